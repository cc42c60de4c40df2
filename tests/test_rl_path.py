"""The RL user's path: the spec's horizon, a task ID in the SB3 adapter, and the thread plan in
the training command (the thread module itself: tests/test_threads.py)."""

import gymnasium as gym
import numpy as np
import pytest

import lylatherm_env as L  # noqa: F401  (registers the tasks)


@pytest.mark.parametrize(("env_id", "kwargs", "horizon"), [
    ("LyLATherm-v0", {}, 300),
    ("LyLATherm-Noisy-v0", {}, 100),
    ("LyLATherm-Lorenz-v0", {"control_interval": 0.5}, 20),
    ("LyLATherm-v0", {"t_f": 1.05, "control_interval": 0.1}, 11),
])
def test_the_spec_carries_the_tasks_horizon(env_id, kwargs, horizon):
    env = gym.make(env_id, **kwargs)
    assert env.spec.max_episode_steps == horizon
    assert env.unwrapped.spec.max_episode_steps == horizon
    # The env truncates itself; no TimeLimit is stacked on it.
    assert "TimeLimit" not in [w.name for w in env.spec.additional_wrappers]


def test_an_episode_lasts_the_spec_horizon():
    env = gym.make("LyLATherm-v0", t_f=1.05, control_interval=0.1)
    env.reset(seed=0)
    steps = 0
    while True:
        steps += 1
        _, _, terminated, truncated, _ = env.step(np.zeros(1, np.float32))
        if terminated or truncated:
            break
    assert truncated and steps == env.spec.max_episode_steps


def test_a_pickled_env_keeps_its_spec():
    import pickle

    env = gym.make("LyLATherm-Noisy-v0").unwrapped
    again = pickle.loads(pickle.dumps(env))
    assert again.spec.max_episode_steps == 100 and again.spec.id == "LyLATherm-Noisy-v0"


# -- a trained policy to use ----------------------------------------------------------------

sb3 = pytest.importorskip("stable_baselines3")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from lylatherm_env.learning.training import train

    folder = tmp_path_factory.mktemp("policy") / "run"
    return train(folder, total_timesteps=128, num_envs=2, task="LyLATherm-Noisy-v0", progress=False, threads=1,
                 env_kwargs={**L.tasks.registry.task_kwargs(L.tasks.registry.TASKS["LyLATherm-Noisy-v0"], {}),
                             "t_f": 0.5, "control_interval": 0.05})


def test_load_policy_acts_as_the_model_behind_its_normalisation(run):
    from lylatherm_env.learning import load_policy
    from lylatherm_env.learning.training import load

    policy = load_policy(run)
    model, normalize, meta = load(run)
    assert policy.env_id == "LyLATherm-Noisy-v0" and policy.env_kwargs["t_f"] == 0.5
    env = policy.make_env()
    assert env.unwrapped.task.config["sensor_noise_std"] == 0.01
    obs, _ = env.reset(seed=3)
    expected, _ = model.predict(normalize.normalize_obs(obs[None]), deterministic=True)
    np.testing.assert_array_equal(policy.act(obs), np.clip(expected[0], -1, 1))
    assert policy.act(np.stack([obs, obs])).shape == (2, 1)


def test_a_rollout_is_the_episode_a_hand_written_loop_gives(run):
    from lylatherm_env.learning import load_policy

    policy = load_policy(run)
    episode = policy.rollout(seed=7)
    env = policy.make_env()
    obs, _ = env.reset(seed=7)
    rewards = []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        rewards.append(reward)
        if terminated or truncated:
            break
    np.testing.assert_array_equal(episode.rewards, rewards)
    assert len(episode.k_t) == env.spec.max_episode_steps == 10
    assert episode.episode_rms_e == info["episode_rms_e"] and not episode.diverged


def test_tensorboard_without_the_package_is_refused_before_anything_is_written(tmp_path, monkeypatch):
    import importlib.util

    from lylatherm_env.learning.training import MissingDependencyError, train

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "tensorboard" else real(name, *a))
    with pytest.raises(MissingDependencyError, match=r"lylatherm_env\[tensorboard\]"):
        train(tmp_path / "run", total_timesteps=64, num_envs=2, tensorboard=True, progress=False)
    assert not (tmp_path / "run").exists()


# -- pages and help that tell the truth -----------------------------------------------------

def test_every_task_page_states_the_tasks_own_horizon_and_initial_state():
    from pathlib import Path

    from lylatherm_env.tasks.registry import TASKS

    pages = Path(__file__).resolve().parent.parent / "docs" / "tasks"
    for env_id in TASKS:
        env = gym.make(env_id)
        config, horizon = env.unwrapped.config, env.unwrapped.task.horizon
        text = (pages / f"{env_id}.md").read_text()
        assert f"`t_f` ({config['t_f']:g} s, {horizon} steps" in text, env_id
        if config["x0_spread"] > 0:
            assert f"within +-{config['x0_spread']:g} of" in text, env_id
        else:
            assert "within +-" not in text, env_id


def test_train_help_gives_each_tasks_own_horizon(capsys):
    from lylatherm_env.cli import main

    with pytest.raises(SystemExit):
        main(["train", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert "30 for LyLATherm-v0, 10 for the other tasks" in help_text


def test_the_learning_curve_is_a_running_median_that_one_divergence_does_not_move():
    from lylatherm_env.learning.evaluation import running_quartiles

    costs = np.full(200, 5.0)
    costs[120] = 150.0  # one diverged episode
    low, median, high = running_quartiles(costs, 50)
    assert len(median) == 151 and np.all(median == 5.0) and np.all(high == 5.0)
    mean = np.convolve(costs, np.ones(50) / 50, mode="valid")
    assert mean.max() > 7.8  # what the running mean showed


def test_the_steady_state_error_is_the_rms_over_the_intervals_after_settling():
    import math

    from lylatherm_env.learning.controllers import ConstantKT
    from lylatherm_env.learning.episodes import SETTLING_TIME, run_episodes

    kwargs = {"t_f": 2.0, "control_interval": 0.1}
    episodes = run_episodes(ConstantKT("c", k_t=0.5), kwargs, [3, 4])
    for i, seed in enumerate([3, 4]):
        env = gym.make("LyLATherm-v0", **kwargs)
        env.reset(seed=seed)
        action = env.unwrapped.task.action.encode(0.5, {})
        late, first = [], None
        while True:
            _, _, terminated, truncated, info = env.step(action)
            first = info["rms_e"] if first is None else first
            if info["time"] - 0.1 >= SETTLING_TIME - 1e-9:
                late.append(info["rms_e"] ** 2)
            if terminated or truncated:
                break
        assert len(late) == 10
        assert episodes.metrics["steady_rms_e"][i] == pytest.approx(math.sqrt(np.mean(late)), rel=1e-12)
        # The transient: the episode RMS is far above the steady state.
        assert episodes.metrics["rms_e"][i] > 3 * episodes.metrics["steady_rms_e"][i]
