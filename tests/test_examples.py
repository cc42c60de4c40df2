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
    tested = {"scripted_rollout.py", "sb3_ppo.py", "cleanrl_ppo.py", "rllib_ppo.py", "constrained_ppo.py"}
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


# -- the study scripts of docs/results.md, in their short modes ---------------------------------

def run_script(name, tmp_path, *args, timeout=600):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / name), "--short", *args], cwd=tmp_path,
                          capture_output=True, text=True, timeout=timeout, env=env)
    assert done.returncode == 0, done.stderr[-4000:]
    return done.stdout


def test_constrained_study_short(tmp_path):
    out = run_script("constrained_study.py", tmp_path, "--out", "study", "--runs", "runs", "--no-progress")
    report = json.loads((tmp_path / "study" / "constrained.json").read_text())
    table = report["table"]
    assert list(table) == ["best constant kT", "PPO + shield", "PPO-Lagrangian", "PPO, unsafe"]
    # The shield never lets an inadmissible action act; the unshielded variants' violations are
    # their inadmissible intervals, which the default cost counts.
    assert table["PPO + shield"]["violations"][0] == 0.0
    for name in ("PPO-Lagrangian", "PPO, unsafe"):
        assert table[name]["violations"][0] <= table[name]["cost"][0]
    assert (tmp_path / "study" / "constrained.png").stat().st_size > 10_000 and "PPO-Lagrangian" in out
    assert (tmp_path / "runs" / "ppo-lagrangian-s0" / "lagrangian.json").exists()


def test_hyperparameter_search_short(tmp_path):
    out = run_script("hyperparameter_search.py", tmp_path, "--grid", "learning_rate=1e-4,1e-3", "--out", "search")
    report = json.loads((tmp_path / "search" / "search.json").read_text())
    assert len(report["rows"]) == 2 and report["tuning_seeds"] == [20_000, 20_001]
    assert report["best"]["mean_return"] == max(r["mean_return"] for r in report["rows"])
    assert "lylatherm train --task LyLATherm-Changing-v0 --algo ppo --learning-rate" in out
    # What scripts/verdict_runs.sh reads: the best combination as lylatherm train flags.
    best = report["best"]["hyperparameters"]["learning_rate"]
    assert report["train_flags"] == f"--learning-rate {best:g}" and report["train_flags"] in out


def test_noise_regimes_short(tmp_path):
    out = run_script("noise_regimes.py", tmp_path, "--out", "regimes")
    report = json.loads((tmp_path / "regimes" / "noise_regimes.json").read_text())
    assert len(report["scripted"]) == 6 * 3 and len(report["tasks"]) == 3 * 2
    nominal_top = next(r for r in report["scripted"] if r["regime"] == "nominal" and r["top"])
    # The pair is on minus off on the same seeds: the interval brackets the mean difference,
    # and the verdict reads the interval.
    d = nominal_top["rms_f"]["on_minus_off"]
    assert d["n"] == 2 and d["low"] <= d["mean"] <= d["high"]
    assert nominal_top["rms_f"]["verdict"] in ("helps", "hurts", "nothing")
    # Zero initial weights with the noise off stay at the saddle far longer than with it on.
    zero = next(r for r in report["scripted"] if r["regime"] == "zero init" and r["top"])
    assert zero["max_theta_norm"]["off"] < zero["max_theta_norm"]["on"]
    assert (tmp_path / "regimes" / "noise_regimes.png").stat().st_size > 10_000 and "Part 2" in out


