"""The native batched env and the stable-baselines3 adapter against single LyLAThermEnv's."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import lylatherm_env as L
from lylatherm_env.envs.vector import LyLAThermVectorEnv

# Short episodes so that resets happen: 6 env steps of 0.05 s each.
FAST = dict(t_f=0.3, control_interval=0.05)


def single_rollouts(n, seed, actions, mode="next", **kwargs):
    """What N single envs seeded seed + i give under the vector env's autoreset rules."""
    out = []
    for i in range(n):
        env = L.LyLAThermEnv(**kwargs)
        obs, _ = env.reset(seed=seed + i)
        rows = [(obs, 0.0, False, False)]
        pending_reset = False
        for a in actions:
            if mode == "next" and pending_reset:
                obs, _ = env.reset()
                rows.append((obs, 0.0, False, False))
                pending_reset = False
                continue
            obs, r, te, tr, info = env.step(a[i])
            if mode == "same" and (te or tr):
                final = obs
                obs, _ = env.reset()
                rows.append((obs, r, te, tr, final))
            else:
                rows.append((obs, r, te, tr))
            pending_reset = te or tr
        out.append(rows)
    return out


def random_actions(n, steps, dim=1, seed=0, low=-1.0):
    rng = np.random.default_rng(seed)
    return [rng.uniform(low, 1.0, (n, dim)).astype(np.float32) for _ in range(steps)]


def test_make_vec_returns_the_native_env_with_gymnasium_1_conventions():
    envs = gym.make_vec("LyLATherm-v0", num_envs=3, **FAST)
    assert isinstance(envs, LyLAThermVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.single_observation_space == L.LyLAThermEnv(**FAST).observation_space
    assert envs.observation_space.shape == (3, 19)
    assert envs.action_space.shape == (3, 1)
    obs, info = envs.reset(seed=0)
    assert envs.observation_space.contains(obs)
    assert info["_run_seed"].all()


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("action_mode", ["k_t", "k_t+law"])
def test_sub_env_i_equals_a_single_env_seeded_seed_plus_i_over_whole_episodes(threads, action_mode):
    n, seed = 4, 11
    dim = 1 if action_mode == "k_t" else 5
    actions = random_actions(n, 20, dim)
    envs = LyLAThermVectorEnv(n, threads=threads, action_mode=action_mode, **FAST)
    assert envs.threads == threads
    obs, _ = envs.reset(seed=seed)
    got = [[(obs[i], 0.0, False, False)] for i in range(n)]
    for a in actions:
        obs, r, te, tr, _ = envs.step(a)
        for i in range(n):
            got[i].append((obs[i], r[i], te[i], tr[i]))
    want = single_rollouts(n, seed, actions, action_mode=action_mode, **FAST)
    resets = 0
    for i in range(n):
        for k, (g, w) in enumerate(zip(got[i], want[i])):
            assert np.array_equal(g[0], w[0]), (i, k)
            assert g[1:] == w[1:4], (i, k)
            resets += bool(w[3])
    assert resets >= n * 2  # every sub-env went through at least two episodes


def test_divergence_terminates_sub_envs_and_they_autoreset():
    n, seed = 3, 5
    kwargs = dict(k_t_max=1e4, shield="off", **FAST)  # unshielded huge gains: some runs blow up
    actions = random_actions(n, 12, low=0.5)
    envs = LyLAThermVectorEnv(n, **kwargs)
    obs, _ = envs.reset(seed=seed)
    terminated = 0
    rows = []
    for a in actions:
        obs, r, te, tr, info = envs.step(a)
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(r))
        terminated += int(te.sum())
        if te.any():
            i = int(np.flatnonzero(te)[0])
            assert info["divergence"]["_reason"][i] and info["divergence"]["reason"][i]
        rows.append((obs.copy(), r.copy(), te.copy()))
    assert terminated > 0
    want = single_rollouts(n, seed, actions, **kwargs)
    for i in range(n):
        for k, (obs, r, _) in enumerate(rows):
            assert np.array_equal(obs[i], want[i][k + 1][0]) and r[i] == want[i][k + 1][1]


