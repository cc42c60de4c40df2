"""A small pure-NumPy reference of the closed loop (``docs/model.md``, section 1), written from the
equations independently of the engine, compared step by step with the Rust engine: the paper's
plant, the Lorenz plant, and the interval sums of the control effort and chatter."""


import numpy as np
import pytest

import lylatherm_env as L


def sizes(n):
    """The paper's network for a plant of dimension n: n inputs, nine hidden layers of 10."""
    return [n] + [10] * 9 + [n]


def unpack(theta, n):
    """Canonical layout -> list of V matrices, V_j of shape (L_j + 1, L_(j+1)), columns stacked."""
    layers, offset = [], 0
    layer_sizes = sizes(n)
    for n_in, n_out in zip(layer_sizes[:-1], layer_sizes[1:]):
        size = (n_in + 1) * n_out
        layers.append(theta[offset:offset + size].reshape(n_out, n_in + 1).T)
        offset += size
    return layers


def swish(y):
    s = 1.0 / (1.0 + np.exp(-y))
    return y * s, s + y * s * (1.0 - s)


def network_and_gradient(x, theta, e):
    """Phi(x, theta) and Phi'^T e (eq. DNN and eq. DNN Gradient)."""
    layers = unpack(theta, len(x))
    inputs, slopes, a = [], [], x
    for j, V in enumerate(layers):
        aug = np.append(a, 1.0)
        inputs.append(aug)
        z = V.T @ aug
        if j < len(layers) - 1:
            a, slope = swish(z)
            slopes.append(slope)
        else:
            a = z
    grads, delta = [None] * len(layers), e.copy()
    for j in reversed(range(len(layers))):
        grads[j] = np.outer(inputs[j], delta)  # d(e.Phi)/dV_j
        if j > 0:
            delta = (layers[j][:-1] @ delta) * slopes[j - 1]
    gradient = np.concatenate([g.T.ravel() for g in grads])  # vec stacks columns
    return a, gradient


def f(x):
    """The paper's plant."""
    x1, x2, x3, x4, x5 = x
    return np.array([
        5 * np.tanh(50 * x1) * x5**2 + np.cos(x4),
        np.cos(20 * x3) + 2 * np.sin(x1 * x2) * np.sin(x4 * x5),
        10 * np.exp(-25 * x4**2) * x3 - 0.1 * x3**3,
        2 * np.sin(15 * (x1 * x5 - x2 * x3)),
        -x1 * x5 + 5 * np.tanh(20 * (x2 - x4)),
    ])


def x_desired(t):
    return np.array([np.sin(2 * t), -np.cos(t), np.sin(3 * t) + np.cos(-2 * t),
                     np.sin(t) - np.cos(-0.5 * t), np.sin(-t)])


def x_desired_rate(t):
    return np.array([2 * np.cos(2 * t), np.sin(t), 3 * np.cos(3 * t) - 2 * np.sin(2 * t),
                     np.cos(t) + 0.5 * np.sin(0.5 * t), -np.cos(t)])


def lorenz(x, sigma=10.0, rho=28.0, beta=8.0 / 3.0):
    return np.array([sigma * (x[1] - x[0]), x[0] * (rho - x[2]) - x[1], x[0] * x[1] - beta * x[2]])


def lorenz_desired(t, r=5.0, w=1.0, h=25.0):
    return np.array([r * np.sin(w * t), r * np.cos(w * t), h + 0.5 * r * np.sin(2 * w * t)])


def lorenz_desired_rate(t, r=5.0, w=1.0):
    return np.array([r * w * np.cos(w * t), -r * w * np.sin(w * t), r * w * np.cos(2 * w * t)])


PAPER = dict(drift=f, x_d=x_desired, x_d_rate=x_desired_rate, x0=[0.0, -1.0, 3.0, -3.0, 3.0])
LORENZ = dict(drift=lorenz, x_d=lorenz_desired, x_d_rate=lorenz_desired_rate, x0=[0.5, 5.5, 25.5])


def krstic(theta, m, theta_bar, eps):
    """eq. (projection definition) with P = |theta|^2 - theta_bar^2."""
    P = theta @ theta - theta_bar**2
    grad = 2 * theta
    if P < 0 or grad @ m <= 0:
        return m
    h = min(1.0, P / eps)
    return m - h * (grad @ m) * grad / (grad @ grad)


