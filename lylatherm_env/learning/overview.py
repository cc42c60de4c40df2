"""``lylatherm tasks``: per task, the constant-kT sweep and the tuned baselines.

``lylatherm tasks``: for every registered task, where the best constant ``kT`` lies and how the
baselines compare, on held-out seeds.

    lylatherm tasks [--task ID ...] [--seeds 16] [--tuning-seeds 4] [--points 9] [--out DIR]

For each task: the constant-``kT`` sweep on the tuning seeds (both ends of the range included),
the best hand-designed schedule, and every baseline of ``lylatherm_env.learning.baseline_table``
on the held-out seeds with 95% intervals, paired by seed: those of
``lylatherm_env.learning.baselines`` and the open-loop schedules of issue 50 (the two-level step,
the CMA-ES piecewise-constant schedule, the refined decay: from their committed tunings where
those match, else tuned here and cached, a quarter of an hour a task or more), each with its
tuning mean, its search budget and the command that reproduces it, and the strongest baseline
(the highest tuning mean). Writes ``tasks.md``, ``tasks.json`` and
``tasks.png`` (return against constant ``kT`` per task, with the baselines as lines).

``--instances train|test|FILE``: each held-out seed on every one of those instances, the
baselines tuned on the task's registered train instances, and a table per instance
(:mod:`lylatherm_env.learning.instance_scoring`).

``--plant FILE [--set FIELD=VALUE ...]``: every chosen task runs a plant of your own
(``docs/own_plant.md``) instead of its own, as ``lylatherm train --plant`` does; the plant's
parameters are fields for ``--set``. The committed open-loop tunings are of the tasks' own plants
and never match: those baselines are tuned afresh for the plant (and cached under it).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env.learning.baseline_table import baseline_table
from lylatherm_env.learning.baselines import steps_of
from lylatherm_env.learning.controllers import ConstantKT
from lylatherm_env.learning.episodes import METRICS
from lylatherm_env.learning.instance_scoring import baseline_rows, plan_of
from lylatherm_env.learning.open_loop_schedules import task_of
from lylatherm_env.outputs import atomic_directory, write_json
from lylatherm_env.settings import FIRST_HELD_OUT_SEED, FIRST_TUNING_SEED, HELD_OUT_SEEDS, SWEEP_POINTS, TUNING_SEEDS
from lylatherm_env.statistics import format_summary, summarize
from lylatherm_env.tasks.registry import TASKS, task_kwargs


def overview(task_ids: list[str], seeds: int = HELD_OUT_SEEDS, tuning_seeds: int = TUNING_SEEDS,
             points: int = SWEEP_POINTS, first_seed: int = FIRST_HELD_OUT_SEED,
             tuning_first_seed: int = FIRST_TUNING_SEED, progress: bool = True, open_loop: bool = True,
             open_loop_cache: Path | str | None = None, instances: Any = None,
             env_overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The overview of ``task_ids`` (see the module documentation).

    Args:
        task_ids: The registered tasks to include.
        seeds: The held-out seeds, from ``first_seed`` on.
        tuning_seeds: The seeds the baselines are tuned on, from ``tuning_first_seed`` on.
        points: The constant ``kT`` values of the sweep, both ends of the range included.
        first_seed: The first held-out seed.
        tuning_first_seed: The first tuning seed.
        progress: Whether to show a progress bar.
        open_loop: Whether the open-loop baselines join the table.
        open_loop_cache: The cache folder of open-loop tunings run here (None: the default).
        instances: None (each task's own instance), ``"train"``, ``"test"`` or a CSV file: each
            held-out seed on every one of those instances, the baselines tuned on the task's
            registered train instances, and a table per instance.
        env_overrides: Arguments over every task's own (e.g. a shorter ``t_f``).

    Returns:
        The report as a JSON-ready dict.
    """
    held_out = list(range(first_seed, first_seed + seeds))
    tuning = list(range(tuning_first_seed, tuning_first_seed + tuning_seeds))
    for task_id, error in refused(task_ids, env_overrides).items():  # checked before anything runs
        raise type(error)(f"{task_id}: {error}")
    report: dict[str, Any] = {"held_out_seeds": held_out, "tuning_seeds": tuning, "tasks": {}}
    if env_overrides:
        report["env_overrides"] = dict(env_overrides)
    for task_id in task_ids:
        env_kwargs = task_kwargs(TASKS[task_id], dict(env_overrides or {}))
        steps = steps_of(env_kwargs)
        plan = plan_of(task_id, instances)
        with tqdm(desc=task_id, unit="step", disable=not progress) as bar:
            table = baseline_table(env_kwargs, tuning, held_out, points, task_id, open_loop, open_loop_cache,
                                   bar=bar, instances=plan)
        baselines, results = table.classic, list(table.episodes.values())
        best_constant, best_schedule, best_robust = (table.episodes[k] for k in ("constant", "schedule", "robust"))
        entry: dict[str, Any] = {
            "episode_steps": steps,
            "sweep": [{"k_t": c.k_t, "mean_return": r} for c, r in baselines.sweep.scores
                      if isinstance(c, ConstantKT)],
            "best_constant_k_t": best_constant.name,
            "best_schedule": best_schedule.name,
            "schedules": [{"name": c.name, "mean_return": r} for c, r in baselines.schedules.scores],
            "best_robust": best_robust.name,
            "robust_modifications": [{"name": c.name, "mean_return": r} for c, r in baselines.robust.scores],
            "controllers": {r.name: {**{m: summarize(r.metrics[m]).as_dict() for m in METRICS},
                                     "diverged": int(sum(r.diverged))} for r in results},
            "schedule_minus_constant": {
                m: summarize(np.asarray(best_schedule.metrics[m]) - np.asarray(best_constant.metrics[m])).as_dict()
                for m in METRICS},
            "baselines": table.as_dict(), "strongest_baseline": table.row(table.strongest).name,
            "minus_constant": {r.name: summarize(np.asarray(table.episodes[r.key].metrics["return"])
                                                 - np.asarray(best_constant.metrics["return"])).as_dict()
                               for r in table.rows if r.key != "constant"},
            "robust_minus_constant": {
                m: summarize(np.asarray(best_robust.metrics[m]) - np.asarray(best_constant.metrics[m])).as_dict()
                for m in METRICS},
        }
        if plan is not None:
            entry["instances"] = {**plan.as_dict(open_loop), "says": plan.says(open_loop)}
            entry["per_instance"] = baseline_rows(plan, {r.key: table.episodes[r.key].metrics["return"]
                                                         for r in table.rows})
        report["tasks"][task_id] = entry
    return report