def test_same_step_autoreset_reports_final_obs():
    n, seed = 2, 3
    actions = random_actions(n, 8)
    envs = LyLAThermVectorEnv(n, autoreset_mode=AutoresetMode.SAME_STEP, **FAST)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    envs.reset(seed=seed)
    want = single_rollouts(n, seed, actions, mode="same", **FAST)
    seen_final = 0
    for k, a in enumerate(actions):
        obs, r, te, tr, info = envs.step(a)
        for i in range(n):
            w = want[i][k + 1]
            assert np.array_equal(obs[i], w[0]) and r[i] == w[1]
            if te[i] or tr[i]:
                assert info["_final_obs"][i]
                assert np.array_equal(info["final_obs"][i], w[4])
                seen_final += 1
    assert seen_final == n


def test_disabled_autoreset_needs_a_reset_mask():
    envs = LyLAThermVectorEnv(2, autoreset_mode="Disabled", **FAST)
    envs.reset(seed=0)
    for _ in range(6):
        _, _, te, tr, _ = envs.step(np.zeros((2, 1), np.float32))
    assert (te | tr).all()
    with pytest.raises(L.RunFinishedError, match="reset_mask"):
        envs.step(np.zeros((2, 1), np.float32))
    mask = np.array([True, False])
    before = envs.sub_envs[1].time
    obs, info = envs.reset(options={"reset_mask": mask})
    assert envs.sub_envs[0].time == 0.0 and envs.sub_envs[1].time == before
    assert info["_run_seed"].tolist() == [True, False]
    with pytest.raises(L.ShapeError, match="reset_mask"):
        envs.reset(options={"reset_mask": np.array([1, 0])})


def test_bad_actions_raise_before_any_sub_env_moves():
    envs = LyLAThermVectorEnv(3, **FAST)
    envs.reset(seed=0)
    envs.step(np.zeros((3, 1), np.float32))
    before = [e.weights.copy() for e in envs.sub_envs]
    bad = np.zeros((3, 1), np.float32)
    bad[2, 0] = np.nan
    with pytest.raises(L.OutOfRangeError, match=r"actions\[2, 0\]"):
        envs.step(bad)
    bad[2, 0] = 1.5
    with pytest.raises(L.OutOfRangeError, match=r"allowed \[-1, 1\]"):
        envs.step(bad)
    with pytest.raises(L.ShapeError, match="actions has shape"):
        envs.step(np.zeros((2, 1), np.float32))
    with pytest.raises(L.WrongTypeError, match="dtype"):
        envs.step(np.array([["a"], ["b"], ["c"]]))
    for e, w in zip(envs.sub_envs, before):
        assert np.array_equal(e.weights, w)
    with pytest.raises(L.OutOfRangeError, match="num_envs"):
        LyLAThermVectorEnv(0)
    with pytest.raises(L.UnknownNameError, match="autoreset_mode"):
        LyLAThermVectorEnv(2, autoreset_mode="sometimes")


def test_attributes_and_calls_per_sub_env():
    envs = LyLAThermVectorEnv(2, render_mode="rgb_array", **FAST)
    envs.reset(seed=0)
    k = L.certify("paper", case="S2")["k_t_max"]
    assert envs.get_attr("k_t_max") == (k, k)
    envs.set_attr("law", [{"c0": 1.0}, {"c0": 2.0}])
    assert [law["c0"] for law in envs.get_attr("law")] == [1.0, 2.0]
    _, _, _, _, info = envs.step(np.zeros((2, 1), np.float32))
    assert info["law"]["c0"].tolist() == [1.0, 2.0]
    frames = envs.render()
    assert len(frames) == 2 and frames[0].ndim == 3
    with pytest.raises(AttributeError, match="allowed law"):
        envs.set_attr("k_t_max", 1.0)


def test_both_envs_show_their_task_settings_as_attributes():
    kwargs = dict(control_interval=0.05, k_t_max=0.5, action_mode="k_t+law", shield="off", preset="published-code")
    single, batch = L.LyLAThermEnv(**kwargs), LyLAThermVectorEnv(2, **kwargs)
    for env in (single, batch, batch.sub_envs[1]):  # a sub-env answers as a single env would
        assert (env.k_t_max, env.control_interval, env.action_mode, env.shield, env.preset) == (
            0.5, 0.05, "k_t+law", "off", "published-code")
        assert env.inner_steps == env.task.inner_steps and env.config is env.task.config
    with pytest.raises(AttributeError):
        single.k_t_max = 1.0  # read-only: the task is the one place they are kept