def test_verdict_pipeline_short(tmp_path):
    """``scripts/verdict_runs.sh`` end to end on tiny runs, two workers side by side
    (``PARALLEL=2``): both searches, every training step and the verdict (a step that fails,
    such as its reading of a search's flags, fails here).
    """
    env = {**os.environ, "MPLBACKEND": "Agg", "SHORT": "1", "PARALLEL": "2", "RUNS": str(tmp_path / "runs"),
           "OUT": str(tmp_path / "results")}
    runs = tmp_path / "runs"
    # With a DEADLINE that SAC cannot make (at 1 env step/s), the workers train every PPO run and
    # leave SAC, its searches (and with them their seeds) and the verdict for the next start.
    early = subprocess.run(["bash", str(ROOT / "scripts" / "verdict_runs.sh")], cwd=tmp_path, capture_output=True,
                           text=True, timeout=1200, env={**env, "DEADLINE": "now + 30 seconds", "SAC_SPEED": "1"})
    assert early.returncode == 0, early.stderr[-4000:]
    assert early.stderr.count("left for the next start") == 3 and "no verdict yet" in early.stderr
    assert not any(runs.glob("*sac*")) and not (tmp_path / "results").exists()
    assert len(list(runs.glob("ppo-*/seed-*"))) == 16
    done = subprocess.run(["bash", str(ROOT / "scripts" / "verdict_runs.sh")], cwd=tmp_path, capture_output=True,
                          text=True, timeout=1200, env=env)
    assert done.returncode == 0, done.stderr[-4000:]
    assert sorted(p.name for p in runs.iterdir()) == [
        "ppo-LyLATherm-Changing-v0", "ppo-LyLATherm-Disturbed-v2", "ppo-LyLATherm-Noisy-v0", "ppo-LyLATherm-v0",
        "ppo-gain-LyLATherm-Changing-v0", "ppo-gain-LyLATherm-Disturbed-v2", "ppo-gain-LyLATherm-Noisy-v0",
        "ppo-gain-LyLATherm-v0", "sac-LyLATherm-Changing-v0", "sac-gain-LyLATherm-Changing-v0", "search-ppo",
        "search-ppo-gain", "search-sac", "search-sac-gain"]
    # Every run trained with its own search's best flags (the gain's runs with the gain's search,
    # which trained without the noise) and kept at most two checkpoints.
    for runs_of, search in (("ppo-LyLATherm-*", "search-ppo"), ("ppo-gain-*", "search-ppo-gain"),
                            ("sac-LyLATherm-*", "search-sac"), ("sac-gain-*", "search-sac-gain")):
        report = json.loads((runs / search / "search.json").read_text())
        assert report["overrides"] == (["weight_noise=false"] if "gain" in search else [])
        for run in runs.glob(f"{runs_of}/seed-*"):
            meta = json.loads((run / "training.json").read_text())
            assert meta["status"] == "finished"
            assert meta["hyperparameters"]["learning_rate"] == report["best"]["hyperparameters"]["learning_rate"]
            assert len(list((run / "checkpoints").glob("*.zip"))) <= 2
        for row in report["rows"]:
            searched = json.loads((Path(row["run"]) / "training.json").read_text())["env_kwargs"]
            assert (searched.get("weight_noise") is False) == ("gain" in search)
    report = (tmp_path / "results" / "verdict" / "verdict.md").read_text()
    assert "| LyLATherm-Changing-v0 | SAC | 2 |" in report and "| LyLATherm-Noisy-v0 | PPO (gain) | 2 |" in report
    assert "| LyLATherm-Changing-v0 | SAC | 2 / 2 |" in report  # SAC on the temperature against SAC on the gain
    assert "Temperature against gain, replayed" in report and "Temperature against gain, trained" in report
    assert (tmp_path / "results" / "verdict" / "learning_curves.png").exists()
    assert (tmp_path / "results" / "verdict" / "k_t.png").exists()
    sac_gain = json.loads((runs / "search-sac-gain" / "search.json").read_text())["train_flags"]
    assert (f"- LyLATherm-Changing-v0 SAC (gain): `lylatherm train --task LyLATherm-Changing-v0 --algo sac "
            f"--num-envs 2 {sac_gain} --t-f 0.5 --control-interval 0.05 --set weight_noise=false --seeds 0 1 "
            f"--timesteps 128 --out {runs}/sac-gain-LyLATherm-Changing-v0`") in report  # each row's command
    # A dry run of the finished pipeline: every run would be skipped, nothing is left.
    dry = subprocess.run(["bash", str(ROOT / "scripts" / "verdict_runs.sh")], cwd=tmp_path, capture_output=True,
                         text=True, timeout=600, env={**env, "DRY_RUN": "1"})
    assert dry.returncode == 0, dry.stderr[-4000:]
    assert dry.stderr.count("would skip") == 20 and "would start" not in dry.stderr and "would resume" not in dry.stderr
    assert dry.stderr.count(": 0 of ") == 20 and f"{runs}/search-sac-gain: 0 env steps left" in dry.stderr
