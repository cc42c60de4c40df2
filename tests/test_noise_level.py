"""LyLATherm-NoiseLevel-v0: the sensor-noise level drawn per episode (issue 50, item 4).

The oracles: an env with ``sensor_noise_std`` fixed at the level drawn, reset with the same seed
(the draw's own stream must not disturb the run's), and the level's frequencies against the
uniform distribution over the levels (a chi-square bound).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import lylatherm_env as L
from lylatherm_env.envs.vector import LyLAThermVectorEnv
from lylatherm_env.tasks.noise_levels import LEVELS, check_levels
from lylatherm_env.tasks.registry import TASKS, task_kwargs

ID = "LyLATherm-NoiseLevel-v0"
SHORT = {"t_f": 0.3}


def kwargs(**more):
    return {**task_kwargs(TASKS[ID], {}), **SHORT, **more}


def fixed_kwargs(level):
    out = kwargs(sensor_noise_std=level)
    out.pop("noise_levels")
    return out


def episode(env, seed, steps=3):
    obs, info = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, reward, *_ = env.step(np.array([0.3], np.float32))
        out += [obs, np.array([reward])]
    return info, np.concatenate([np.ravel(o) for o in out])


def test_levels_are_log_spaced_and_the_best_constant_of_noisy_is_inside():
    ratios = np.diff(np.log(LEVELS))
    assert len(LEVELS) == 7 and LEVELS[0] == pytest.approx(0.001) and LEVELS[-1] == pytest.approx(0.03)
    assert np.allclose(ratios, ratios[0])


def test_same_seed_same_bits_and_the_fixed_instance_oracle():
    env = gym.make(ID, **SHORT)
    info, bits = episode(env, 11)
    _, again = episode(gym.make(ID, **SHORT), 11)
    assert np.array_equal(bits, again)
    level = info["instance"]["sensor_noise_std"]
    assert level in LEVELS
    # The draw has its own stream: the run is the fixed instance's, bit for bit.
    _, fixed = episode(L.LyLAThermEnv(**fixed_kwargs(level)), 11)
    assert np.array_equal(bits, fixed)
    assert env.unwrapped.task.config.sensor_noise_std == level


def test_vector_slots_match_the_single_env_across_autoresets():
    n, seed = 3, 40
    vec = LyLAThermVectorEnv(n, **kwargs(t_f=0.2))  # two intervals an episode
    obs, info = vec.reset(seed=seed)
    singles = [L.LyLAThermEnv(**kwargs(t_f=0.2)) for _ in range(n)]
    firsts = [s.reset(seed=seed + i) for i, s in enumerate(singles)]
    for i in range(n):
        assert np.array_equal(obs[i], firsts[i][0])
        assert info["instance"]["sensor_noise_std"][i] == firsts[i][1]["instance"]["sensor_noise_std"]
    action = np.full((n, 1), 0.2, np.float32)
    levels_vec, levels_single = [], []
    for _ in range(3):  # episodes 1..3 of every slot: NEXT_STEP autoreset after each 2-step episode
        for _ in range(2):
            obs, rewards, *_ = vec.step(action)
            for i, s in enumerate(singles):
                o, r, *_ = s.step(action[i])
                assert np.array_equal(obs[i], o) and rewards[i] == r
        obs, _, _, _, info = vec.step(action)  # the autoreset step
        levels_vec.append(list(info["instance"]["sensor_noise_std"]))
        again = [s.reset() for s in singles]  # no seed: the draw continues its stream
        levels_single.append([a[1]["instance"]["sensor_noise_std"] for a in again])
        for i in range(n):
            assert np.array_equal(obs[i], again[i][0])
    assert levels_vec == levels_single


def test_the_draw_is_uniform_over_the_levels():
    env = L.LyLAThermEnv(**kwargs())
    counts = dict.fromkeys(LEVELS, 0)
    draws = 1400
    for seed in range(draws):
        _, info = env.reset(seed=seed)
        counts[info["instance"]["sensor_noise_std"]] += 1
    expected = draws / len(LEVELS)
    chi2 = sum((c - expected) ** 2 / expected for c in counts.values())
    assert chi2 < 22.46  # the chi-square(6) 0.999 quantile
    # The unseeded resets after a seeded one continue the stream, which also covers every level.
    env.reset(seed=0)
    assert {env.reset()[1]["instance"]["sensor_noise_std"] for _ in range(200)} == set(LEVELS)


def test_other_tasks_have_no_instance_in_info():
    _, info = gym.make("LyLATherm-Noisy-v0", t_f=0.3).reset(seed=0)
    assert "instance" not in info
    assert L.LyLAThermEnv(t_f=0.3).task.noise_levels is None


@pytest.mark.parametrize(("levels", "error", "words"), [
    ((), L.OutOfRangeError, "empty"),
    ((0.01, 0.0), L.OutOfRangeError, "noise_levels[1]"),
    ((0.01, float("nan")), L.OutOfRangeError, "noise_levels[1]"),
    ((2.0,), L.OutOfRangeError, "(0, 1]"),
    ("0.01", L.WrongTypeError, "sequence"),
    ((0.01, "a"), L.WrongTypeError, "noise_levels[1]"),
])
def test_bad_levels_are_rejected_naming_the_entry(levels, error, words):
    with pytest.raises(error, match=__import__("re").escape(words)):
        check_levels(levels)
    with pytest.raises(error):
        L.LyLAThermEnv(**{**kwargs(), "noise_levels": levels})


def test_options_config_is_rejected_before_anything_changes():
    env = L.LyLAThermEnv(**kwargs())
    obs, info = env.reset(seed=3)
    with pytest.raises(L.OutOfRangeError, match="options\\['config'\\] is not allowed"):
        env.reset(seed=4, options={"config": {"sensor_noise_std": 0.1}})
    vec = LyLAThermVectorEnv(2, **kwargs())
    vec.reset(seed=3)
    with pytest.raises(L.OutOfRangeError, match="options\\['config'\\] is not allowed"):
        vec.reset(seed=4, options={"config": {}})
    with pytest.raises(L.OutOfRangeError, match="slot_configs"):
        LyLAThermVectorEnv(2, slot_configs=[{}, {}], **kwargs())
    # The refused reset left the draw's stream alone: the next unseeded reset is the one it would
    # have been after the first.
    reference = L.LyLAThermEnv(**kwargs())
    reference.reset(seed=3)
    assert env.reset()[1]["instance"] == reference.reset()[1]["instance"]


def test_the_sb3_adapter_draws_too():
    pytest.importorskip("stable_baselines3")
    from lylatherm_env.integrations.sb3 import LyLAThermVecEnv

    venv = LyLAThermVecEnv(2, seed=7, env_id=ID, t_f=0.3)
    obs = venv.reset()
    single = L.LyLAThermEnv(**kwargs())
    assert np.array_equal(obs[1], single.reset(seed=8)[0])
    assert venv.vector_env.sub_envs[1].task.config.sensor_noise_std in LEVELS


def test_the_feedback_task_study_runs_short_with_a_run(tmp_path):
    """``scripts/studies/feedback_task.py --short`` on a tiny PPO run, and its oracle checked on the
    task itself: the study scores the oracle on envs with the level fixed; the same schedule on
    the task, which draws the level, must return the same on every seed whose level it drew.
    """
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("cma")
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    from lylatherm_env.learning.episodes import run_episodes
    from lylatherm_env.learning.open_loop_schedules import task_of, two_level_step

    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "MPLBACKEND": "Agg"}  # the installed package, as the other studies' tests
    run = tmp_path / "runs" / "ppo-x" / "seed-0"
    trained = subprocess.run([sys.executable, "-m", "lylatherm_env", "train", "--task", ID, "--timesteps", "40",
                              "--num-envs", "2", "--n-steps", "20", "--t-f", "0.5", "--control-interval", "0.05",
                              "--out", str(run), "--no-progress"], cwd=tmp_path, capture_output=True, text=True,
                             timeout=600, env=env)
    assert trained.returncode == 0, trained.stderr[-3000:]
    done = subprocess.run([sys.executable, str(root / "scripts" / "studies" / "feedback_task.py"), "--short",
                           "--out", "out", "--cache", "cache.json", "--runs", "runs", "--no-progress"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=900, env=env)
    assert done.returncode == 0, done.stderr[-4000:]
    report = json.loads((tmp_path / "out" / "feedback_task.json").read_text())
    base = report["baselines"]
    seeds = base["held_out_seeds"]
    short = {**task_kwargs(TASKS[ID], {}), "t_f": 0.5, "control_interval": 0.05}
    singles = [L.LyLAThermEnv(**short).reset(seed=s)[1]["instance"]["sensor_noise_std"] for s in seeds]
    assert base["drawn_levels"] == singles
    checked = 0
    for level, (k, k_t) in base["oracle"]["k_and_k_t"].items():
        at = [i for i, d in enumerate(base["drawn_levels"]) if d == float(level)]
        if at:
            got = run_episodes(two_level_step(task_of(short), k, k_t), short, [seeds[i] for i in at])
            assert list(got.metrics["return"]) == [base["oracle"]["returns"][i] for i in at]
            checked += len(at)
    assert checked == len(seeds)
    difference = np.asarray(base["oracle"]["returns"]) - np.asarray(base["cma"]["returns"])
    assert base["oracle_minus_single"]["mean"] == pytest.approx(float(np.mean(difference)))
    (row,) = report["runs"]
    assert row["algo"] == "ppo" and len(row["policy_returns"]) == len(seeds)
    assert "minus its own mean kT(t)" in (tmp_path / "out" / "feedback_task.md").read_text()
