"""``lylatherm uub`` (``docs/model.md``, section 8.5): the supremum it measures against recorded
trajectories, its intervals against the closed form, its bound against the certificate, and the
command's files and errors."""

import json
import math

import numpy as np
import pytest

import lylatherm_env as L
from lylatherm_env import uub
from lylatherm_env.cli import main


def test_clopper_pearson_matches_its_closed_form_at_the_ends():
    # k = 0: [0, 1 - (alpha/2)^(1/n)]; k = n: [(alpha/2)^(1/n), 1].
    low, high = uub.clopper_pearson(0, 8)
    assert low == 0.0 and high == pytest.approx(1 - 0.025 ** (1 / 8), rel=1e-9)
    low, high = uub.clopper_pearson(200, 200)
    assert high == 1.0 and low == pytest.approx(0.025 ** (1 / 200), rel=1e-9)
    low, high = uub.clopper_pearson(100, 200)
    assert low < 0.5 < high and high - low == pytest.approx(0.1425, abs=2e-3)


def test_the_supremum_is_the_largest_error_of_every_inner_step_after_t0():
    report = uub.study(["LyLATherm-v0"], runs=3, points=2, t0=0.05, t_f=0.2, threads=1, progress=False)
    task = report["tasks"][0]
    for row in task["rows"]:
        for i, measured in enumerate(row["sup_e"]):
            r = L.simulate("paper", "S2", k_t=row["k_t"], seed=uub.SEED_OFFSET + i, t_f=0.2, record_stride=1)
            e = np.linalg.norm(r.trajectories.x - r.trajectories.x_d, axis=1)
            assert measured == pytest.approx(e[500:].max(), rel=1e-12)
            assert measured < e[:500].max()  # the transient before t0 is left out


def test_the_probabilities_count_the_runs_inside_each_level():
    report = uub.study(["LyLATherm-Noisy-v0"], runs=4, points=2, t0=0.05, t_f=0.2, threads=2, progress=False)
    task = report["tasks"][0]
    for row in task["rows"]:
        sup = np.asarray(row["sup_e"])
        for cell in row["error"]:
            assert cell["inside"] == int(np.sum(sup <= cell["level"])) and cell["runs"] == 4
            assert cell["low"] <= cell["p"] <= cell["high"]
        assert row["certified"][0]["p_lower"] == 0.0  # far below the certified bound: it says nothing
        assert row["ultimate_error_bound"] > 100


def test_the_certified_bound_is_the_lemmas_and_says_something_only_far_out():
    config = L.resolve_config("paper")
    certificate = L.certify("paper", case="S2")
    assert uub.certified_lower_bound(certificate, config, 1.0, 1.0) == 0.0
    far = uub.certified_lower_bound(certificate, config, 1e4, 1.0)
    assert 0.9 < far < 1.0


def test_the_command_writes_its_files_and_refuses_bad_input(tmp_path, capsys):
    out = tmp_path / "uub"
    assert main(["uub", "--task", "LyLATherm-v0", "--runs", "3", "--points", "2", "--t0", "0.05", "--t-f", "0.1",
                 "--out", str(out)]) == 0
    report = json.loads((out / "uub.json").read_text())
    assert report["runs"] == 3 and (out / "uub.png").stat().st_size > 10_000
    assert "Clopper-Pearson" in (out / "uub.md").read_text()
    with pytest.raises(SystemExit) as exit_info:
        main(["uub", "--runs", "1", "--out", str(tmp_path / "x")])
    assert exit_info.value.code == 2 and "runs" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["uub", "--t0", "5", "--t-f", "1", "--out", str(tmp_path / "y")])
    assert "t0" in capsys.readouterr().err


def test_the_levels_count_diverged_runs_as_infinite_and_a_diverged_run_is_never_inside():
    pooled = np.array([0.1, 0.2, 0.3, 0.4, np.inf, np.inf])
    # Quartiles with the diverged as +inf: 0.225, 0.35, then among the diverged: the largest finite.
    assert uub.levels_of(pooled) == [0.23, 0.35, 0.4]
    point = uub.Point(0.0, pooled, pooled)
    assert point.probability(pooled, 1e300)["inside"] == 4
    assert all(math.isnan(v) for v in uub.levels_of(np.array([np.inf, np.inf])))