# -- stable-baselines3 ----------------------------------------------------------------------

sb3 = pytest.importorskip("stable_baselines3")


def test_sb3_adapter_same_step_semantics_match_single_envs():
    from lylatherm_env.integrations.sb3 import LyLAThermVecEnv

    n, seed = 3, 21
    actions = random_actions(n, 9)
    venv = LyLAThermVecEnv(n, **FAST)
    venv.seed(seed)
    obs = venv.reset()
    want = single_rollouts(n, seed, actions, mode="same", **FAST)
    for i in range(n):
        assert np.array_equal(obs[i], want[i][0][0])
    for k, a in enumerate(actions):
        obs, rewards, dones, infos = venv.step(a)
        assert rewards.dtype == np.float32
        for i in range(n):
            w = want[i][k + 1]
            assert np.array_equal(obs[i], w[0])
            assert rewards[i] == np.float32(w[1])
            assert dones[i] == (w[2] or w[3])
            if dones[i]:
                assert np.array_equal(infos[i]["terminal_observation"], w[4])
                assert infos[i]["TimeLimit.truncated"] == (w[3] and not w[2])
    assert venv.get_attr("k_t_max") == [L.certify("paper", case="S2")["k_t_max"]] * n
    assert venv.env_is_wrapped(gym.Wrapper) == [False] * n
    venv.set_attr("law", {"c0": 3.0}, indices=[1])
    assert [law["c0"] for law in venv.env_method("__getattribute__", "law")] == [9.0, 3.0, 9.0]
    with pytest.raises(L.ShapeError):
        venv.step(np.zeros((n + 1, 1), np.float32))


def test_ppo_trains_on_the_adapter_wrapped_in_vecnormalize_and_vecmonitor(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from lylatherm_env.integrations.sb3 import LyLAThermVecEnv

    venv = VecNormalize(VecMonitor(LyLAThermVecEnv(4, **FAST), str(tmp_path / "monitor")))
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=128)
    assert model.num_timesteps >= 128
    assert (tmp_path / "monitor.monitor.csv").exists()


def test_max_episode_steps_is_a_horizon_in_env_steps():
    envs = gym.make_vec("LyLATherm-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        max_episode_steps=3, autoreset_mode="same_step", **FAST)
    envs.reset(seed=0)
    single = gym.make("LyLATherm-v0", max_episode_steps=3, **FAST)
    single.reset(seed=0)
    for k in range(1, 7):
        obs, rewards, terminated, truncated, info = envs.step(np.zeros((2, 1), np.float32))
        s_obs, s_reward, s_term, s_trunc, _ = single.step(np.zeros(1, np.float32))
        assert list(truncated) == [k % 3 == 0] * 2 and not terminated.any()
        assert s_trunc == (k % 3 == 0)
        if k == 3:  # the first episode step by step; after it only the horizon is compared
            assert np.array_equal(info["final_obs"][0], s_obs) and rewards[0] == s_reward
        elif k < 3:
            assert np.array_equal(obs[0], s_obs) and rewards[0] == s_reward
        if s_trunc:
            single.reset(seed=k)
    state = envs.unwrapped.get_state() if hasattr(envs, "unwrapped") else envs.get_state()
    assert state["episode_steps"] == [0, 0]
    with pytest.raises(L.OutOfRangeError, match="max_episode_steps = 0"):
        LyLAThermVectorEnv(2, max_episode_steps=0)


@pytest.mark.parametrize("mode", ["same_step", "SAME_STEP", "Same_Step", "SameStep", AutoresetMode.SAME_STEP])
def test_autoreset_mode_takes_the_enum_its_value_and_its_name_in_any_case(mode):
    assert LyLAThermVectorEnv(1, autoreset_mode=mode).autoreset_mode == AutoresetMode.SAME_STEP


def test_the_sb3_adapter_takes_a_seed_like_make_vec_env():
    pytest.importorskip("stable_baselines3")
    from lylatherm_env.integrations.sb3 import LyLAThermVecEnv

    seeded = LyLAThermVecEnv(2, seed=7, **FAST).reset()
    later = LyLAThermVecEnv(2, **FAST)
    later.seed(7)
    assert np.array_equal(seeded, later.reset())
