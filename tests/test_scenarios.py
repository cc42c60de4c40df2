"""Scenario ingredients: off by default and then bit-identical to the paper's task, each on its
own stream, each doing what its field says; the registered task family; the schedule mode."""

import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lylatherm_env as L
from lylatherm_env.tasks.registry import FAMILY

OFF = dict(x0_spread=0.0, weight_scale_range=(1.0, 1.0), sensor_noise_std=0.0, u_max=math.inf,
           disturbance_rate=0.0, disturbance_noise_std=0.0, change_field="", change_rate=0.0,
           reference_switch_rate=0.0)


def bits(r):
    return [float(v).hex() for v in (r.rms_e, r.rms_f, r.off_rms, r.final_e)] + [r.final_weights.tobytes()]


@pytest.mark.parametrize("case", ["S1", "S2", "S4"])
def test_every_ingredient_off_gives_the_paper_task_bit_for_bit(case):
    assert bits(L.simulate("paper", case, seed=5, t_f=0.3, **OFF)) == bits(L.simulate("paper", case, seed=5, t_f=0.3))


def test_each_ingredient_has_its_own_stream():
    """Turning an ingredient on shifts neither the initial weights, nor the Wiener increments'
    draws, nor another ingredient's draws."""
    base = L.resolve_config("paper", t_f=0.5)
    weights = L._core.Simulation(base, 7).weights
    sensor = L._core.Simulation(base.replace(sensor_noise_std=0.1), 7)
    both = L._core.Simulation(base.replace(sensor_noise_std=0.1, disturbance_rate=5.0, disturbance_amplitude=1.0,
                                     x0_spread=0.2, reference_switch_rate=1.0), 7)
    for run in (sensor, both):
        np.testing.assert_array_equal(run.weights, weights)
    # The first sensor noise sample (measured minus true state) is the same with the others on.
    np.testing.assert_array_equal(sensor.measured_state - sensor.state,
                                  both.measured_state - both.state + 0.0 * (both.state - sensor.state))
    assert not np.array_equal(both.state, sensor.state)  # x0 was drawn
    # The disturbance sequence does not depend on the sensor noise or the state.
    dist = base.replace(disturbance_rate=5.0, disturbance_amplitude=1.0, disturbance_duration=0.05)
    a = L._core.Simulation(dist, 3)
    b = L._core.Simulation(dist.replace(sensor_noise_std=0.05, k_e=200.0), 3)
    for _ in range(10):
        ra = a.advance(100, 0.0, (9.0, 0.0, 0.0, 0.0))
        rb = b.advance(100, 0.0, (9.0, 0.0, 0.0, 0.0))
        assert ra.disturbance_norm == rb.disturbance_norm


def test_sensor_noise_is_seen_by_the_controller_and_not_by_the_metrics():
    config = L.resolve_config("paper", t_f=0.2, sensor_noise_std=0.02)
    samples = np.array([(lambda r: r.measured_state - r.state)(L._core.Simulation(config, s)) for s in range(400)])
    assert abs(samples.mean()) < 4 * 0.02 / math.sqrt(samples.size)
    assert samples.std() == pytest.approx(0.02, rel=0.05)
    r = L.simulate("paper", "S2", seed=1, t_f=0.2, sensor_noise_std=0.02, record_stride=1)
    tr = r.trajectories
    np.testing.assert_allclose(tr.e, tr.x - tr.x_d, rtol=0, atol=1e-15)  # the recorded error is the true one
    assert r.rms_e == pytest.approx(math.sqrt(np.mean(np.sum(tr.e**2, axis=1))), rel=1e-12)
    clean = L.simulate("paper", "S2", seed=1, t_f=0.2)
    assert r.rms_e != clean.rms_e and r.config.sensor_noise_std == 0.02  # the controller saw the noise


