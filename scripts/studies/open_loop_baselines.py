"""Does feedback matter? The committed verdict runs against optimised open-loop schedules (issue 50).

    python scripts/studies/open_loop_baselines.py                 # every registered task, in full
    python scripts/studies/open_loop_baselines.py --short         # the whole pipeline, tiny (a test runs it)
    python scripts/studies/open_loop_baselines.py --task LyLATherm-Lorenz-v0

For every registered task (the committed runs in ``--runs``, ``ppo-*/seed-*`` and
``sac-*/seed-*`` of ``runs/verdict`` and ``runs/feedback``, cover five of them; a task without
runs has no learned rows): the four open-loop
baselines of :mod:`lylatherm_env.learning.open_loop` (the best constant of the verdict's sweep,
the two-level step, the CMA-ES piecewise-constant schedule, the refined decay), tuned on the
verdict's tuning seeds (20000-20003) with the search budgets of :data:`PLANS`, then scored on the
held-out seeds (10000-10015) beside every run's policy; each learned row's paired difference
against each baseline and the best of them (averaged over the row's runs, as ``lylatherm verdict``
pairs), and for every run the feedback test of :mod:`lylatherm_env.learning.feedback` (the policy
minus its own mean ``kT(t)`` replayed open-loop, paired by seed).

Writes ``open_loop_baselines.json``, ``open_loop_baselines.md`` and ``open_loop_baselines.png``
into ``--out`` (each file renamed into place). Each task's result is cached in ``--cache`` (keyed
by its settings), so a run stopped part-way resumes with the next task; a task's baselines and a
run's feedback test are also taken from the report already in ``--out`` (``--reuse``) when it holds
them for the same environment, settings and seeds (a run: the same folder name and timesteps), so
the committed report is the study's cache too.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env.learning.episodes import Episodes, run_episodes
from lylatherm_env.learning.feedback import feedback_test, paired_difference
from lylatherm_env.learning.open_loop import episode_steps, open_loop_baselines, task_of
from lylatherm_env.learning.training import budget_of, read_meta
from lylatherm_env.learning.verdict import group_runs, mean_trace, task_env_kwargs
from lylatherm_env.outputs import atomic_write, write_json, write_json_atomically
from lylatherm_env.settings import ENV_OPTION_DEFAULTS, OPEN_LOOP_PLAN
from lylatherm_env.statistics import format_summary, summarize
from lylatherm_env.tasks.registry import TASKS, task_kwargs

ROOT = Path(__file__).resolve().parents[2]

#: The search budgets: for every task, and (``long``) for tasks of more than 150 intervals (the
#: paper's task: 300 intervals, three times the cost of an episode).
PLANS: dict[str, dict[str, Any]] = {
    "full": {"seeds": 16, "first_seed": 10_000, "tuning_seeds": 4, "tuning_first_seed": 20_000,
             **json.loads(json.dumps(dict(OPEN_LOOP_PLAN)))},  # the plan evaluate, tasks and verdict check against
    "short": {"seeds": 2, "first_seed": 10_000, "tuning_seeds": 2, "tuning_first_seed": 20_000,
              "points": 3, "knots": 3, "cma_budget": 9, "popsize": 4, "cma_sigma0": 0.05,
              "two_level": {"points": 3, "refine": 2}, "decay": {"taus": [1.0, 2.0], "floors": [1.0, 1.4]},
              "env": {"t_f": 0.5, "control_interval": 0.05}, "tasks": 1, "runs": 1},
}

#: The tasks in the order of the report (others after them, by name).
ORDER = ("LyLATherm-Changing-v0", "LyLATherm-Noisy-v0", "LyLATherm-Disturbed-v2", "LyLATherm-v0")

#: The rows of a task, as the verdict labels them.
ROW_NAMES = {"ppo": "PPO", "ppo-gain": "PPO (gain)", "sac": "SAC", "sac-gain": "SAC (gain)"}

BASELINES = ("constant", "two_level", "cma", "decay")
BASELINE_NAMES = {"constant": "best constant kT", "two_level": "two-level step", "cma": "CMA-ES schedule",
                  "decay": "refined decay"}


def committed_runs(folders: list[Path]) -> list[Path]:
    """The committed runs: ``ppo-*/seed-*`` and ``sac-*/seed-*`` under each folder."""
    return sorted(run for runs in folders for run in [*runs.glob("ppo-*/seed-*"), *runs.glob("sac-*/seed-*")])


def registered_env(task_id: str) -> dict[str, Any]:
    """A registered task's environment arguments, with ``lylatherm train``'s environment defaults
    (the arguments a run of it records, and that ``lylatherm tasks`` matches the committed tunings by).
    """
    return json.loads(json.dumps({**task_kwargs(TASKS[task_id], {}),
                                  **{k: v for k, v in ENV_OPTION_DEFAULTS.items() if v is not None}}))


def previous_report(path: Path) -> dict[str, Any]:
    """The report at ``path`` (``{}``: none, or unreadable)."""
    try:
        return dict(json.loads(path.read_text()))
    except (OSError, ValueError):
        return {}


def reused_baselines(previous: dict[str, Any], task_id: str, env_kwargs: dict[str, Any],
                     settings: dict[str, Any], tuning: list[int], held_out: list[int]) -> dict[str, Any] | None:
    """A task's baselines from a previous report, if it tuned them with the same environment,
    settings and seeds (its rows and feedback tests left out: they are recomputed).
    """
    entry = previous.get("tasks", {}).get(task_id)
    if not entry or "tunings" not in entry:
        return None
    same = (entry["env_kwargs"] == json.loads(json.dumps(env_kwargs)) and entry["tuning_seeds"] == tuning
            and entry["held_out_seeds"] == held_out and entry["settings"] == json.loads(json.dumps(settings)))
    return {k: v for k, v in entry.items() if k not in ("rows", "feedback")} if same else None


def reused_test(previous: dict[str, Any], run: Path, held_out: list[int]) -> dict[str, Any] | None:
    """A run's feedback test from a previous report: the same run folder, budget and seeds."""
    timesteps = budget_of(read_meta(run))
    for entry in previous.get("tasks", {}).values():
        for test in entry.get("feedback", []):
            if (Path(test["run"]).parts[-2:] == run.parts[-2:] and test["seeds"] == held_out
                    and int(test["timesteps"]) == timesteps):
                return dict(test)
    return None


