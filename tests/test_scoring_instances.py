"""``lylatherm verdict``, ``evaluate`` and ``tasks`` with ``--instances`` (issue 48, item 3), in a short
mode: the baselines are tuned on the task's train instances (the best constant is the argmax of
the sweep's mean over train instances x tuning seeds, each episode a single env of its own), and
each chosen instance's returns are those of single envs on that instance, seed for seed."""

import json

import numpy as np
import pytest

pytest.importorskip("rliable")

from lylatherm_env.cli import main as cli  # noqa: E402
from lylatherm_env.learning.baselines import constants  # noqa: E402
from lylatherm_env.learning.controllers import ConstantKT  # noqa: E402
from lylatherm_env.learning.episodes import run_episodes  # noqa: E402
from lylatherm_env.learning.open_loop_schedules import task_of  # noqa: E402
from lylatherm_env.learning.run_folder import read_meta  # noqa: E402
from lylatherm_env.tasks.instance_splits import SPLITS  # noqa: E402
from lylatherm_env.tasks.registry import TASKS, task_kwargs  # noqa: E402

TASK = "LyLATherm-Noisy-v0"
SHORT = ["--seeds", "2", "--tuning-seeds", "1", "--no-progress"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("instances") / "runs"
    cli(["train", "--task", TASK, "--instances", "train", "--timesteps", "32", "--num-envs", "2", "--n-steps", "16",
         "--t-f", "0.3", "--control-interval", "0.05", "--seeds", "0", "1", "--out", str(out), "--no-progress"])
    return sorted(out.glob("seed-*"))


def single_env_returns(controller, env_kwargs, fields, seeds):
    """The oracle: one plain env per instance (its fields over the task's), no instance set."""
    return run_episodes(controller, {**env_kwargs, **fields}, seeds).metrics["return"]


def test_verdict_on_the_test_instances_tunes_on_train_and_scores_each_instance(runs, tmp_path, capsys):
    out = tmp_path / "verdict"
    cli(["verdict", *map(str, runs), "--instances", "test", "--sweep-points", "3", "--reps", "10", "--no-open-loop",
         "--out", str(out), *SHORT])
    report = json.loads((out / "verdict.json").read_text())
    entry = report["tasks"][TASK]
    env_kwargs, split = entry["env_kwargs"], SPLITS[TASK]
    # The best constant: the argmax of the sweep's mean over every train instance and tuning seed.
    sweep = constants(task_of(env_kwargs), 3)
    means = [np.mean([single_env_returns(c, env_kwargs, {split.field: v}, [20000]) for v in split.train])
             for c in sweep]
    best = sweep[int(np.argmax(means))]
    assert isinstance(best, ConstantKT) and entry["best_constant"] == f"best constant kT = {best.k_t:.4g}"
    rows = entry["algorithms"]["ppo"]["per_instance"]
    assert [row["fields"] for row in rows] == [{split.field: v} for v in split.test]
    for row in rows:
        oracle = single_env_returns(best, env_kwargs, row["fields"], [10000, 10001])
        assert row["baseline_returns"]["constant"] == pytest.approx(np.mean(oracle), rel=0, abs=1e-12)
    # The aggregate pairs the same episodes: the mean of the per-instance differences.
    aggregate = entry["algorithms"]["ppo"]["paired_difference"]["best constant"]["mean"]
    assert aggregate == pytest.approx(np.mean([r["paired_difference"]["constant"]["mean"] for r in rows]))
    text = (out / "verdict.md").read_text()
    assert "registered train instances" in text and "sensor_noise_std=0.0225" in text
    assert entry["instances"]["spec"] == "test"


def test_evaluate_on_the_test_instances_reports_each_instance(runs, tmp_path, capsys):
    out = tmp_path / "evaluation"
    cli(["evaluate", str(runs[0]), "--instances", "test", "--sweep-points", "3", "--no-open-loop",
         "--out", str(out), *SHORT])
    report = json.loads((out / "evaluation.json").read_text())
    split, env_kwargs = SPLITS[TASK], read_meta(runs[0])["env_kwargs"]
    rows = report["per_instance"]
    assert [row["fields"] for row in rows] == [{split.field: v} for v in split.test]
    best = ConstantKT("c", k_t=float(report["sweep"][int(np.argmax([s["mean_return"] for s in report["sweep"]]))]
                                     ["k_t"]))
    for row in rows:
        oracle = single_env_returns(best, env_kwargs, row["fields"], [10000, 10001])
        assert row["baseline_returns"]["constant"] == pytest.approx(np.mean(oracle), rel=0, abs=1e-12)
    assert "registered train instances" in (out / "evaluation.md").read_text()


def test_tasks_on_the_test_instances_reports_each_instance(tmp_path):
    from lylatherm_env.learning.overview import markdown, overview

    report = overview([TASK], seeds=2, tuning_seeds=1, points=3, progress=False, open_loop=False, instances="test",
                      env_overrides={"t_f": 0.3, "control_interval": 0.05})
    entry, split = report["tasks"][TASK], SPLITS[TASK]
    rows = entry["per_instance"]
    assert [row["fields"] for row in rows] == [{split.field: v} for v in split.test]
    env_kwargs = task_kwargs(TASKS[TASK], {"t_f": 0.3, "control_interval": 0.05})
    best = next(c for c in constants(task_of(env_kwargs), 3)
                if f"best constant kT = {c.k_t:.4g}" == entry["best_constant_k_t"])
    for row in rows:
        oracle = single_env_returns(best, env_kwargs, row["fields"], [10000, 10001])
        assert row["returns"]["constant"]["mean"] == pytest.approx(np.mean(oracle), rel=0, abs=1e-12)
    assert "registered train instances" in markdown(report)


def test_tasks_on_instances_that_move_the_top_of_the_k_t_range(tmp_path):
    """A file of instances whose ``k_t_max`` differs from the task's: the best constant means the
    same ``kT`` on every instance (clipped to its top), as on a single env made there."""
    from lylatherm_env.learning.overview import overview

    short = {"t_f": 0.3, "control_interval": 0.05}
    env_kwargs = task_kwargs(TASKS[TASK], short)
    top = task_of(env_kwargs).k_t_max
    path = tmp_path / "tops.csv"
    path.write_text(f"k_t_max\n{top / 4!r}\n{top!r}\n")
    report = overview([TASK], seeds=2, tuning_seeds=1, points=3, progress=False, open_loop=False,
                      instances=str(path), env_overrides=short)
    entry = report["tasks"][TASK]
    best = next(c for c in constants(task_of(env_kwargs), 3)
                if f"best constant kT = {c.k_t:.4g}" == entry["best_constant_k_t"])
    for row in entry["per_instance"]:
        oracle = single_env_returns(best, env_kwargs, row["fields"], [10000, 10001])
        assert row["returns"]["constant"]["mean"] == pytest.approx(np.mean(oracle), rel=1e-5)
    assert [row["fields"]["k_t_max"] for row in entry["per_instance"]] == [top / 4, top]
