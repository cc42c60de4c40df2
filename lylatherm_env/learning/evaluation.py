"""A trained policy against tuned baselines, on held-out seeds.

Controllers: the policy (deterministic), and the baselines of
:mod:`lylatherm_env.learning.baselines`, tuned on separate tuning seeds in the policy's own task
(same scenario, reward and shield): the best constant ``kT`` (a sweep with both ends of the
range), the best hand-designed schedule, the gain-matched deterministic controller, S1, and the
paper's laws at ``kT = 0.03``. Every controller runs the same held-out seeds, so differences are
paired by seed; the verdict is stated per metric, against the best constant and against the best
schedule.
"""

from __future__ import annotations

import csv
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env._validation import as_count
from lylatherm_env.learning.baselines import steps_of, tuned_baselines
from lylatherm_env.learning.controllers import ConstantKT, Policy
from lylatherm_env.learning.episodes import METRICS, SETTLING_TIME, Episodes, run_episodes
from lylatherm_env.learning.run_folder import load
from lylatherm_env.outputs import atomic_directory, check_destination, write_json
from lylatherm_env.settings import (
    DEFAULT_TASK,
    FIRST_HELD_OUT_SEED,
    FIRST_TUNING_SEED,
    HELD_OUT_SEEDS,
    SWEEP_POINTS,
    TUNING_SEEDS,
)
from lylatherm_env.statistics import format_summary, summarize
from lylatherm_env.tasks import Task
from lylatherm_env.threads import apply_threads, plan_threads

#: For each metric, whether larger is better.
LARGER_IS_BETTER = {"rms_e": False, "steady_rms_e": False, "rms_f": False, "off_rms": False, "return": True,
                    "mean_k_t": None, "max_theta_norm": None, "approximation_blown_up": False,
                    "cost": False, "violations": False}


def verdict(difference: dict[str, Any], metric: str, other: str) -> str:
    """What a paired policy-minus-``other`` interval of ``metric`` says."""
    better = LARGER_IS_BETTER[metric]
    if better is None or difference["n"] < 2:
        return "-"
    if difference["low"] > 0:
        return f"policy {'better' if better else 'worse'} than {other}"
    if difference["high"] < 0:
        return f"policy {'worse' if better else 'better'} than {other}"
    return "no significant difference"


def paired(policy: Episodes, other: Episodes) -> dict[str, Any]:
    """Policy minus ``other``, paired by seed, per metric."""
    return {m: summarize(np.asarray(policy.metrics[m]) - np.asarray(other.metrics[m])).as_dict() for m in METRICS}


