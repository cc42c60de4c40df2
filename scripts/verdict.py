"""The RL verdict across tasks: one table and one figure from several ``lylatherm evaluate`` reports.

    python3 scripts/verdict.py EVALUATION_DIR [EVALUATION_DIR ...] --out verdict

Each EVALUATION_DIR holds the ``evaluation.json`` of one trained run (``lylatherm evaluate RUN``
writes it to ``RUN/evaluation``). The table gives, per task and algorithm, the training budget
and wall time (from the run's ``training.json``), the policy's return, and the paired differences
policy minus best constant kT and policy minus best hand schedule, with 95% intervals over the
held-out seeds. The figure draws those differences as intervals. Writes ``verdict.md`` and
``verdict.png`` into ``--out`` (renamed into place).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from lylatherm_env.outputs import atomic_directory, check_destination
from lylatherm_env.reproduce.statistics import format_summary

AGAINST = ("best constant kT", "best schedule")


def load(folder: Path) -> dict[str, Any]:
    """An evaluation report with its run's training budget and wall time."""
    report = json.loads((folder / "evaluation.json").read_text())
    training = Path(report["run"]) / "training.json"
    meta = json.loads(training.read_text()) if training.exists() else {}
    report["elapsed_s"] = meta.get("elapsed_s")
    return report


def markdown(reports: list[dict[str, Any]]) -> str:
    """The verdict table."""
    lines = ["| task | algorithm | env steps | wall time | policy return | policy - best constant kT | "
             "policy - best schedule | verdict |", "|---|---|---|---|---|---|---|---|"]
    for r in reports:
        policy = next(iter(r["controllers"].values()))["return"]
        diffs = [r["policy_minus"][a]["return"] for a in AGAINST]
        outcome = ["beats" if d["low"] > 0 else "loses to" if d["high"] < 0 else "ties with" for d in diffs]
        verdict = (f"{outcome[0]} both" if outcome[0] == outcome[1]
                   else f"{outcome[0]} the best constant, {outcome[1]} the best schedule")
        wall = f"{r['elapsed_s'] / 60:.1f} min" if r.get("elapsed_s") else "-"
        lines.append(f"| {r['task']} | {r['algo'].upper()} | {r['timesteps']} | {wall} | "
                     f"{format_summary(policy, '.4g')} | {format_summary(diffs[0], '.3g')} | "
                     f"{format_summary(diffs[1], '.3g')} | {verdict} |")
    seeds = {len(r["held_out_seeds"]) for r in reports}
    lines += ["", f"Returns over {', '.join(map(str, sorted(seeds)))} held-out seeds, paired by seed; "
              "mean [95% interval]; positive differences favour the policy."]
    return "\n".join(lines) + "\n"


def figure(reports: list[dict[str, Any]], path: Path) -> Path:
    """The paired return differences as intervals, one row per run, one panel per baseline."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 0.5 * len(reports) + 1.6), dpi=110)
    axes = fig.subplots(1, len(AGAINST), sharey=True)
    labels = [f"{r['task'].removeprefix('LyLATherm-')} {r['algo'].upper()} {r['timesteps'] / 1000:.0f}k"
              for r in reports]
    for ax, against in zip(axes, AGAINST):
        for i, r in enumerate(reports):
            d = r["policy_minus"][against]["return"]
            colour = "C2" if d["low"] > 0 else "C3" if d["high"] < 0 else "C7"
            ax.errorbar(d["mean"], i, xerr=[[d["mean"] - d["low"]], [d["high"] - d["mean"]]], fmt="o",
                        color=colour, capsize=3)
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_title(f"policy minus {against}", fontsize=9)
        ax.set_xlabel("return difference (95% interval)")
        ax.grid(alpha=0.3)
    axes[0].set_yticks(range(len(reports)), labels, fontsize=8)
    axes[0].invert_yaxis()
    fig.suptitle("RL verdict: green beats the baseline, red loses to it, grey no significant difference",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    return path


def main(argv: list[str] | None = None) -> int:
    """Reads the reports, prints the table, writes ``verdict.md`` and ``verdict.png``."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("evaluations", type=Path, nargs="+", help="folders holding evaluation.json")
    parser.add_argument("--out", type=Path, default=Path("verdict"), help="the output folder (default verdict)")
    args = parser.parse_args(argv)
    check_destination(args.out)
    reports = [load(folder) for folder in args.evaluations]
    table = markdown(reports)
    with atomic_directory(args.out) as work:
        (work / "verdict.md").write_text(table)
        figure(reports, work / "verdict.png")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
