"""One definition of the strongest non-learned baseline (issue 48): ``lylatherm score`` and the
reference-score table choose it among every baseline of the verdict's table, as the verdict does.
The oracle: the committed verdict (``docs/data/verdict/verdict.json``), which tuned every baseline
itself, names the same strongest baseline with the same tuning means, bit for bit (the shipped
classic baselines are recomputed by ``scripts/tools/generate_reference_classic.py --check``, some
CPU minutes, too slow for the suite; this test is its quick twin)."""

import json
from pathlib import Path

from lylatherm_env.learning.reference_scores import every_baseline, reference_scores, shipped, strongest_key
from lylatherm_env.learning.strongest import CANDIDATES, strongest

ROOT = Path(__file__).resolve().parents[1]
VERDICT = json.loads((ROOT / "docs/data/verdict/verdict.json").read_text())


def test_score_s_strongest_is_the_verdict_s_on_every_task():
    for task_id, entry in VERDICT["tasks"].items():
        if task_id not in shipped():
            continue
        rows = {r["key"]: r for r in entry["baselines"]["rows"]}
        mine = every_baseline(task_id)
        assert set(mine) == set(rows) == set(CANDIDATES)
        for key, row in rows.items():
            assert mine[key]["tuning_mean"] == row["tuning_mean"], (task_id, key)
            assert mine[key]["name"] == row["name"], (task_id, key)
        assert strongest_key(task_id) == entry["baselines"]["strongest_key"], task_id
        scores = reference_scores(task_id)
        assert scores["normalised"] == entry["normalised"]
        assert scores["gap"]["mean"] == entry["best_minus_constant"]["mean"]


def test_ties_go_to_the_first_candidate_in_the_table_s_order():
    assert strongest({"cma": 1.0, "constant": 1.0}) == "constant"
    assert strongest({"decay": 2.0, "schedule": 1.0, "two_level": 2.0}) == "two_level"
