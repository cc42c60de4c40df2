"""The report of ``lylatherm verdict``.

The report of ``lylatherm verdict`` (:mod:`lylatherm_env.learning.verdict`): the verdict as
Markdown, and its figures (the IQM scores, probabilities of improvement and performance
profiles; the learning curves; the ``kT`` each run applies), written into one folder.
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from lylatherm_env.learning.curves import BINS
from lylatherm_env.learning.curves import draw as draw_curve
from lylatherm_env.learning.instance_scoring import figure as instances_figure
from lylatherm_env.learning.instance_scoring import markdown as instance_markdown
from lylatherm_env.learning.verdict_runs import NOISE_METRICS, mean_trace
from lylatherm_env.outputs import atomic_directory, check_destination, write_json
from lylatherm_env.statistics import format_summary


def _interval(entry: dict[str, float], number: str = ".3g") -> str:
    return f"{entry['mean']:{number}} [{entry['low']:{number}}, {entry['high']:{number}}]"


def _row(algo: str) -> str:
    """A row's name: ``PPO``, or ``PPO (gain)`` for the runs trained on the gain."""
    return algo.removesuffix("-gain").upper() + (" (gain)" if algo.endswith("-gain") else "")


def markdown(report: dict[str, Any]) -> str:
    """The verdict as Markdown."""
    lines = ["# RL verdict", "",
             f"{len(report['held_out_seeds'])} held-out seeds, baselines tuned on {len(report['tuning_seeds'])} "
             "tuning seeds. Score: 0 = the best constant kT, 1 = the strongest non-learned baseline (the one of "
             "the highest mean return on the tuning seeds, the open-loop schedules included; raw return "
             "difference where it does not beat the constant on the held-out seeds). IQM and mean over training "
             f"runs with stratified bootstrap 95% intervals ({report['reps']} resamples, rliable); P(improvement) of "
             "each run's mean return over the baseline's. (gain): trained with the weight noise off, kT as "
             "the Ito compensation gain alone. Flattened: the training return of the budget's last fifth "
             "minus the fifth before, in score units, over runs.", "",
             "| task | algorithm | runs | env steps | IQM score | mean score | P(> best constant) | "
             "P(> strongest baseline) | policy - best constant | policy - strongest baseline | flattened? |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for task, entry in report["tasks"].items():
        for algo, a in entry["algorithms"].items():
            unit = "" if entry["normalised"] else " (raw)"
            curve = a["learning_curve"]
            change = curve.get("last_fifth_minus_previous_score", curve["last_fifth_minus_previous"])
            lines.append(
                f"| {task} | {_row(algo)} | {len(a['runs'])} | {'/'.join(map(str, a['timesteps']))} | "
                f"{_interval(a['iqm'])}{unit} | {_interval(a['mean'])}{unit} | "
                f"{_interval(a['probability_of_improvement']['best constant'], '.2f')} | "
                f"{_interval(a['probability_of_improvement']['best baseline'], '.2f')} | "
                f"{format_summary(a['paired_difference']['best constant'], '.3g')} | "
                f"{format_summary(a['paired_difference']['best baseline'], '.3g')} | "
                f"{curve['says']}: {format_summary(change, '.2g')}{unit} |")
    lines += ["", "The strongest baseline of each task (chosen on the tuning seeds): "
              + "; ".join(f"{task}: {entry['best_baseline']}" for task, entry in report["tasks"].items()) + ".", ""]
    lines += _instance_lines(report)
    lines += _open_loop_lines(report)
    lines += _feedback_lines(report)
    lines += ["", "Temperature against gain, replayed: the policy minus its own kT trajectory replayed with the "
              "weight noise off, paired by held-out seed, averaged over runs (mean [95% interval]):", "",
              "| task | algorithm | return | rms_e | steady rms_e | off_rms | the weight noise |",
              "|---|---|---|---|---|---|---|"]
    for task, entry in report["tasks"].items():
        for algo, a in entry["algorithms"].items():
            noise = a["noise_minus_no_noise"]
            if noise is None:
                continue
            cells = " | ".join(format_summary(noise[m], ".3g") for m in NOISE_METRICS)
            lines.append(f"| {task} | {_row(algo)} | {cells} | {noise_says(noise)} |")
    trained = [(task, algo, c) for task, entry in report["tasks"].items()
               for algo, c in entry.get("temperature_against_gain", {}).items()]
    if trained:
        lines += ["", "Temperature against gain, trained: the runs trained on the temperature against those trained "
                  "on the gain (weight noise off), held-out mean return, stratified bootstrap 95% intervals over "
                  "both sets of runs (rliable):", "",
                  "| task | algorithm | runs (temperature / gain) | return difference | score difference | "
                  "P(temperature run > gain run) | verdict | the schedules alone (noise off) | verdict |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for task, algo, c in trained:
            unit = "" if report["tasks"][task]["normalised"] else " (raw)"
            schedules = (f"{_interval(c['schedule_difference'])} | {c['schedule_says']}" if "schedule_difference" in c
                         else "- | -")
            lines.append(f"| {task} | {_row(algo)} | {c['runs'][0]} / {c['runs'][1]} | "
                         f"{_interval(c['return_difference'])} | {_interval(c['score_difference'])}{unit} | "
                         f"{_interval(c['probability_of_improvement'], '.2f')} | {c['says']} | {schedules} |")
        lines += ["", "The schedules alone: the temperature's runs with their own kT trajectories replayed without "
                  "the weight noise, against the gain's runs (both on the deterministic loop; return difference, "
                  "bootstrap over both sets of runs). The return difference is the schedules' plus the noise's "
                  "cost at evaluation (the replayed table)."]
    lines += ["", "The kT each row applies (each run's mean over the episode and the held-out seeds; mean over "
              "runs [lowest run, highest run]; each baseline's in parentheses; `k_t.png` has the trajectories):", ""]
    for task, entry in report["tasks"].items():
        applied = [f"{_row(algo)} {np.mean(a['run_mean_k_t']):.3g} [{min(a['run_mean_k_t']):.3g}, "
                   f"{max(a['run_mean_k_t']):.3g}]" for algo, a in entry["algorithms"].items() if "run_mean_k_t" in a]
        baselines = [f"{name} ({np.nanmean(trace):.3g})" for name, trace in entry.get("baseline_k_t", {}).items()]
        lines.append(f"- {task}: " + "; ".join(applied + baselines))
    lines += ["", "Each row's runs were trained with:", ""]
    for task, entry in report["tasks"].items():
        for algo, a in entry["algorithms"].items():
            lines.append(f"- {task} {_row(algo)}: " + "; ".join(f"`{c}`" for c in a.get("commands", [])))
    lines += _baseline_lines(report)
    return "\n".join(lines) + "\n"


def _instance_lines(report: dict[str, Any]) -> list[str]:
    """Per instance, where the verdict ran across instances (``--instances``): each row's table."""
    lines: list[str] = []
    for task, entry in report["tasks"].items():
        for algo, a in entry["algorithms"].items():
            if "per_instance" not in a:
                continue
            keys = [r["key"] for r in entry["baselines"]["rows"]]
            lines += [f"{task} {_row(algo)}, policy minus each baseline (held-out return, paired by seed, runs "
                      f"averaged; the strongest: {entry['baselines']['strongest_key']}). "
                      + "\n".join(instance_markdown(a["per_instance"], keys, entry["instances"]["says"])), ""]
    return lines


#: The open-loop baselines' keys and their columns.
OPEN_LOOP = (("two_level", "two-level step"), ("cma", "CMA-ES schedule"), ("decay", "refined decay"))


def _difference(entry: dict[str, Any], row: dict[str, Any], key: str) -> str:
    """A row's paired difference against the baseline ``key`` of its task (``-``: not in the table)."""
    names = {b["key"]: b["name"] for b in entry.get("baselines", {}).get("rows", [])}
    if key not in names:
        return "-"
    if names[key] == entry["best_baseline"]:
        return format_summary(row["paired_difference"]["best baseline"], ".3g") + " (the strongest)"
    if names[key] == entry["best_constant"]:
        return format_summary(row["paired_difference"]["best constant"], ".3g")
    return format_summary(row.get("paired_against", {}).get(names[key], {"n": 0}), ".3g")


def _open_loop_lines(report: dict[str, Any]) -> list[str]:
    """Each row against each open-loop schedule, paired by held-out seed, averaged over its runs."""
    lines = ["Policy minus the open-loop schedules (issue 50), held-out return, paired by seed, averaged over "
             "the row's runs (mean [95% interval]):", "",
             "| task | algorithm | " + " | ".join(f"policy - {name}" for _, name in OPEN_LOOP) + " |",
             "|---|---|" + "---|" * len(OPEN_LOOP)]
    for task, entry in report["tasks"].items():
        for algo, a in entry["algorithms"].items():
            lines.append(f"| {task} | {_row(algo)} | " + " | ".join(_difference(entry, a, k) for k, _ in OPEN_LOOP)
                         + " |")
    return [*lines, ""]


def _feedback_lines(report: dict[str, Any]) -> list[str]:
    """Does feedback matter? Each row's policy minus its own mean kT(t) replayed open-loop."""
    lines = ["Does feedback matter? Each run's policy minus its own mean kT(t) (over the held-out seeds) played "
             "back open-loop on the same seeds, paired by seed, averaged over the row's runs; runs: how many beat "
             "their replay / lose to it / tie (each run's own 95% interval):", "",
             "| task | algorithm | policy - its own mean kT(t), open-loop | says | runs better / worse / tie |",
             "|---|---|---|---|---|"]
    for task, entry in report["tasks"].items():
        for algo, a in entry["algorithms"].items():
            f = a.get("feedback")
            if f is None:
                continue
            lines.append(f"| {task} | {_row(algo)} | {format_summary(f['policy_minus_open_loop'], '.3g')} | "
                         f"{f['says']} | {f['runs_better']} / {f['runs_worse']} / {f['runs_tied']} |")
    return [*lines, ""]


def _baseline_lines(report: dict[str, Any]) -> list[str]:
    """Every task's baseline table: tuning mean, held-out return, search budget, where from, command."""
    lines = ["", "Baselines per task: the mean return on the tuning seeds (where each was chosen; the strongest is "
             "the highest), the held-out return (mean [95% interval]), the search budget and the command that "
             "reproduces the tuning:", ""]
    for task, entry in report["tasks"].items():
        if "baselines" not in entry:
            returns = ", ".join(f"{name}: {format_summary(r, '.4g')}" for name, r in entry["baseline_returns"].items())
            lines.append(f"- {task}: {returns}; the best baseline is {entry['best_baseline']}.")
            continue
        lines += [f"{task}:", "", "| baseline | chosen | tuning mean | held-out return | search budget | from | "
                  "command |", "|---|---|---|---|---|---|---|"]
        for b in entry["baselines"]["rows"]:
            mark = " (strongest)" if b["name"] == entry["best_baseline"] else ""
            lines.append(f"| {b['family']}{mark} | {b['name']} | {b['tuning_mean']:.4f} | "
                         f"{format_summary(b['held_out_return'], '.4f')} | {b['search_budget']} | {b['source']} | "
                         f"`{b['command']}` |")
        lines.append("")
    return lines


def noise_says(noise: dict[str, dict[str, float]]) -> str:
    """Whether the weight noise helps, hurts or does nothing, from the paired return interval."""
    r = noise["return"]
    if not (r.get("n", 0) >= 2 and np.isfinite(r["low"])):
        return "-"
    return "helps" if r["low"] > 0 else "hurts" if r["high"] < 0 else "no significant effect"


def figure(report: dict[str, Any], path: Path) -> Path:
    """IQM scores with intervals, probabilities of improvement, and the performance profiles."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    rows = [(task, algo, a) for task, entry in report["tasks"].items() for algo, a in entry["algorithms"].items()]
    fig = Figure(figsize=(14, 0.45 * len(rows) + 2.4), dpi=110)
    axes = fig.subplots(1, 3)
    tasks = list(report["tasks"])
    styles = {task: dict(zip(entry["algorithms"], ("-", "--", "-.", ":") * 4))
              for task, entry in report["tasks"].items()}
    labels = [f"{task.removeprefix('LyLATherm-')} {_row(algo)}"
              + ("" if report["tasks"][task]["normalised"] else " (raw)") for task, algo, _ in rows]
    for i, (_, _, a) in enumerate(rows):
        iqm = a["iqm"]
        axes[0].errorbar(iqm["mean"], i, xerr=[[iqm["mean"] - iqm["low"]], [iqm["high"] - iqm["mean"]]],
                         fmt="o", color="C0", capsize=3)
        axes[0].plot(a["run_scores"], [i] * len(a["run_scores"]), ".", color="C0", alpha=0.4)
        for j, label in enumerate(("best constant", "best baseline")):
            p = a["probability_of_improvement"][label]
            axes[1].errorbar(p["mean"], i + 0.15 * (2 * j - 1), fmt="o", color=f"C{j + 1}", capsize=3,
                             xerr=[[p["mean"] - p["low"]], [p["high"] - p["mean"]]],
                             label=label.replace("best baseline", "strongest baseline") if i == 0 else None)
        # The profiles: one colour per task and one line style per row of a task (its first
        # algorithm solid, that algorithm on the gain dashed, the next dash-dot and dotted), so
        # that a dozen rows stay apart.
        profile, colour, style = a["profile"], f"C{tasks.index(rows[i][0]) % 10}", styles[rows[i][0]][rows[i][1]]
        axes[2].step(profile["tau"], profile["fraction"], where="post", color=colour, ls=style, label=labels[i])
        if "low" in profile:
            axes[2].fill_between(profile["tau"], profile["low"], profile["high"], step="post", color=colour,
                                 alpha=0.12, lw=0)
    for ax, x, title in ((axes[0], 0.0, "IQM normalised score (dots: runs; 0 best constant, 1 strongest baseline)"),
                         (axes[1], 0.5, "P(run's return > baseline's)")):
        ax.axvline(x, color="k", lw=0.8)
        if ax is axes[0]:
            ax.axvline(1.0, color="k", lw=0.8, ls=":")
        ax.set_yticks(range(len(rows)), labels, fontsize=8)
        ax.invert_yaxis()
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    axes[1].set_xlim(-0.05, 1.05)
    axes[1].legend(fontsize=7)
    axes[2].set_title("performance profile: runs with score > tau (95% band)", fontsize=8)
    axes[2].set_xlabel("tau (normalised score)")
    axes[2].grid(alpha=0.3)
    axes[2].legend(fontsize=6, loc="lower left")  # below the profiles, which are 1 left of the lowest score
    fig.tight_layout()
    fig.savefig(path)
    return path


def curves_figure(report: dict[str, Any], path: Path) -> Path:
    """The learning curves across runs, one panel per task.

    The learning curves across runs, one panel per task, with the held-out returns of the best
    constant kT and the best baseline as lines (the training returns are the exploring policy's).
    """
    tasks = list(report["tasks"].items())
    fig, axes = _task_panels(len(tasks), 3.6)
    for ax, (task, entry) in zip(axes, tasks):
        shown = []  # what the y axis holds: the curves after the budget's first tenth, and the lines
        for i, (algo, a) in enumerate(entry["algorithms"].items()):
            draw_curve(ax, a["learning_curve"], f"{_row(algo)}, {len(a['runs'])} runs", f"C{i}")
            shown += [np.asarray(a["learning_curve"][k], float)[BINS // 10:] for k in ("low", "mean", "high")]
        for name, style in ((entry["best_constant"], "--"), (entry["best_baseline"], ":")):
            ax.axhline(entry["baseline_returns"][name]["mean"], color="k", lw=0.9, ls=style,
                       label=f"{name if len(name) <= 48 else name[:45] + '...'} (held-out)")
            shown.append(np.array([entry["baseline_returns"][name]["mean"]]))
        values = np.concatenate(shown)
        low, high = np.nanmin(values), np.nanmax(values)
        ax.set_ylim(low - 0.15 * (high - low + 1e-12), high + 0.15 * (high - low + 1e-12))
        _label_panel(ax, task, "env steps")
    title = ("training return: the mean over runs with its 95% band, thin lines the runs (the y axis from the "
             "budget's first tenth on); black lines: the baselines' held-out returns")
    return _save_panels(fig, axes, len(tasks), title, path)


def _task_panels(count: int, height: float) -> tuple[Any, np.ndarray]:
    """A figure of one panel per task, two a row, and its axes (flat)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    columns, rows = min(count, 2), (count + 1) // 2
    fig = Figure(figsize=(6.5 * columns, height * rows), dpi=110)
    return fig, np.atleast_1d(fig.subplots(rows, columns, squeeze=False)).ravel()


def _label_panel(ax: Any, task: str, xlabel: str) -> None:
    """A task's panel: its title, x label, grid and legend."""
    ax.set_title(task, fontsize=9)
    ax.set_xlabel(xlabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6)


def _save_panels(fig: Any, axes: np.ndarray, count: int, title: str, path: Path) -> Path:
    """Saves the task panels' figure.

    :func:`_task_panels`' figure with its unused panels hidden and ``title`` wrapped to its
    width, saved to ``path``.
    """
    for ax in axes[count:]:
        ax.set_visible(False)
    fig.suptitle(textwrap.fill(title, 100 * min(count, 2)), fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    return path


def k_t_figure(report: dict[str, Any], path: Path) -> Path:
    """What the runs learned to do: the kT each run applies.

    What the runs learned to do: per task, the kT each run applies interval by interval (its
    mean over the held-out seeds; thin lines the runs, one colour per row, thick their mean), with
    the best constant kT and the best baseline's kT (its mean over the same seeds) in black.
    """
    tasks = list(report["tasks"].items())
    fig, axes = _task_panels(len(tasks), 3.4)
    for ax, (task, entry) in zip(axes, tasks):
        t = np.asarray(entry["k_t_time"], float)
        for i, (algo, a) in enumerate(entry["algorithms"].items()):
            traces = np.asarray(a["k_t"], float)
            for trace in traces:
                ax.plot(t, trace, color=f"C{i}", lw=0.6, alpha=0.45)
            ax.plot(t, mean_trace(traces.tolist()), color=f"C{i}", lw=1.8, label=f"{_row(algo)}, {len(traces)} runs")
        for (name, trace), style in zip(entry["baseline_k_t"].items(), ("--", ":")):
            ax.plot(t, trace, color="k", lw=1.0, ls=style, label=name if len(name) <= 48 else name[:45] + "...")
        _label_panel(ax, task, "time in the episode (s)")
        ax.set_ylabel("applied kT")
    title = ("the kT each run applies, interval by interval, as its mean over the held-out seeds (thin lines: the "
             "runs; thick: their mean); black: the best constant kT (dashed) and the strongest baseline (dotted)")
    return _save_panels(fig, axes, len(tasks), title, path)


def write(report: dict[str, Any], out: Path) -> None:
    """Writes the verdict's files.

    ``verdict.md``, ``verdict.json``, ``verdict.png``, ``learning_curves.png`` and ``k_t.png``
    (and ``instances.png``, across instances) in ``out``, renamed into place.
    """
    check_destination(out)
    with atomic_directory(out) as work:
        (work / "verdict.md").write_text(markdown(report))
        write_json(work / "verdict.json", report)
        figure(report, work / "verdict.png")
        curves_figure(report, work / "learning_curves.png")
        k_t_figure(report, work / "k_t.png")
        if any(e.get("instances") for e in report["tasks"].values()):
            instances_figure(report, work / "instances.png")


__all__ = ["curves_figure", "figure", "k_t_figure", "markdown", "noise_says", "write"]