def refused(task_ids: list[str], env_overrides: dict[str, Any] | None) -> dict[str, Exception]:
    """The tasks whose arguments with ``env_overrides`` on top are refused, with their errors.

    E.g. a ``--plant`` file's plant in a task whose ``change_field`` is a parameter of the task's
    own plant.
    """
    from lylatherm_env import LyLAThermError

    errors: dict[str, Exception] = {}
    for task_id in task_ids:
        try:
            task_of(task_kwargs(TASKS[task_id], dict(env_overrides or {})))
        except LyLAThermError as error:
            errors[task_id] = error
    return errors


def markdown(report: dict[str, Any]) -> str:
    """The overview as Markdown."""
    lines = ["# Task overview", "",
             f"{len(report['held_out_seeds'])} held-out seeds, {len(report['tuning_seeds'])} tuning seeds; "
             "mean [95% interval].", ""]
    plant = (report.get("env_overrides") or {}).get("plant")
    if plant is not None:
        fields = {k: v for k, v in report["env_overrides"].items() if k != "plant"}
        lines += [f"Every task runs the plant {plant.get('name', '')!r} of a `--plant` file instead of its own"
                  + (f", with {', '.join(f'{k}={v}' for k, v in fields.items())}" if fields else "")
                  + "; the commands below need the same `--plant` and `--set`, and the open-loop baselines are "
                  "tuned for this plant (never the committed tunings of the task's own).", ""]
    for task_id, entry in report["tasks"].items():
        lines += [f"## {task_id}", "", "Constant-kT sweep on the tuning seeds (mean return):", "",
                  "| kT | " + " | ".join(f"{s['k_t']:.4g}" for s in entry["sweep"]) + " |",
                  "|---|" + "---|" * len(entry["sweep"]),
                  "| return | " + " | ".join(f"{s['mean_return']:.4g}" for s in entry["sweep"]) + " |", "",
                  f"Best constant: {entry['best_constant_k_t']}; best hand schedule: {entry['best_schedule']}.", "",
                  "| controller | return | rms_e | rms_f | mean kT | diverged |", "|---|---|---|---|---|---|"]
        for name, c in entry["controllers"].items():
            lines.append(f"| {name} | " + " | ".join(format_summary(c[m], ".4g") for m in
                                                     ("return", "rms_e", "rms_f", "mean_k_t"))
                         + f" | {c['diverged']} |")
        diff = entry["schedule_minus_constant"]["return"]
        lines += ["", "Best schedule minus best constant, paired by seed: return "
                  + format_summary(diff, ".4g") + "."]
        if "robust_minus_constant" in entry:
            lines += ["", f"Best constant with the best robust modification ({entry['best_robust']}) minus the "
                      "best constant, paired by seed: return "
                      + format_summary(entry["robust_minus_constant"]["return"], ".4g") + "."]
        if "baselines" in entry:
            lines += ["", "Every baseline: its mean return on the tuning seeds (where it was chosen), its held-out "
                      "return minus the best constant's (paired by seed), its search budget and the command that "
                      f"reproduces its tuning. The strongest (the highest tuning mean): {entry['strongest_baseline']}.",
                      "", "| baseline | chosen | tuning mean | minus best constant (held out) | search budget | from | "
                      "command |", "|---|---|---|---|---|---|---|"]
            for b in entry["baselines"]["rows"]:
                diff = entry["minus_constant"].get(b["name"])
                lines.append(f"| {b['family']} | {b['name']} | {b['tuning_mean']:.4g} | "
                             f"{'-' if diff is None else format_summary(diff, '.4g')} | {b['search_budget']} | "
                             f"{b['source']} | `{b['command']}` |")
        lines += _instance_lines(entry)
        lines.append("")
    return "\n".join(lines)


