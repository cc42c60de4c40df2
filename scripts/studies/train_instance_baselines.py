"""The open-loop baselines tuned on each task's registered train instances (issue 48).

    python scripts/studies/train_instance_baselines.py                      # every task with instances
    python scripts/studies/train_instance_baselines.py --task LyLATherm-Noisy-v0
    python scripts/studies/train_instance_baselines.py --check              # the shipped file is the report's
    python scripts/studies/train_instance_baselines.py --short --out DIR    # the pipeline, tiny (a test runs it)

For every task with registered instances (:mod:`lylatherm_env.tasks.instance_splits`): the three
open-loop schedules of :func:`lylatherm_env.learning.strongest.tuned_open_loop` (the two-level
step, the CMA-ES piecewise-constant schedule, the refined decay), tuned with the plan of
:data:`~lylatherm_env.settings.OPEN_LOOP_PLAN` on the tuning seeds 20000-20003 on every train
instance (a candidate's score: its mean return over those episodes), and the best constant ``kT``
of the same sweep ``lylatherm tasks`` tunes; then each scored on the held-out seeds 10000-10015
on every test instance and every train instance, paired by seed and instance against the best
constant.

Writes ``docs/data/train_instance_baselines/train_instance_baselines.{json,md}`` and the shipped
tunings ``lylatherm_env/learning/reference_train_instances.json`` (what ``lylatherm tasks``,
``evaluate``, ``verdict`` and ``score`` with ``--instances`` use instead of tuning again), each
renamed into place. A task's tuning is cached in ``--cache`` as it ends (the cache of
:func:`~lylatherm_env.learning.strongest.tuned_open_loop`), so a run stopped part-way (Ctrl-C,
SIGTERM) resumes with the task it was on; the report is rewritten after every task.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env.envs.instance_sets import registered
from lylatherm_env.learning.episodes import run_episodes
from lylatherm_env.learning.feedback import paired_difference
from lylatherm_env.learning.open_loop import best_constant
from lylatherm_env.learning.open_loop_schedules import episode_steps, task_of
from lylatherm_env.learning.strongest import (
    COMMITTED_TRAIN,
    KEYS,
    NAMES,
    normalised_env,
    on_instances,
    plan_for,
    tuned_open_loop,
)
from lylatherm_env.outputs import atomic_write, write_json
from lylatherm_env.settings import SWEEP_POINTS
from lylatherm_env.statistics import format_summary
from lylatherm_env.tasks.instance_splits import SPLITS
from lylatherm_env.tasks.registry import TASKS, task_kwargs

ROOT = Path(__file__).resolve().parents[2]
#: The plans: the environment arguments laid over the task's, the tuning and the held-out seeds.
#: ``short`` runs tiny episodes (0.5 s, 10 intervals) on one task: the pipeline, not a result.
PLANS = {
    "full": {"overrides": {}, "tuning": list(range(20_000, 20_004)), "held_out": list(range(10_000, 10_016)),
             "tasks": list(SPLITS)},
    "short": {"overrides": {"t_f": 0.5, "control_interval": 0.05}, "tuning": [20_000], "held_out": [10_000, 10_001],
              "tasks": ["LyLATherm-Noisy-v0"]},
}
ROWS = ("constant", *KEYS)
ROW_NAMES = {"constant": "best constant kT", **NAMES}


def held_out(controllers: dict[str, Any], env: dict[str, Any], split: str, task_id: str, seeds: list[int],
             bar: tqdm) -> dict[str, Any]:
    """Every row on the held-out seeds on every instance of ``split``: per instance and in all."""
    instances = registered(task_id, split)
    env_k, episodes = on_instances(env, seeds, instances)
    k = len(instances)
    returns = {key: np.asarray(run_episodes(c, env_k, episodes, bar=bar).metrics["return"], float).reshape(-1, k).T
               for key, c in controllers.items()}  # (instances, seeds)
    out: dict[str, Any] = {"instances": instances.as_dict()["instances"], "rows": {}}
    for key, r in returns.items():
        out["rows"][key] = {
            "name": controllers[key].name, "mean": float(np.mean(r)), "diverged": int(np.isnan(r).sum()),
            "per_instance": [float(np.mean(row)) for row in r],
            "minus_constant": None if key == "constant" else paired_difference(
                r.ravel(), returns["constant"].ravel()).as_dict()}
    return out


def task_report(task_id: str, plan: dict[str, Any], cache: Path, bar: tqdm) -> tuple[dict[str, Any], dict[str, Any]]:
    """One task: its shipped entry (the tunings) and its report entry (tunings and held-out scores)."""
    env = normalised_env(task_kwargs(TASKS[task_id], plan["overrides"]))
    train = registered(task_id, "train")
    tuning = plan["tuning"]
    begun = time.perf_counter()
    tuned = tuned_open_loop(env, tuning, task_id, cache=cache, committed=None, bar=bar, instances=train)
    env_k, episodes = on_instances(env, tuning, train)
    constant = best_constant(env_k, episodes, points=SWEEP_POINTS, bar=bar)
    tuning_s = time.perf_counter() - begun
    controllers = {"constant": constant.best, **{b.key: b.controller for b in tuned}}
    settings = plan_for(episode_steps(task_of(env)))
    shipped = {"env_kwargs": env, "tuning_seeds": tuning, "settings": settings,
               "instances": json.loads(json.dumps(train.as_dict())),
               "tunings": {b.key: b.tuning for b in tuned}}
    report = {**{k: v for k, v in shipped.items() if k != "tunings"},
              "tuning_means": {"constant": float(constant.best_score), **{b.key: b.tuning_mean for b in tuned}},
              "budgets": {"constant": f"{constant.evaluations} constants", **{b.key: b.budget() for b in tuned}},
              "chosen": {key: c.name for key, c in controllers.items()}, "constant_k_t": float(constant.best.k_t),
              "held_out_seeds": plan["held_out"],
              "strongest": max(KEYS, key=lambda key: next(b.tuning_mean for b in tuned if b.key == key)),
              "test": held_out(controllers, env, "test", task_id, plan["held_out"], bar),
              "train": held_out(controllers, env, "train", task_id, plan["held_out"], bar),
              "timings": {"tuning_s": tuning_s, "total_s": time.perf_counter() - begun}}
    return shipped, report


def _values(instances: list[dict[str, Any]]) -> str:
    """``field`` = v1, v2, ... of instances that vary one field (else each instance's fields)."""
    fields = {k for f in instances for k in f}
    if len(fields) == 1:
        [name] = fields
        return f"`{name}` = " + ", ".join(f"{f[name]:g}" for f in instances)
    return "; ".join(", ".join(f"{k}={v:g}" for k, v in f.items()) for f in instances)


def _span(seeds: list[int]) -> str:
    return f"{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else str(seeds[0])


def markdown(report: dict[str, Any]) -> str:
    """The report as Markdown: per task, each row's tuning mean and held-out means."""
    plan = PLANS[report["plan"]]
    lines = ["# Open-loop baselines tuned on the train instances (issue 48)", "",
             f"`{report['command']}`. Tuned on the tuning seeds {_span(plan['tuning'])} on every train instance; "
             f"scored on the held-out seeds {_span(plan['held_out'])} on every instance; mean return, and "
             "minus the best constant paired by seed and instance [95% t-interval].", ""]
    if report["plan"] == "short":
        lines += ["(`--short`: episodes of 0.5 s, one tuning seed: the pipeline, not a result.)", ""]
    for task_id, entry in report["tasks"].items():
        lines += [f"## {task_id}", "", f"Train: {_values(entry['instances']['instances'])}; test: "
                  f"{_values(entry['test']['instances'])}.", "",
                  "| baseline | chosen on the train instances | search budget | tuning mean | train mean | "
                  "test mean | test minus the best constant |", "|---|---|---|---|---|---|---|"]
        for key in ROWS:
            t = entry["test"]["rows"][key]
            diff = "-" if t["minus_constant"] is None else format_summary(t["minus_constant"], "+.4f")
            lines.append(f"| {ROW_NAMES[key]}{' *' if key == entry['strongest'] else ''} | {entry['chosen'][key]} | "
                         f"{entry['budgets'][key]} | {entry['tuning_means'][key]:.4f} | "
                         f"{entry['train']['rows'][key]['mean']:.4f} | {t['mean']:.4f} | {diff} |")
        lines += ["", f"* the strongest open-loop schedule (the best tuning mean). Tuning "
                      f"{entry['timings']['tuning_s'] / 60:.1f} min, in all {entry['timings']['total_s'] / 60:.1f} "
                      "min.", ""]
    return "\n".join(lines)


def summary_table(report: dict[str, Any]) -> str:
    """The table of ``docs/results.md``: each task's open-loop schedules minus the best constant on test.

    Each cell: held-out return minus the best constant's, paired by seed and instance [95%
    t-interval], over every test episode; the strongest (best tuning mean on the train
    instances) marked *.
    """
    lines = ["| task | train; test instances | best constant kT (train) | " + " | ".join(NAMES[k] for k in KEYS)
             + " |", "|---|---|---|" + "---|" * len(KEYS)]
    for task_id, entry in report["tasks"].items():
        cells = []
        for key in KEYS:
            diff = format_summary(entry["test"]["rows"][key]["minus_constant"], "+.4f")
            cells.append(f"{diff}{' *' if key == entry['strongest'] else ''}")
        lines.append(f"| `{task_id}` | {_values(entry['instances']['instances'])}; "
                     f"{_values(entry['test']['instances']).split(' = ', 1)[-1]} | {entry['constant_k_t']:.4g} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", action="append", default=None, help="only this task (repeatable)")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "data" / "train_instance_baselines")
    parser.add_argument("--shipped", type=Path, default=COMMITTED_TRAIN)
    parser.add_argument("--cache", type=Path, default=ROOT / "results" / "train_instance_baselines_cache")
    parser.add_argument("--check", action="store_true", help="fail when the shipped file is not the report's")
    parser.add_argument("--short", action="store_true", help="tiny episodes on one task: the pipeline (a test)")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--summary", action="store_true", help="print the table of docs/results.md from the report")
    args = parser.parse_args(argv)
    plan_name = "short" if args.short else "full"
    plan = PLANS[plan_name]
    if args.short and not args.check and (args.out == parser.get_default("out")
                                          or args.shipped == parser.get_default("shipped")):
        parser.error("--short writes a tiny report: give it its own --out and --shipped (not the committed ones)")
    path = args.out / "train_instance_baselines.json"
    previous = json.loads(path.read_text()) if path.exists() else {"tasks": {}}
    if args.summary:
        print(summary_table(previous), end="")
        return 0
    if args.check:
        wanted = {"tasks": {t: e for t, e in shipped_of(previous).items()}}
        have = json.loads(args.shipped.read_text()) if args.shipped.exists() else None
        if have != wanted:
            print(f"{args.shipped} is not the tunings of {path}: run {sys.argv[0]}", file=sys.stderr)
            return 1
        return 0
    if previous.get("plan", plan_name) != plan_name:
        previous = {"tasks": {}}  # another plan's report: begin a new one
    tasks = args.task or plan["tasks"]
    unknown = sorted(set(tasks) - set(SPLITS))
    if unknown:
        parser.error(f"--task {', '.join(unknown)}: no registered instances; allowed {', '.join(SPLITS)}")
    report = {"plan": plan_name, "command": " ".join(["python", "scripts/studies/train_instance_baselines.py",
                                   *(argv if argv is not None else sys.argv[1:])]).strip(),
              "tasks": dict(previous.get("tasks", {}))}
    for task_id in tasks:
        with tqdm(desc=task_id, unit="step", disable=args.no_progress) as bar:
            shipped, entry = task_report(task_id, plan, args.cache, bar)
        report["tasks"][task_id] = {**entry, "shipped": shipped}
        report["tasks"] = {t: report["tasks"][t] for t in SPLITS if t in report["tasks"]}
        args.out.mkdir(parents=True, exist_ok=True)
        atomic_write(path, lambda p: write_json(p, report))
        atomic_write(args.out / "train_instance_baselines.md", lambda p: p.write_text(markdown(report)))
        atomic_write(args.shipped, lambda p: write_json(p, {"tasks": shipped_of(report)}))
        print(f"{task_id}: done in {entry['timings']['total_s'] / 60:.1f} min", file=sys.stderr)
    return 0


def shipped_of(report: dict[str, Any]) -> dict[str, Any]:
    """The shipped tunings of a report, by task."""
    return {t: e["shipped"] for t, e in report.get("tasks", {}).items()}


if __name__ == "__main__":
    raise SystemExit(main())
