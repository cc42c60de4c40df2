"""The bound ``rho0`` of the network's Taylor remainder (``docs/model.md``, section 3.1) against
the exact remainder ``Phi(x, theta*) - Phi(x, theta_hat) - Phi'(x, theta_hat) theta~`` of a NumPy
reference network, written here from eq. (DNN) independently of the engine (the network of
``tests/test_reference_loop.py`` for any layer sizes, with a forward-mode derivative), on 10,000
random points of the weight ball and the state bound per network; and the three levels of
``certify`` (section 3.2)."""

import numpy as np
import pytest

import lylatherm_env as L


def activation(name, y):
    """Value and derivative of the hidden activation."""
    if name == "swish":
        s = 0.5 * (1.0 + np.tanh(0.5 * y))  # sigmoid, without overflow
        return y * s, s + y * s * (1.0 - s)
    t = np.tanh(y)
    return t, 1.0 - t * t


def unpack(theta, sizes):
    """Canonical layout -> the V matrices, V_j of shape (L_j + 1, L_(j+1)), columns stacked."""
    layers, offset = [], 0
    for n_in, n_out in zip(sizes[:-1], sizes[1:]):
        size = (n_in + 1) * n_out
        layers.append(theta[offset:offset + size].reshape(n_out, n_in + 1).T)
        offset += size
    assert offset == theta.size
    return layers


def network_and_directional_derivative(x, theta, d, sizes, act):
    """Phi(x, theta) and Phi'(x, theta) d by forward-mode differentiation of eq. (DNN)."""
    layers, directions = unpack(theta, sizes), unpack(d, sizes)
    a, da = x, np.zeros_like(x)
    for j, (V, dV) in enumerate(zip(layers, directions)):
        aug, daug = np.append(a, 1.0), np.append(da, 0.0)
        z = V.T @ aug
        dz = dV.T @ aug + V.T @ daug
        if j < len(layers) - 1:
            value, slope = activation(act, z)
            a, da = value, slope * dz
        else:
            a, da = z, dz
    return a, da


def sizes_of(config):
    n = len(config.x0)
    return [n] + [config.width] * config.hidden_layers + [n]


def coefficients(certificate):
    return np.array([certificate.remainder_a0, certificate.remainder_a1, certificate.remainder_a2])


def random_in_ball(rng, p, radius):
    """A point of the ball |v| <= radius: a random direction, the radius uniform in [0, radius]."""
    v = rng.standard_normal(p)
    return v / np.linalg.norm(v) * radius * rng.uniform()


def worst_ratio(preset, count, seed, state_scale=1.0, **overrides):
    """max over random points of |R| / (rho0(|x|) |theta~|^2), and the same for rounding: the
    largest |R| the bound must still cover after the rounding of the three terms."""
    config = L.Config(preset, **overrides)
    sizes, act = sizes_of(config), config.activation
    a0, a1, a2 = coefficients(L.certify(preset, **overrides))
    r = np.sqrt(config.theta_bar**2 * (1.0 + config.eps_rel))
    p = sum((i + 1) * o for i, o in zip(sizes[:-1], sizes[1:]))
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(count):
        theta_hat = random_in_ball(rng, p, r)
        theta_star = random_in_ball(rng, p, config.theta_bar)
        x = random_in_ball(rng, sizes[0], config.state_bound * state_scale)
        d = theta_star - theta_hat
        phi_hat, jd = network_and_directional_derivative(x, theta_hat, d, sizes, act)
        phi_star, _ = network_and_directional_derivative(x, theta_star, d, sizes, act)
        remainder = np.linalg.norm(phi_star - phi_hat - jd)
        rounding = 1e-12 * (np.linalg.norm(phi_star) + np.linalg.norm(phi_hat) + np.linalg.norm(jd))
        X = np.linalg.norm(x)
        bound = (a2 * X * X + a1 * X + a0) * (d @ d)
        assert remainder <= bound + rounding, (x, remainder, bound)
        worst = max(worst, remainder / bound)
    return worst


def test_the_forward_mode_derivative_is_the_finite_difference():
    """The oracle's own check: Phi' d against a central difference."""
    rng = np.random.default_rng(0)
    sizes = [5, 10, 10, 5]
    p = sum((i + 1) * o for i, o in zip(sizes[:-1], sizes[1:]))
    for act in ("swish", "tanh"):
        theta, d, x = rng.standard_normal(p) * 0.5, rng.standard_normal(p), rng.standard_normal(5)
        _, jd = network_and_directional_derivative(x, theta, d, sizes, act)
        h = 1e-6
        plus, _ = network_and_directional_derivative(x, theta + h * d, d, sizes, act)
        minus, _ = network_and_directional_derivative(x, theta - h * d, d, sizes, act)
        assert np.allclose((plus - minus) / (2 * h), jd, rtol=1e-6, atol=1e-8)


SMALL = dict(hidden_layers=1, width=2, theta_bar=1.0)