def _instance_lines(entry: dict[str, Any]) -> list[str]:
    """Per instance (``--instances``): each baseline's held-out return minus the best constant's."""
    if not entry.get("per_instance"):
        return []
    keys = [b["key"] for b in entry["baselines"]["rows"] if b["key"] != "constant"]
    lines = ["", f"Per instance ({entry['instances']['says']}): the best constant's held-out return, and each "
             "baseline's minus it, paired by seed:", "",
             "| instance | fields | best constant | " + " | ".join(keys) + " |", "|---|---|---|" + "---|" * len(keys)]
    for row in entry["per_instance"]:
        fields = ", ".join(f"{k}={v:g}" for k, v in row["fields"].items())
        lines.append(f"| {row['index']} | {fields} | {format_summary(row['returns']['constant'], '.4g')} | "
                     + " | ".join(format_summary(row["minus_constant"][k], ".3g") for k in keys) + " |")
    return lines


def figure(report: dict[str, Any], path: Path) -> Path:
    """:func:`draw_figure`, written to ``path``."""
    draw_figure(report).savefig(path)
    return path


def draw_figure(report: dict[str, Any]) -> Any:
    """The cost against constant kT per task.

    The cost (minus the mean return, log axis) against constant kT per task on the tuning
    seeds, with the best hand schedule as a line. The sweep's kT are geometric from the top of
    the range down, plus 0, so the kT axis is logarithmic above the smallest positive kT and
    linear below it (matplotlib's ``symlog``): every point of the sweep stays apart, 0 included.
    A matplotlib ``Figure``.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    tasks = report["tasks"]
    figure = Figure(figsize=(4.2 * len(tasks), 3.6), dpi=110)
    axes = figure.subplots(1, len(tasks), squeeze=False)[0]
    for ax, (task_id, entry) in zip(axes, tasks.items()):
        finite = [(s["k_t"], -s["mean_return"]) for s in entry["sweep"] if math.isfinite(s["mean_return"])]
        ax.plot([a for a, _ in finite], [max(b, 1e-6) for _, b in finite], "o-", label="constant kT")
        best = max(entry["schedules"], key=lambda s: s["mean_return"])
        ax.axhline(max(-best["mean_return"], 1e-6), color="C1", ls="--", label="best hand schedule")
        ax.set_xlabel("kT (log above the smallest positive one)")
        positive = [a for a, _ in finite if a > 0]
        if positive:
            ax.set_xscale("symlog", linthresh=min(positive), linscale=1.0)
            ax.set_xlim(0.0, 1.5 * max(positive))  # room for the top point's marker
        else:
            ax.set_xlim(left=0.0)
        ax.set_yscale("log")
        ax.set_ylabel("cost = -mean return (tuning seeds)")
        ax.set_title(task_id, fontsize=9)
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=7)
    figure.tight_layout()
    return figure


def write(report: dict[str, Any], out: Path) -> None:
    """Writes the overview's files.

    ``tasks.md``, ``tasks.json`` and ``tasks.png`` into ``out`` (written beside it and renamed
    into place).
    """
    with atomic_directory(out) as work:
        (work / "tasks.md").write_text(markdown(report))
        write_json(work / "tasks.json", report)
        figure(report, work / "tasks.png")
