"""Reliability: snapshots, pickling, subprocess vector envs, threads, and long divergence runs."""

import copy
import pickle
from concurrent.futures import ThreadPoolExecutor

import gymnasium as gym
import numpy as np
import pytest

import lylatherm_env as L
from lylatherm_env.envs.snapshots import STATE_VERSION
from lylatherm_env.envs.vector import LyLAThermVectorEnv

FAST = dict(t_f=0.3, control_interval=0.05)


def steps(env, actions):
    out = []
    for a in actions:
        obs, r, te, tr, _ = env.step(a)
        out.append((obs, r, te, tr))
        if np.any(te) or np.any(tr):
            if not isinstance(env, LyLAThermVectorEnv):
                env.reset()
    return out


def same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        for u, v in zip(x, y):
            assert np.array_equal(u, v)


ACTIONS = [np.array([v], np.float32) for v in np.linspace(-1, 1, 9)]


def test_get_state_set_state_continue_bit_identically_including_the_generator():
    env = L.LyLAThermEnv(render_mode="rgb_array", **FAST)
    env.reset(seed=3)
    steps(env, ACTIONS[:3])
    state = env.get_state()
    first = steps(env, ACTIONS)  # crosses an episode end: the next run seed comes from np_random
    history = list(env._history)
    env.set_state(state)
    same(first, steps(env, ACTIONS))
    assert list(env._history) == history
    # A fresh env with the same arguments takes the state too.
    other = L.LyLAThermEnv(render_mode="rgb_array", **FAST)
    other.set_state(state)
    same(first, steps(other, ACTIONS))


def test_set_state_refuses_bad_states_and_leaves_the_env_unchanged():
    env = L.LyLAThermEnv(**FAST)
    env.reset(seed=0)
    state = env.get_state()
    weights = env._simulation.weights
    bad_states = [
        {**state, "run": state["run"][:-9]},
        {**state, "run": b"\x00" * 40},
        {**state, "k_t": float("nan")},
        {**state, "law": {"c9": 1.0}},
        {k: v for k, v in state.items() if k != "law"},
        {**state, "np_random": {"bit_generator": "NoSuchGenerator"}},
        "not a state",
    ]
    for bad in bad_states:
        with pytest.raises(L.LyLAThermError):
            env.set_state(bad)
        assert np.array_equal(env._simulation.weights, weights)
    with pytest.raises(L.SnapshotError, match="different configuration"):
        L.LyLAThermEnv(t_f=0.3, k_e=50.0).set_state(state)


def test_pickle_and_deepcopy_continue_bit_identically():
    env = L.LyLAThermEnv(**FAST)
    env.reset(seed=8)
    steps(env, ACTIONS[:2])
    clones = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    reference = steps(env, ACTIONS)
    for clone in clones:
        same(reference, steps(clone, ACTIONS))


def test_vector_env_state_pickle_and_deepcopy():
    envs = LyLAThermVectorEnv(3, **FAST)
    envs.reset(seed=2)
    batch = [np.full((3, 1), v, np.float32) for v in np.linspace(-1, 1, 8)]
    steps(envs, batch[:3])
    state = envs.get_state()
    clones = [pickle.loads(pickle.dumps(envs)), copy.deepcopy(envs)]
    reference = steps(envs, batch)
    for clone in clones:
        same(reference, steps(clone, batch))
    envs.set_state(state)
    same(reference, steps(envs, batch))


def test_async_vector_env_equals_sync_vector_env():
    make = [lambda: L.LyLAThermEnv(**FAST)] * 3
    sync = gym.vector.SyncVectorEnv(make)
    asynchronous = gym.vector.AsyncVectorEnv(make)
    try:
        actions = [np.full((3, 1), v, np.float32) for v in np.linspace(-1, 1, 9)]
        results = []
        for envs in (sync, asynchronous):
            envs.reset(seed=5)
            results.append(steps(envs, actions))
        same(*results)
        assert asynchronous.call("get_state")[0]["version"] == STATE_VERSION
    finally:
        asynchronous.close()
        sync.close()


def test_sb3_subproc_vec_env_equals_dummy_vec_env():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    make = [lambda: L.LyLAThermEnv(**FAST)] * 2
    out = []
    for cls in (DummyVecEnv, SubprocVecEnv):
        venv = cls(make)
        try:
            venv.seed(4)
            rows = [venv.reset()]
            for v in np.linspace(-1, 1, 8):
                obs, rewards, dones, infos = venv.step(np.full((2, 1), v, np.float32))
                rows.append((obs, rewards, dones))
            out.append(rows)
            assert venv.env_method("get_state")[1]["version"] == STATE_VERSION
        finally:
            venv.close()
    # DummyVecEnv keeps rewards in float32, SubprocVecEnv in float64: compare in float32.
    for a, b in zip(*out):
        for u, v in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)):
            assert np.array_equal(np.asarray(u, np.float32), np.asarray(v, np.float32))


def test_envs_in_several_python_threads_equal_sequential_runs():
    def episode(seed):
        env = L.LyLAThermEnv(t_f=0.5, control_interval=0.05)
        obs, _ = env.reset(seed=seed)
        rows = [obs]
        for v in np.linspace(-1, 1, 10):
            rows.append(env.step(np.array([v], np.float32))[0])
        return np.array(rows)

    sequential = [episode(s) for s in range(6)]
    with ThreadPoolExecutor(max_workers=3) as pool:
        threaded = list(pool.map(episode, range(6)))
    for a, b in zip(sequential, threaded):
        assert np.array_equal(a, b)


def test_a_thousand_extreme_episodes_report_every_divergence():
    """Random and extreme actions, shield off: divergence is a termination with its reason and
    no NaN ever reaches an observation or a reward."""
    n, per_env = 50, 20
    envs = LyLAThermVectorEnv(n, action_mode="k_t+law", shield="off", k_t_max=1e3,
                              autoreset_mode="SameStep", t_f=0.05, control_interval=0.01)
    rng = np.random.default_rng(0)
    envs.reset(seed=0)
    episodes = np.zeros(n, dtype=int)
    diverged = 0
    while episodes.min() < per_env:
        kind = rng.integers(3)
        if kind == 0:
            actions = rng.uniform(-1, 1, (n, 5))
        elif kind == 1:
            actions = rng.choice([-1.0, 1.0], (n, 5))
        else:
            actions = np.ones((n, 5))
        obs, rewards, terminated, truncated, info = envs.step(actions.astype(np.float32))
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rewards))
        assert envs.observation_space.contains(obs)
        for i in np.flatnonzero(terminated):
            final = info["final_info"]
            assert final["_divergence"][i] and final["divergence"]["reason"][i] in (
                "state_not_finite", "state_out_of_bound", "weights_not_finite", "output_not_finite")
            assert np.all(np.isfinite(info["final_obs"][i]))
        diverged += int(terminated.sum())
        episodes += terminated | truncated
    assert episodes.sum() >= 1000
    assert diverged > 0
