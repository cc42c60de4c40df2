"""Property-based tests: generated configurations, actions and bytes at every public entry point.

Each call either works (and then every number it returns is finite) or raises a
``LyLAThermError`` (a ``ValueError``) and leaves the state unchanged. A Rust panic would surface
as ``pyo3_runtime.PanicException`` (a ``BaseException``), which these tests treat as a failure.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import lylatherm_env as L
from lylatherm_env import _core
from lylatherm_env.envs.vector import LyLAThermVectorEnv

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

wild_floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, -1.0, 1e300, math.nan, math.inf, -math.inf]),
)
wild_values = st.one_of(wild_floats, st.integers(-(2**70), 2**70), st.booleans(), st.text(max_size=5),
                        st.none(), st.lists(wild_floats, max_size=6))

# Field values that keep runs tiny (at most a few hundred steps) when they are valid.
FIELDS = {
    "dt": st.one_of(st.sampled_from([1e-4, 5e-3, 1e-2]), wild_values),
    "t_f": st.one_of(st.sampled_from([0.002, 0.01, 0.02]), wild_values),
    "k_e": st.one_of(st.floats(0, 2e3), wild_values),
    "gamma": st.one_of(st.floats(0, 10), wild_values),
    "sigma": wild_values,
    "theta_bar": st.one_of(st.floats(0, 1e3), wild_values),
    "eps_rel": wild_values,
    "k_t": st.one_of(st.floats(0, 1e3), wild_values),
    "c0": wild_values,
    "cx": wild_values,
    "ctheta": wild_values,
    "ce": wild_values,
    "activation": st.one_of(st.sampled_from(["swish", "tanh", "relu"]), wild_values),
    "hidden_layers": st.one_of(st.integers(-2, 70), wild_values),
    "width": st.one_of(st.integers(-2, 5000), wild_values),
    "feedforward": st.one_of(st.sampled_from(["analytic", "integrated", "x"]), wild_values),
    "ito_compensation": wild_values,
    "projection": st.one_of(st.sampled_from(["krstic", "radial-shrink", "none?"]), wild_values),
    "state_bound": wild_values,
    "x0": st.one_of(st.lists(st.floats(-10, 10), min_size=5, max_size=5), wild_values),
    "off_trajectory_after_update": st.one_of(st.integers(-1, 500), st.none(), wild_values),
    "certificate_rate": wild_values,
    "not_a_field": wild_values,
}
overrides = st.dictionaries(st.sampled_from(sorted(FIELDS)), st.none()).flatmap(
    lambda keys: st.fixed_dictionaries({k: FIELDS[k] for k in keys}))


def small(config):
    """Whether a configuration is cheap enough to run here (a few hundred thousand flops)."""
    return config["steps"] * config["parameter_count"] <= 5e6


@SETTINGS
@given(overrides=overrides, seed=st.integers(0, 2**64 - 1), case=st.sampled_from(["S1", "S2", "S4"]))
def test_generated_configurations_run_or_raise_a_named_error(overrides, seed, case):
    base = {"t_f": 0.01, "dt": 1e-3}
    try:
        config = L.resolve_config("paper", **{**base, **overrides})
    except L.LyLAThermError as error:
        assert str(error)
        return
    if not small(config):
        return
    try:
        r = L.simulate("paper", case, seed=seed, **{**base, **overrides})
    except L.LyLAThermError as error:  # e.g. Kaiming weights outside a tiny projection ball
        assert str(error)
        return
    tracking = (r.rms_e, r.rms_f, r.final_e, r.final_f)
    if r.steps == 0:
        # Diverged at its first step: no step was committed, and the tracking metrics are NaN by
        # design (never a perfect score), with the divergence reported.
        assert r.diverged and r.divergence.step == 0 and all(math.isnan(v) for v in tracking)
        tracking = ()
    for value in (*tracking, r.off_rms, r.max_theta_norm):
        assert math.isfinite(value)
    assert np.all(np.isfinite(r.final_weights))


@SETTINGS
@given(k_t=wild_floats, law=st.tuples(wild_floats, wild_floats, wild_floats, wild_floats),
       steps=st.integers(0, 40))
def test_generated_actions_on_the_stepper(k_t, law, steps):
    run = _core.Simulation(L.resolve_config("paper", t_f=0.003), 1)
    before = run.weights
    try:
        raw = run.advance(steps, k_t, law)
    except L.LyLAThermError:
        assert np.array_equal(run.weights, before) and run.step_index == 0
        return
    assert all(math.isfinite(raw[k]) for k in ("sum_e_sq", "sum_f_sq", "sum_temperature"))
    assert np.all(np.isfinite(run.state)) and np.all(np.isfinite(run.weights))


actions = st.one_of(
    hnp.arrays(st.sampled_from([np.float32, np.float64, np.int64, np.bool_]),
               hnp.array_shapes(min_dims=0, max_dims=3, max_side=6), elements=None),
    hnp.arrays(np.float32, st.just((1,)), elements=st.floats(-1, 1, width=32)),
    st.lists(wild_floats, max_size=3),
    wild_values,
)


@SETTINGS
@given(action=actions)
def test_generated_actions_on_the_env(action):
    env = L.LyLAThermEnv(t_f=0.02, control_interval=0.005)
    env.reset(seed=0)
    weights = env._simulation.weights
    try:
        obs, reward, terminated, truncated, info = env.step(action)
    except L.LyLAThermError as error:
        assert "action" in str(error)
        assert np.array_equal(env._simulation.weights, weights) and env._simulation.step_index == 0
        return
    assert env.observation_space.contains(obs) and math.isfinite(reward)


@SETTINGS
@given(action=actions)
def test_generated_actions_on_the_vector_env(action):
    envs = LyLAThermVectorEnv(2, t_f=0.02, control_interval=0.005)
    envs.reset(seed=0)
    before = [e.weights for e in envs.sub_envs]
    try:
        obs, rewards, *_ = envs.step(action)
    except L.LyLAThermError as error:
        assert "actions" in str(error)
        assert all(np.array_equal(e.weights, w) for e, w in zip(envs.sub_envs, before))
        return
    assert envs.observation_space.contains(obs) and np.all(np.isfinite(rewards))


@SETTINGS
@given(action=actions)
def test_generated_actions_on_the_sb3_adapter(action):
    pytest.importorskip("stable_baselines3")
    from lylatherm_env.integrations.sb3 import LyLAThermVecEnv

    venv = LyLAThermVecEnv(2, t_f=0.02, control_interval=0.005)
    venv.reset()
    try:
        obs, rewards, dones, infos = venv.step(action)
    except L.LyLAThermError:
        return
    assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rewards))


@SETTINGS
@given(data=st.binary(max_size=400))
def test_generated_bytes_are_refused_as_snapshots(data):
    with pytest.raises(L.LyLAThermError):
        _core.simulation_from_snapshot(data)


@SETTINGS
@given(position=st.integers(0, 10**6), flip=st.integers(1, 255))
def test_damaged_snapshots_are_refused(position, flip):
    """The snapshot's CRC-32 detects every error burst of up to 32 bits."""
    good = _core.Simulation(L.resolve_config("paper", t_f=0.003), 2).to_snapshot()
    damaged = bytearray(good)
    damaged[position % len(damaged)] ^= flip
    with pytest.raises(L.SnapshotError):
        _core.simulation_from_snapshot(bytes(damaged))


@SETTINGS
@given(options=st.dictionaries(st.sampled_from(["initial_weights", "law", "case", "other"]), wild_values,
                               max_size=2), seed=st.one_of(st.integers(-5, 2**64), st.none()))
def test_generated_reset_options(options, seed):
    env = L.LyLAThermEnv(t_f=0.02, control_interval=0.005)
    try:
        env.reset(seed=seed, options=options)
    except L.LyLAThermError as error:
        assert str(error)
        return
    assert env.observation_space.contains(env._observation())


@SETTINGS
@given(seed=st.one_of(st.integers(-5, 2**65), st.lists(st.integers(-2, 5), max_size=3), wild_values))
def test_generated_vector_seeds(seed):
    envs = LyLAThermVectorEnv(2, t_f=0.02, control_interval=0.005)
    try:
        obs, _ = envs.reset(seed=seed)
    except L.LyLAThermError as error:
        assert "seed" in str(error)
        return
    assert envs.observation_space.contains(obs)
