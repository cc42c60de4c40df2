"""The report of ``lylatherm evaluate``.

The report of ``lylatherm evaluate`` (:mod:`lylatherm_env.learning.evaluation`): Markdown
tables, the episodes as CSV, the learning curve and the figure.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from lylatherm_env.learning.episodes import METRICS, SETTLING_TIME, Episodes
from lylatherm_env.learning.instance_scoring import markdown as instance_markdown
from lylatherm_env.outputs import write_json
from lylatherm_env.statistics import format_summary


def markdown(report: dict[str, Any]) -> str:
    """The evaluation as Markdown tables."""
    lines = [f"# Evaluation of {report['run']} ({report['algo']}, {report['timesteps']} steps, {report['task']})", "",
             f"{len(report['held_out_seeds'])} held-out seeds"
             + ("" if not report.get("instances") else f" x {len(report['per_instance'])} instances")
             + "; mean [95% interval].", "",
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
    if report.get("per_instance"):
        keys = [r["key"] for r in report["baselines"]["rows"]]
        lines += ["", *instance_markdown(report["per_instance"], keys, report["instances"]["says"])]
    lines += _feedback_lines(report)
    lines += _baseline_lines(report)
    lines += ["", "Constant-kT sweep on the tuning seeds (mean return): " + ", ".join(
        f"{s['k_t']:.4g}: {s['mean_return']:.4g}" for s in report["sweep"]) + "."]
    return "\n".join(lines) + "\n"


def _feedback_lines(report: dict[str, Any]) -> list[str]:
    """Does feedback matter, and temperature against gain: the policy against its two replays."""
    lines = []
    if "feedback" in report:
        f = report["feedback"]
        lines += ["", "Does feedback matter? The policy minus its own mean kT(t) (over the held-out seeds) played back "
                  "open-loop on the same seeds, paired by seed: return "
                  f"{format_summary(f['policy_minus_open_loop'], '.4g')} ({f['says']}; the replay returns "
                  f"{format_summary(f['open_loop'], '.4g')})."]
    noise = report.get("noise_minus_no_noise")
    if noise:
        lines += ["", "Temperature against gain, replayed: the policy minus its own actions replayed with the weight "
                  "noise off (the same kT, so the same Ito compensation gain), paired by seed: "
                  + ", ".join(f"{m} {format_summary(noise[m], '.4g')}" for m in noise) + "."]
    return lines


def _baseline_lines(report: dict[str, Any]) -> list[str]:
    """The baselines: tuning mean, search budget, where each came from, the command that reproduces it."""
    if "baselines" not in report:
        return []
    lines = ["", f"Baselines: the mean return on the tuning seeds (where each was chosen), the search budget and the "
             f"command that reproduces the tuning. The strongest (the highest tuning mean): "
             f"{report['baselines']['strongest']}.", "",
             "| baseline | chosen | tuning mean | search budget | from | command |", "|---|---|---|---|---|---|"]
    for b in report["baselines"]["rows"]:
        lines.append(f"| {b['family']} | {b['name']} | {b['tuning_mean']:.4g} | {b['search_budget']} | {b['source']} | "
                     f"`{b['command']}` |")
    return lines


def write(report: dict[str, Any], results: list[Episodes], out: Path) -> None:
    """Writes the evaluation's files.

    ``evaluation.md``, ``evaluation.json``, ``episodes.csv``, ``evaluation.png`` and, from the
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
    """Running quartiles over a window.

    The 25th, 50th and 75th percentiles of every ``window`` consecutive values (each array has
    ``len(values) - window + 1`` entries).
    """
    windows = np.lib.stride_tricks.sliding_window_view(np.asarray(values, float), window)
    low, median, high = np.percentile(windows, [25, 50, 75], axis=1)
    return low, median, high


def learning_curve(monitor: Path, report: dict[str, Any], path: Path, window: int = 50) -> Path | None:
    """The learning curve of a run, from its ``monitor.csv``.

    The training episodes' minus return, RMS tracking error (and cost, when any) against env steps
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
    """The per-interval error and kT of the policy and the best baselines.

    The per-interval tracking error and kT of the policy, the best constant and the best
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

