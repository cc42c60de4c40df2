"""The committed runs across instances (issue 48): learned on their task's own instance, scored there
and on the task's registered test instances, against the shipped baselines.

    python scripts/studies/score_across_instances.py            # Changing-v0 and Noisy-v0, every committed run
    python scripts/studies/score_across_instances.py --short    # one run, 2 seeds (a test runs it)

Every run of ``--runs`` (``ppo-<task>/seed-*``, ``ppo-gain-``, ``sac-``, ``sac-gain-``; trained with
``lylatherm train`` on the task's own instance) is scored with
:func:`lylatherm_env.learning.score.score`: on the task's own instance (the held-out seeds
10000-10015, paired with the shipped baselines' returns) and on its registered test instances
(``lylatherm_env.tasks.instance_splits``, the same seeds, the best constant and the strongest
baseline replayed there; both tuned on the task's own instance too). A run trained on another loop
(the gain runs, ``weight_noise=False``) runs in its own loop, the baselines in the task's, as the
open-loop study pairs them. Per row: the runs' mean
normalised score on each (0 the best constant, 1 the strongest baseline, each on its own scale),
and the mean paired difference minus the strongest baseline with its 95% t-interval, per test
instance. Writes ``score_across_instances.json`` and ``.md`` into ``--out``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from lylatherm_env.learning.policy import load_policy
from lylatherm_env.learning.reference_scores import reference
from lylatherm_env.learning.score import score
from lylatherm_env.outputs import atomic_write, write_json_atomically
from lylatherm_env.statistics import summarize

ROOT = Path(__file__).resolve().parents[2]
TASKS = ("LyLATherm-Changing-v0", "LyLATherm-Noisy-v0")
ROWS = {"ppo": "PPO", "ppo-gain": "PPO (gain)", "sac": "SAC", "sac-gain": "SAC (gain)"}


def runs_of(runs: Path, task: str) -> dict[str, list[Path]]:
    """The committed runs of a task, by row."""
    found = {label: sorted((runs / f"{label}-{task}").glob("seed-*")) for label in ROWS}
    return {label: paths for label, paths in found.items() if paths}


def _paired(values: list[list[float]]) -> dict[str, Any]:
    """The runs' mean paired difference per seed, summarised."""
    return summarize(np.mean(np.asarray(values, float), axis=0)).as_dict()


def task_entry(task: str, rows: dict[str, list[Path]], seeds: list[int] | None) -> dict[str, Any]:
    """Every run of a task scored on its own instance and on the test instances."""
    entry: dict[str, Any] = {"rows": {}}
    for label, paths in rows.items():
        own, test = [], []
        for path in paths:
            policy = load_policy(path)
            # A run trained on another loop (the gain runs: weight_noise=False) is scored in its own.
            task_kwargs = reference(task)["env_kwargs"]
            overrides = {k: v for k, v in policy.env_kwargs.items() if task_kwargs.get(k) != v}
            name = str(path.relative_to(path.parents[1]))
            own.append(score(policy.act, task, seeds=seeds, name=name, env_overrides=overrides))
            test.append(score(policy.act, task, instances="test", seeds=seeds, name=name, env_overrides=overrides))
            print(f"{task} {own[-1]['policy']}: own {own[-1]['score']:.3f}, test {test[-1]['score']:.3f}", flush=True)
        instances = len(test[0]["per_instance"])
        entry["rows"][label] = {
            "runs": [r["policy"] for r in own], "env_overrides": own[0]["env_overrides"],
            "own": {"scores": [r["score"] for r in own], "mean": float(np.mean([r["score"] for r in own])),
                    "normalised": own[0]["normalised"],
                    "minus_strongest": _paired([np.subtract(r["returns"]["policy"][0], r["returns"]["strongest"][0])
                                                for r in own])},
            "test": {"scores": [r["score"] for r in test], "mean": float(np.mean([r["score"] for r in test])),
                     "normalised": test[0]["normalised"],
                     "per_instance": [{
                         "fields": test[0]["instances"]["instances"][j],
                         "score": float(np.mean([r["per_instance"][j]["score"] for r in test])),
                         "minus_strongest": _paired([np.subtract(r["returns"]["policy"][j],
                                                                 r["returns"]["strongest"][j]) for r in test])}
                         for j in range(instances)]}}
        entry.setdefault("baselines", {
            "own": {"strongest": own[0]["baselines"]["strongest"], "gap": own[0]["strongest_minus_constant"]},
            "test": [{"fields": test[0]["instances"]["instances"][j],
                      "strongest_minus_constant": test[0]["per_instance"][j]["strongest_minus_constant"]}
                     for j in range(instances)],
            "test_gap": test[0]["strongest_minus_constant"]})
        entry["seeds"] = own[0]["seeds"]
    return entry


def _interval(s: dict[str, Any]) -> str:
    return f"{s['mean']:+.4f} [{s['low']:+.4f}, {s['high']:+.4f}]" if s["n"] > 1 else f"{s['mean']:+.4f}"


def markdown(report: dict[str, Any]) -> str:
    """The study's tables."""
    lines = ["# The committed runs across instances (issue 48)", "",
             f"`{report['command']}` ({report['minutes']:.1f} min). Scores: 0 the best constant kT, 1 the strongest "
             "baseline (each on its own scale: the task's own instance, or the test instances); both baselines "
             "tuned on the task's own instance.", ""]
    for task, entry in report["tasks"].items():
        base = entry["baselines"]
        gaps = ", ".join(f"{b['fields']}: {_interval(b['strongest_minus_constant'])}" for b in base["test"])
        lines += [f"## {task}", "",
                  f"Seeds {entry['seeds'][0]}-{entry['seeds'][-1]}; the strongest baseline: "
                  f"{base['own']['strongest']}; its gap over the constant: own instance "
                  f"{_interval(base['own']['gap'])}, test instances {_interval(base['test_gap'])} ({gaps}).", ""]
        columns = [f"minus strongest, {b['fields']}" for b in base["test"]]
        lines += ["| row | runs | score, own instance | score, test instances | " + " | ".join(columns) + " |",
                  "|---|---|---|---|" + "---|" * len(columns)]
        for label, row in entry["rows"].items():
            own, test = row["own"], row["test"]
            cells = [ROWS[label], str(len(row["runs"])), f"{own['mean']:.3f}{'' if own['normalised'] else ' raw'}",
                     f"{test['mean']:.3f}{'' if test['normalised'] else ' raw'}",
                     *(_interval(p["minus_strongest"]) for p in test["per_instance"])]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="one run of Noisy-v0, 2 seeds")
    parser.add_argument("--runs", type=Path, default=ROOT / "runs" / "verdict", help="the committed runs")
    parser.add_argument("--out", type=Path, default=Path("score_across_instances"), help="the report folder")
    args = parser.parse_args()
    started = time.perf_counter()
    report: dict[str, Any] = {"command": "python scripts/studies/score_across_instances.py"
                              + (" --short" if args.short else ""), "tasks": {}}
    for task in (TASKS[1:] if args.short else TASKS):
        rows = runs_of(args.runs, task)
        if args.short:
            rows = {"ppo": rows["ppo"][:1]}
        report["tasks"][task] = task_entry(task, rows, [10_000, 10_001] if args.short else None)
    report["minutes"] = (time.perf_counter() - started) / 60
    args.out.mkdir(parents=True, exist_ok=True)
    write_json_atomically(args.out / "score_across_instances.json", report)
    text = markdown(report)
    atomic_write(args.out / "score_across_instances.md", lambda temporary: temporary.write_text(text + "\n"))
    print(text)


if __name__ == "__main__":
    main()
