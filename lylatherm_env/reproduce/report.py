"""The report: results of the planned runs folded into tables, written as Markdown, CSV and JSON."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

from lylatherm_env.outputs import write_json
from lylatherm_env.reproduce.plan import CASE_NAMES, ROAD, Run
from lylatherm_env.reproduce.statistics import format_summary, paired_improvement, summarize
from lylatherm_env.rollout import SimulationResult

#: Table 1 as printed in the paper: ``|e|`` and ``|f - Phi|`` at the last step, off-trajectory RMS.
TABLE_1 = {
    "S1": (0.0734, 7.2575, 5.7432),
    "S2": (0.0586, 5.7656, 5.0960),
    "S3": (0.0587, 5.7743, 5.0937),
    "S4": (0.0582, 5.7412, 5.3619),
}

#: Table 1's columns (``docs/model.md``, section 2, item 12).
FINAL_METRICS = ("final_e", "final_f", "off_rms")

#: Every metric the report summarises.
METRICS = ("rms_e", "rms_f", "off_rms", "final_e", "final_f")

#: Tolerance of "matches": one unit of the last printed digit (and rounding to it).
PRINTED_UNIT = 1e-4


def metric(result: SimulationResult, name: str) -> float:
    """A metric of a run, NaN when the run diverged."""
    return math.nan if result.diverged else float(getattr(result, name))


def matches_printed(value: float, printed: float, exact: bool) -> bool:
    """Whether ``value`` rounds to ``printed`` (``exact``) or to within one printed unit."""
    rounded = round(value, 4)
    return rounded == printed if exact else abs(rounded - printed) <= PRINTED_UNIT * 1.0001


def _group(runs: list[Run], results: list[SimulationResult], section: str, row: str,
           case: str) -> list[SimulationResult]:
    return [r for run, r in zip(runs, results) if (run.section, run.row, run.case) == (section, row, case)]


def build(runs: list[Run], results: list[SimulationResult], meta: dict[str, Any]) -> dict[str, Any]:
    """The report as a JSON-ready dict (see the module documentation of ``command``)."""
    report: dict[str, Any] = {"meta": meta, "table1": {
        c: dict(zip(FINAL_METRICS, v)) for c, v in TABLE_1.items()}}

    published: dict[str, Any] = {}
    for case in CASE_NAMES:
        group = _group(runs, results, "published", "published code", case)
        entry: dict[str, Any] = {"printed": dict(zip(FINAL_METRICS, TABLE_1[case]))}
        if len(group) == 1:
            values = {m: metric(group[0], m) for m in FINAL_METRICS}
            entry["values"] = values
            exact = case == "S1"
            entry["matches"] = all(
                matches_printed(values[m], p, exact) for m, p in zip(FINAL_METRICS, TABLE_1[case]))
            entry["noise"] = "none" if case == "S1" else "published increments (torch)"
        else:
            entry["summary"] = {m: summarize([metric(r, m) for r in group]).as_dict()
                                for m in FINAL_METRICS}
            entry["noise"] = f"engine generator, {len(group)} seeds"
            entry["matches"] = None
        entry["diverged"] = sum(r.diverged for r in group)
        published[case] = entry
    report["published"] = published

    road = []
    for rung in ROAD:
        cases = {}
        for case in CASE_NAMES:
            group = _group(runs, results, "road", rung.name, case)
            cases[case] = {
                **{m: summarize([metric(r, m) for r in group]).as_dict() for m in METRICS},
                "diverged": sum(r.diverged for r in group), "runs": len(group)}
        road.append({"rung": rung.name, "change": rung.change, "cases": cases})
    report["road"] = road

    paper: dict[str, Any] = {"cases": {}, "improvement_over_S1": {}}
    per_seed: dict[str, dict[str, list[float]]] = {}
    for case in CASE_NAMES:
        keyed = [(run.seed, r) for run, r in zip(runs, results)
                 if (run.section, run.case) == ("paper", case)]
        keyed.sort(key=lambda item: -1 if item[0] is None else item[0])
        per_seed[case] = {m: [metric(r, m) for _, r in keyed] for m in METRICS}
        paper["cases"][case] = {
            **{m: summarize(per_seed[case][m]).as_dict() for m in METRICS},
            "diverged": sum(r.diverged for _, r in keyed), "runs": len(keyed)}
    for case in CASE_NAMES[1:]:
        paper["improvement_over_S1"][case] = {
            m: paired_improvement(per_seed["S1"][m], per_seed[case][m]).as_dict() for m in METRICS}
    paper["per_seed"] = per_seed
    report["paper"] = paper
    return report


def _fmt(summary: dict[str, Any], digits: int = 4, percent: bool = False) -> str:
    return format_summary(summary, f".{digits}f", "diverged", percent)


def markdown(report: dict[str, Any]) -> str:
    """The report as Markdown tables (what the command prints)."""
    meta = report["meta"]
    lines = ["# LyLA-Therm reproduction report", "",
             f"Seeds: {meta['seeds']}; backend: {meta['backend']}; torch: {meta['torch']}; "
             f"runs: {meta['runs']}; wall time {meta['elapsed_s']:.1f} s.",
             "Intervals are 95% Student-t intervals over seeds; diverged runs are excluded from "
             "means and counted.", ""]

    lines += ["## 1. Table 1 as printed", "",
              "| run | e | f - Phi | off-trajectory |", "|---|---|---|---|"]
    lines += [f"| {c} | " + " | ".join(f"{v:.4f}" for v in TABLE_1[c]) + " |" for c in CASE_NAMES]

    lines += ["", "## 2. Published-code preset, shipped initial weights", "",
              "Table 1's columns are |e| and |f - Phi| at the last loop step and the off-trajectory "
              "RMS at step 5500 (docs/model.md, section 2, item 12).", "",
              "| run | noise | e | f - Phi | off-trajectory | printed | match |",
              "|---|---|---|---|---|---|---|"]
    for case, entry in report["published"].items():
        printed = " / ".join(f"{v:.4f}" for v in TABLE_1[case])
        if "values" in entry:
            cells = [f"{entry['values'][m]:.4f}" for m in FINAL_METRICS]
            match = "yes" if entry["matches"] else "NO"
        else:
            cells = [_fmt(entry["summary"][m]) for m in FINAL_METRICS]
            match = "(interval)"
        lines.append(f"| {case} | {entry['noise']} | " + " | ".join(cells) + f" | {printed} | {match} |")

    lines += ["", "## 3. From the published code to the paper, one switch at a time", "",
              "Shipped initial weights throughout; S2..S4 averaged over the noise seeds. Each rung "
              "keeps every change above it.", ""]
    for title, metrics in (("Final-time values (Table 1's columns)", FINAL_METRICS),
                           ("RMS over the run", ("rms_e", "rms_f"))):
        lines += [f"### {title}", "", "| rung | change | " + " | ".join(
            f"{c} {m}" for m in metrics for c in CASE_NAMES) + " |",
            "|---|---|" + "---|" * (len(metrics) * len(CASE_NAMES))]
        for rung in report["road"]:
            cells = []
            for m in metrics:
                for c in CASE_NAMES:
                    s = rung["cases"][c][m]
                    cells.append("diverged" if s["n"] == 0 else f"{s['mean']:.4f}")
            lines.append(f"| {rung['rung']} | {rung['change']} | " + " | ".join(cells) + " |")
        lines.append("")
    diverged = [(r["rung"], c, r["cases"][c]["diverged"], r["cases"][c]["runs"])
                for r in report["road"] for c in CASE_NAMES if r["cases"][c]["diverged"]]
    lines.append("Diverged road runs: " + (", ".join(f"{n}: {c} {d}/{t}" for n, c, d, t in diverged)
                                          if diverged else "none") + ".")

    paper = report["paper"]
    lines += ["", f"## 4. Paper preset over {meta['seeds']} seeds", "",
              "| run | rms_e | rms_f | off_rms | final e | final f - Phi | diverged |",
              "|---|---|---|---|---|---|---|"]
    for case, entry in paper["cases"].items():
        lines.append(f"| {case} | " + " | ".join(_fmt(entry[m]) for m in METRICS)
                     + f" | {entry['diverged']}/{entry['runs']} |")
    lines += ["", "Improvement over S1, paired by seed ((S1 - Sk) / S1; positive is better):", "",
              "| run | rms_e | rms_f | off_rms | final e | final f - Phi |", "|---|---|---|---|---|---|"]
    for case, entry in paper["improvement_over_S1"].items():
        lines.append(f"| {case} | " + " | ".join(_fmt(entry[m], 1, percent=True) for m in METRICS) + " |")
    figures = meta.get("figures") or []
    if figures:
        lines += ["", "## 5. Figures", ""] + [f"![{Path(f).stem}]({Path(f).name})" for f in figures]
    return "\n".join(lines) + "\n"


def write(report: dict[str, Any], runs: list[Run], results: list[SimulationResult],
          out: Path) -> list[Path]:
    """Writes ``report.md``, ``report.json`` and ``runs.csv`` into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "report.md", out / "report.json", out / "runs.csv"]
    paths[0].write_text(markdown(report))
    write_json(paths[1], report)
    with paths[2].open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["section", "row", "case", "seed", *METRICS, "diverged", "reason"])
        for run, r in zip(runs, results):
            reason = r.divergence["reason"] if r.divergence else ""
            writer.writerow([run.section, run.row, run.case, "" if run.seed is None else run.seed,
                             *(repr(float(getattr(r, m))) for m in METRICS), int(r.diverged), reason])
    return paths