def evaluate(run_dir: Path | str, out: Path | str | None = None, seeds: int = HELD_OUT_SEEDS,
             first_seed: int = FIRST_HELD_OUT_SEED, tuning_seeds: int = TUNING_SEEDS,
             tuning_first_seed: int = FIRST_TUNING_SEED, sweep_points: int = SWEEP_POINTS, progress: bool = True,
             **deprecated: int) -> dict[str, Any]:
    """Evaluates the policy of ``run_dir`` (see the module documentation) and writes the report.

    Args:
        run_dir: A run folder written by ``lylatherm train`` (an unfinished one: its latest checkpoint).
        out: The report folder (None: ``run_dir/evaluation``).
        seeds: The held-out seeds, from ``first_seed`` on.
        first_seed: The first held-out seed.
        tuning_seeds: The seeds the baselines are tuned on, from ``tuning_first_seed`` on.
        tuning_first_seed: The first tuning seed.
        sweep_points: The constant ``kT`` values of the sweep, both ends of the range included.
        progress: Whether to show a progress bar.
        **deprecated: ``sweep_seeds`` and ``sweep_first_seed``, the earlier names of
            ``tuning_seeds`` and ``tuning_first_seed`` (with a ``DeprecationWarning``).

    Returns:
        The report, as written to ``evaluation.json``.

    Raises:
        OutOfRangeError: A count out of its range (named, with the range).
        FileNotFoundError: ``run_dir`` holds no run.
    """
    renamed = {"sweep_seeds": "tuning_seeds", "sweep_first_seed": "tuning_first_seed"}
    for old in deprecated:
        if old not in renamed:
            raise TypeError(f"evaluate() got an unexpected keyword argument {old!r}")
        warnings.warn(f"evaluate({old}=...) is deprecated: use {renamed[old]}", DeprecationWarning, stacklevel=2)
    tuning_seeds = deprecated.get("sweep_seeds", tuning_seeds)
    tuning_first_seed = deprecated.get("sweep_first_seed", tuning_first_seed)
    for name, value, low in (("seeds", seeds, 2), ("tuning_seeds", tuning_seeds, 1),
                             ("sweep_points", sweep_points, 2), ("first_seed", first_seed, 0),
                             ("tuning_first_seed", tuning_first_seed, 0)):
        as_count(name, value, low=low)
    run_dir = Path(run_dir)
    out = Path(out) if out is not None else run_dir / "evaluation"
    check_destination(out)
    apply_threads(plan_threads())
    model, normalize, meta = load(run_dir)
    env_kwargs = dict(meta["env_kwargs"])
    held_out = list(range(first_seed, first_seed + seeds))
    tuning = list(range(tuning_first_seed, tuning_first_seed + tuning_seeds))
    with tqdm(desc="evaluate", unit="step", disable=not progress) as bar:
        baselines = tuned_baselines(env_kwargs, tuning, sweep_points, bar)
        policy = Policy(f"policy ({meta['algo']})", model, normalize)
        results = [run_episodes(c, env_kwargs, held_out, bar=bar) for c in (policy, *baselines.controllers)]
    policy_episodes, constant, schedule, robust = results[0], results[1], results[2], results[3]
    against = {"best constant kT": paired(policy_episodes, constant),
               "best schedule": paired(policy_episodes, schedule),
               "best constant + robust modification": paired(policy_episodes, robust)}
    report: dict[str, Any] = {
        "run": str(run_dir), "algo": meta["algo"], "timesteps": meta["total_timesteps"],
        "task": meta.get("task", DEFAULT_TASK), "env_kwargs": env_kwargs,
        "held_out_seeds": held_out, "tuning_seeds": tuning,
        "episode_steps": steps_of(env_kwargs),
        "sweep": [{"k_t": c.k_t, "mean_return": r} for c, r in baselines.sweep.scores if isinstance(c, ConstantKT)],
        "schedules": [{"name": c.name, "mean_return": r} for c, r in baselines.schedules.scores],
        "robust_modifications": [{"name": c.name, "mean_return": r} for c, r in baselines.robust.scores],
        "controllers": {r.name: {**{m: summarize(r.metrics[m]).as_dict() for m in METRICS},
                                 "diverged": int(sum(r.diverged))} for r in results},
        "policy_minus": against,
        "verdicts": {other: {m: verdict(d[m], m, other) for m in METRICS} for other, d in against.items()},
    }
    report["verdict"] = report["verdicts"]["best constant kT"]["return"]
    report["reward"] = Task(**env_kwargs).reward.describe()
    report["settling_time"] = SETTLING_TIME
    with atomic_directory(out) as work:
        write(report, results, work)
    return report