def plan_for(plan: dict[str, Any], steps: int) -> dict[str, Any]:
    """The plan of a task of ``steps`` intervals (the ``long`` settings on top for long tasks)."""
    settings = {k: v for k, v in plan.items() if k != "long"}
    if steps > 150 and "long" in plan:
        settings.update(plan["long"])
    return settings


def held_out_entry(episodes: Episodes) -> dict[str, Any]:
    """A baseline's held-out returns, summarised and per seed, and its mean applied kT(t)."""
    return {"name": episodes.name, "return": summarize(episodes.metrics["return"]).as_dict(),
            "rms_e": summarize(episodes.metrics["rms_e"]).as_dict(),
            "mean_k_t": summarize(episodes.metrics["mean_k_t"]).as_dict(),
            "returns": [float(v) for v in episodes.metrics["return"]], "diverged": int(sum(episodes.diverged)),
            "k_t_t": list(episodes.trace_t), "k_t_trace": mean_trace(episodes.trace_k_t)}


def row_differences(returns: list[list[float]], baseline: list[float]) -> dict[str, Any]:
    """A row's policy minus a baseline, paired by held-out seed, averaged over the row's runs (as
    ``lylatherm verdict``'s paired difference).
    """
    mean_over_runs = np.mean([np.asarray(r, float) - np.asarray(baseline, float) for r in returns], axis=0)
    return summarize(mean_over_runs).as_dict()


def cached(path: Path, key: dict[str, Any], compute: Any) -> tuple[Any, bool]:
    """``compute()``, or what ``path`` holds for ``key``; written atomically when computed."""
    key = json.loads(json.dumps(key))
    if path.exists():
        try:
            saved = json.loads(path.read_text())
            if saved.get("key") == key:
                return saved["value"], True
        except (ValueError, KeyError):
            pass
    value = compute()
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomically(path, {"key": key, "value": value})
    return value, False


