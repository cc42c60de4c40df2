"""Any policy scored against the tuned baselines (issue 48, item 4): the shipped controllers are
the study's bit for bit, the baselines score 0 and 1, on instances the baselines are tuned on
the train ones (the verdict's table) and pair by seed and instance, the command writes its
JSON, and docs/results.md's reference table is the shipped data's."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import trim_mean

pytest.importorskip("rliable")

from lylatherm_env import __version__, _core  # noqa: E402
from lylatherm_env.cli import main as cli  # noqa: E402
from lylatherm_env.learning.episodes import run_episodes  # noqa: E402
from lylatherm_env.learning.instance_options import instances_of  # noqa: E402
from lylatherm_env.learning.open_loop_schedules import task_of  # noqa: E402
from lylatherm_env.learning.reference_scores import (  # noqa: E402
    controller_of,
    reference,
    reference_scores,
    reference_table,
    shipped,
)
from lylatherm_env.learning.score import load_policy, score, tuned_on_train  # noqa: E402
from lylatherm_env.tasks.instance_splits import SPLITS  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: The held-out seeds of the short scores on instances (the tuning on train is kept for the process).
SHORT_SEEDS = [10_003, 10_004]
STUDY = json.loads((ROOT / "docs/data/open_loop_baselines/open_loop_baselines.json").read_text())


def as_policy(controller, task_id):
    """A shipped controller as a plain batched callable (what a user hands to score)."""
    task = task_of(reference(task_id)["env_kwargs"])
    return lambda obs: controller(obs, task)


def test_the_shipped_file_is_what_the_study_gives():
    done = subprocess.run([sys.executable, str(ROOT / "scripts/tools/generate_reference_baselines.py"), "--check"],
                          capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stdout + done.stderr
    for task_id, entry in STUDY["tasks"].items():
        mine = shipped()[task_id]
        assert mine["strongest"] == max(mine["baselines"], key=lambda k: entry["tunings"][k]["best_score"])
        for key, baseline in mine["baselines"].items():
            assert baseline["returns"] == entry["held_out"][key]["returns"]


@pytest.mark.parametrize("task_id", sorted(STUDY["tasks"]))
def test_every_shipped_controller_replays_the_study_s_held_out_return_bit_for_bit(task_id):
    entry = reference(task_id)
    seeds = entry["held_out_seeds"][:1]
    for key, baseline in entry["baselines"].items():
        got = run_episodes(controller_of(baseline), entry["env_kwargs"], seeds).metrics["return"]
        assert got == STUDY["tasks"][task_id]["held_out"][key]["returns"][:1], key


def test_the_strongest_baseline_scores_1_and_its_differences_are_0():
    task_id = "LyLATherm-Noisy-v0"
    entry = reference(task_id)
    strongest = controller_of(entry["baselines"][entry["strongest"]])
    report = score(as_policy(strongest, task_id), task_id, name="the strongest, replayed")
    assert report["baselines"]["returns"] == "shipped" and report["normalised"]
    assert report["returns"]["policy"] == [entry["baselines"][entry["strongest"]]["returns"]]
    assert report["score"] == 1.0 and report["per_instance"][0]["score"] == 1.0
    assert report["minus_strongest"]["mean"] == 0.0 and report["minus_strongest"]["high"] == 0.0
    # The oracle of the scale: the study's paired difference of the strongest over the constant.
    assert report["strongest_minus_constant"] == pytest.approx(STUDY["tasks"][task_id]["minus_constant"]["cma"])
    # rliable's IQM is the 25% trimmed mean of the episodes' scores.
    scores = (np.array(report["returns"]["policy"]) - report["returns"]["constant"]) / report["scale"]
    assert report["iqm"]["mean"] == pytest.approx(trim_mean(scores.ravel(), 0.25), rel=1e-12)
    assert report["iqm"]["low"] <= report["iqm"]["mean"] <= report["iqm"]["high"]
    assert report["schema_version"] == 1 and report["package"]["version"] == __version__
    assert report["task"] == {"id": task_id, "version": 0, "env_kwargs": entry["env_kwargs"]}
    assert report["seeds"] == list(range(10_000, 10_016))


def test_on_other_seeds_and_instances_the_baselines_are_replayed_there_and_paired():
    task_id = "LyLATherm-Changing-v0"
    entry = reference(task_id)
    constant = controller_of(entry["baselines"]["constant"])
    report = score(as_policy(constant, task_id), task_id, seeds=[10_000, 10_001])
    assert report["baselines"]["returns"].startswith("replayed")
    assert report["returns"]["constant"] == [entry["baselines"]["constant"]["returns"][:2]]  # the study's
    assert report["score"] == 0.0 and report["minus_constant"]["high"] == 0.0
    # Instances of a task without registered train instances: the shipped baselines replayed there,
    # on the plain arguments with the instance's fields, the policy through the instance set.
    own = "LyLATherm-Disturbed-v0"
    assert own not in SPLITS
    constant = controller_of(reference(own)["baselines"]["constant"])
    instances = [{"paper_a1": 1.0}, {"paper_a1": 3.0}]
    report = score(as_policy(constant, own), own, instances=instances, seeds=[10_003])
    assert [row["index"] for row in report["per_instance"]] == [0, 1]
    assert report["returns"]["policy"] == report["returns"]["constant"]  # the same episodes
    assert report["returns"]["policy"][0] != report["returns"]["policy"][1]
    assert report["instances"]["instances"] == instances
    assert report["baselines"]["tuned_on"] == "the task's own instance (the task has no registered train instances)"
    with pytest.raises(_core.OutOfRangeError, match="tuning_seeds, sweep_points and open_loop"):
        score(as_policy(constant, own), own, instances=instances, seeds=[10_003], sweep_points=3)
    with pytest.raises(_core.OutOfRangeError, match="tuning_seeds, sweep_points and open_loop"):
        score(as_policy(constant, task_id), task_id, seeds=[10_003], open_loop=False)
    def never(obs):
        raise AssertionError("the policy ran before its arguments were checked")

    with pytest.raises(_core.OutOfRangeError, match="tuning_seeds is empty"):
        score(never, task_id, instances="test", seeds=[10_003], tuning_seeds=[])
    with pytest.raises(_core.OutOfRangeError, match="sweep_points"):
        score(never, task_id, instances="test", seeds=[10_003], sweep_points=1)
    with pytest.raises(_core.OutOfRangeError, match="sampler"):
        from lylatherm_env.envs.instance_sets import InstanceSet

        score(as_policy(constant, task_id), task_id, instances=InstanceSet.sampler({"change_rate": (0.1, 1.0)}))
    with pytest.raises(_core.UnknownNameError, match="no shipped baselines"):
        score(as_policy(constant, task_id), "LyLATherm-NoiseLevel-v1")


def test_on_instances_the_baselines_are_tuned_on_the_train_instances_as_the_verdict_s():
    """On Changing-v0's test instances (one tuning seed, a short sweep): the baselines are the verdict's
    table on the task's train instances; the policy is its best constant, so every episode pairs
    with the constant's (score 0). The oracle of "tuned on train": the constant run again on the
    train instances x the tuning seed, each a single env of its own, has the table's tuning mean."""
    task_id = "LyLATherm-Changing-v0"
    entry = reference(task_id)
    short = dict(tuning_seeds=[20_000], sweep_points=3, open_loop=False)
    plan, table = tuned_on_train(task_id, "test", SHORT_SEEDS, **short)  # the command's test below: the same table
    assert plan.tuning.name == f"{task_id} train" and len(plan.tuning) > 1 and table.tuning_seeds == [20_000]
    constant = table.row("constant").controller
    train = [run_episodes(constant, {**entry["env_kwargs"], **plan.tuning[j]}, [20_000]).metrics["return"][0]
             for j in range(len(plan.tuning))]
    assert table.row("constant").tuning_mean == pytest.approx(np.mean(train), rel=1e-12)
    report = score(as_policy(constant, task_id), task_id, instances="test", seeds=SHORT_SEEDS, **short)
    baselines = report["baselines"]
    assert baselines["returns"] == "tuned on the train instances, run on these seeds and instances"
    assert "registered train instances" in baselines["tuned_on"]
    assert baselines["constant"] == table.row("constant").name and baselines["strongest_key"] == table.strongest
    assert report["returns"]["constant"] == plan.split(table.episodes["constant"].metrics["return"]).tolist()
    assert report["returns"]["strongest"] == plan.split(table.episodes[table.strongest].metrics["return"]).tolist()
    assert np.shape(report["returns"]["policy"]) == (3, 2)  # (instances, seeds)
    assert report["returns"]["policy"] == report["returns"]["constant"]
    assert report["returns"]["policy"][0] != report["returns"]["policy"][1]
    assert report["score"] == 0.0 and report["minus_constant"]["high"] == 0.0
    assert [row["key"] for row in baselines["table"]["rows"]] == [r.key for r in table.rows]


