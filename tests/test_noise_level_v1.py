"""LyLATherm-NoiseLevel-v1: NoiseLevel-v0's levels as an instance set (issue 50, item 4; issue 48).

The oracles: an env with ``sensor_noise_std`` fixed at the level whose index the reset info
names, reset with the same seed (the instance stream must not disturb the run's); the
frequencies of the indices against the uniform distribution (a chi-square bound); the
registered splits against the task's levels; and, for v0 left as it was, the levels it drew and
the returns it gave on the held-out seeds as ``docs/data/feedback_task`` committed them.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import lylatherm_env as L
from lylatherm_env.envs.vector import LyLAThermVectorEnv
from lylatherm_env.tasks.instance_splits import SPLITS
from lylatherm_env.tasks.noise_levels import LEVELS
from lylatherm_env.tasks.registry import TASKS, task_kwargs

sys.path.insert(0, os.path.dirname(__file__))  # NoiseLevel-v0's helpers (tests import in importlib mode)
from test_noise_level import episode  # noqa: E402  (an episode's reset info and its bits)

ID, V0 = "LyLATherm-NoiseLevel-v1", "LyLATherm-NoiseLevel-v0"
SHORT = {"t_f": 0.3}
ROOT = Path(__file__).resolve().parents[1]


def kwargs(**more):
    return {**task_kwargs(TASKS[ID], {}), **SHORT, **more}


def fixed_kwargs(level, **more):
    out = {k: v for k, v in kwargs(**more).items() if k not in ("instances", "instance_selector")}
    return {**out, "sensor_noise_std": level}


def test_v1_has_v0s_arguments_but_the_draw():
    v0, v1 = dict(TASKS[V0].kwargs), dict(TASKS[ID].kwargs)
    assert v0.pop("noise_levels") == LEVELS
    assert [i["sensor_noise_std"] for i in v1.pop("instances")] == list(LEVELS)
    assert v1.pop("instance_selector") == "random"
    assert v0 == v1


def test_the_index_names_the_level_and_the_run_is_the_fixed_instances():
    env = gym.make(ID, **SHORT)
    info, bits = episode(env, 11)
    assert isinstance(info["instance"], int) and 0 <= info["instance"] < len(LEVELS)
    level = LEVELS[info["instance"]]
    assert env.unwrapped.task.config.sensor_noise_std == level
    _, again = episode(gym.make(ID, **SHORT), 11)
    assert np.array_equal(bits, again)
    # The instance stream is the env's own: the run is the fixed level's, bit for bit.
    _, fixed = episode(L.LyLAThermEnv(**fixed_kwargs(level)), 11)
    assert np.array_equal(bits, fixed)


def test_the_draw_is_uniform_over_the_levels_and_not_v0s():
    env = L.LyLAThermEnv(**kwargs())
    v0 = gym.make(V0, **SHORT)
    draws = 1400
    counts = np.zeros(len(LEVELS))
    same = 0
    for seed in range(draws):
        index = env.reset(seed=seed)[1]["instance"]
        counts[index] += 1
        same += LEVELS[index] == v0.reset(seed=seed)[1]["instance"]["sensor_noise_std"]
    expected = draws / len(LEVELS)
    assert ((counts - expected) ** 2 / expected).sum() < 22.46  # the chi-square(6) 0.999 quantile
    # Its own stream: it agrees with v0's draw about as often as two independent draws (1/7).
    assert abs(same / draws - 1 / 7) < 0.05


def test_vector_slots_match_the_single_env_across_autoresets():
    n, seed = 3, 40
    vec = LyLAThermVectorEnv(n, **kwargs(t_f=0.2))  # two intervals an episode
    obs, info = vec.reset(seed=seed)
    singles = [L.LyLAThermEnv(**kwargs(t_f=0.2)) for _ in range(n)]
    firsts = [s.reset(seed=seed + i) for i, s in enumerate(singles)]
    for i in range(n):
        assert np.array_equal(obs[i], firsts[i][0])
        assert info["instance"][i] == firsts[i][1]["instance"]
    action = np.full((n, 1), 0.2, np.float32)
    for _ in range(3):  # episodes 1..3 of every slot: NEXT_STEP autoreset after each 2-step episode
        for _ in range(2):
            obs, rewards, *_ = vec.step(action)
            for i, s in enumerate(singles):
                o, r, *_ = s.step(action[i])
                assert np.array_equal(obs[i], o) and rewards[i] == r
        obs, *_ = vec.step(action)  # the autoreset step
        again = [s.reset() for s in singles]  # no seed: the selector continues its stream
        for i in range(n):
            assert np.array_equal(obs[i], again[i][0])
            assert vec.instance_of(i) == singles[i].instance_of(0)


def test_the_splits_are_the_levels_train_below_test():
    split = SPLITS[ID]
    assert split.train + split.test == LEVELS and max(split.train) < min(split.test)
    assert TASKS[ID].kwargs["sensor_noise_std"] in split.train
    env = gym.make(ID, **SHORT).unwrapped
    env.use_test_set()
    seen = {env.reset(seed=s)[1]["instance"] for s in range(40)}
    assert seen == {0, 1}
    assert env.task.config.sensor_noise_std in split.test
    env.use_training_set()
    levels = set()
    for s in range(60):
        env.reset(seed=s)
        levels.add(env.task.config.sensor_noise_std)
    assert levels == set(split.train)


def test_a_task_built_from_its_arguments_keeps_the_instance_arguments():
    task = L.tasks.Task(**task_kwargs(TASKS[ID], {}))
    assert task.instance_arguments["instance_selector"] == "random"
    assert task.config.sensor_noise_std == LEVELS[3]
    assert L.tasks.Task(**task_kwargs(TASKS[V0], {})).instance_arguments == {}


def test_v0_draws_and_returns_as_committed():
    """v0 unchanged: the levels it drew on the 28 held-out seeds and two held-out returns of the
    single schedule, as ``scripts/studies/feedback_task.py`` committed them.
    """
    from lylatherm_env.learning.episodes import run_episodes
    from lylatherm_env.learning.open_loop_schedules import task_of, two_level_step

    base = json.loads((ROOT / "docs/data/feedback_task/feedback_task.json").read_text())["baselines"]
    assert base["task"] == V0
    env = gym.make(V0)
    drawn = [env.reset(seed=s)[1]["instance"]["sensor_noise_std"] for s in base["held_out_seeds"]]
    assert drawn == base["drawn_levels"]
    env_kwargs = task_kwargs(TASKS[V0], {})
    k = int(base["single"]["name"].split("for ")[1].split(" ")[0])
    k_t = next(v for v in base["grid"]["k_t"] if f"{v:.4g}" == base["single"]["name"].rsplit("= ", 1)[1])
    schedule = two_level_step(task_of(env_kwargs), k, k_t)
    assert schedule.name == base["single"]["name"]
    seeds = base["held_out_seeds"][:2]
    got = run_episodes(schedule, env_kwargs, seeds).metrics["return"]
    assert got == base["single"]["returns"][:2]


@pytest.mark.parametrize("selector", ["round_robin", ("fixed", 6)])
def test_a_users_selector_or_set_overrides_the_tasks(selector):
    env = gym.make(ID, instance_selector=selector, **SHORT)
    first = env.reset(seed=0)[1]["instance"]
    assert first == (0 if selector == "round_robin" else 6)
    own = gym.make(ID, instances=[{"sensor_noise_std": 0.02}], **SHORT).unwrapped
    own.reset(seed=0)
    assert own.task.config.sensor_noise_std == 0.02
