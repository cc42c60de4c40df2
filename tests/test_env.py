import copy
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence

import lylatherm_env as L

FAST = dict(t_f=0.5, control_interval=0.05)


def test_registered_and_reachable_by_module_prefix():
    env = gym.make("LyLATherm-v0", **FAST)
    assert isinstance(env.unwrapped, L.LyLAThermEnv)
    env2 = gym.make("lylatherm_env:LyLATherm-v0", **FAST)
    assert isinstance(env2.unwrapped, L.LyLAThermEnv)


@pytest.mark.parametrize("action_mode", ["k_t", "k_t+law"])
def test_gymnasium_check_env_passes_without_warnings(action_mode):
    env = gym.make("LyLATherm-v0", action_mode=action_mode, **FAST)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


def test_stable_baselines3_check_env_and_short_ppo():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("LyLATherm-v0", **FAST)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(env)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=16, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=64)
    action, _ = model.predict(env.reset(seed=1)[0], deterministic=True)
    assert env.action_space.contains(action)


def rollout(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info["rms_e"]))
        if term or trunc:
            break
    return out


def test_same_seed_same_bits_and_matches_simulate():
    env = L.LyLAThermEnv(**FAST)
    actions = [np.array([0.2], np.float32)] * 10
    assert data_equivalence(rollout(env, 5, actions), rollout(env, 5, actions), exact=True)
    assert not data_equivalence(rollout(env, 5, actions), rollout(env, 6, actions))
    # A constant action equals the scripted rollout with the same weights and seed.
    obs, info = env.reset(seed=9)
    run_seed = info["run_seed"]
    total, steps, done = 0.0, 0, False
    while not done:
        _, _, term, trunc, info = env.step(np.array([0.2], np.float32))
        total += info["rms_e"] ** 2 * env.inner_steps
        steps += env.inner_steps
        done = term or trunc
    assert info["k_t"] == (float(np.float32(0.2)) + 1.0) * 0.5 * env.k_t_max
    r = L.simulate("paper", "S2", k_t=info["k_t"], seed=run_seed, t_f=0.5)
    assert r.rms_e == pytest.approx(np.sqrt(total / steps), rel=1e-12)


def test_episode_truncates_at_t_f():
    env = L.LyLAThermEnv(**FAST)
    env.reset(seed=0)
    n = 0
    while True:
        _, _, term, trunc, info = env.step(env.action_space.sample())
        n += 1
        if term or trunc:
            break
    assert trunc and not term and n == 10 and info["time"] == pytest.approx(0.5)


def test_divergence_terminates_with_reason():
    env = L.LyLAThermEnv(k_t_max=1e6, shield="off", **FAST)
    env.reset(seed=1)
    _, reward, term, trunc, info = env.step(np.array([1.0], np.float32))
    assert term and not trunc and info["divergence"]["reason"]
    assert np.isfinite(reward)


def test_the_reward_of_a_diverging_step_is_bounded_and_other_steps_are_the_plain_sum():
    """A blow-up over part of an interval once scored about -5000; now the step scores within
    [-2P, -P] (P the divergence penalty), and a non-diverging step is the plain weighted sum."""
    for k_t, penalty in ((10.0, None), (10.0, 30.0), (1e4, None)):
        env = L.LyLAThermEnv(k_t_max=k_t, shield="off", divergence_penalty=penalty, control_interval=0.05)
        env.reset(seed=1)
        _, reward, term, _, info = env.step(np.array([1.0], np.float32))
        p = 100.0 if penalty is None else penalty
        terms = info["reward_terms"]
        assert term and -2 * p <= reward <= -p, reward
        raw = terms["tracking_rms"] + 0.01 * terms["approximation_rms"]
        assert reward == -(p + min(raw, p))
    env = L.LyLAThermEnv(control_interval=0.05)
    env.reset(seed=1)
    _, reward, term, _, info = env.step(np.array([1.0], np.float32))
    terms = info["reward_terms"]
    assert not term and reward == -(1.0 * terms["tracking_rms"] + 0.01 * terms["approximation_rms"])


def test_clip_actions_clips_finite_actions_and_still_refuses_nan():
    clipped, plain = L.LyLAThermEnv(clip_actions=True, **FAST), L.LyLAThermEnv(**FAST)
    clipped.reset(seed=3)
    plain.reset(seed=3)
    a = clipped.step(np.array([7.5], np.float32))
    b = plain.step(np.array([1.0], np.float32))
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    with pytest.raises(L.OutOfRangeError, match="not finite"):
        clipped.step(np.array([np.nan], np.float32))
    with pytest.raises(L.OutOfRangeError, match="allowed \\[-1, 1\\]"):
        plain.step(np.array([7.5], np.float32))
    with pytest.raises(L.WrongTypeError, match="clip_actions"):
        L.LyLAThermEnv(clip_actions="yes")


@pytest.mark.parametrize("bad", [np.array([np.nan], np.float32), np.array([1.5], np.float32),
                                 np.array([0.0, 0.0], np.float32), np.array(["x"]), [[0.1]]])
def test_rejected_action_leaves_state_unchanged(bad):
    env = L.LyLAThermEnv(**FAST)
    env.reset(seed=2)
    env.step(np.array([0.0], np.float32))
    before = copy.deepcopy(env._simulation)
    with pytest.raises(ValueError, match="action"):
        env.step(bad)
    np.testing.assert_array_equal(env._simulation.weights, before.weights)
    assert env._simulation.step_index == before.step_index


def test_reset_options_and_render():
    env = L.LyLAThermEnv(render_mode="rgb_array", **FAST)
    w = L.published_initial_weights()
    obs, info = env.reset(seed=0, options={"initial_weights": w, "case": "S4"})
    assert info["theta_norm"] == pytest.approx(np.linalg.norm(w))
    for _ in range(3):
        env.step(env.action_space.sample())
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (360, 480, 3)
    with pytest.raises(ValueError, match="bogus"):
        env.reset(options={"bogus": 1})


def test_the_frame_draws_each_panel_line_in_its_colour_where_the_values_are():
    from lylatherm_env.plotting import FRAME_SHAPE, PANELS, render_history

    rising = [(0.1 * k, 10.0 ** (k / 10 - 3), 0.1 * k, 1e-3 * (k + 1)) for k in range(30)]
    frame = render_history(rising)
    assert frame.shape == (*FRAME_SHAPE, 3)
    for _, _, _, colour in PANELS:
        rows, cols = np.nonzero(np.all(frame == colour, axis=-1))
        assert rows.size > 100  # the label (10 pixels high, above the panel) and the line
        line = rows > rows.min() + 11
        left, right = cols[line] < 150, cols[line] > 350  # the line rises from left to right
        assert rows[line][left].mean() > rows[line][right].mean() + 20
    for history in ([], [(0.0, 1.0, 0.0, 0.0)], [(0.0, np.nan, np.inf, -1.0)] * 3):
        assert render_history(history).shape == (*FRAME_SHAPE, 3)
