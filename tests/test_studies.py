"""Every study of ``scripts/studies/`` in its short mode (the CI mode each one has), checked
against what it is meant to find; and ``scripts/benchmarks/interleaved``, the module the
benchmark scripts share. ``scripts/README.md`` lists the studies and names the test of each."""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
STUDIES = ROOT / "scripts" / "studies"

#: Every study and the test that runs its short mode (``file::function``).
TESTED = {
    "anti_windup.py": "tests/test_studies.py::test_anti_windup_short",
    "certified_search.py": "tests/test_studies.py::test_certified_search_short",
    "constrained.py": "tests/test_studies.py::test_constrained_study_short",
    "convergence.py": "tests/test_studies.py::test_the_short_convergence_study_finds_order_one",
    "feedback_task.py": "tests/test_noise_level.py::test_the_feedback_task_study_runs_short_with_a_run",
    "hyperparameter_search.py": "tests/test_studies.py::test_hyperparameter_search_short",
    "kaiming_divergence.py": "tests/test_studies.py::test_kaiming_divergence_short",
    "learning_curve.py": "tests/test_studies.py::test_learning_curve_short",
    "noise_regimes.py": "tests/test_studies.py::test_noise_regimes_short",
    "open_loop_baselines.py": "tests/test_open_loop.py::test_the_study_runs_short_and_writes_its_report",
    "score_across_instances.py": "tests/test_studies.py::test_score_across_instances_short",
    "shield_blowups.py": "tests/test_studies.py::test_shield_blowups_short",
    "train_instance_baselines.py": "tests/test_studies.py::test_train_instance_baselines_short",
    "verdict_runs.sh": "tests/test_studies.py::test_verdict_pipeline_short",
}


def load(path: Path):
    """A script as a module (its ``main`` can then be called in this process)."""
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_study_has_a_test_of_its_short_mode_and_a_row_in_the_readme():
    studies = {p.name for p in STUDIES.iterdir() if p.suffix in (".py", ".sh")}
    assert studies == set(TESTED), "a study without a test of its short mode, or a test of a study that is gone"
    readme = (ROOT / "scripts" / "README.md").read_text()
    for study, test in TESTED.items():
        path, _, name = test.partition("::")
        assert f"def {name}(" in (ROOT / path).read_text(), test
        row = next((line for line in readme.splitlines() if line.startswith(f"| [`{study}`]")), None)
        assert row is not None, f"scripts/README.md has no row for {study}"
        assert f"`{name}`" in row, f"the row of {study} does not name its test {name}"
        assert "--short" in (STUDIES / study).read_text() or "SHORT" in (STUDIES / study).read_text(), study


def test_every_row_of_the_readme_table_sends_to_the_docs():
    """Each study's row links the section of the docs it feeds (``tests/test_docs.py`` checks
    that the link and its anchor resolve)."""
    readme = (ROOT / "scripts" / "README.md").read_text()
    for study in TESTED:
        row = next(line for line in readme.splitlines() if line.startswith(f"| [`{study}`]"))
        assert "](../docs/" in row, row


def run_script(name, tmp_path, *args, timeout=600):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    done = subprocess.run([sys.executable, str(STUDIES / name), "--short", *args], cwd=tmp_path,
                          capture_output=True, text=True, timeout=timeout, env=env)
    assert done.returncode == 0, done.stderr[-4000:]
    return done.stdout


def test_constrained_study_short(tmp_path):
    out = run_script("constrained.py", tmp_path, "--out", "study", "--runs", "runs", "--no-progress")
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
    # What scripts/studies/verdict_runs.sh reads: the best combination as lylatherm train flags.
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


