"""Smoke test of ``lylatherm train`` and ``lylatherm evaluate`` (a few hundred steps), and the
evaluation's numbers against single-env episodes run here."""

import csv
import json
import math

import numpy as np
import pytest

import lylatherm_env as L

pytest.importorskip("stable_baselines3")

ENV = ["--t-f", "0.5", "--control-interval", "0.05"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    from lylatherm_env.cli import main

    run = tmp_path_factory.mktemp("run")
    assert main(["train", "--timesteps", "256", "--num-envs", "2", "--out", str(run),
                 "--checkpoint-every", "128", "--no-progress", *ENV]) == 0
    assert main(["evaluate", str(run), "--seeds", "3", "--sweep-seeds", "1", "--sweep-points", "3",
                 "--no-progress"]) == 0
    return run


def test_train_writes_model_statistics_monitor_and_checkpoints(trained):
    for name in ("model.zip", "vecnormalize.pkl", "training.json", "monitor.csv"):
        assert (trained / name).stat().st_size > 0
    assert any((trained / "checkpoints").iterdir())
    meta = json.loads((trained / "training.json").read_text())
    assert meta["algo"] == "ppo" and meta["total_timesteps"] >= 256
    assert meta["env_kwargs"]["t_f"] == 0.5
    rows = (trained / "monitor.csv").read_text().splitlines()
    assert len(rows) > 2  # header lines plus episodes


def test_evaluation_report_and_its_numbers(trained):
    out = trained / "evaluation"
    for name in ("evaluation.md", "evaluation.json", "episodes.csv", "evaluation.png"):
        assert (out / name).stat().st_size > 0
    report = json.loads((out / "evaluation.json").read_text())
    names = list(report["controllers"])
    assert names[0] == "policy (ppo)" and names[1].startswith("best constant kT")
    assert names[2].startswith("best schedule: ") and names[3].startswith("gain-matched S1")
    assert names[4:] == ["S1 (kT = 0)", "mu2, kT = 0.03", "mu3, kT = 0.03", "mu4, kT = 0.03"]
    # The sweep holds both ends of the kT range, and the verdict is stated per metric.
    assert report["sweep"][0]["k_t"] == 0.0 and report["sweep"][-1]["k_t"] == pytest.approx(
        L.LyLAThermEnv(t_f=0.5).k_t_max)
    assert set(report["verdicts"]) == {"best constant kT", "best schedule"}
    assert report["held_out_seeds"] == [10_000, 10_001, 10_002]
    # The S1 baseline on seed 10001, recomputed with a single env stepped here.
    env = L.LyLAThermEnv(t_f=0.5, control_interval=0.05, shield="off", k_t_max=0.06)
    env.reset(seed=10_001, options={"case": "S1"})
    sum_e_sq, steps, total = 0.0, 0, 0.0
    while True:
        _, reward, terminated, truncated, info = env.step(np.array([-1.0], np.float32))
        n = env.inner_steps
        sum_e_sq += info["rms_e"] ** 2 * n
        steps += n
        total += reward
        if terminated or truncated:
            break
    rows = [r for r in csv.DictReader((out / "episodes.csv").open())
            if r["controller"] == "S1 (kT = 0)" and r["seed"] == "10001"]
    assert float(rows[0]["rms_e"]) == pytest.approx(math.sqrt(sum_e_sq / steps), rel=1e-9)
    assert float(rows[0]["return"]) == pytest.approx(total, rel=1e-12)


def test_bad_command_line_values_end_with_a_message(tmp_path, capsys):
    from lylatherm_env.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--timesteps", "0", "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert "total_timesteps = 0 is out of range" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["evaluate", str(tmp_path / "missing")])
    assert "training.json" in capsys.readouterr().err


def test_bad_training_arguments_are_refused(tmp_path):
    from lylatherm_env.learning.training import train

    with pytest.raises(L.UnknownNameError, match="algorithm"):
        train(tmp_path, algo="dqn")
    with pytest.raises(L.OutOfRangeError, match="total_timesteps"):
        train(tmp_path, total_timesteps=0)
    with pytest.raises(FileNotFoundError, match="training.json"):
        from lylatherm_env.learning.evaluation import evaluate

        evaluate(tmp_path)


def test_sac_trains_and_its_run_loads(tmp_path):
    from lylatherm_env.learning.training import load, train

    train(tmp_path, algo="sac", total_timesteps=64, num_envs=2, progress=False,
          env_kwargs={"t_f": 0.3, "control_interval": 0.05})
    model, normalize, meta = load(tmp_path)
    assert meta["algo"] == "sac"
    obs = normalize.normalize_obs(np.zeros((1, 19), np.float32))
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (1, 1) and np.all(np.abs(action) <= 1)
