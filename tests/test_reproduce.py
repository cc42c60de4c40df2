"""``lylatherm reproduce``: the report's structure, and its numbers against simulate()."""

import csv
import json
import math

import numpy as np
import pytest

import lylatherm_env as L
from lylatherm_env.reproduce import reproduce
from lylatherm_env.reproduce.backends import run_all
from lylatherm_env.reproduce.plan import ROAD, rung_overrides
from lylatherm_env.statistics import paired_improvement, summarize


def test_t_interval_against_a_hand_computed_value():
    s = summarize([1.0, 2.0, 3.0])
    half = 4.302652729749464 * 1.0 / math.sqrt(3)  # t(0.975, 2) * sd / sqrt(n)
    assert s.mean == 2.0 and s.n == 3
    assert math.isclose(s.high - s.mean, half, rel_tol=1e-9)
    assert summarize([float("nan"), 5.0]).n == 1
    p = paired_improvement([2.0, 4.0, float("nan")], [1.0, 1.0, 1.0])
    assert p.n == 2 and p.mean == pytest.approx((0.5 + 0.75) / 2)


def test_the_road_ends_at_the_paper_preset_and_starts_at_the_published_code():
    assert rung_overrides(0) == {}
    last = L.resolve_config("published-code", **rung_overrides(len(ROAD) - 1))
    assert last == L.resolve_config("paper")


@pytest.fixture(scope="module")
def small_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    return reproduce(seeds=2, out=out, progress=False), out


def test_report_files_and_structure(small_report):
    built, out = small_report
    for name in ("report.md", "report.json", "runs.csv", "trajectories.png", "distributions.png"):
        assert (out / name).stat().st_size > 0, name
    text = (out / "report.md").read_text()
    for heading in ("## 1. Table 1", "## 2. Published-code", "## 3. From the published code",
                    "## 4. Paper preset over 2 seeds", "## 5. What the improvement is made of: ablations, paper",
                    "## 6. What the improvement is made of: ablations, published-code", "## 7. Figures"):
        assert heading in text
    on_disk = json.loads((out / "report.json").read_text())
    assert set(on_disk) == {"meta", "table1", "published", "road", "paper", "ablations"}
    assert [r["rung"] for r in on_disk["road"]] == [r.name for r in ROAD]
    assert on_disk["paper"]["cases"]["S2"]["runs"] == 2
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert len(rows) == built["meta"]["runs"]


def test_published_rows_match_table_1(small_report):
    built, _ = small_report
    assert built["published"]["S1"]["matches"] is True
    assert built["published"]["S1"]["values"]["final_e"] == pytest.approx(0.0734, abs=5e-5)
    if L.torch_available():
        assert all(built["published"][c]["matches"] for c in ("S2", "S3", "S4"))


def test_report_numbers_equal_independent_simulate_calls(small_report):
    built, _ = small_report
    paper = built["paper"]
    s2 = [L.simulate("paper", "S2", seed=s) for s in range(2)]
    assert paper["per_seed"]["S2"]["rms_e"] == [r.rms_e for r in s2]
    want_off = np.mean([r.off_rms for r in s2])
    assert paper["cases"]["S2"]["off_rms"]["mean"] == pytest.approx(want_off, rel=1e-15)
    s1 = [L.simulate("paper", "S1", seed=s) for s in range(2)]
    want = np.mean([(a.rms_e - b.rms_e) / a.rms_e for a, b in zip(s1, s2)])
    assert paper["improvement_over_S1"]["S2"]["rms_e"]["mean"] == pytest.approx(want, rel=1e-12)
    # A road rung, with its switches written out here rather than taken from the plan.
    swish = L.simulate("published-code", "S1", initial_weights=L.published_initial_weights(),
                       adaptation_gradient=True, mu_gradient_scale=1.0, ito_compensation=True,
                       feedforward="analytic", activation="swish")
    rung = next(r for r in built["road"] if r["rung"] == "swish")
    assert rung["cases"]["S1"]["final_f"]["mean"] == swish.final_f
    noisy = [L.simulate("published-code", "S3", seed=s, initial_weights=L.published_initial_weights(),
                        adaptation_gradient=True, mu_gradient_scale=1.0) for s in range(2)]
    rung = next(r for r in built["road"] if r["rung"] == "gradient term")
    assert rung["cases"]["S3"]["rms_f"]["mean"] == pytest.approx(np.mean([r.rms_f for r in noisy]), rel=1e-15)