def task_baselines(task_id: str, env_kwargs: dict[str, Any], settings: dict[str, Any],
                   progress: bool) -> dict[str, Any]:
    """The four open-loop baselines of one task, tuned and scored on the held-out seeds, JSON-ready."""
    started = time.perf_counter()
    tuning = list(range(settings["tuning_first_seed"], settings["tuning_first_seed"] + settings["tuning_seeds"]))
    held_out = list(range(settings["first_seed"], settings["first_seed"] + settings["seeds"]))
    timings: dict[str, float] = {}
    with tqdm(desc=f"{task_id}: tuning", unit="step", disable=not progress) as bar:
        baselines = open_loop_baselines(env_kwargs, tuning, points=settings["points"], knots=settings["knots"],
                                        cma_budget=settings["cma_budget"], cma_seed=0,
                                        cma_sigma0=settings["cma_sigma0"],
                                        two_level=settings["two_level"], decay=settings["decay"],
                                        popsize=settings["popsize"], bar=bar)
    timings["tuning_s"] = time.perf_counter() - started
    with tqdm(desc=f"{task_id}: held out", unit="step", disable=not progress) as bar:
        episodes = {key: run_episodes(c, env_kwargs, held_out, bar=bar)
                    for key, c in zip(BASELINES, baselines.controllers)}
    timings["held_out_s"] = time.perf_counter() - started - timings["tuning_s"]
    means = {key: float(np.mean(e.metrics["return"])) for key, e in episodes.items()}
    return {
        "env_kwargs": env_kwargs, "episode_steps": episode_steps(task_of(env_kwargs)), "tuning_seeds": tuning,
        "held_out_seeds": held_out, "settings": settings,
        "tunings": {key: t.as_dict() for key, t in zip(BASELINES, baselines.tunings)},
        "held_out": {key: held_out_entry(e) for key, e in episodes.items()},
        "minus_constant": {key: paired_difference(e.metrics["return"], episodes["constant"].metrics["return"]).as_dict()
                           for key, e in episodes.items() if key != "constant"},
        "best_held_out": max(means, key=lambda k: means[k]), "timings": timings}


def strongest_baseline(baselines: dict[str, Any]) -> str:
    """The strongest non-learned baseline: the best tuning mean, chosen on the tuning seeds only.

    Args:
        baselines: A task's entry of :func:`task_baselines` (or its cache).

    Returns:
        The key of :data:`BASELINES` whose tuned schedule scored highest on the tuning seeds.
    """
    return max(BASELINES, key=lambda key: baselines["tunings"][key]["best_score"])