def reference_run(theta, increments, k_t, law, dt=1e-4, k_e=100.0, gamma=1.0, sigma=0.001,
                  theta_bar=100.0, eps_rel=0.1, plant=PAPER):
    """The loop from the equations; returns the states, the final weights and the sums of
    |u|^2 and |u_k - u_(k-1)|^2."""
    c0, cx, ctheta, ce = law
    p = theta.size
    eps = eps_rel * theta_bar**2
    x = np.array(plant["x0"])
    xs, effort, chatter, previous_u = [], 0.0, 0.0, None
    for k, dW in enumerate(increments):
        t = k * dt
        e = x - plant["x_d"](t)
        phi, g = network_and_gradient(x, theta, e)
        c = c0 + cx * (x @ x) + ctheta * (theta @ theta) + ce * (e @ e)
        mu = c * e
        T = e @ mu
        u = plant["x_d_rate"](t) - k_e * e - phi - 0.5 * (p + 1) * gamma * k_t * mu
        if "u_max" in plant:
            u = np.clip(u, -plant["u_max"], plant["u_max"])
        effort += u @ u
        chatter += 0.0 if previous_u is None else (u - previous_u) @ (u - previous_u)
        previous_u = u
        rho = g + 0.5 * (p + 1) * gamma * k_t * (2 * ctheta * (e @ e) * theta) - sigma * theta
        new = (theta + gamma * krstic(theta, rho * dt, theta_bar, eps)
               + gamma * krstic(theta, np.sqrt(k_t * T) * dW, theta_bar, eps))
        if new @ new > theta_bar**2 + eps:
            new = new * np.sqrt((theta_bar**2 + eps) / (new @ new))
        xs.append(x)
        x = x + (plant["drift"](x) + u) * dt
        theta = new
    return np.array(xs), theta, effort, chatter