def markdown(report: dict[str, Any]) -> str:
    """The evaluation as Markdown tables."""
    lines = [f"# Evaluation of {report['run']} ({report['algo']}, {report['timesteps']} steps, {report['task']})", "",
             f"{len(report['held_out_seeds'])} held-out seeds; mean [95% interval].", "",
             f"The reward is `{report.get('reward', '?')}`, a sum of interval RMS values, so the return follows "
             f"the steady state: `steady_rms_e` is the RMS of |e| over the intervals from "
             f"t = {report.get('settling_time', SETTLING_TIME):g} s on, while the episode's `rms_e` is dominated "
             "by the first tenth of a second.", "",
             "| controller | return | rms_e | steady rms_e | rms_f | off_rms | mean kT | cost | violations "
             "| diverged |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, entry in report["controllers"].items():
        lines.append(f"| {name} | " + " | ".join(format_summary(entry[m], ".4g") if m in entry else "-" for m in
                                                 ("return", "rms_e", "steady_rms_e", "rms_f", "off_rms", "mean_k_t",
                                                  "cost", "violations"))
                     + f" | {entry['diverged']} |")
    for other, diff in report["policy_minus"].items():
        lines += ["", f"Policy minus {other}, paired by seed:", "",
                  "| metric | difference | verdict |", "|---|---|---|"]
        for m in METRICS:
            lines.append(f"| {m} | {format_summary(diff[m], '.4g')} | {report['verdicts'][other][m]} |")
    lines += ["", "Constant-kT sweep on the tuning seeds (mean return): " + ", ".join(
        f"{s['k_t']:.4g}: {s['mean_return']:.4g}" for s in report["sweep"]) + "."]
    return "\n".join(lines) + "\n"


def write(report: dict[str, Any], results: list[Episodes], out: Path) -> None:
    """``evaluation.md``, ``evaluation.json``, ``episodes.csv``, ``evaluation.png`` and, from the
    run's ``monitor.csv``, ``learning_curve.png``.
    """
    (out / "evaluation.md").write_text(markdown(report))
    write_json(out / "evaluation.json", report)
    with (out / "episodes.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["controller", "seed", *METRICS, "diverged"])
        for r in results:
            for i, seed in enumerate(r.seeds):
                writer.writerow([r.name, seed, *(repr(r.metrics[m][i]) for m in METRICS), int(r.diverged[i])])
    figure(report, results, out / "evaluation.png")
    monitor = Path(report["run"]) / "monitor.csv"
    if monitor.exists():
        learning_curve(monitor, report, out / "learning_curve.png")


def running_quartiles(values: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 25th, 50th and 75th percentiles of every ``window`` consecutive values (each array has
    ``len(values) - window + 1`` entries).
    """
    windows = np.lib.stride_tricks.sliding_window_view(np.asarray(values, float), window)
    low, median, high = np.percentile(windows, [25, 50, 75], axis=1)
    return low, median, high


def learning_curve(monitor: Path, report: dict[str, Any], path: Path, window: int = 50) -> Path | None:
    """The training episodes' minus return, RMS tracking error (and cost, when any) against env steps
    (the running median over ``window`` episodes with its interquartile band: one diverged
    episode, at a cost of 100 and more, would make a running mean jump), from ``monitor.csv``,
    with the held-out means of the best constant kT and the best schedule as reference lines.
    None when the file has no episode.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    with monitor.open() as handle:
        handle.readline()  # the JSON header line
        rows = list(csv.DictReader(handle))
    if not rows:
        return None
    steps = np.cumsum([float(r["l"]) for r in rows])
    panels = [("r", "-return of the episode")]
    if "episode_rms_e" in rows[0]:
        panels.append(("episode_rms_e", "episode rms |e|"))
    if "episode_cost" in rows[0] and any(float(r["episode_cost"]) > 0 for r in rows):
        panels.append(("episode_cost", "episode cost (docs/constrained.md)"))
    figure = Figure(figsize=(9, 3.2 * len(panels)), dpi=110)
    axes = figure.subplots(len(panels), 1, squeeze=False)[:, 0]
    for ax, (key, label) in zip(axes, panels):
        values = np.array([float(r[key]) for r in rows]) * (-1.0 if key == "r" else 1.0)
        w = min(window, len(values))
        low, median, high = running_quartiles(values, w)
        ax.plot(steps, np.maximum(values, 1e-6), ".", ms=2, alpha=0.25, color="C0")
        ax.fill_between(steps[w - 1:], np.maximum(low, 1e-6), np.maximum(high, 1e-6), color="C0", alpha=0.2,
                        label="interquartile range")
        ax.plot(steps[w - 1:], np.maximum(median, 1e-6), color="C0", lw=1.5,
                label=f"training episodes (median of {w})")
        metric, sign = {"r": ("return", -1.0), "episode_rms_e": ("rms_e", 1.0)}.get(key, ("cost", 1.0))
        for i, (name, entry) in enumerate(list(report["controllers"].items())[1:3]):
            if metric in entry and entry[metric]["mean"] * sign > 0:
                ax.axhline(sign * entry[metric]["mean"], color=f"C{i + 1}", ls="--", lw=1,
                           label=f"{name} (held-out mean)")
        ax.set_ylabel(label)
        ax.set_yscale("log")
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("env steps")
    figure.suptitle(f"{report['task']}: {report['algo']} training, {int(steps[-1])} steps", fontsize=10)
    figure.tight_layout()
    figure.savefig(path)
    return path


def _band(ax: Any, t: list[float], rows: list[list[float]], label: str, log: bool) -> None:
    """The mean over seeds with a 95% band."""
    data = np.asarray(rows, float)
    mean = np.nanmean(data, axis=0)
    count = np.sum(np.isfinite(data), axis=0)
    half = 1.96 * np.nanstd(data, axis=0) / np.sqrt(np.maximum(count, 1))
    line = ax.plot(t[: len(mean)], mean, lw=1.2, label=label)[0]
    low = np.maximum(mean - half, 1e-12) if log else mean - half
    ax.fill_between(t[: len(mean)], low, mean + half, color=line.get_color(), alpha=0.2)


def figure(report: dict[str, Any], results: list[Episodes], path: Path) -> Path:
    """:func:`draw_figure`, written to ``path``."""
    draw_figure(report, results).savefig(path)
    return path


def draw_figure(report: dict[str, Any], results: list[Episodes]) -> Any:
    """The per-interval tracking error and kT of the policy, the best constant and the best
    schedule (mean and 95% band over the held-out seeds), and every controller's per-seed
    return (a matplotlib ``Figure``).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    figure = Figure(figsize=(11, 7), dpi=110)
    grid = figure.add_gridspec(2, 2, width_ratios=(1.6, 1.0))
    error_ax, k_t_ax = figure.add_subplot(grid[0, 0]), figure.add_subplot(grid[1, 0])
    returns_ax = figure.add_subplot(grid[:, 1])
    for r in results[:3]:
        _band(error_ax, r.trace_t, r.trace_e, r.name, log=True)
        _band(k_t_ax, r.trace_t, r.trace_k_t, r.name, log=False)
    error_ax.set_yscale("log")
    error_ax.set_ylabel("rms |e| per interval")
    k_t_ax.set_ylabel("applied kT")
    k_t_ax.set_xlabel("t (s)")
    k_t_ax.set_ylim(bottom=0.0)
    error_ax.legend(fontsize=7)
    for ax in (error_ax, k_t_ax):
        ax.grid(alpha=0.3)
    names = [r.name for r in results]
    # Minus the return on a log axis: every controller stays visible, the failing baselines
    # (returns near -100 from divergence) and the close ones (near -1) alike.
    for i, r in enumerate(results):
        cost = -np.asarray(r.metrics["return"], float)
        finite = np.maximum(cost[np.isfinite(cost)], 1e-6)
        jitter = np.linspace(-0.15, 0.15, len(finite)) if len(finite) > 1 else np.zeros(len(finite))
        returns_ax.plot(finite, i + jitter, ".", ms=4, alpha=0.7)
        if len(finite):
            returns_ax.plot([finite.mean()], [i], "k|", ms=14)
    # Matplotlib's log axis labels only the decades when the costs span several, and some
    # minor ticks too when they span less than one (costs of 20 to 40 would otherwise show
    # no number at all).
    returns_ax.set_xscale("log")
    returns_ax.set_yticks(range(len(names)), [n if len(n) < 38 else n[:36] + "..." for n in names], fontsize=7)
    returns_ax.invert_yaxis()
    returns_ax.set_xlabel("-return per held-out seed\n(log scale; | marks the mean)")
    returns_ax.grid(alpha=0.3, which="both")
    figure.suptitle(f"{report['task']}: {report['algo']}, {report['timesteps']} steps, "
                    f"{len(report['held_out_seeds'])} held-out seeds", fontsize=10)
    figure.tight_layout()
    return figure

