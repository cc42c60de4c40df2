"""The plant as a configuration choice: the Lorenz system in every entry point, the paper plant's
named coefficients, and the typed configuration."""

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lylatherm_env as L
from lylatherm_env.envs.vector import LyLAThermVectorEnv

LORENZ = dict(plant="lorenz", t_f=0.3, control_interval=0.05)


def test_lorenz_runs_in_simulate_with_its_own_dimension_and_streams():
    r = L.simulate("paper", "S2", plant="lorenz", seed=4, t_f=0.5, record_stride=100)
    assert not r.diverged and r.config.dimension == 3
    assert r.config.parameter_count == 4 * 10 + 8 * 11 * 10 + 11 * 3
    assert r.trajectories.x.shape == (50, 3) and r.trajectories.u.shape == (50, 3)
    np.testing.assert_array_equal(r.trajectories.x[0], [0.5, 5.5, 25.5])
    again = L.simulate("paper", "S2", plant="lorenz", seed=4, t_f=0.5)
    assert again.rms_e == r.rms_e and np.array_equal(again.final_weights, r.final_weights)
    many = L.simulate_many([{"case": "S2", "plant": "lorenz", "seed": s, "t_f": 0.5} for s in (4, 5)])
    assert many[0].rms_e == r.rms_e and many[1].rms_e != r.rms_e
    points = L._core.off_trajectory_points(r.config)
    np.testing.assert_array_equal(points, np.random.RandomState(42).rand(3, 90).T - 0.5)


def test_lorenz_parameters_are_fields_and_change_the_run():
    base = L.simulate("paper", "S1", plant="lorenz", seed=1, t_f=0.2)
    faster = L.simulate("paper", "S1", plant="lorenz", lorenz_rho=35.0, seed=1, t_f=0.2)
    assert faster.config.lorenz_rho == 35.0 and faster.rms_f != base.rms_f
    # A parameter of a plant that is not configured is refused, whatever the order of the keys.
    with pytest.raises(L.OutOfRangeError, match='lorenz_rho applies to plant "lorenz"'):
        L.simulate("paper", "S1", lorenz_rho=35.0, t_f=0.01)
    ok = L.resolve_config("paper", lorenz_rho=30.0, plant="lorenz")
    assert ok.plant == "lorenz" and ok.lorenz_rho == 30.0
    with pytest.raises(L.ShapeError, match="x0 has length 5, expected 3"):
        L.resolve_config("paper", plant="lorenz", x0=[0.0] * 5)


def test_the_paper_plant_coefficients_are_overridable_and_default_to_the_paper():
    default = L.simulate("paper", "S1", seed=2, t_f=0.2)
    same = L.simulate("paper", "S1", seed=2, t_f=0.2, paper_a1=5.0, paper_b5=20.0)
    assert same.rms_e == default.rms_e
    changed = L.simulate("paper", "S1", seed=2, t_f=0.2, paper_a1=6.0)
    assert changed.rms_f != default.rms_f


@pytest.mark.parametrize("action_mode", ["k_t", "k_t+law"])
def test_lorenz_env_passes_the_gymnasium_checker(action_mode):
    env = gym.make("LyLATherm-v0", action_mode=action_mode, **LORENZ)
    assert env.observation_space.shape == (13,)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


def test_lorenz_through_overrides_and_make_vec_equals_single_envs():
    single = gym.make("LyLATherm-v0", overrides={"plant": "lorenz"}, t_f=0.3, control_interval=0.05)
    assert single.unwrapped.config.plant == "lorenz"
    envs = gym.make_vec("LyLATherm-v0", num_envs=3, **LORENZ)
    assert isinstance(envs, LyLAThermVectorEnv) and envs.observation_space.shape == (3, 13)
    obs, _ = envs.reset(seed=7)
    rng = np.random.default_rng(1)
    actions = [rng.uniform(-1, 1, (3, 1)).astype(np.float32) for _ in range(5)]
    rows = [obs]
    for a in actions:
        rows.append(envs.step(a)[0])
    for i in range(3):
        env = L.LyLAThermEnv(**LORENZ)
        o, _ = env.reset(seed=7 + i)
        assert np.array_equal(o, rows[0][i])
        for k, a in enumerate(actions):
            o = env.step(a[i])[0]
            assert np.array_equal(o, rows[k + 1][i]), (i, k)


def test_lorenz_in_the_sb3_adapter_and_its_snapshots():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    from lylatherm_env.integrations.sb3 import LyLAThermVecEnv

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(L.LyLAThermEnv(**LORENZ))
    venv = LyLAThermVecEnv(2, **LORENZ)
    venv.seed(3)
    assert venv.reset().shape == (2, 13)
    env = L.LyLAThermEnv(**LORENZ)
    env.reset(seed=2)
    env.step(np.array([0.5], np.float32))
    state = env.get_state()
    clone = pickle.loads(pickle.dumps(env))
    a, b = env.step(np.array([0.1], np.float32)), clone.step(np.array([0.1], np.float32))
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    env.set_state(state)
    assert np.array_equal(env.step(np.array([0.1], np.float32))[0], a[0])
    # The run's configuration, plant parameters included, travels with the snapshot.
    with pytest.raises(L.SnapshotError, match="different configuration"):
        L.LyLAThermEnv(**LORENZ, lorenz_rho=30.0).set_state(state)


def test_the_configuration_is_a_typed_object_and_a_mapping():
    config = L.resolve_config("paper", dt=5e-5)
    assert isinstance(config, L.Config) and config == L.Config("paper", dt=5e-5)
    assert config.dt == 5e-5 and config["dt"] == 5e-5 and config.steps == 600_000
    assert config.activation == "swish" and config.x0 == [0.0, -1.0, 3.0, -3.0, 3.0]
    assert set(L.CONFIG_FIELDS) | {"steps", "parameter_count", "dimension"} == set(dict(config))
    assert config.replace(k_e=50.0).k_e == 50.0 and config.k_e == 100.0
    assert pickle.loads(pickle.dumps(config)) == config
    assert "dt=5e-05" in repr(config)
    published = L.resolve_config("published-code")
    assert published.activation == "tanh" and published.off_trajectory_after_update == 5500
    with pytest.raises(KeyError):
        config["nope"]
    for name, kind, doc in L._core.CONFIG_SCHEMA:
        assert doc and name in L.CONFIG_FIELDS
        value = getattr(config, name)
        expected = {"float": float, "int": int, "bool": bool, "str": str, "list[float]": list,
                    "tuple[float, float]": tuple, "int | None": (int, type(None))}[kind]
        assert isinstance(value, expected), (name, kind, value)
