"""The robust modifications and anti-windup (``docs/model.md``, section 8) against a NumPy reference
written from the equations, and the properties the section derives."""

import math
import os
import sys

import numpy as np
import pytest

import lylatherm_env as L

sys.path.insert(0, os.path.dirname(__file__))  # the reference loop's helpers (tests import in importlib mode)
from test_reference_loop import PAPER, krstic, network_and_gradient  # noqa: E402


def robust_reference_run(theta, increments, k_t, law, u_max, anti_windup="off", dead_zone=0.0,
                         e_modification=0.0, dt=1e-4, k_e=100.0, gamma=1.0, sigma=0.001,
                         theta_bar=100.0, eps_rel=0.1):
    """The paper's loop with an actuator limit and the modifications of section 8, from the
    equations. Returns the states, the final weights, and per step: eps, the deficit, whether
    u saturated and whether theta was updated."""
    c0, cx, ctheta, ce = law
    p = theta.size
    eps_layer = eps_rel * theta_bar**2
    x = np.array(PAPER["x0"])
    e_d = np.zeros_like(x)
    xs, epss, deficits, saturated, updated, phis, gains = [], [], [], [], [], [], []
    for k, dW in enumerate(increments):
        t = k * dt
        e = x - PAPER["x_d"](t)
        augmented = anti_windup in ("augmented", "augmented-freeze")
        eps = e - e_d if augmented else e
        phi, gradient = network_and_gradient(x, theta, eps)
        c = c0 + cx * (x @ x) + ctheta * (theta @ theta) + ce * (eps @ eps)
        mu = c * eps
        T = eps @ mu
        gain = k_e + 0.5 * (p + 1) * gamma * k_t * c  # the loop's gain g
        u_cmd = PAPER["x_d_rate"](t) - gain * e - phi
        u = np.clip(u_cmd, -u_max, u_max)
        sat = bool(np.any(u != u_cmd))
        adapts = not (dead_zone > 0 and eps @ eps < dead_zone**2)
        if anti_windup in ("freeze", "augmented-freeze") and sat:
            gradient = np.zeros_like(gradient)
        leakage = sigma + e_modification * np.sqrt(eps @ eps)
        rho = gradient + 0.5 * (p + 1) * gamma * k_t * (2 * ctheta * (eps @ eps) * theta) - leakage * theta
        if adapts:
            new = (theta + gamma * krstic(theta, rho * dt, theta_bar, eps_layer)
                   + gamma * krstic(theta, np.sqrt(k_t * T) * dW, theta_bar, eps_layer))
            if new @ new > theta_bar**2 + eps_layer:
                new = new * np.sqrt((theta_bar**2 + eps_layer) / (new @ new))
        else:
            new = theta
        xs.append(x)
        epss.append(eps)
        deficits.append(u - u_cmd)
        saturated.append(sat)
        updated.append(adapts)
        phis.append(phi)
        gains.append(gain)
        x = x + (PAPER["drift"](x) + u) * dt
        if augmented:
            e_d = e_d + dt * (-gain * e_d + (u - u_cmd))
        theta = new
    return dict(x=np.array(xs), theta=theta, eps=np.array(epss), deficit=np.array(deficits),
                saturated=np.array(saturated), updated=np.array(updated), phi=np.array(phis),
                gain=np.array(gains))


STEPS, DT, U_MAX, K_T, LAW = 1000, 1e-4, 200.0, 0.3, (9.0, 0.0, 0.0, 0.0)


def engine_and_reference(**modifications):
    theta0 = L.published_initial_weights()
    rng = np.random.default_rng(5)
    increments = rng.standard_normal((STEPS, theta0.size)) * np.sqrt(DT)
    r = L.simulate("paper", "S2", k_t=K_T, initial_weights=theta0, increments=increments, record_stride=1,
                   t_f=STEPS * DT, u_max=U_MAX, **modifications)
    reference = robust_reference_run(theta0, increments, K_T, LAW, U_MAX, **modifications)
    return r, reference