def test_certified_search_short(tmp_path):
    """Every level the search reports is what a fresh ``certify`` of the recorded configuration
    says (the search evaluates nothing itself); the known certified toy network is found, the paper
    preset and the paper network in the paper's ball are not, and the certified runs track."""
    import lylatherm_env as L

    out = run_script("certified_search.py", tmp_path, "--out", "cs")
    report = json.loads((tmp_path / "cs" / "certified_search.json").read_text())
    assert report["paper"]["level"] == "necessary-only" and "a2" in report["paper"]["blocking_term"]
    for row in report["rows"]:
        best = row["best"]
        c = L.certify("paper", case="S2", k_t=report["k_t"], **best["params"])
        assert c.level == best["level"] and c.whole_margin == pytest.approx(best["whole_margin"], rel=1e-12)
        if best["level"] == "certified" and row["arch"][0] > 0:  # honestly: eps_bar = the bound of |f| on Omega
            radius = c.domain_radius + c.reference_bound
            eps_bar = L.certify("paper", case="S2", k_t=report["k_t"], state_bound=radius, **best["params"]).drift_bound
            honest = L.certify("paper", case="S2", k_t=report["k_t"], eps_bar=eps_bar, **best["params"])
            assert honest.level == best["honest_level"] and eps_bar == pytest.approx(best["honest_eps_bar"])
        assert (best["level"] == "certified") == (row["certified"] > 0)  # the best is certified when any is
    table = {tuple(r["arch"]): r for r in report["table"]}
    assert table[(1, 2)]["theta_bar_honest"] >= 1.0  # the configuration of tests/test_remainder_bound.py
    assert 0.1 <= table[(9, 10)]["theta_bar_honest"] < 10.0 and table[(0, 10)]["theta_bar_honest"] is None
    deep = table[(9, 10)]
    fail = deep["fails_at"]["best"]
    assert fail["honest_level"] != "certified"
    assert fail.get("honest", fail)["blocking_term"].startswith("the remainder's")
    assert deep["theta_bar_honest"] < deep["theta_bar_edge"] <= deep["fails_at"]["theta_bar"]
    # The certified kT range is the certified level's: certified at its end, not above it.
    row = table[(1, 2)]
    assert L.certify("paper", case="S2", k_t=row["k_t_max_S2"], **row["best"]["params"]).level == "certified"
    tracking = report["tracking"]
    assert all(r["diverged"] == 0 for r in tracking.values()) and len(tracking) >= 4
    assert tracking["paper preset"]["minus_paper"]["rms_e"]["mean"] == 0.0
    assert (tmp_path / "cs" / "certified_search.png").stat().st_size > 10_000 and "Tracking" in out


def test_learning_curve_short(tmp_path):
    """The windows' RMS against a direct run and NumPy, the gain's effect on |e|, and a resumed
    study that runs nothing again."""
    import numpy as np

    import lylatherm_env as L

    run_script("learning_curve.py", tmp_path, "--out", "lc", "--cells", "cells")
    report = json.loads((tmp_path / "lc" / "learning_curve.json").read_text())
    assert [(r["k_t"], r["frozen"]) for r in report["rows"]] == [(0.0, False), (2.2, False), (0.0, True)]
    assert len(report["windows"]) == 5 and all("gain_over_frozen" in r for r in report["rows"][:2])
    # The frozen reference keeps its initial weights: its final norm is the Kaiming draw's.
    frozen = json.loads((tmp_path / "cells" / "S2_kT0_frozen_seed10000.json").read_text())
    draw = L.simulate("paper", "S2", seed=10000, t_f=1e-4).initial_weights
    assert frozen["final_theta_norm"] == pytest.approx(float(np.linalg.norm(draw)), rel=1e-9)
    cell = json.loads((tmp_path / "cells" / "S2_kT2.2_seed10001.json").read_text())
    r = L.simulate("paper", "S2", seed=10001, t_f=report["t_f"], k_t=2.2, record_stride=report["record_stride"])
    t, f = np.asarray(r.trajectories.t), np.asarray(r.trajectories.f_error)
    low, high = report["windows"][2]
    assert cell["rms_f"][2] == pytest.approx(np.sqrt(np.mean(f[(t >= low) & (t < high)] ** 2)), rel=1e-12)
    # The gain drives |e| down: at the top of the range the last window's |e| is far below kT = 0's.
    zero, top, _ = report["rows"]
    assert top["rms_e"][-1]["high"] < 0.1 * zero["rms_e"][-1]["low"]
    again = subprocess.run([sys.executable, str(STUDIES / "learning_curve.py"), "--short", "--out", "lc",
                            "--cells", "cells"], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                           env={**os.environ, "MPLBACKEND": "Agg"})
    assert again.returncode == 0 and "runs" not in again.stderr, again.stderr
    assert json.loads((tmp_path / "lc" / "learning_curve.json").read_text())["rows"] == report["rows"]