def test_command_line_quick_options_are_checked():
    from lylatherm_env.cli import main

    with pytest.raises(SystemExit):
        main(["reproduce", "--backend", "cluster"])
    with pytest.raises(SystemExit) as exit_info:
        main(["reproduce", "--seeds", "0"])
    assert exit_info.value.code == 2
    with pytest.raises(L.OutOfRangeError, match="seeds"):
        reproduce(seeds=0)


def test_ray_backend_gives_the_local_results():
    pytest.importorskip("ray")
    import ray

    runs = [{"preset": "paper", "case": c, "seed": s, "t_f": 0.2} for c in ("S1", "S4") for s in (0, 1)]
    local = run_all(runs, backend="local", progress=False)
    try:
        remote = run_all(runs, backend="ray", progress=False)
    finally:
        ray.shutdown()
    for a, b in zip(local, remote):
        assert (a.rms_e, a.rms_f, a.off_rms, a.final_e) == (b.rms_e, b.rms_f, b.off_rms, b.final_e)
        np.testing.assert_array_equal(a.final_weights, b.final_weights)


def test_without_torch_the_published_rows_are_intervals_over_seeds():
    from lylatherm_env.reproduce import plan, report

    runs = plan.published_runs(L.published_initial_weights(), None, seeds=3)
    assert [r.seed for r in runs if r.case == "S3"] == [0, 1, 2]
    results = run_all([r.kwargs for r in runs], progress=False)
    meta = {"seeds": 3, "backend": "local", "torch": False, "runs": len(runs), "elapsed_s": 0.0}
    built = report.build(runs, results, meta)
    s2 = built["published"]["S2"]
    assert s2["matches"] is None and s2["summary"]["final_e"]["n"] == 3
    want = np.mean([L.simulate("published-code", "S2", seed=s,
                               initial_weights=L.published_initial_weights()).final_e for s in range(3)])
    assert s2["summary"]["final_e"]["mean"] == pytest.approx(want, rel=1e-15)
    assert built["published"]["S1"]["matches"] is True
    assert "(interval)" in report.markdown(built)


def test_ablation_numbers_equal_independent_runs(small_report):
    """Each ablation cell against simulate calls made here, and the contrasts against their rows."""
    built, out = small_report
    paper = built["ablations"]["paper"]
    runs = [L.simulate("paper", "S3", seed=s, ito_compensation=True, weight_noise=False) for s in (0, 1)]
    cell = paper["variants"]["gain-matched"]["S3"]["off_rms"]
    assert cell["mean"] == pytest.approx(np.mean([r.off_rms for r in runs]), rel=1e-15)
    s1 = [L.simulate("paper", "S1", seed=s) for s in (0, 1)]
    difference = paper["contrasts"]["gain-matched - S1"]["S3"]["off_rms"]
    assert difference["mean"] == pytest.approx(np.mean([a.off_rms - b.off_rms for a, b in zip(runs, s1)]), rel=1e-12)
    published = built["ablations"]["published-code"]
    alone = [L.simulate("published-code", "S4", seed=s, ito_compensation=False) for s in (0, 1)]
    assert published["variants"]["noise only"]["S4"]["rms_e"]["mean"] == pytest.approx(
        np.mean([r.rms_e for r in alone]), rel=1e-15)
    assert paper["gain_check"]["1"]["max_relative_difference"] < 1e-2
    assert "Ito compensation" in paper["conclusion"] and (out / "ablations.png").stat().st_size > 0
