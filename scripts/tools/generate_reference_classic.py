"""Writes ``lylatherm_env/learning/reference_classic.json``: the classic baselines of every shipped task.

    python3 scripts/tools/generate_reference_classic.py [--check] [--task ID ...]

Beside the open-loop study's four baselines (``reference_baselines.json``), the strongest
non-learned baseline is chosen among every baseline of the verdict's table
(``lylatherm_env.learning.strongest``): also the eight classic ones of
``lylatherm_env.learning.baseline_table.classic_rows`` (the best constant, the best hand schedule,
the best constant with a robust modification, the gain-matched S1, S1, the paper's three laws),
tuned or run on the task's tuning seeds. This file ships each one's name, tuning mean and
held-out returns per seed, so ``lylatherm score`` and the reference-score table choose the
strongest without tuning them again (a few CPU minutes). ``--check`` (with ``--task``: only those
tasks) fails when the file differs from what the package computes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from lylatherm_env.learning.baseline_table import classic_rows
from lylatherm_env.learning.episodes import run_episodes
from lylatherm_env.learning.reference_scores import shipped
from lylatherm_env.settings import SWEEP_POINTS

OUT = Path(__file__).resolve().parents[2] / "lylatherm_env" / "learning" / "reference_classic.json"


def classic(task_id: str) -> dict:
    """A shipped task's classic baselines: name, tuning mean and held-out returns, by key."""
    entry = shipped()[task_id]
    env, held_out = dict(entry["env_kwargs"]), list(entry["held_out_seeds"])
    _, rows = classic_rows(env, list(entry["tuning_seeds"]), SWEEP_POINTS)
    return {r.key: {"name": r.name, "tuning_mean": r.tuning_mean,
                    "returns": [float(v) for v in run_episodes(r.controller, env, held_out).metrics["return"]]}
            for r in rows}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="fail when the file differs")
    parser.add_argument("--task", action="append", default=None, help="only these tasks (with --check)")
    args = parser.parse_args()
    tasks = args.task or list(shipped())
    computed = {task: classic(task) for task in tasks}
    if args.check:
        saved = json.loads(OUT.read_text())["tasks"]
        stale = [task for task in tasks if saved.get(task) != json.loads(json.dumps(computed[task]))]
        if stale:
            print(f"{OUT} is out of date for {', '.join(stale)}: run python3 {Path(__file__).name}", file=sys.stderr)
            return 1
        print(f"{OUT}: up to date ({', '.join(tasks)})")
        return 0
    OUT.write_text(json.dumps({"generated_by": "python3 scripts/tools/generate_reference_classic.py",
                               "tasks": computed}, indent=1) + "\n")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