def test_the_command_scores_a_policy_file_and_writes_its_json(tmp_path, capsys):
    out = tmp_path / "score.json"
    status = cli(["score", "--policy", f"{ROOT}/examples/score_a_schedule.py:policy", "--task", "LyLATherm-Changing-v0",
                  "--seeds", "2", "--first-seed", "10003", "--instances", "test", "--out", str(out), "--no-progress",
                  "--tuning-seeds", "1", "--sweep-points", "3", "--no-open-loop"])
    assert status == 0
    report = json.loads(out.read_text())
    assert report["baselines"]["tuning"]["tuning"]["name"] == "LyLATherm-Changing-v0 train"
    assert report["baselines"]["table"]["tuning_seeds"] == [20_000]
    assert report["seeds"] == SHORT_SEEDS and len(report["per_instance"]) == 3
    assert report["command"] == {"policy": f"{ROOT}/examples/score_a_schedule.py:policy", "instances": "test"}
    assert report["instances"]["name"] == "LyLATherm-Changing-v0 test"
    assert "| all |" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        cli(["score", "--policy", "numpy:no_such_function", "--out", str(out)])
    assert "no callable 'no_such_function'" in capsys.readouterr().err
    with pytest.raises(FileNotFoundError, match="--instances 'nowhere.csv'"):
        instances_of("nowhere.csv")
    assert load_policy("numpy:zeros_like") is np.zeros_like