@pytest.mark.parametrize("case", ["S1", "S2", "S3", "S4"])
@pytest.mark.parametrize("theta_bar", [100.0, 14.3])
def test_engine_matches_numpy_reference_step_by_step(case, theta_bar):
    steps, dt = 2000, 1e-4
    theta0 = L.published_initial_weights()  # |theta0| = 14.15: theta_bar = 14.3 exercises projection
    rng = np.random.default_rng(7)
    increments = rng.standard_normal((steps, theta0.size)) * np.sqrt(dt)
    k_t, law = L.case_action(case)
    if case != "S1":
        k_t = 0.3  # ten times the paper's, so that noise and projection matter over 0.2 s
    result = L.simulate("paper", case, k_t=k_t, seed=0, initial_weights=theta0, increments=increments,
                        record_stride=1, t_f=steps * dt, theta_bar=theta_bar)
    xs, theta, _, _ = reference_run(theta0, increments, k_t, L.law_tuple(law), theta_bar=theta_bar)
    assert result.trajectories.x.shape == xs.shape
    np.testing.assert_allclose(result.trajectories.x, xs, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(result.final_weights, theta, rtol=1e-10, atol=1e-12)
    if theta_bar < 20:
        assert result.projected_steps > 0 or case == "S1"


@pytest.mark.parametrize("case", ["S1", "S2", "S4"])
def test_lorenz_plant_matches_the_numpy_reference_and_so_do_effort_and_chatter(case):
    """The Lorenz plant (n = 3, p = 953) through the same loop, stepped in the env's intervals;
    the engine's sums of |u|^2 and |u_k - u_(k-1)|^2 against the reference's."""
    steps, dt = 1500, 1e-4
    config = L.resolve_config("paper", plant="lorenz", t_f=steps * dt)
    rng = np.random.default_rng(3)
    theta0 = rng.standard_normal(config.parameter_count) * 0.1
    increments = rng.standard_normal((steps, theta0.size)) * np.sqrt(dt)
    k_t, law = L.case_action(case)
    k_t = 0.0 if case == "S1" else 0.05
    run = L._core.Simulation(config, 0, theta0)
    effort = chatter = 0.0
    for start in range(0, steps, 500):  # three intervals: chatter carries across them
        report = run.advance(500, k_t, L.law_tuple(law), "off", increments[start:start + 500])
        effort += report.sum_u_sq
        chatter += report.sum_du_sq
    xs, theta, effort_ref, chatter_ref = reference_run(theta0, increments, k_t, L.law_tuple(law),
                                                       plant=LORENZ)
    assert not run.divergence and run.step_index == steps
    np.testing.assert_allclose(run.weights, theta, rtol=1e-10, atol=1e-12)
    assert effort == pytest.approx(effort_ref, rel=1e-10)
    assert chatter == pytest.approx(chatter_ref, rel=1e-10) and chatter > 0
    totals = run.totals()
    assert totals.sum_u_sq == pytest.approx(effort_ref, rel=1e-10)
    recorded = L.simulate("paper", case, k_t=k_t, plant="lorenz", t_f=steps * dt, initial_weights=theta0,
                          increments=increments, record_stride=1)
    np.testing.assert_allclose(recorded.trajectories.x, xs, rtol=1e-10, atol=1e-12)


def test_the_actuator_limit_saturates_u_as_the_reference_loop_does():
    steps, dt, u_max = 1000, 1e-4, 200.0  # u saturates in 15% of the steps, all in the initial transient
    theta0 = L.published_initial_weights()
    rng = np.random.default_rng(5)
    increments = rng.standard_normal((steps, theta0.size)) * np.sqrt(dt)
    k_t, law = 0.3, (9.0, 0.0, 0.0, 0.0)
    r = L.simulate("paper", "S2", k_t=k_t, initial_weights=theta0, increments=increments, record_stride=1,
                   t_f=steps * dt, u_max=u_max)
    assert np.max(np.abs(r.trajectories.u)) <= u_max
    xs, theta, effort, _ = reference_run(theta0, increments, k_t, law, plant={**PAPER, "u_max": u_max})
    np.testing.assert_allclose(r.trajectories.x, xs, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(r.final_weights, theta, rtol=1e-10, atol=1e-12)
    assert 0.1 < np.mean(np.any(np.abs(r.trajectories.u) >= u_max, axis=1)) < 0.2
    run = L._core.Simulation(L.resolve_config("paper", t_f=0.1, u_max=u_max), 0, theta0)
    report = run.advance(1000, k_t, law, "off", increments)
    assert report.saturated_fraction == pytest.approx(np.mean(np.any(np.abs(r.trajectories.u) >= u_max, axis=1)))
    assert report.sum_u_sq == pytest.approx(effort, rel=1e-12) and report.mean_u_sq <= 5 * u_max**2


def vdp_ring(mu=1.0, kappa=1.0, amplitude=2.0, w=1.0, n=6):
    """The Van der Pol ring of n / 2 oscillators, written from its equations."""
    m = n // 2
    phases = 2 * np.pi * np.arange(m) / m

    def drift(x):
        q, p = x[0::2], x[1::2]
        out = np.empty(n)
        out[0::2] = p
        out[1::2] = mu * (1 - q**2) * p - q + kappa * (np.roll(q, 1) - 2 * q + np.roll(q, -1))
        return out

    def x_d(t):
        out = np.empty(n)
        out[0::2] = amplitude * np.sin(w * t + phases)
        out[1::2] = amplitude * w * np.cos(w * t + phases)
        return out

    def x_d_rate(t):
        out = np.empty(n)
        out[0::2] = amplitude * w * np.cos(w * t + phases)
        out[1::2] = -amplitude * w**2 * np.sin(w * t + phases)
        return out

    return dict(drift=drift, x_d=x_d, x_d_rate=x_d_rate, x0=x_d(0.0) + 0.1)


@pytest.mark.parametrize("n", [4, 10])
@pytest.mark.parametrize("case", ["S1", "S2"])
def test_the_van_der_pol_ring_matches_the_numpy_reference(case, n):
    """A plant of any dimension: the ring's drift, wave and default x0 from their equations
    (with other parameters than the defaults), through the same loop."""
    steps, dt = 1500, 1e-4
    fields = dict(vdp_mu=1.5, vdp_coupling=0.7, vdp_amplitude=1.2, vdp_frequency=2.0)
    ring = vdp_ring(1.5, 0.7, 1.2, 2.0, n)
    default_x0 = vdp_ring(n=n)["x0"]
    config = L.resolve_config("paper", plant=f"vdp-ring-{n}", t_f=steps * dt, **fields)
    np.testing.assert_allclose(config.x0, default_x0, rtol=0, atol=1e-15)
    ring["x0"] = config.x0
    assert config.dimension == n and config.parameter_count == (n + 1) * 10 + 8 * 110 + 11 * n
    rng = np.random.default_rng(n)
    theta0 = rng.standard_normal(config.parameter_count) * 0.1
    increments = rng.standard_normal((steps, theta0.size)) * np.sqrt(dt)
    k_t, law = L.case_action(case)
    k_t = 0.0 if case == "S1" else 0.05
    r = L.simulate("paper", case, k_t=k_t, plant=f"vdp-ring-{n}", t_f=steps * dt, initial_weights=theta0,
                   increments=increments, record_stride=1, **fields)
    xs, theta, _, _ = reference_run(theta0, increments, k_t, L.law_tuple(law), plant=ring)
    assert not r.diverged
    np.testing.assert_allclose(r.trajectories.x, xs, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(r.final_weights, theta, rtol=1e-10, atol=1e-12)