def test_verdict_pipeline_short(tmp_path):
    """``scripts/studies/verdict_runs.sh`` end to end on tiny runs, two workers side by side
    (``PARALLEL=2``): both searches, every training step and the verdict (a step that fails,
    such as its reading of a search's flags, fails here).
    """
    env = {**os.environ, "MPLBACKEND": "Agg", "SHORT": "1", "PARALLEL": "2", "RUNS": str(tmp_path / "runs"),
           "OUT": str(tmp_path / "results")}
    runs = tmp_path / "runs"
    # With a DEADLINE that SAC cannot make (at 1 env step/s), the workers train every PPO run and
    # leave SAC, its searches (and with them their seeds) and the verdict for the next start.
    early = subprocess.run(["bash", str(STUDIES / "verdict_runs.sh")], cwd=tmp_path, capture_output=True,
                           text=True, timeout=1200, env={**env, "DEADLINE": "now + 30 seconds", "SAC_SPEED": "1"})
    assert early.returncode == 0, early.stderr[-4000:]
    assert early.stderr.count("left for the next start") == 3 and "no verdict yet" in early.stderr
    assert not any(runs.glob("*sac*")) and not (tmp_path / "results").exists()
    assert len(list(runs.glob("ppo-*/seed-*"))) == 16
    done = subprocess.run(["bash", str(STUDIES / "verdict_runs.sh")], cwd=tmp_path, capture_output=True,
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
    dry = subprocess.run(["bash", str(STUDIES / "verdict_runs.sh")], cwd=tmp_path, capture_output=True,
                         text=True, timeout=600, env={**env, "DRY_RUN": "1"})
    assert dry.returncode == 0, dry.stderr[-4000:]
    assert dry.stderr.count("would skip") == 20 and "would start" not in dry.stderr and "would resume" not in dry.stderr
    assert dry.stderr.count(": 0 of ") == 20 and f"{runs}/search-sac-gain: 0 env steps left" in dry.stderr


def test_the_short_convergence_study_finds_order_one(tmp_path):
    """The orders are those of Euler-Maruyama on this loop: about 1, since the diffusion of theta
    depends on x and e, which carry no noise themselves (and on abs(theta) only through a small
    ctheta), so the Milstein correction that would lower the strong order to 1/2 vanishes or is
    small."""
    convergence = load(STUDIES / "convergence.py")
    assert convergence.main(["--short", "--out", str(tmp_path / "out")]) == 0
    table = (tmp_path / "out" / "convergence.md").read_text()
    assert "| S1 | x |" in table and (tmp_path / "out" / "convergence.png").stat().st_size > 0
    result = convergence.study(["S1", "S2"], convergence.SHORT_STEPS, 0.05, 1, refinement=4)
    for case in ("S1", "S2"):
        for quantity in ("x", "theta"):
            entry = result["cases"][case][quantity]
            assert 0.8 < entry["order"] < 1.3, (case, quantity, entry)
            errors = [entry["errors"][dt] for dt in convergence.SHORT_STEPS]
            assert errors == sorted(errors, reverse=True)  # the error falls with the step


def test_anti_windup_short(tmp_path):
    run_script("anti_windup.py", tmp_path, "--out", "aw", timeout=300)
    report = json.loads((tmp_path / "aw" / "anti_windup.json").read_text())
    assert [(r["k_t"], r["u_max"], r["seeds"]) for r in report["simulate"]] == [(0.3, 300.0, 3), (0.03, 100.0, 3)]
    for row in report["simulate"]:
        for scheme in ("off", "freeze", "augmented", "augmented-freeze"):
            r = row[scheme]
            assert 0 <= r["blown_up"] <= 3 and r["rms_f_ratio_median"] <= r["rms_f_ratio_max"]
        d = row["augmented_minus_off_rms_e"]
        assert d["low"] <= d["mean"] <= d["high"]
    # What the study shows at any length: with the augmented error (v1) or the frozen gradient on
    # top (v2) no episode blows the approximation up at any constant kT of the range, while the
    # paper's law without anti-windup does (at the top of the range in every episode here).
    disturbed = report["disturbed"]
    assert [round(r["k_t"], 3) for r in disturbed] == [0.0, 0.03, 0.1, 0.307, 2.209]
    for row in disturbed:
        assert row["augmented"]["blown_up"] == 0 and row["augmented-freeze"]["blown_up"] == 0, row["k_t"]
        assert row["augmented-freeze"]["max_theta_norm_max"] < row["off"]["max_theta_norm_max"] or \
            row["off"]["blown_up"] == 0
    assert disturbed[-1]["off"]["blown_up"] == 3
    assert "| 2.209 | v2 (augmented-freeze) | 0 |" in (tmp_path / "aw" / "anti_windup.md").read_text()


def test_kaiming_divergence_short(capsys):
    from scipy.stats import binomtest, norm

    study = load(STUDIES / "kaiming_divergence.py")
    diverged = study.main(["--short"])
    fixed, adaptive = diverged[1e-4, 0], diverged[1e-4, 12]
    # Some draws diverge with the fixed step at dt = 1e-4 (56 of 1,000 in the full study), and
    # every one of them is the integrator's: the adaptive step or a ten times smaller step
    # saves it.
    assert 0 < len(fixed) < study.SHORT_SEEDS / 5
    assert not adaptive and not (fixed & diverged[1e-5, 0])
    assert f"{len(fixed)} of 200 draws diverge" in capsys.readouterr().out
    # Its interval is the Wilson score interval (z = 1.96 in the study, the exact quantile here).
    low, high = study.wilson(len(fixed), study.SHORT_SEEDS, z=norm.ppf(0.975))
    ci = binomtest(len(fixed), study.SHORT_SEEDS).proportion_ci(method="wilson")
    assert low == pytest.approx(ci.low, rel=1e-9) and high == pytest.approx(ci.high, rel=1e-9)


def test_score_across_instances_short(tmp_path):
    pytest.importorskip("rliable")
    run_script("score_across_instances.py", tmp_path, "--out", "sa", timeout=900)
    report = json.loads((tmp_path / "sa" / "score_across_instances.json").read_text())
    entry = report["tasks"]["LyLATherm-Noisy-v0"]
    row = entry["rows"]["ppo"]
    assert entry["seeds"] == [10_000, 10_001] and row["runs"] == ["ppo-LyLATherm-Noisy-v0/seed-0"]
    assert [p["fields"] for p in row["test"]["per_instance"]] == [
        {"sensor_noise_std": v} for v in (0.0175, 0.02, 0.0225)]
    assert "| PPO | 1 |" in (tmp_path / "sa" / "score_across_instances.md").read_text()


def test_train_instance_baselines_short(tmp_path):
    """The tunings on the train instances: the constant row's held-out means are those of single
    envs on each instance, the paired differences pair seed and instance, the shipped file is the
    report's (``--check``), and a second run takes the tunings from the cache."""
    pytest.importorskip("cma")
    from lylatherm_env.learning.controllers import ConstantKT
    from lylatherm_env.learning.episodes import run_episodes
    from lylatherm_env.learning.strongest import normalised_env
    from lylatherm_env.tasks.registry import TASKS, task_kwargs

    args = ["--out", "tib", "--shipped", "tib/shipped.json", "--cache", "cache", "--no-progress"]
    run_script("train_instance_baselines.py", tmp_path, *args, timeout=900)
    report = json.loads((tmp_path / "tib" / "train_instance_baselines.json").read_text())
    assert report["plan"] == "short" and list(report["tasks"]) == ["LyLATherm-Noisy-v0"]
    entry = report["tasks"]["LyLATherm-Noisy-v0"]
    assert entry["instances"]["instances"] == [{"sensor_noise_std": v} for v in (0.005, 0.0075, 0.01, 0.0125, 0.015)]
    assert entry["strongest"] == max(("two_level", "cma", "decay"), key=lambda k: entry["tuning_means"][k])
    env = entry["env_kwargs"]  # the task's arguments with the short episodes, as lylatherm train fills them
    assert env == normalised_env(task_kwargs(TASKS["LyLATherm-Noisy-v0"], {"t_f": 0.5, "control_interval": 0.05}))
    constant = ConstantKT("constant", k_t=entry["constant_k_t"])
    test = entry["test"]
    single = [run_episodes(constant, {**env, **fields}, entry["held_out_seeds"]).metrics["return"]
              for fields in test["instances"]]
    assert test["rows"]["constant"]["per_instance"] == pytest.approx([float(np.mean(r)) for r in single], rel=1e-12)
    for key in ("two_level", "cma", "decay"):
        row = test["rows"][key]
        assert row["minus_constant"]["mean"] == pytest.approx(row["mean"] - test["rows"]["constant"]["mean"],
                                                              rel=1e-9, abs=1e-12)
    assert json.loads((tmp_path / "tib" / "shipped.json").read_text()) == {
        "tasks": {"LyLATherm-Noisy-v0": entry["shipped"]}}
    check = subprocess.run([sys.executable, str(STUDIES / "train_instance_baselines.py"), "--check", *args[:4]],
                           cwd=tmp_path, capture_output=True, text=True)
    assert check.returncode == 0, check.stderr
    # The second run tunes nothing: the tunings come from the cache, the report is the same.
    run_script("train_instance_baselines.py", tmp_path, *args, timeout=900)
    again = json.loads((tmp_path / "tib" / "train_instance_baselines.json").read_text())["tasks"]["LyLATherm-Noisy-v0"]
    assert again["tuning_means"] == entry["tuning_means"] and again["test"] == entry["test"]


def test_shield_blowups_short(tmp_path):
    run_script("shield_blowups.py", tmp_path, "--out", "sb", timeout=300)
    report = json.loads((tmp_path / "sb" / "shield_blowups.json").read_text())
    assert report["seeds"] == [10_000, 10_001] and len(report["results"]) == 1
    rows = report["results"][0]["rows"]
    # The replay of the policy's recorded kT is the policy's own episode, bit for bit; the
    # replays under a change are not.
    for metric in ("rms_f", "max_theta_norm", "mean_k_t"):
        assert rows["as trained"][metric] == rows["policy"][metric], metric
    assert rows["no weight noise"]["rms_f"] != rows["policy"]["rms_f"]
    assert rows["kT = 0"]["mean_k_t"] == [0.0, 0.0]
    assert len(rows["constant mean kT"]["max_theta_norm"]) == 2
    assert "| as trained |" in (tmp_path / "sb" / "shield_blowups.md").read_text()


def test_the_benchmarks_share_interleaved_rounds_as_a_module(tmp_path, capsys):
    """``benchmarks.interleaved`` is imported as a module of the ``benchmarks`` package, as the
    benchmark scripts import it; its rounds alternate the sides (a, b, a, b) and keep each side's
    best figure: the smallest, or the largest for the figures named so."""
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        from benchmarks.interleaved import rounds
    finally:
        sys.path.remove(str(ROOT / "scripts"))
    counter = tmp_path / "calls"
    counter.write_text("0")
    code = (f"import json, pathlib; p = pathlib.Path({str(counter)!r}); n = int(p.read_text()) + 1; "
            "p.write_text(str(n)); print('a line before the figures'); print(json.dumps({'time': n, 'rate': n}))")
    best = rounds(code, {"a": sys.executable, "b": sys.executable}, 2, frozenset({"rate"}))
    assert best == {"a": {"time": 1, "rate": 3}, "b": {"time": 2, "rate": 4}}
    assert "round 2/2: a time 3.000, rate 3.000; b time 4.000, rate 4.000" in capsys.readouterr().out
