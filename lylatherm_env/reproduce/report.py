"""The report: results of the planned runs folded into tables, written as Markdown, CSV and JSON."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np

from lylatherm_env.outputs import write_json
from lylatherm_env.reproduce.plan import ABLATION_PRESETS, ABLATIONS, CASE_NAMES, GAIN_CHECK_K_T, ROAD, Run
from lylatherm_env.rollout import SimulationResult
from lylatherm_env.statistics import format_summary, paired_improvement, summarize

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

#: The metrics of the ablation tables.
ABLATION_METRICS = ("rms_e", "rms_f", "off_rms")

#: The paired differences of the ablations: ``(treatment, baseline)``, each per case.
ABLATION_CONTRASTS = (("noise with compensation", "gain-matched"), ("noise only", "S1"),
                      ("gain-matched", "S1"), ("noise with compensation", "S1"))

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
    if any(run.section.startswith("ablation/") for run in runs):
        report["ablations"] = {preset: ablations(runs, results, preset) for preset in ABLATION_PRESETS}
    return report


def _by_seed(runs: list[Run], results: list[SimulationResult], section: str, row: str | None,
             case: str) -> dict[int, SimulationResult]:
    """The results of one row (``row`` None: any row) and case of a section, by seed."""
    return {run.seed: r for run, r in zip(runs, results) if run.section == section
            and (row is None or run.row == row) and run.case == case and run.seed is not None}


def ablations(runs: list[Run], results: list[SimulationResult], preset: str) -> dict[str, Any]:
    """The ablation tables of one preset.

    Every variant's summaries, the paired contrasts of :data:`ABLATION_CONTRASTS`, and S2
    against S1 at the equivalent gain.
    """
    section = f"ablation/{preset}"
    rows: dict[str, dict[str, dict[int, SimulationResult]]] = {}
    for variant in ("S1", *(a.name for a in ABLATIONS)):
        rows[variant] = {}
        for case in CASE_NAMES[1:] if variant != "S1" else ("S1",):
            if preset == "paper" and variant in ("S1", "noise with compensation"):
                rows[variant][case] = _by_seed(runs, results, "paper", None, case)
            else:
                rows[variant][case] = _by_seed(runs, results, section, variant, case)
    seeds = sorted(rows["S1"]["S1"])

    def values(variant: str, case: str, m: str) -> np.ndarray:
        group = rows[variant]["S1" if variant == "S1" else case]
        return np.array([metric(group[seed], m) if seed in group else math.nan for seed in seeds])

    out: dict[str, Any] = {"seeds": len(seeds), "variants": {}, "contrasts": {}, "gain_check": {}}
    for variant, cases in rows.items():
        out["variants"][variant] = {
            case: {**{m: summarize(values(variant, case, m)).as_dict() for m in ABLATION_METRICS},
                   "diverged": sum(r.diverged for r in group.values())}
            for case, group in cases.items()}
    for treatment, baseline in ABLATION_CONTRASTS:
        out["contrasts"][f"{treatment} - {baseline}"] = {
            case: {m: summarize(values(treatment, case, m) - values(baseline, case, m)).as_dict()
                   for m in ABLATION_METRICS} for case in CASE_NAMES[1:]}
    for k_t in GAIN_CHECK_K_T:
        noisy = (rows["noise with compensation"]["S2"] if preset == "paper" and k_t == 0.03
                 else _by_seed(runs, results, section, f"S2 at kT = {k_t:g}", "S2"))
        matched = _by_seed(runs, results, section, f"S1 at the gain of kT = {k_t:g}", "S1")
        common = [seed for seed in seeds if seed in noisy and seed in matched]
        a = np.array([metric(noisy[seed], "rms_e") for seed in common])
        b = np.array([metric(matched[seed], "rms_e") for seed in common])
        relative = np.abs(a - b) / np.abs(b)
        finite = relative[np.isfinite(relative)]
        out["gain_check"][f"{k_t:g}"] = {
            "S2_rms_e": summarize(a).as_dict(), "S1_matched_rms_e": summarize(b).as_dict(),
            "max_relative_difference": float(finite.max()) if finite.size else math.nan,
            "k_e": float(matched[common[0]].config["k_e"]) if common else math.nan}
    out["conclusion"] = conclusion(out, preset)
    return out


def _excludes_zero(summary: dict[str, Any]) -> int:
    """+1 when the interval lies above 0, -1 below, 0 when it holds 0 (or is undefined)."""
    if summary["n"] < 2 or not (math.isfinite(summary["low"]) and math.isfinite(summary["high"])):
        return 0
    return 1 if summary["low"] > 0 else -1 if summary["high"] < 0 else 0


def _difference(summary: dict[str, Any]) -> str:
    return format_summary(summary, ".3g")


def _significance(summary: dict[str, Any]) -> str:
    sign = _excludes_zero(summary)
    return "better" if sign < 0 else "worse" if sign > 0 else "no different"


def conclusion(ablation: dict[str, Any], preset: str) -> str:
    """What the ablation numbers show, in words derived from them (every claim with its numbers)."""
    words = []
    for k_t, entry in ablation["gain_check"].items():
        noisy, matched = entry["S2_rms_e"], entry["S1_matched_rms_e"]
        if noisy["n"] == 0 or matched["n"] == 0:
            words.append(f"At kT = {k_t} S2 and S1 at the equivalent gain k_e = {entry['k_e']:.5g} both diverge "
                         "numerically (the Euler step's condition dt k_e < 1 fails).")
            continue
        relative = abs(noisy["mean"] - matched["mean"]) / matched["mean"]
        words.append(f"At kT = {k_t} S2 tracks like S1 with the extra feedback gain 1/2 (p+1) gamma kT c0 "
                     f"(k_e = {entry['k_e']:.5g}): mean rms_e {noisy['mean']:.5g} against {matched['mean']:.5g}, "
                     f"a relative difference of {relative:.1e} in the mean and at most "
                     f"{entry['max_relative_difference']:.1e} on a seed.")
    contrasts = ablation["contrasts"]
    helps = []
    for case in CASE_NAMES[1:]:
        effect = contrasts["noise with compensation - gain-matched"][case]
        alone = contrasts["noise only - S1"][case]
        gain = contrasts["gain-matched - S1"][case]
        added = ", ".join(f"{m} {_significance(effect[m])} ({_difference(effect[m])})" for m in ABLATION_METRICS)
        helps += [m for m in ABLATION_METRICS if _excludes_zero(effect[m]) < 0]
        words.append(f"{case}: the compensation gain alone changes rms_e by {_difference(gain['rms_e'])} against S1 "
                     f"({_significance(gain['rms_e'])}); adding the weight noise to that deterministic loop leaves "
                     f"{added}; the noise without the compensation changes rms_e by {_difference(alone['rms_e'])} "
                     f"against S1 ({_significance(alone['rms_e'])}).")
    words.append("So the improvement of S2..S4 over S1 is the extra feedback gain of the Ito compensation term; "
                 + ("the weight noise on top of it improves " + ", ".join(sorted(set(helps)))
                    + " in some case (the rows above marked better)." if helps else
                    "the weight noise on top of it improves no metric in any case."))
    if preset == "published-code":
        words.append("Under the published-code preset the adaptation gradient is zero, so the weights move only "
                     "through the leakage and the noise.")
    return " ".join(words)


def _fmt(summary: dict[str, Any], digits: int = 4, percent: bool = False) -> str:
    return format_summary(summary, f".{digits}f", "diverged", percent)


def markdown(report: dict[str, Any]) -> str:
    """The report as Markdown tables (what the command prints)."""
    meta = report["meta"]
    lines = ["# LyLA-Therm reproduction report", "",
             f"Seeds: {meta['seeds']}; backend: {meta['backend']}; torch: {meta['torch']}; "
             f"runs: {meta['runs']}; Wiener stream: {meta.get('noise_stream', 'sequential')}; "
             f"wall time {meta['elapsed_s']:.1f} s.",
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
    number = 5
    for preset, ablation in report.get("ablations", {}).items():
        lines += ablation_markdown(preset, ablation, number)
        number += 1
    figures = meta.get("figures") or []
    if figures:
        lines += ["", f"## {number}. Figures", ""] + [f"![{Path(f).stem}]({Path(f).name})" for f in figures]
    return "\n".join(lines) + "\n"


def ablation_markdown(preset: str, ablation: dict[str, Any], number: int) -> list[str]:
    """The ablation section of one preset."""
    lines = ["", f"## {number}. What the improvement is made of: ablations, {preset} preset, "
             f"{ablation['seeds']} seeds", "",
             "| variant | what it is |", "|---|---|",
             "| S1 | kT = 0: no noise, no compensation |"]
    lines += [f"| {a.name} | {a.meaning} |" for a in ABLATIONS]
    lines += ["", "| variant | case | " + " | ".join(ABLATION_METRICS) + " | diverged |",
              "|---|---|" + "---|" * len(ABLATION_METRICS) + "---|"]
    for variant, cases in ablation["variants"].items():
        for case, entry in cases.items():
            lines.append(f"| {variant} | {case} | " + " | ".join(_fmt(entry[m]) for m in ABLATION_METRICS)
                         + f" | {entry['diverged']} |")
    lines += ["", "Paired differences by seed (treatment minus baseline; negative is better):", "",
              "| contrast | case | " + " | ".join(ABLATION_METRICS) + " |",
              "|---|---|" + "---|" * len(ABLATION_METRICS)]
    for contrast, cases in ablation["contrasts"].items():
        for case, entry in cases.items():
            lines.append(f"| {contrast} | {case} | " + " | ".join(_difference(entry[m]) for m in ABLATION_METRICS)
                         + " |")
    lines += ["", "S2 against S1 at the equivalent gain k_e + 1/2 (p+1) gamma kT c0 (rms_e):", "",
              "| kT | k_e of S1 | S2 | S1 at that gain | largest relative difference |", "|---|---|---|---|---|"]
    for k_t, entry in ablation["gain_check"].items():
        lines.append(f"| {k_t} | {entry['k_e']:.5g} | {_fmt(entry['S2_rms_e'], 5)} | "
                     f"{_fmt(entry['S1_matched_rms_e'], 5)} | {entry['max_relative_difference']:.1e} |")
    lines += ["", "**Conclusion.** " + ablation["conclusion"]]
    return lines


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
