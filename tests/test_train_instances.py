"""``lylatherm train --instances`` (issue 48): the run records its instance set in training.json,
its training env runs those instances, ``--resume`` rebuilds the same env from the record (even
with the CSV file gone), and a task without registered sets is refused before anything is
written."""

import json

import pytest

from lylatherm_env import _core
from lylatherm_env.cli import main as cli
from lylatherm_env.learning.instance_options import recorded_set
from lylatherm_env.learning.options import train_options
from lylatherm_env.learning.run_folder import read_meta
from lylatherm_env.learning.training import make_training_env, train
from lylatherm_env.tasks.instance_splits import SPLITS

TASK = "LyLATherm-Changing-v0"
SHORT = ["--t-f", "0.3", "--control-interval", "0.05", "--num-envs", "2", "--n-steps", "16", "--no-progress"]


def test_train_instances_are_recorded_run_and_rebuilt_on_resume(tmp_path, capsys):
    run = tmp_path / "run"
    cli(["train", "--task", TASK, "--instances", "train", "--timesteps", "32", "--out", str(run), *SHORT])
    meta = read_meta(run)
    split = SPLITS[TASK]
    record = meta["instances"]
    assert record["spec"] == "train" and meta["status"] == "finished"
    assert [fields[split.field] for fields in record["instances"]] == list(split.train)
    assert record["ranges"] == {split.field: [split.low, split.high]}
    assert train_options(meta)[-2:] == ["--instances", "train"]
    # The env the run trains on: sub-environment i's first episode on instance i (round robin).
    env = make_training_env(2, meta["env_kwargs"], instances=recorded_set(record), task=TASK)
    env.seed(0)
    env.reset()
    vector = env.venv.venv.venv.vector_env
    assert [vector.instance_of(i) for i in range(2)] == [0, 1]
    assert [vector.task_of(i).config[split.field] for i in range(2)] == list(split.train[:2])
    cli(["train", "--resume", str(run), "--timesteps", "64", "--no-progress"])
    resumed = read_meta(run)
    assert resumed["instances"] == record and resumed["total_timesteps"] >= 64


def test_a_csv_file_s_instances_are_kept_when_the_file_is_gone(tmp_path, capsys):
    csv = tmp_path / "rates.csv"
    csv.write_text("change_rate\n0.2\n0.7\n")
    run = tmp_path / "run"
    train(run, task=TASK, instances=str(csv), total_timesteps=32, num_envs=2, progress=False,
          env_kwargs={**json.loads(json.dumps(_task_kwargs())), "t_f": 0.3, "control_interval": 0.05},
          hyperparameters={"n_steps": 16})
    csv.unlink()
    assert [f["change_rate"] for f in read_meta(run)["instances"]["instances"]] == [0.2, 0.7]
    train(run, total_timesteps=64, resume=True, progress=False)
    assert read_meta(run)["instances"]["spec"] == str(csv)


def test_instances_of_a_task_without_registered_sets_are_refused_before_anything_is_written(tmp_path):
    run = tmp_path / "run"
    with pytest.raises(_core.UnknownNameError, match="no registered instances"):
        train(run, task="LyLATherm-v0", instances="train", total_timesteps=32, num_envs=2, progress=False)
    assert not run.exists()


def _task_kwargs():
    from lylatherm_env.tasks.registry import TASKS, task_kwargs

    return task_kwargs(TASKS[TASK], {})
