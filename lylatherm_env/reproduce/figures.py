"""The report's PNG figures."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lylatherm_env.rollout import SimulationResult


def _figure(rows: int, cols: int, size: tuple[float, float]):  # type: ignore[no-untyped-def]
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    figure = Figure(figsize=size, dpi=110)
    return figure, figure.subplots(rows, cols, squeeze=False)


def trajectories(results: dict[str, SimulationResult], path: Path, title: str) -> Path:
    """``|e|``, ``|f - Phi|``, ``T`` and ``|theta|`` against time, one line per case."""
    figure, axes = _figure(2, 2, (10, 7))
    panels = (
        ("|e|", lambda tr: np.linalg.norm(tr.e, axis=1), "log"),
        ("|f - Phi|", lambda tr: tr.f_error, "log"),
        ("temperature T (symlog)", lambda tr: tr.T, "symlog"),
        ("|theta|", lambda tr: tr.theta_norm, "linear"),
    )
    for ax, (label, value, scale) in zip(axes.ravel(), panels):
        for case, result in results.items():
            tr = result.trajectories
            assert tr is not None
            ax.plot(tr.t, value(tr), lw=1.0, label=case)
        if scale == "symlog":
            ax.set_yscale("symlog", linthresh=1e-3)
        elif scale == "log":
            ax.set_yscale("log")
        ax.set_ylabel(label)
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
    axes[0, 0].legend()
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path)
    return path


def distributions(values: dict[str, dict[str, list[float]]], path: Path, title: str) -> Path:
    """Across-seed distribution of each metric per case: box plots with the seeds overlaid.

    ``values[metric][case]`` is the list over seeds (NaN for diverged runs, left out).
    """
    metrics = list(values)
    figure, axes = _figure(1, len(metrics), (3.2 * len(metrics), 3.6))
    for ax, metric in zip(axes.ravel(), metrics):
        cases = list(values[metric])
        data = [np.asarray(values[metric][c], float) for c in cases]
        data = [d[np.isfinite(d)] for d in data]
        ax.boxplot(data, tick_labels=cases, showmeans=True)
        for i, d in enumerate(data, start=1):
            jitter = np.linspace(-0.12, 0.12, len(d)) if len(d) > 1 else np.zeros(len(d))
            ax.plot(i + jitter, d, ".", ms=4, alpha=0.6, color="k")
        ax.set_title(metric)
        ax.grid(alpha=0.3)
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path)
    return path


def ablations(ablation: dict[str, dict[str, Any]], path: Path, title: str) -> Path:
    """The ablation variants' means and intervals.

    The ablation variants' mean and 95% interval per case, one panel per metric and preset:
    ``ablation[preset]["variants"][variant][case][metric]`` (summaries).
    """
    presets = list(ablation)
    metrics = ("rms_e", "off_rms")
    figure, axes = _figure(len(presets), len(metrics), (5.2 * len(metrics), 3.2 * len(presets)))
    for row, preset in enumerate(presets):
        variants = ablation[preset]["variants"]
        names = list(variants)
        for col, metric in enumerate(metrics):
            ax = axes[row, col]
            cases = [c for c in variants[names[-1]]]
            for j, name in enumerate(names):
                for i, case in enumerate(cases):
                    entry = variants[name].get(case) or variants[name].get("S1")
                    summary = entry[metric]
                    x = i + (j - (len(names) - 1) / 2) * 0.18
                    if summary["n"] >= 2:
                        ax.errorbar(x, summary["mean"], yerr=[[summary["mean"] - summary["low"]],
                                                              [summary["high"] - summary["mean"]]],
                                    fmt="o", ms=4, capsize=3, color=f"C{j}", label=name if i == 0 else None)
            ax.set_xticks(range(len(cases)), cases)
            ax.set_ylabel(metric)
            ax.set_title(f"{preset} preset", fontsize=9)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path)
    return path