def test_disturbances_events_and_band_limited_noise():
    config = L.resolve_config("paper", t_f=20.0, disturbance_rate=2.0, disturbance_amplitude=3.0,
                              disturbance_duration=0.2)
    run = L._core.Simulation(config, 11)
    norms = [run.advance(100, 0.0, (9.0, 0.0, 0.0, 0.0)).disturbance_norm for _ in range(199)]
    assert max(norms) <= 3.0 * math.sqrt(5) and 0.0 in norms and max(norms) > 0
    active = np.mean(np.array(norms) > 0)
    assert 0.15 < active < 0.55  # events of 0.2 s at 2 per second: about 1 - exp(-0.4) = 0.33 of the time
    noise = L.resolve_config("paper", t_f=1.0, disturbance_noise_std=0.5, disturbance_noise_bandwidth=2.0)
    values = np.array([L._core.Simulation(noise, s).advance(1, 0.0, (9.0, 0.0, 0.0, 0.0)).disturbance_norm
                       for s in range(300)])
    # |d| of five stationary N(0, 0.25) coordinates: mean square 5 * 0.25.
    assert np.mean(values**2) == pytest.approx(1.25, rel=0.12)


def test_plant_changes_jump_within_their_range_and_drift_linearly():
    config = L.resolve_config("paper", t_f=10.0, change_field="paper_a1", change_rate=1.0, change_range=(2.0, 4.0))
    run = L._core.Simulation(config, 2)
    values = [run.advance(10_000, 0.0, (9.0, 0.0, 0.0, 0.0)).plant_parameter for _ in range(10)]  # 1 s each
    jumped = [v for v in values if v != 5.0]  # 5 is the nominal value, before the first jump
    assert all(2.0 <= v <= 4.0 for v in jumped) and len(set(jumped)) > 2
    assert values[-1] != 5.0 and values[: len(values) - len(jumped)] == [5.0] * (len(values) - len(jumped))
    drift = L.resolve_config("paper", t_f=2.0, change_field="paper_a1", change_drift=1.5, change_range=(0.0, 7.0))
    run = L._core.Simulation(drift, 2)
    assert run.advance(10_000, 0.0, (9.0, 0.0, 0.0, 0.0)).plant_parameter == pytest.approx(6.5, rel=1e-9)
    assert run.advance(10_000, 0.0, (9.0, 0.0, 0.0, 0.0)).plant_parameter == 7.0
    base = L.simulate("paper", "S1", seed=1, t_f=1.0)
    changed = L.simulate("paper", "S1", seed=1, t_f=1.0, change_field="paper_a1", change_drift=-5.0,
                         change_range=(0.0, 5.0))
    assert changed.rms_f != base.rms_f
    with pytest.raises(L.UnknownNameError, match="change_field"):
        L.resolve_config("paper", change_field="lorenz_rho")
    with pytest.raises(L.OutOfRangeError, match="change_rate"):
        L.resolve_config("paper", change_rate=1.0)


def test_a_switching_reference_keeps_its_phase_and_with_unit_factors_is_the_reference():
    unit = L.simulate("paper", "S1", seed=3, t_f=2.0, record_stride=1, reference_switch_rate=5.0)
    plain = L.simulate("paper", "S1", seed=3, t_f=2.0, record_stride=1)
    np.testing.assert_allclose(unit.trajectories.x_d, plain.trajectories.x_d, rtol=1e-11, atol=1e-12)
    switching = L.simulate("paper", "S1", seed=3, t_f=2.0, record_stride=1, reference_switch_rate=5.0,
                           reference_frequency_range=(0.5, 2.0))
    steps = np.abs(np.diff(switching.trajectories.x_d, axis=0)).max()
    assert steps < 1e-3  # the phase is continuous: no jump at a switch
    assert not np.allclose(switching.trajectories.x_d, plain.trajectories.x_d)


def test_initial_conditions_are_drawn_per_run_and_can_be_set_at_reset():
    config = L.resolve_config("paper", x0_spread=0.3, weight_scale_range=(0.5, 2.0))
    plain = L.resolve_config("paper")
    for seed in range(20):
        run = L._core.Simulation(config, seed)
        assert np.all(np.abs(run.state - np.array(config.x0)) <= 0.3)
        ratio = run.weight_norm / L._core.Simulation(plain, seed).weight_norm
        assert 0.5 <= ratio <= 2.0
    assert not np.array_equal(L._core.Simulation(config, 1).state, L._core.Simulation(config, 2).state)
    np.testing.assert_array_equal(L._core.Simulation(config, 1).state, L._core.Simulation(config, 1).state)
    env = L.LyLAThermEnv(x0_spread=0.3)
    obs, _ = env.reset(seed=0, options={"x0": [0.1, 0.2, 0.3, 0.4, 0.5]})
    np.testing.assert_array_equal(env._simulation.state, [0.1, 0.2, 0.3, 0.4, 0.5])
    with pytest.raises(L.ShapeError, match="x0"):
        env.reset(options={"x0": [0.0, 0.0]})


