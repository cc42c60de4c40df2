"""Every script in ``examples/`` runs in its short mode (what the docs tell users to copy), and the
RLlib helper builds the native batch: the RLlib example runs one PPO iteration on 2 env runners
of a local Ray instance, which create their environments from the plain task ID."""

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest

import lylatherm_env as L
from lylatherm_env.integrations.rllib import Iteration, RLlibRun, make_rllib_env, throughput

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"


def run_example(name, tmp_path, *args, timeout=600):
    env = {**os.environ, "MPLBACKEND": "Agg", "RAY_DEDUP_LOGS": "0"}
    done = subprocess.run([sys.executable, str(EXAMPLES / name), "--short", *args], cwd=tmp_path,
                          capture_output=True, text=True, timeout=timeout, env=env)
    assert done.returncode == 0, done.stderr[-4000:]
    return done.stdout


def test_every_example_is_tested_here():
    tested = {"scripted_rollout.py", "sb3_ppo.py", "cleanrl_ppo.py", "rllib_ppo.py", "constrained_ppo.py",
              "score_a_schedule.py", "own_plant.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_constrained_ppo(tmp_path):
    out = run_example("constrained_ppo.py", tmp_path, "--out", "run")
    history = json.loads((tmp_path / "run" / "lagrangian.json").read_text())["history"]
    assert history and all(h["multiplier"] >= 0 for h in history)
    # The multiplier follows dual ascent from 0: lambda_k = max(0, lambda_(k-1) + 0.05 (cost_k - 5)).
    multiplier = 0.0
    for h in history:
        multiplier = max(0.0, multiplier + 0.05 * (h["mean_cost"] - 5.0))
        assert h["multiplier"] == pytest.approx(multiplier, rel=1e-12, abs=1e-15)
    assert "lambda = " in out and (tmp_path / "run" / "model.zip").stat().st_size > 0


def test_own_plant(tmp_path):
    out = run_example("own_plant.py", tmp_path)
    # The tutorial's Duffing oscillator, declared again here: its S2 run is the printed one.
    duffing = L.Plant("duffing", states=["x", "v"], drift=["v", "-delta * v - alpha * x - beta * x^3"],
                      reference=["A * sin(w * t)", "A * w * cos(w * t)"], x0=[0.5, 0.0],
                      parameters={"delta": (0.2, 0, 5), "alpha": (-1.0, -10, 10), "beta": (1.0, 0, 10),
                                  "A": (1.0, 0, 3), "w": (1.2, 0.1, 10)})
    run = L.simulate(case="S2", seed=0, plant=duffing, t_f=2.0, state_bound=10.0)
    assert f"one run (S2): rms_e = {run.rms_e:.5f}" in out
    assert "trained 256 steps" in out and "over 4 held-out seeds" in out


def test_scripted_rollout(tmp_path):
    out = run_example("scripted_rollout.py", tmp_path, "--out", "figure.png")
    assert (tmp_path / "figure.png").stat().st_size > 10_000
    s2 = L.simulate("paper", "S2", seed=0, t_f=1.0)
    assert f"S2: rms_e = {s2.rms_e:.5f}" in out


def test_sb3_ppo_with_callbacks_and_vecnormalize(tmp_path):
    out = run_example("sb3_ppo.py", tmp_path, "--out", "run")
    assert "trained 512 steps" in out
    assert (tmp_path / "run" / "model.zip").exists() and (tmp_path / "run" / "vecnormalize.npz").exists()
    assert not list((tmp_path / "run").rglob("*.pkl"))  # the statistics as plain arrays, no pickle
    assert list((tmp_path / "run" / "checkpoints").glob("rl_model_*_steps.zip"))
    assert (tmp_path / "run" / "best" / "best_model.zip").exists()


def test_sb3_ppo_short_writes_nothing_into_the_current_folder(tmp_path):
    out = run_example("sb3_ppo.py", tmp_path)
    assert "trained 512 steps" in out
    assert list(tmp_path.iterdir()) == []


def test_cleanrl_style_ppo_on_make_vec(tmp_path):
    out = run_example("cleanrl_ppo.py", tmp_path)
    assert "update 2/2: 512 steps" in out
    assert "n/a" not in out and "mean return of the last episodes -" in out  # episodes finished


def test_cleanrl_s_policy_scored_against_the_shipped_baselines(tmp_path):
    pytest.importorskip("rliable")
    out = run_example("cleanrl_ppo.py", tmp_path, "--score", "2")
    report = json.loads((tmp_path / "cleanrl_score.json").read_text())
    assert report["policy"] == "CleanRL PPO, 512 steps, seed 0" and report["seeds"] == [10_000, 10_001]
    assert report["task"]["id"] == "LyLATherm-Noisy-v0" and "| all |" in out


def test_a_hand_written_schedule_scored_against_the_shipped_baselines(tmp_path):
    pytest.importorskip("rliable")
    out = run_example("score_a_schedule.py", tmp_path)
    report = json.loads((tmp_path / "schedule_score.json").read_text())
    assert report["policy"] == "hand-written schedule" and report["task"]["id"] == "LyLATherm-Changing-v0"
    assert len(report["returns"]["policy"][0]) == 2 and "hand-written schedule on LyLATherm-Changing-v0" in out


def test_rllib_ppo_one_iteration_on_two_env_runners(tmp_path):
    pytest.importorskip("ray.rllib")
    out = run_example("rllib_ppo.py", tmp_path, "--out", "run")
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["run"]["env_runners"] == 2 and summary["run"]["env_id"] == "LyLATherm-v0"
    assert len(summary["iterations"]) == 1 and summary["iterations"][0]["env_steps"] >= 512
    assert summary["env_steps_per_second"] > 0
    assert (tmp_path / "run" / "checkpoint").is_dir()
    assert "iteration 1:" in out


def test_the_rllib_creator_builds_the_native_batch_or_one_env():
    batch = make_rllib_env("LyLATherm-Noisy-v0", {"num_envs": 3, "t_f": 1.0})
    assert isinstance(batch.unwrapped, L.LyLAThermVectorEnv) and batch.num_envs == 3
    assert batch.unwrapped.task.config["sensor_noise_std"] == 0.01
    single = make_rllib_env("LyLATherm-v0", {"t_f": 1.0})
    assert isinstance(single.unwrapped, L.LyLAThermEnv)
    batch.close(), single.close()
    # the same sub-env bits as gym.make_vec
    reference = gym.make_vec("LyLATherm-Noisy-v0", num_envs=3, vectorization_mode="vector_entry_point", t_f=1.0)
    again = make_rllib_env("LyLATherm-Noisy-v0", {"num_envs": 3, "t_f": 1.0})
    assert (reference.reset(seed=5)[0] == again.reset(seed=5)[0]).all()


def test_rllib_settings_are_checked_before_anything_starts():
    with pytest.raises(ValueError, match="env_runners"):
        RLlibRun(env_runners=-1)
    with pytest.raises(ValueError, match="minibatch_size"):
        RLlibRun(train_batch_size=100, minibatch_size=200)
    with pytest.raises(ValueError, match="gamma"):
        RLlibRun(gamma=1.5)
    with pytest.raises(L.UnknownNameError, match="LyLATherm-Noisy-v0"):
        RLlibRun(env_id="LyLATherm-Nosy-v0")


def test_throughput_leaves_out_the_warmup_iteration():
    its = [Iteration(0, 10.0, 9.0, 100, None), Iteration(1, 1.0, 0.5, 100, None), Iteration(2, 1.0, 0.5, 300, None)]
    assert throughput(its) == 200.0
    assert throughput(its, sampling_only=True) == 400.0
    assert throughput(its[:1]) == 10.0