def task_entry(baselines: dict[str, Any] | None, rows: dict[str, list[Path]],
               tests: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """A task's report: its baselines (None: not done yet), each row against them, and the
    feedback test of every run.
    """
    entry: dict[str, Any] = {**(baselines or {}), "rows": {},
                             "feedback": [tests[str(r)] for v in rows.values() for r in v if str(r) in tests]}
    for label, row_runs in rows.items():
        done = [tests[str(r)] for r in row_runs if str(r) in tests]
        if not done:
            continue
        returns = [t["policy_returns"] for t in done]
        row: dict[str, Any] = {
            "runs": [t["run"] for t in done], "training_seeds": [t["training_seed"] for t in done],
            "run_returns": [float(np.mean(r)) for r in returns],
            "return": summarize(np.mean(returns, axis=0)).as_dict(),
            "feedback": summarize(np.mean([np.asarray(t["policy_returns"]) - np.asarray(t["open_loop_returns"])
                                           for t in done], axis=0)).as_dict()}
        if baselines is not None:
            held = baselines["held_out"]
            row["minus"] = {key: row_differences(returns, held[key]["returns"]) for key in BASELINES}
            row["minus_best"] = row_differences(returns, held[strongest_baseline(baselines)]["returns"])
        entry["rows"][label] = row
    return entry


def _f(summary: dict[str, Any], number: str = ".4f") -> str:
    """``mean [low, high]``."""
    return format_summary(summary, number)


def _signed(summary: dict[str, Any], number: str = "+.4f") -> str:
    """``+mean [low, high]`` with signs."""
    if summary["n"] < 2:
        return format_summary(summary, number.lstrip("+"))
    return f"{summary['mean']:{number}} [{summary['low']:{number}}, {summary['high']:{number}}]"


def _feedback_lines(entry: dict[str, Any]) -> list[str]:
    """The feedback test of a task's runs, run by run."""
    lines = ["Feedback test, run by run (policy minus its own mean kT(t) over the held-out seeds, replayed "
             "open-loop on the same seeds):", "",
             "| run | policy | its mean kT(t), open-loop | policy - open-loop | says |", "|---|---|---|---|---|"]
    for f in entry["feedback"]:
        lines.append(f"| `{Path(f['run']).parent.name}/{Path(f['run']).name}` | {f['policy']['mean']:.4f} | "
                     f"{f['open_loop']['mean']:.4f} | {_signed(f['policy_minus_open_loop'])} | {f['says']} |")
    return [*lines, ""]


def _baseline_minutes(report: dict[str, Any]) -> float:
    """The minutes the tasks' baselines took (from their cached timings)."""
    return sum(e["timings"]["tuning_s"] + e["timings"]["held_out_s"] for e in report["tasks"].values()
               if "timings" in e) / 60


def overview_table(report: dict[str, Any]) -> str:
    """Every task's four baselines, held-out return [95% interval], * the strongest (``docs/results.md``'s table)."""
    lines = ["| task | " + " | ".join(BASELINE_NAMES[k] for k in BASELINES) + " |", "|---" * (1 + len(BASELINES)) + "|"]
    for task_id, entry in report["tasks"].items():
        if "tunings" not in entry:
            continue
        best, held = strongest_baseline(entry), entry["held_out"]
        cells = []
        for key in BASELINES:
            if key != "constant" and held[key]["returns"] == held["constant"]["returns"]:
                cells.append("= the constant")
                continue
            number = ".3f" if abs(held[key]["return"]["mean"]) >= 10 else ".4f"
            cells.append(("* " if key == best else "") + _f(held[key]["return"], number))
        name = "paper's task" if task_id == "LyLATherm-v0" else task_id.removeprefix("LyLATherm-")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def markdown(report: dict[str, Any]) -> str:
    """The study as Markdown tables."""
    settings = report["settings"]
    lines = ["# Does feedback matter? Open-loop baselines against the committed runs (issue 50)", "",
             f"`{report['command']}` (the baselines: {_baseline_minutes(report):.0f} min of computing on a shared "
             "2-core machine, each task cached as it ends). Baselines tuned on the tuning seeds "
             f"{report['tuning_seeds'][0]}-{report['tuning_seeds'][-1]}, scored on the held-out seeds "
             f"{report['held_out_seeds'][0]}-{report['held_out_seeds'][-1]}; mean return [95% t-interval]; "
             "differences paired by held-out seed (a row's: averaged over its runs first, as `lylatherm verdict` "
             "pairs). CMA-ES seed 0.", ""]
    lines += ["Every task's baselines, held-out return [95% t-interval]; * the strongest (the best tuning mean):", "",
              overview_table(report), ""]
    if report["plan"] == "short":
        lines += ["(`--short`: the baselines run shortened episodes and the policies their own: the pipeline, "
                  "not a comparison.)", ""]
    for task_id, entry in report["tasks"].items():
        lines += [f"## {task_id}", ""]
        if "tunings" not in entry:
            lines += ["The baselines of this task have not run yet.", ""]
            lines += _feedback_lines(entry)
            continue
        lines += ["| baseline | chosen on the tuning seeds | search budget (schedules x "
                  f"{len(entry['tuning_seeds'])} tuning seeds) | tuning mean | held-out return | minus the best "
                  "constant |", "|---|---|---|---|---|---|"]
        for key in BASELINES:
            t, h = entry["tunings"][key], entry["held_out"][key]
            grid = t["budget"].get("grid") or (f"CMA-ES, {t['budget']['knots']} pieces, popsize "
                                               f"{t['budget']['popsize']}, {t['budget']['generations']} generations "
                                               "+ the warm start (the best two-level step)")
            diff = "-" if key == "constant" else _signed(entry["minus_constant"][key])
            lines.append(f"| {BASELINE_NAMES[key]} | {h['name']} | {t['evaluations']}: {grid} | "
                         f"{t['best_score']:.4f} | {_f(h['return'])} | {diff} |")
        best = strongest_baseline(entry)
        lines += ["", f"The strongest baseline (the best tuning mean, chosen on the tuning seeds only): the "
                      f"{BASELINE_NAMES[best]}; the best on the held-out seeds: the "
                      f"{BASELINE_NAMES[entry.get('best_held_out', entry.get('best_baseline', best))]}.", ""]
        timings = entry["timings"]
        timed = f"Time: tuning {timings['tuning_s'] / 60:.1f} min, held-out {timings['held_out_s'] / 60:.1f} min."
        if not entry["rows"]:
            lines += ["No committed learned runs of this task: no learned rows.", "", timed, ""]
            continue
        lines += ["| row | runs | return | minus best constant | minus two-level step | minus CMA-ES schedule | "
                  "minus refined decay | minus the strongest (tuning seeds) | "
                  "policy minus its own mean kT(t) open-loop |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for label, row in entry["rows"].items():
            lines.append(f"| {ROW_NAMES.get(label, label)} | {len(row['runs'])} | {_f(row['return'])} | "
                         + " | ".join(_signed(row["minus"][k]) for k in BASELINES)
                         + f" | {_signed(row['minus_best'])} | {_signed(row['feedback'])} |")
        lines.append("")
        lines += _feedback_lines(entry)
        lines += [timed, ""]
    lines += ["Settings: `" + json.dumps({k: v for k, v in settings.items()}) + "`", ""]
    return "\n".join(lines)


def figure(report: dict[str, Any], path: Path) -> None:
    """Per task: the baselines' kT(t) (held-out mean of the applied kT) and each run's own mean
    kT(t) (thin, by row), against time.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    tasks = report["tasks"]
    columns = min(2, len(tasks))
    rows = -(-len(tasks) // columns)
    fig = Figure(figsize=(5.8 * columns, 4.0 * rows), dpi=110)
    axes = fig.subplots(rows, columns, squeeze=False).ravel()
    for ax in axes[len(tasks):]:
        ax.set_visible(False)
    for ax, (task_id, entry) in zip(axes, tasks.items()):
        colours = {"ppo": "0.55", "ppo-gain": "tab:olive", "sac": "tab:purple", "sac-gain": "tab:pink"}
        seen: set[str] = set()
        interval = float(entry.get("env_kwargs", {}).get("control_interval", 0.1))
        for f in entry["feedback"]:
            row = f["row"]
            values = list(f["mean_k_t"])
            t = np.arange(len(values) + 1) * interval  # each interval's start, and the episode's end
            ax.step(t, [*values, values[-1]], where="post", lw=0.6, alpha=0.6, color=colours.get(row, "0.5"),
                    label=None if row in seen else f"{ROW_NAMES.get(row, row)} runs (mean over seeds)")
            seen.add(row)
        for i, key in enumerate(BASELINES if "held_out" in entry else ()):
            h = entry["held_out"][key]
            values = list(h["k_t_trace"])
            t = np.arange(len(values) + 1) * interval
            ax.step(t, [*values, values[-1]], where="post", lw=1.6, color=f"C{i}",
                    label=f"{BASELINE_NAMES[key]} ({h['return']['mean']:.4g})")
        ax.set_xscale("symlog", linthresh=1.0, linscale=1.0)
        ax.set_xlim(0.0, len(values) * interval if entry["feedback"] or "held_out" in entry else 1.0)
        ax.set_xlabel("t (s; linear to 1 s, log beyond)")
        ax.set_ylabel("applied kT (mean over the held-out seeds)")
        ax.set_title(task_id, fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=6)
    fig.suptitle("kT(t): open-loop baselines (held-out return) and learned runs", fontsize=9)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 0.3 / fig.get_figheight()))  # room for the title
    fig.savefig(path, format="png")


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=Path, action="append", default=None,
                        help="a folder of committed runs (repeatable; default runs/verdict and runs/feedback)")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "data" / "open_loop_baselines")
    parser.add_argument("--cache", type=Path, default=ROOT / "results" / "open_loop_baselines_cache")
    parser.add_argument("--task", action="append", default=None, help="only this task (repeatable)")
    parser.add_argument("--skip", action="append", default=[], help="leave this task out (repeatable)")
    parser.add_argument("--reuse", type=Path, default=None,
                        help="a previous report to take matching results from (default: the one in --out)")
    parser.add_argument("--short", action="store_true", help="tiny settings: the pipeline in under a minute")
    parser.add_argument("--cma-budget", type=int, default=None,
                        help="the CMA-ES schedule's evaluations on every task (default: the plan's)")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    plan_name = "short" if args.short else "full"
    plan = PLANS[plan_name]
    if args.cma_budget is not None:
        if args.cma_budget < 1:
            parser.error(f"--cma-budget = {args.cma_budget} is out of range: allowed [1, inf)")
        plan = {**plan, "cma_budget": args.cma_budget,
                **({"long": {**plan["long"], "cma_budget": args.cma_budget}} if "long" in plan else {})}
    started = time.perf_counter()
    groups = group_runs(committed_runs(args.runs or [ROOT / "runs" / "verdict", ROOT / "runs" / "feedback"]))
    known = {*TASKS, *groups}
    order = [t for t in ORDER if t in known] + sorted(t for t in known if t not in ORDER)
    if args.task:
        unknown = sorted(set(args.task) - known)
        if unknown:
            parser.error(f"--task {', '.join(unknown)}: no registered task nor committed runs; allowed "
                         f"{', '.join(order)}")
        order = [t for t in order if t in args.task]
    order = [t for t in order if t not in args.skip]
    previous = previous_report(args.reuse or args.out / "open_loop_baselines.json")
    if "tasks" in plan:
        order = order[: plan["tasks"]]
    report: dict[str, Any] = {"command": " ".join(["python", "scripts/studies/open_loop_baselines.py",
                                                   *(argv if argv is not None else sys.argv[1:])]).strip(),
                              "plan": plan_name, "settings": plan, "tasks": {}}
    selected: dict[str, dict[str, list[Path]]] = {}
    for task_id in order:
        rows = groups.get(task_id, {})
        if "runs" in plan and rows:
            first = next(iter(rows))
            rows = {first: rows[first][: plan["runs"]]}
        selected[task_id] = rows
    held_out = list(range(plan["first_seed"], plan["first_seed"] + plan["seeds"]))
    report["tuning_seeds"] = list(range(plan["tuning_first_seed"], plan["tuning_first_seed"] + plan["tuning_seeds"]))
    report["held_out_seeds"] = held_out
    tests: dict[str, dict[str, Any]] = {}
    baselines: dict[str, dict[str, Any]] = {}
    elapsed = {"feedback_s": 0.0, "baselines_s": 0.0}

    def write_report() -> None:
        report["tasks"] = {t: task_entry(baselines.get(t), selected[t], tests) for t in order}
        report["elapsed_s"] = time.perf_counter() - started
        report["timings"] = elapsed
        args.out.mkdir(parents=True, exist_ok=True)
        atomic_write(args.out / "open_loop_baselines.json", lambda p: write_json(p, report))
        atomic_write(args.out / "open_loop_baselines.md", lambda p: p.write_text(markdown(report)))
        atomic_write(args.out / "open_loop_baselines.png", lambda p: figure(report, p))

    # 1. The feedback test of every run (each cached on its own: a stopped study resumes).
    all_runs = [r for t in order for v in selected[t].values() for r in v]
    with tqdm(desc="feedback tests", total=len(all_runs), unit="run", disable=args.no_progress) as bar:
        for run in all_runs:
            begun = time.perf_counter()
            reused = reused_test(previous, run, held_out)
            test, hit = (reused, True) if reused is not None else cached(
                args.cache / f"{plan_name}-feedback-{run.parent.name}-{run.name}.json",
                {"run": str(run), "seeds": held_out}, partial(feedback_test, run, held_out))
            tests[str(run)] = test
            elapsed["feedback_s"] += time.perf_counter() - begun
            bar.update(1)
            print(f"feedback {run.parent.name}/{run.name}: {_signed(test['policy_minus_open_loop'])}"
                  + (" (cached)" if hit else ""), file=sys.stderr)
    write_report()
    # 2. The baselines of every task.
    for task_id in order:
        rows = selected[task_id]
        recorded = task_env_kwargs(read_meta(next(iter(rows.values()))[0])) if rows else registered_env(task_id)
        env_kwargs = {**recorded, **plan.get("env", {})}
        steps = episode_steps(task_of(env_kwargs))
        settings = plan_for(plan, steps)
        begun = time.perf_counter()
        print(f"{task_id}: baselines, {steps} intervals an episode", file=sys.stderr)
        reused = reused_baselines(previous, task_id, env_kwargs, settings, report["tuning_seeds"], held_out)
        if reused is not None:
            baselines[task_id], hit = reused, True
        else:
            baselines[task_id], hit = cached(args.cache / f"{plan_name}-baselines-{task_id}.json",
                                             {"task": task_id, "env_kwargs": env_kwargs, "settings": settings},
                                             partial(task_baselines, task_id, env_kwargs, settings,
                                                     not args.no_progress))
        elapsed["baselines_s"] += time.perf_counter() - begun
        took = ("from the previous report" if reused is not None else "from the cache" if hit
                else f"done in {(time.perf_counter() - begun) / 60:.1f} min")
        print(f"{task_id}: {took}", file=sys.stderr)
        write_report()
    print(f"wrote {args.out} in {(time.perf_counter() - started) / 60:.1f} min", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