@pytest.mark.parametrize("modifications", [
    dict(anti_windup="augmented"),
    dict(anti_windup="freeze"),
    dict(anti_windup="augmented-freeze"),
    dict(dead_zone=0.6),
    dict(e_modification=0.5),
    dict(anti_windup="augmented", dead_zone=0.6, e_modification=0.5),
], ids=["augmented", "freeze", "augmented-freeze", "dead_zone", "e_modification", "all"])
def test_each_modification_matches_the_numpy_reference_step_by_step(modifications):
    r, ref = engine_and_reference(**modifications)
    np.testing.assert_allclose(r.trajectories.x, ref["x"], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(r.final_weights, ref["theta"], rtol=1e-10, atol=1e-12)
    # Both branches of every switch are exercised.
    assert 0 < ref["saturated"].mean() < 1
    if "dead_zone" in modifications:
        assert 0 < ref["updated"].mean() < 1


def test_the_augmented_error_obeys_the_unsaturated_error_recursion():
    """Section 8.1: eps_(k+1) - eps_k = dt (f - Phi - g eps_k) minus the reference's Euler remainder,
    with g = ke + 1/2 (p+1) gamma kT c the loop's gain, whatever the deficit (on the reference loop,
    with the weight noise on)."""
    theta0 = L.published_initial_weights()
    rng = np.random.default_rng(5)
    increments = rng.standard_normal((STEPS, theta0.size)) * np.sqrt(DT)
    ref = robust_reference_run(theta0, increments, K_T, LAW, U_MAX, anti_windup="augmented")
    x, eps, phi, gain = ref["x"], ref["eps"], ref["phi"], ref["gain"]
    t = np.arange(STEPS - 1) * DT
    remainder = np.array([PAPER["x_d"](s + DT) - PAPER["x_d"](s) - DT * PAPER["x_d_rate"](s) for s in t])
    drift = np.array([PAPER["drift"](xk) for xk in x[:-1]])
    predicted = eps[:-1] + DT * (drift - phi[:-1] - gain[:-1, None] * eps[:-1]) - remainder
    assert ref["saturated"].any() and np.abs(ref["deficit"]).max() > 1.0
    np.testing.assert_allclose(predicted, eps[1:], rtol=0, atol=1e-12)
    # The true error does not obey it: the deficit is in e, not in eps.
    e = x - np.array([PAPER["x_d"](s) for s in np.arange(STEPS) * DT])
    assert np.abs(e[1:] - (e[:-1] + DT * (drift - phi[:-1] - gain[:-1, None] * e[:-1]) - remainder)).max() > 1e-4


def test_without_a_limit_the_augmented_error_changes_no_bit():
    base = L.simulate("paper", "S2", seed=3, t_f=0.2, k_t=0.3)
    augmented = L.simulate("paper", "S2", seed=3, t_f=0.2, k_t=0.3, anti_windup="augmented")
    assert float(base.rms_e).hex() == float(augmented.rms_e).hex()
    np.testing.assert_array_equal(base.final_weights, augmented.final_weights)


def test_anti_windup_keeps_the_weights_inside_the_ball_where_the_paper_law_winds_up():
    """The issue's case: simulate("paper", "S2", seed=3, t_f=2, k_t=0.3, u_max=300) winds the weights
    up to the ball's edge; the augmented error keeps them near the unsaturated loop's. (A shorter
    run of it: the first 0.5 s, where the winding-up happens.)"""
    common = dict(seed=3, t_f=0.5, k_t=0.3)
    free = L.simulate("paper", "S2", **common)
    wound = L.simulate("paper", "S2", u_max=300.0, **common)
    held = L.simulate("paper", "S2", u_max=300.0, anti_windup="augmented", **common)
    assert wound.max_theta_norm > 90.0
    assert held.max_theta_norm < 2 * free.max_theta_norm
    assert held.rms_f < 10 * free.rms_f


def test_bad_modifications_are_refused_naming_the_field():
    with pytest.raises(ValueError, match="anti_windup"):
        L.simulate("paper", "S2", t_f=0.01, anti_windup="hedge")
    with pytest.raises(ValueError, match="dead_zone"):
        L.simulate("paper", "S2", t_f=0.01, dead_zone=-1.0)
    with pytest.raises(ValueError, match="e_modification"):
        L.simulate("paper", "S2", t_f=0.01, e_modification=float("nan"))
    with pytest.raises(ValueError, match="adaptive_substeps"):
        L.simulate("paper", "S2", t_f=0.01, anti_windup="augmented", adaptive_substeps=2)


def test_snapshots_carry_the_augmented_error():
    config = L.resolve_config("paper", t_f=0.2, u_max=150.0, anti_windup="augmented")
    run = L._core.Simulation(config, 1, None)
    run.advance(500, 0.3, LAW, "off", None)
    copy = L._core.simulation_from_snapshot(run.to_snapshot())
    a = run.advance(500, 0.3, LAW, "off", None)
    b = copy.advance(500, 0.3, LAW, "off", None)
    assert a.sum_e_sq == b.sum_e_sq and np.array_equal(run.weights, copy.weights)


def test_the_certificate_reports_what_it_covers():
    nominal = L.certify("paper", case="S2", u_max=100.0, sensor_noise_std=0.01)
    assert nominal.ingredients == ["sensor_noise", "saturation"]
    assert nominal.covered == ["sensor_noise"] and "saturation" in nominal.not_covered
    assert nominal.admissible and not nominal.extended_admissible  # the nominal scope still says yes
    extended = L.certify("paper", case="S2", u_max=100.0, sensor_noise_std=0.01, anti_windup="augmented",
                         certificate_scope="extended")
    # The augmented error bounds (eps, theta~), but x's domain needs sup |e_D|: covered only under
    # the explicit hypothesis deficit_bound (docs/model.md, 8.4).
    assert extended.covered == ["sensor_noise"] and "deficit_bound" in extended.not_covered["saturation"]
    assert not extended.admissible
    assumed = L.certify("paper", case="S2", u_max=100.0, sensor_noise_std=0.01, anti_windup="augmented",
                        certificate_scope="extended", deficit_bound=300.0)
    assert assumed.covered == ["sensor_noise", "saturation"] and assumed.admissible
    # The frozen gradient's cross term is bounded through the projection (docs/model.md, 8.1), with
    # L over |x| <= state_bound; the bound it leads to, about 1e25, is far outside: not covered.
    both = L.certify("paper", case="S2", u_max=100.0, anti_windup="augmented-freeze", certificate_scope="extended",
                     deficit_bound=300.0)
    assert both.covered == ["saturation"] and "state_bound" in both.not_covered["anti_windup_freeze"]
    assert both.ultimate_error_bound > 1e24 and not both.admissible
    # b1 gains a^2 / ke, a = L (theta_bar + r), L = sqrt(sum_j ((1.1 r)^(k-j) |u_j|)^2) the
    # network's bound of |Phi'| (checked against its Jacobian in the Rust tests).
    r, k, layer_input, total = math.sqrt(100.0**2 * 1.1), 9, math.sqrt(1000.0**2 + 1.0), 0.0
    for j in range(k + 1):
        total += ((1.1 * r) ** (k - j) * layer_input) ** 2
        layer_input = math.sqrt((r * layer_input) ** 2 + 1.0)
    a = math.sqrt(total) * (100.0 + r)
    plain = L.certify("paper", case="S2", u_max=100.0, anti_windup="augmented", certificate_scope="extended",
                      deficit_bound=300.0)
    assert both.b1_known - plain.b1_known == pytest.approx(a * a / 100.0, rel=1e-12)
    freeze = L.certify("paper", case="S2", u_max=100.0, anti_windup="freeze", certificate_scope="extended")
    assert set(freeze.not_covered) == {"saturation", "anti_windup_freeze"} and not freeze.admissible
    # Sensor noise: b1 grows with kT through the gain g = ke + 1/2 (p+1) gamma kT c.
    b1 = [L.certify("paper", case="S2", k_t=k, sensor_noise_std=0.01).b1_known for k in (0.0, 0.1, 1.0)]
    assert b1[0] < b1[1] < b1[2]
    # ... and through the weight noise's Ito term at the measured error, 1/2 gamma (p+1) kT c n s^2:
    # at the top of LyLATherm-Noisy-v0's range 4.95, against 2.50 for the -g n term.
    k_t, s = 2.209, 0.01
    g = 100 + 0.5 * 996 * k_t * 9
    noisy = L.certify("paper", case="S2", k_t=k_t, sensor_noise_std=s)
    assert noisy.b1_known == pytest.approx(5 + 0.5 * 5 * g * g * s * s * 1e-4 + 0.5 * 996 * k_t * 9 * 5 * s * s,
                                           rel=1e-12)
    assert noisy.ultimate_error_bound == pytest.approx(223, abs=1)


def test_disturbed_v1_is_v0_with_the_anti_windup_the_extended_certificate_and_the_approximation_reward():
    import gymnasium as gym

    with pytest.warns(DeprecationWarning, match="out of date"):  # Gymnasium's versioning convention
        gym.make("LyLATherm-Disturbed-v0")
    for version, anti_windup in ((1, "augmented"), (2, "augmented-freeze")):
        _assert_disturbed_is_v0_with(version, anti_windup)


def _assert_disturbed_is_v0_with(version, anti_windup):
    import gymnasium as gym

    v1 = gym.make(f"LyLATherm-Disturbed-v{version}", t_f=0.5).unwrapped
    v0_with_remedies = gym.make("LyLATherm-Disturbed-v0", t_f=0.5, anti_windup=anti_windup,
                                certificate_scope="extended",
                                reward_weights={"tracking_rms": 1.0, "approximation_rms": 0.01}).unwrapped
    assert type(v1).__name__ == f"LyLAThermDisturbedV{version}Env"
    o1, _ = v1.reset(seed=3)
    o0, _ = v0_with_remedies.reset(seed=3)
    assert np.array_equal(o1, o0)
    for a in (0.5, -0.3, 1.0):
        s1, s0 = v1.step(np.array([a], np.float32)), v0_with_remedies.step(np.array([a], np.float32))
        assert np.array_equal(s1[0], s0[0]) and s1[1] == s0[1]
        info = s1[4]
        # Saturation is covered only under an assumed deficit_bound, which the task does not make.
        assert info["covered"] is False and info["ultimate_error_bound"] > 0
        assert info["reward_terms"]["approximation_rms"] > 0


def test_disturbed_v2_keeps_the_weights_in_where_v1_winds_them_up_at_kt_0():
    # Held-out seed 10031 at kT = 0 (action -1) over the whole episode: v1's augmented error
    # alone lets the saturated transient wind the weights to the ball's edge (the shielded
    # policy's blow-up, docs/results.md); v2's frozen gradient keeps them at the loop's size.
    import gymnasium as gym

    peaks, approximation = {}, {}
    for version in (1, 2):
        env = gym.make(f"LyLATherm-Disturbed-v{version}").unwrapped
        env.reset(seed=10031)
        norms, done = [], False
        while not done:
            _, _, terminated, truncated, info = env.step(np.array([-1.0], np.float32))
            norms.append(info["theta_norm"])
            done = terminated or truncated
        peaks[version], approximation[version] = max(norms), info["episode_rms_f"]
    assert peaks[1] > 100.0 and approximation[1] > 1e6
    assert peaks[2] < 20.0 and approximation[2] < 100.0

