"""Learning curves across training seeds, and whether they have flattened.

Learning curves across training seeds, and whether they have flattened by the end of the
budget: a verdict is only worth its budget if more training would not change it.

Each run's training episodes (its ``monitor.csv``: one row per episode, with the return ``r``
and the length ``l`` in env steps) are binned by the env step at which they ended, in
:data:`BINS` equal spans of the budget, and averaged per bin. The curve of a task and algorithm
is the mean of the runs' bins with a 95% t-interval over runs.

**Flattened?** Per run, the mean training return of the budget's last fifth minus that of the
fifth before it, summarised over runs (mean and 95% t-interval, and in normalised score units
when the verdict has a scale): "still improving" when the interval lies above 0, "falling" when
below, "flat" when it holds 0. Training returns are those of the stochastic (exploring) policy,
so they sit below the deterministic policy's held-out returns.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from lylatherm_env.statistics import summarize

#: Spans of the budget a learning curve is binned into.
BINS = 20

#: The spans compared by the flatness check: the last fifth against the fifth before it.
FIFTH = BINS // 5


def read_monitor(run: Path) -> tuple[np.ndarray, np.ndarray]:
    """Each training episode's last env step and return.

    The env step at which each training episode of ``run`` ended, and its return (empty
    arrays when the run has no ``monitor.csv`` or no episode in it).
    """
    path = run / "monitor.csv"
    if not path.exists():
        return np.zeros(0), np.zeros(0)
    with path.open() as handle:
        handle.readline()  # the JSON header line
        rows = [r for r in csv.DictReader(handle) if r.get("r") and r.get("l")]
    lengths = np.array([float(r["l"]) for r in rows])
    return np.cumsum(lengths), np.array([float(r["r"]) for r in rows])


def binned(steps: np.ndarray, returns: np.ndarray, budget: float, bins: int = BINS) -> np.ndarray:
    """The mean return of the episodes ending in each span of the budget.

    The mean return of the episodes ending in each of ``bins`` equal spans of ``[0, budget]``
    (NaN for a span without an episode, as in a run whose monitor misses a stretch).
    """
    edges = np.linspace(0.0, budget, bins + 1)
    which = np.clip(np.searchsorted(edges, steps, side="left") - 1, 0, bins - 1)
    sums = np.bincount(which, weights=returns, minlength=bins)
    counts = np.bincount(which, minlength=bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def flatness_says(change: dict[str, float]) -> str:
    """"still improving", "falling" or "flat", from the interval of the last fifth's change."""
    if not (change.get("n", 0) >= 2 and np.isfinite(change["low"])):
        return "-"
    return "still improving" if change["low"] > 0 else "falling" if change["high"] < 0 else "flat"


def learning_curves(runs: list[Path], budget: float, scale: float | None = None, bins: int = BINS) -> dict[str, Any]:
    """The runs' binned training returns, with a band and the flatness check.

    The runs' binned training returns, their mean with a 95% band over runs, and the
    flatness check (see the module); ``scale`` (the verdict's score scale) also gives the change
    in normalised score units.
    """
    per_run = np.array([binned(*read_monitor(run), budget, bins) for run in runs]).reshape(len(runs), bins)
    columns = [summarize(per_run[:, b]) for b in range(bins)]
    change = per_run[:, -FIFTH:].mean(axis=1) - per_run[:, -2 * FIFTH:-FIFTH].mean(axis=1)  # NaN: a gap
    summary = summarize(change).as_dict()
    curve: dict[str, Any] = {
        "steps": ((np.arange(bins) + 0.5) * budget / bins).tolist(), "runs": per_run.tolist(),
        "mean": [c.mean for c in columns], "low": [c.low for c in columns], "high": [c.high for c in columns],
        "last_fifth_minus_previous": summary, "complete_runs": int(np.isfinite(change).sum()),
        "says": flatness_says(summary)}
    if scale:
        curve["last_fifth_minus_previous_score"] = summarize(change / scale).as_dict()
    return curve


def draw(ax: Any, curve: dict[str, Any], label: str, color: str) -> None:
    """One learning curve: the runs thin, their mean with its band."""
    steps = np.asarray(curve["steps"])
    for run in curve["runs"]:
        ax.plot(steps, run, color=color, lw=0.6, alpha=0.35)
    mean, low, high = (np.asarray(curve[k], float) for k in ("mean", "low", "high"))
    ax.plot(steps, mean, color=color, lw=1.6, label=f"{label} ({curve['says']} at the end)")
    ax.fill_between(steps, low, high, color=color, alpha=0.2, lw=0)


__all__ = ["BINS", "binned", "draw", "flatness_says", "learning_curves", "read_monitor"]
