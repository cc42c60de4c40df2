"""Prints docs/results.md's generalization table from a ``lylatherm verdict --instances`` report (issue 48).

    python3 scripts/tools/generalization_table.py docs/data/generalization/verdict.json

One row per baseline of the verdict: the learned algorithm minus it, per instance and over all the
chosen instances' episodes (95% t-intervals), and the normalised score's IQM over runs.
"""

from __future__ import annotations

import json
import sys
from typing import Any


def interval(summary: dict[str, Any], number: str = "+.3f") -> str:
    """``mean [low, high]``."""
    return f"{summary['mean']:{number}} [{summary['low']:{number}}, {summary['high']:{number}}]"


def table(report: dict[str, Any], algorithm: str = "ppo") -> str:
    """The Markdown table of every task of ``report`` for ``algorithm``."""
    lines: list[str] = []
    for entry in report["tasks"].values():
        scores = entry["algorithms"][algorithm]
        rows = {row["key"]: row for row in entry["baselines"]["rows"]}
        strongest = entry["baselines"]["strongest_key"]
        instances = scores["per_instance"]
        field = next(iter(instances[0]["fields"]))
        aggregate = {}
        for key, row in rows.items():
            if key == "constant":
                aggregate[key] = scores["paired_difference"]["best constant"]
            elif key == strongest:
                aggregate[key] = scores["paired_difference"]["best baseline"]
            else:
                aggregate[key] = scores["paired_against"][row["name"]]
        lines.append(f"| {algorithm.upper()} minus | chosen on the train instances | "
                     + " | ".join(f"{field} = {i['fields'][field]:g}" for i in instances) + " | all test episodes |")
        lines.append("|---|---|" + "---|" * (len(instances) + 1))
        for key, row in rows.items():
            mark = " (strongest)" if key == strongest else ""
            lines.append(f"| {row['family']}{mark} | {row['name'][:60]} | "
                         + " | ".join(interval(i["paired_difference"][key]) for i in instances)
                         + f" | {interval(aggregate[key])} |")
        lines.append("| score IQM over runs | | " + " | ".join(interval(i["iqm"], ".2f") for i in instances)
                     + f" | {interval(scores['iqm'], '.2f')} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Prints the table of the report named on the command line."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    with open(args[0]) as f:
        print(table(json.load(f)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