@pytest.mark.parametrize("preset, overrides, state_scale", [
    ("paper", {}, 1.0),                                   # the paper's network, |x| <= 1000
    ("published-code", {}, 1.0),                          # tanh
    ("paper", SMALL, 0.003),                              # a small network, |x| <= 3
    ("paper", dict(SMALL, activation="tanh"), 0.003),
    ("paper", dict(hidden_layers=2, width=3, theta_bar=2.0), 0.002),
])
def test_rho0_is_never_below_the_exact_remainder(preset, overrides, state_scale):
    worst_ratio(preset, 10_000, seed=1, state_scale=state_scale, **overrides)


def test_the_bound_is_not_vacuous_on_a_small_network():
    """On one hidden layer of two the worst of 10,000 random points reaches a tenth of the bound,
    so a bound ten times too small would fail the test above."""
    assert worst_ratio("paper", 10_000, seed=2, state_scale=0.003, **SMALL) > 0.1


def test_no_hidden_layer_means_no_remainder():
    c = L.certify("paper", hidden_layers=0)
    assert coefficients(c).tolist() == [0.0, 0.0, 0.0]


def whole_margin_by_hand(certificate, preset="paper", **overrides):
    """b0 - b2 - rho(sqrt(alpha2/alpha1 (|z(0)|^2 + b1/b2))) from the theorem's formulas
    (``docs/model.md``, section 3.2), with the a-priori |z(0)|."""
    config = L.Config(preset, **overrides)
    a0, a1, a2 = coefficients(certificate)
    xd = certificate.reference_bound
    r = np.sqrt(config.theta_bar**2 * (1.0 + config.eps_rel))
    e0 = np.linalg.norm(config.x0) + xd  # x0_spread = 0 here
    z0_sq = e0**2 + (config.theta_bar + r) ** 2
    b2, gamma = config.certificate_rate, config.gamma
    b1 = config.eps_bar**2 / (2 * config.k_e) + certificate.b1_known
    s = np.sqrt(max(1, 1 / gamma) / min(1, 1 / gamma) * (z0_sq + b1 / b2))
    rho = (a2 * (s + xd) ** 2 + a1 * (s + xd) + a0) * s
    return certificate.extended_gain_margin - rho


def test_the_paper_preset_is_necessary_only_blocked_by_the_remainder():
    c = L.certify("paper", case="S2")
    assert c.admissible and c.level == "necessary-only"
    assert c.whole_margin == pytest.approx(whole_margin_by_hand(c), rel=1e-12)
    assert c.whole_margin < -1e40 and c.set_margin < 0
    assert c.blocking_term == "the remainder's a2 (s + x_d_bar)^2 s"
    assert c.eps_bar == 0.0 and c.b1 == pytest.approx(5.0)
    # No eps_bar rescues it: it only enlarges b1.
    assert L.certify("paper", case="S2", eps_bar=10.0).whole_margin < c.whole_margin
    assert L.certify("paper", case="S4").level == "inadmissible"


CERTIFIED = dict(hidden_layers=1, width=2, theta_bar=1.0, k_e=2000.0, sigma=2000.0, certificate_rate=100.0)


def test_a_small_network_in_a_small_ball_with_large_gains_is_certified():
    c = L.certify("paper", case="S2", **CERTIFIED)
    assert c.level == "certified" and c.blocking_term == ""
    assert 0 < c.whole_margin == pytest.approx(whole_margin_by_hand(c, **CERTIFIED), rel=1e-12)
    assert 0 < c.certified_probability <= 0.95 and c.certified_radius <= c.domain_radius
    # The same with an assumed eps_bar large enough to block it, by the computed amount.
    rough = dict(CERTIFIED, eps_bar=1e4)
    c = L.certify("paper", case="S2", **rough)
    assert c.level == "necessary-only" and c.whole_margin < 0
    assert c.whole_margin == pytest.approx(whole_margin_by_hand(c, **rough), rel=1e-12)


@pytest.mark.parametrize("switch, name", [
    (dict(ito_compensation=False), "ito_compensation_off"),
    (dict(adaptation_gradient=False), "adaptation_gradient_off"),
    (dict(projection="radial-shrink", post_step_clamp=False), "projection_without_clamp"),
])
def test_a_switch_that_breaks_the_proof_is_not_covered_and_blocks_certification(switch, name):
    c = L.certify("paper", case="S2", **switch)
    assert c.ingredients == [name] and name in c.not_covered and c.not_covered[name]
    assert c.admissible and c.level == "necessary-only"  # the nominal shield's set is unchanged
    certified = L.certify("paper", case="S2", **CERTIFIED, **switch)
    assert certified.whole_margin > 0 and certified.level == "necessary-only"
    assert certified.blocking_term.startswith("an active ingredient or switch")
    assert L.certify("paper", case="S2", certificate_scope="extended", **switch).level == "inadmissible"


def test_the_published_code_has_all_three_switches():
    c = L.certify("published-code", case="S2")
    assert list(c.not_covered) == ["adaptation_gradient_off", "ito_compensation_off", "projection_without_clamp"]
    assert c.admissible and c.level == "necessary-only"