def test_the_reference_table_in_the_results_is_the_shipped_data_s():
    text = (ROOT / "docs/results.md").read_text()
    start = text.index("<!-- reference scores: generated")
    table = text[text.index("\n", start) + 1:text.index("<!-- end of reference scores -->")].strip()
    assert table == reference_table()
    # The oracle: the study's own numbers. Changing-v0's PPO row: (R_ppo - R_constant) over the
    # CMA-ES schedule's gap, from the study's report.
    changing = STUDY["tasks"]["LyLATherm-Changing-v0"]
    scores = reference_scores("LyLATherm-Changing-v0")
    gap = changing["minus_constant"]["cma"]["mean"]
    assert scores["rows"]["ppo"]["mean"] == pytest.approx(changing["rows"]["ppo"]["minus"]["constant"]["mean"] / gap)
    assert scores["baselines"]["cma"] == 1.0 and scores["baselines"]["constant"] == 0.0
    assert not reference_scores("LyLATherm-v0")["normalised"]  # the strongest does not beat the constant


@pytest.mark.parametrize("run, overrides", [("ppo-LyLATherm-Noisy-v0/seed-0", {}),
                                             ("ppo-gain-LyLATherm-Noisy-v0/seed-0", {"weight_noise": False})])
def test_a_committed_run_s_policy_scores_the_study_s_returns_bit_for_bit(run, overrides):
    pytest.importorskip("stable_baselines3")
    from lylatherm_env.learning.policy import load_policy as load_run

    report = score(load_run(ROOT / "runs/verdict" / run).act, "LyLATherm-Noisy-v0", name=run, env_overrides=overrides)
    assert report["env_overrides"] == overrides
    study = next(t for t in STUDY["tasks"]["LyLATherm-Noisy-v0"]["feedback"] if t["run"].endswith(run))
    assert report["returns"]["policy"] == [study["policy_returns"]]
    # Its score, from the study's numbers: its paired difference over the constant, over the gap.
    task = STUDY["tasks"]["LyLATherm-Noisy-v0"]
    difference = np.mean(np.subtract(study["policy_returns"], task["held_out"]["constant"]["returns"]))
    assert report["score"] == pytest.approx(difference / task["minus_constant"]["cma"]["mean"], rel=1e-12)