@pytest.mark.parametrize("spec", FAMILY, ids=[s.id for s in FAMILY])
def test_every_task_of_the_family_passes_the_checkers_and_its_batch_equals_single_envs(spec):
    env = gym.make(spec.id, t_f=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # Gymnasium's notice that a newer version of a task exists (Disturbed-v0 beside v1).
        warnings.filterwarnings("ignore", message=".*is out of date", category=DeprecationWarning)
        check_env(env.unwrapped, skip_render_check=True)
        pytest.importorskip("stable_baselines3")
        from stable_baselines3.common.env_checker import check_env as sb3_check_env

        sb3_check_env(gym.make(spec.id, t_f=0.5))
    assert spec.ingredients in type(env.unwrapped).__doc__ and spec.reward in type(env.unwrapped).__doc__
    envs = gym.make_vec(spec.id, num_envs=2, t_f=0.5)
    obs, _ = envs.reset(seed=4)
    actions = [np.full((2, 1), v, np.float32) for v in (-0.5, 0.2, 0.9, 0.0, -1.0)]
    rows = [envs.step(a) for a in actions]
    for i in range(2):
        single = gym.make(spec.id, t_f=0.5).unwrapped
        o, _ = single.reset(seed=4 + i)
        assert np.array_equal(o, obs[i])
        for k, a in enumerate(actions):
            o, r, _, _, _ = single.step(a[i])
            assert np.array_equal(o, rows[k][0][i]) and r == rows[k][1][i]
    clone = pickle.loads(pickle.dumps(single))
    assert type(clone) is type(single)


def test_snapshots_continue_bit_identically_with_every_ingredient_on():
    kwargs = dict(t_f=1.0, control_interval=0.05, sensor_noise_std=0.01, u_max=80.0, disturbance_rate=3.0,
                  disturbance_amplitude=5.0, disturbance_duration=0.1, disturbance_noise_std=0.5,
                  change_field="paper_b5", change_rate=2.0, change_range=(10.0, 30.0), reference_switch_rate=2.0,
                  reference_amplitude_range=(0.8, 1.2), x0_spread=0.2)
    env = L.LyLAThermEnv(**kwargs)
    env.reset(seed=9)
    for v in (0.1, -0.3, 0.5):
        env.step(np.array([v], np.float32))
    state = env.get_state()
    after = [env.step(np.array([v], np.float32)) for v in np.linspace(-1, 1, 8)]
    env.set_state(state)
    again = [env.step(np.array([v], np.float32)) for v in np.linspace(-1, 1, 8)]
    for a, b in zip(after, again):
        assert np.array_equal(a[0], b[0]) and a[1] == b[1] and a[4]["plant_parameter"] == b[4]["plant_parameter"]
    assert {"saturated_fraction", "disturbance_norm", "plant_parameter", "reference_amplitude"} <= set(after[0][4])


def test_the_schedule_mode_fixes_the_schedule_with_the_first_action():
    env = L.LyLAThermEnv(action_mode="schedule", t_f=1.0)
    env.reset(seed=0)
    first = env.task.action.encode_schedule(2.0, 0.5, 0.2)
    _, _, _, _, info = env.step(first)
    assert info["k_t"] == pytest.approx(2.0, rel=1e-6)  # kT(0) = kT0
    for k in range(1, 6):
        _, _, _, _, info = env.step(np.array([-1.0, -1.0, -1.0], np.float32))  # ignored
        expected = 0.2 + (2.0 - 0.2) * math.exp(-0.1 * k / 0.5)
        assert info["k_t"] == pytest.approx(expected, rel=1e-5)
    obs, _ = env.reset(seed=1)
    _, _, _, _, info = env.step(np.array([-1.0, 0.0, -1.0], np.float32))
    assert info["k_t"] == 0.0  # a new episode chooses anew
