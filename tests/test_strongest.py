"""The open-loop baselines in evaluate, tasks and verdict (issue 50): committed tunings read only
when they rebuild and score their recorded tuning means, tunings run here cached and refused when
stale, the strongest baseline by tuning mean, and the verdict's normalised score on hand-computed
cases."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cma")

from lylatherm_env.envs.instance_sets import registered  # noqa: E402
from lylatherm_env.learning import strongest as S  # noqa: E402
from lylatherm_env.learning.episodes import run_episodes  # noqa: E402
from lylatherm_env.learning.open_loop import open_loop_baselines, piecewise_constant, task_of  # noqa: E402
from lylatherm_env.tasks.instance_splits import SPLITS  # noqa: E402
from lylatherm_env.tasks.registry import TASKS, task_kwargs  # noqa: E402

TINY = {"t_f": 0.5, "control_interval": 0.05}


def test_the_score_is_hand_computed_on_a_small_case():
    # The strongest baseline beats the constant on every seed by 0.1, 0.12, 0.08: the interval of
    # the mean gap 0.1 is 0.1 +- t(0.975, 2) 0.02 / sqrt(3) = [0.0503, 0.1497], above 0: normalised,
    # its unit the gap of the mean returns, -0.9 - (-1.0) = 0.1.
    constant = [-1.0, -1.2, -0.8]
    best = [-0.9, -1.08, -0.72]
    normalised, scale, gap = S.score_scale(constant, best)
    assert normalised and scale == pytest.approx(0.1, rel=1e-12)
    assert gap["mean"] == pytest.approx(0.1) and gap["low"] == pytest.approx(0.1 - 4.302652729911275 * 0.02 / 3**0.5)
    # A run of mean return -0.95 is half-way from the constant to the strongest; -0.85 is 50% past it.
    assert S.normalised_score(-0.95, np.mean(constant), scale) == pytest.approx(0.5, rel=1e-9)
    assert S.normalised_score(-0.85, np.mean(constant), scale) == pytest.approx(1.5, rel=1e-9)
    assert S.normalised_score(np.mean(best), np.mean(constant), scale) == pytest.approx(1.0, rel=1e-12)
    # Gaps of 0.1, -0.1, 0.05: the interval holds 0, so the score is the raw difference.
    normalised, scale, _ = S.score_scale(constant, [-0.9, -1.3, -0.75])
    assert not normalised and scale == 1.0
    assert S.normalised_score(-0.95, -1.0, scale) == pytest.approx(0.05)


def test_the_strongest_is_the_highest_tuning_mean_the_first_of_equal_ones():
    assert S.strongest({"constant": -1.0, "cma": -0.7, "two_level": -0.71}) == "cma"
    assert S.strongest({"a": -0.5, "b": -0.5, "c": -0.6}) == "a"
    assert S.strongest({"a": -math.inf, "b": -2.0}) == "b"


def test_plan_for_puts_the_long_settings_on_top_past_150_intervals():
    assert S.plan_for(100)["cma_budget"] == 121 and S.plan_for(300)["cma_budget"] == 41
    assert S.plan_for(300)["two_level"]["ks"] == [0, 1, 2, 4] and "ks" not in S.plan_for(100)["two_level"]


def test_the_committed_tunings_are_read_only_when_they_score_their_recorded_means():
    committed = json.loads(S.COMMITTED.read_text())
    task = "LyLATherm-Noisy-v0"
    entry = committed["tasks"][task]
    env = task_kwargs(TASKS[task], {})
    seeds = list(entry["tuning_seeds"])
    said = []
    baselines = S.tuned_open_loop(env, seeds, task, cache="/nonexistent-never-written", say=said.append)
    assert said == [] and [b.source for b in baselines] == ["committed"] * 3
    assert [b.name for b in baselines] == [entry["tunings"][k]["best"] for k in S.KEYS]
    # The CMA-ES schedule is its pieces' kT held from each start; each baseline's tuning mean is
    # the recorded one, and its command the study's.
    cma = entry["tunings"]["cma"]["budget"]
    assert baselines[1].controller.k_t == piecewise_constant(task_of(env), cma["best_k_t"], cma["starts"]).k_t
    assert baselines[1].tuning_mean == entry["tunings"]["cma"]["best_score"]
    assert baselines[0].command == f"{S.STUDY} --task {task}"
    assert "121 schedules x 4 tuning seeds" in baselines[1].budget()
    # A record whose tuning mean is off by 1e-9 is refused, naming the baseline and both numbers.
    settings = S.plan_for(100)
    tampered = json.loads(json.dumps(entry["tunings"]))
    tampered["two_level"]["best_score"] += 1e-9
    controllers, why = S.checked(env, seeds, tampered, settings)
    assert controllers is None and "two-level step scores" in why and "recorded" in why
    # Other tuning seeds, other search settings or another environment: refused before anything runs.
    found, why = S._committed_entry(S.COMMITTED, task, S.normalised_env(env), [30_000 + i for i in range(8)], settings)
    assert found is None and "tuned on the seeds [20000, 20001, 20002, 20003]" in why
    found, why = S._committed_entry(S.COMMITTED, task, S.normalised_env(env), seeds, {**settings, "cma_budget": 50})
    assert found is None and "search settings" in why
    found, why = S._committed_entry(S.COMMITTED, task, S.normalised_env({**env, "sensor_noise_std": 0.02}), seeds,
                                    settings)
    assert found is None and "environment arguments differ" in why


def test_a_tuning_run_here_is_cached_rebuilt_exactly_and_refused_when_stale(tmp_path, monkeypatch):
    env = task_kwargs(TASKS["LyLATherm-v0"], TINY)
    seeds = [20_000]
    said = []
    first = S.tuned_open_loop(env, seeds, "LyLATherm-v0", cache=tmp_path, say=said.append)
    assert [b.source for b in first] == ["tuned"] * 3
    assert "the committed open-loop baselines are not used: its environment arguments differ" in said[0]
    assert "tuning the open-loop baselines on 1 tuning seeds" in said[1]
    [path] = tmp_path.glob("LyLATherm-v0-*.json")
    # The same tuning rebuilt from its record: the same schedules, bit for bit, and the same
    # tuning means, which the tuned schedules score on the tuning seed.
    again = S.tuned_open_loop(env, seeds, "LyLATherm-v0", cache=tmp_path, say=said.append)
    assert [b.source for b in again] == ["cached"] * 3 and len(said) == 3
    for a, b in zip(first, again):
        assert a.name == b.name and a.tuning_mean == b.tuning_mean
        assert getattr(a.controller, "k_t", None) == getattr(b.controller, "k_t", None)
        assert vars(a.controller) == vars(b.controller)
        assert run_episodes(b.controller, env, seeds).mean("return") == pytest.approx(b.tuning_mean, rel=1e-12)
    # The tuned schedules are those open_loop_baselines chooses with the plan's settings.
    settings = S.plan_for(10)
    direct = open_loop_baselines(env, seeds, points=settings["points"], knots=settings["knots"],
                                 cma_budget=settings["cma_budget"], cma_sigma0=settings["cma_sigma0"],
                                 two_level=settings["two_level"], decay=settings["decay"], popsize=settings["popsize"])
    assert [c.name for c in direct.controllers[1:]] == [b.name for b in first]
    # A cache whose tuning mean no longer matches is refused, said, and tuned again.
    saved = json.loads(path.read_text())
    saved["tunings"]["decay"]["best_score"] -= 0.5
    path.write_text(json.dumps(saved))
    third = S.tuned_open_loop(env, seeds, "LyLATherm-v0", cache=tmp_path, say=said.append)
    assert [b.source for b in third] == ["tuned"] * 3
    assert any("are stale: its refined decay scores" in line for line in said)
    # An interrupted tuning (Ctrl-C) leaves no cache file behind.
    path.unlink()

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(S, "open_loop_baselines", interrupted)
    with pytest.raises(KeyboardInterrupt):
        S.tuned_open_loop(env, seeds, "LyLATherm-v0", cache=tmp_path, say=said.append)
    assert list(tmp_path.iterdir()) == []


def test_a_tuning_on_instances_scores_every_seed_on_every_instance_and_is_refused_on_others(tmp_path):
    from lylatherm_env import LyLAThermError
    from lylatherm_env.envs.instance_sets import InstanceSet

    task = "LyLATherm-Noisy-v0"
    env = task_kwargs(TASKS[task], TINY)
    seeds = [20_000, 20_001]
    two = InstanceSet.of([{"sensor_noise_std": 0.005}, {"sensor_noise_std": 0.015}], name="two")
    said = []
    tuned = S.tuned_open_loop(env, seeds, task, cache=tmp_path, say=said.append, instances=two)
    assert [b.source for b in tuned] == ["tuned"] * 3
    assert "on 2 instances (two)" in said[-1] and "x 4 episodes" in said[-1]
    # The oracle: each tuned schedule on plain single envs, one per instance (its fields laid
    # over the task's), every seed: the tuning mean is the mean over those episodes.
    for b in tuned:
        single = [run_episodes(b.controller, {**env, **fields}, seeds).metrics["return"] for fields in two.instances]
        assert b.tuning_mean == pytest.approx(float(np.mean(single)), rel=1e-12, abs=1e-12)
        assert "2 tuning seeds x 2 instances" in b.budget()
    # The schedules differ from a tuning on the task's own instance only through the instances:
    # a set of one instance at the task's own noise is the plain tuning.
    own = InstanceSet.of([{"sensor_noise_std": env["sensor_noise_std"]}], name="own")
    plain = S.tuned_open_loop(env, seeds, task, cache=tmp_path / "plain", committed=None, say=said.append)
    on_own = S.tuned_open_loop(env, seeds, task, cache=tmp_path / "own", committed=None, say=said.append,
                               instances=own)
    assert [b.name for b in plain] == [b.name for b in on_own]
    assert [b.tuning_mean for b in plain] == [b.tuning_mean for b in on_own]
    # The second call comes from the cache, which is keyed by the instances too.
    again = S.tuned_open_loop(env, seeds, task, cache=tmp_path, committed=None, say=said.append, instances=two)
    assert [b.source for b in again] == ["cached"] * 3
    assert [b.tuning_mean for b in again] == [b.tuning_mean for b in tuned]
    # A committed entry tuned on another set of instances is refused, saying why.
    other = InstanceSet.of([{"sensor_noise_std": 0.005}, {"sensor_noise_std": 0.01}], name="other")
    committed = tmp_path / "committed.json"
    committed.write_text(json.dumps({"tasks": {task: {
        "env_kwargs": S.normalised_env(env), "tuning_seeds": seeds, "settings": S.plan_for(10),
        "instances": other.as_dict(), "tunings": {b.key: b.tuning for b in tuned}}}}))
    said.clear()
    refused = S.tuned_open_loop(env, seeds, task, cache=tmp_path, committed=committed, say=said.append, instances=two)
    assert [b.source for b in refused] == ["cached"] * 3
    assert "not used: it was tuned on the instances" in said[0] and "0.01}" in said[0]
    # The same entry on its own set is read as committed, once its tunings replay there.
    entry = json.loads(committed.read_text())
    entry["tasks"][task]["instances"] = json.loads(json.dumps(two.as_dict()))
    committed.write_text(json.dumps(entry))
    assert [b.source for b in S.tuned_open_loop(env, seeds, task, cache=tmp_path, committed=committed,
                                                say=said.append, instances=two)] == ["committed"] * 3
    # A sampler has no fixed episodes to tune on.
    with pytest.raises(LyLAThermError, match="instances: s is a sampler"):
        S.tuned_open_loop(env, seeds, task, cache=tmp_path, instances=InstanceSet.sampler(
            {"sensor_noise_std": (0.005, 0.015)}, name="s"))


def test_the_shipped_train_instance_tunings_are_the_study_report_and_replay(tmp_path):
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    study = root / "scripts" / "studies" / "train_instance_baselines.py"
    check = subprocess.run([sys.executable, str(study), "--check"], capture_output=True, text=True)
    assert check.returncode == 0, check.stderr
    # docs/results.md holds the table the study prints from its committed report.
    summary = subprocess.run([sys.executable, str(study), "--summary"], capture_output=True, text=True, check=True)
    page = (root / "docs" / "results.md").read_text()
    begin = "<!-- train-instance baselines: python scripts/studies/train_instance_baselines.py --summary -->\n"
    block = page[page.index(begin) + len(begin):page.index("<!-- end of train-instance baselines -->")]
    shipped = json.loads(S.COMMITTED_TRAIN.read_text())["tasks"]
    assert block == summary.stdout and summary.stdout.count("\n") == 2 + len(shipped)
    assert sorted(shipped) == sorted(SPLITS)
    # One task's committed tunings replay their recorded tuning means on the train instances.
    task = "LyLATherm-Noisy-v0"
    entry = shipped[task]
    said = []
    tuned = S.tuned_open_loop(entry["env_kwargs"], entry["tuning_seeds"], task, cache=tmp_path, say=said.append,
                              instances=registered(task, "train"))
    assert [b.source for b in tuned] == ["committed"] * 3, said
    assert list(tmp_path.iterdir()) == []


def test_lylatherm_tasks_shows_the_open_loop_baselines_with_budget_and_command(tmp_path):
    from lylatherm_env.cli import main

    out = tmp_path / "tasks"
    assert main(["tasks", "--task", "LyLATherm-Noisy-v0", "--seeds", "2", "--out", str(out),
                 "--open-loop-cache", str(tmp_path / "cache"), "--no-progress"]) == 0
    entry = json.loads((out / "tasks.json").read_text())["tasks"]["LyLATherm-Noisy-v0"]
    rows = {r["key"]: r for r in entry["baselines"]["rows"]}
    committed = json.loads(S.COMMITTED.read_text())["tasks"]["LyLATherm-Noisy-v0"]["tunings"]
    for key in S.KEYS:  # read from the committed tunings, which the tuning seeds 20000-20003 match
        assert rows[key]["source"] == "committed" and rows[key]["name"] == committed[key]["best"]
        assert rows[key]["tuning_mean"] == committed[key]["best_score"]
        assert rows[key]["command"] == f"{S.STUDY} --task LyLATherm-Noisy-v0"
    assert rows["two_level"]["search_budget"].startswith("64 schedules x 4 tuning seeds")
    assert rows["cma"]["search_budget"].startswith("121 schedules x 4 tuning seeds")
    assert entry["strongest_baseline"] == max(rows.values(), key=lambda r: r["tuning_mean"])["name"]
    assert not (tmp_path / "cache").exists()  # nothing tuned
    text = (out / "tasks.md").read_text()
    for key in ("two_level", "cma"):
        assert f"| {rows[key]['name']} | {rows[key]['tuning_mean']:.4g} |" in text
        assert f"`{S.STUDY} --task LyLATherm-Noisy-v0`" in text


def test_the_committed_verdict_is_computed_from_the_committed_runs():
    """``docs/data/verdict/verdict.json`` (the 36 runs re-scored): each score from its run's return
    on the task's scale, the scale from the strongest baseline (the highest tuning mean), and each
    run's feedback replay the study's (``docs/data/open_loop_baselines``, run one schedule at a time
    where the verdict batches them)."""
    root = Path(__file__).resolve().parents[1]
    report = json.loads((root / "docs" / "data" / "verdict" / "verdict.json").read_text())
    study_file = root / "docs" / "data" / "open_loop_baselines" / "open_loop_baselines.json"
    study = json.loads(study_file.read_text())["tasks"]
    for task, entry in report["tasks"].items():  # every committed run of the task, once
        committed = sorted(str(r.relative_to(root)) for prefix in ("ppo", "ppo-gain", "sac", "sac-gain")
                           for r in (root / "runs" / "verdict").glob(f"{prefix}-{task}/seed-*"))
        assert sorted(r for a in entry["algorithms"].values() for r in a["runs"]) == committed
    for task, entry in report["tasks"].items():
        rows = entry["baselines"]["rows"]
        strongest = max(rows, key=lambda r: r["tuning_mean"])
        assert entry["best_baseline"] == strongest["name"]
        assert {r["key"]: r["source"] for r in rows if r["key"] in S.KEYS} == dict.fromkeys(S.KEYS, "committed")
        returns = entry["baseline_returns"]
        r_constant = returns[entry["best_constant"]]["mean"]
        gap = returns[entry["best_baseline"]]["mean"] - r_constant
        assert entry["scale"] == (pytest.approx(gap, rel=1e-12) if entry["normalised"] else 1.0)
        assert entry["normalised"] == (entry["best_minus_constant"]["low"] > 0)
        tests = {f["run"]: f for f in study[task]["feedback"]}
        for row in entry["algorithms"].values():
            for score, mean in zip(row["run_scores"], row["run_returns"]):
                assert score == pytest.approx((mean - r_constant) / entry["scale"], rel=1e-12, abs=1e-15)
            feedback = row["feedback"]
            assert feedback["runs_better"] + feedback["runs_worse"] + feedback["runs_tied"] == len(row["runs"])
            for run, test, mean in zip(row["runs"], feedback["per_run"], row["run_returns"]):
                assert test["run"] == run
                theirs = tests[next(k for k in tests if k.endswith(run))]
                assert test["open_loop_return"] == pytest.approx(np.mean(theirs["open_loop_returns"]), rel=1e-12)
                assert mean == pytest.approx(theirs["policy"]["mean"], rel=1e-12)
                assert test["says"] == theirs["says"]
