"""Summaries of a metric over independent seeds: mean and a 95% Student-t interval."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

#: Coverage of every interval in the report.
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Summary:
    """Mean of ``n`` finite values with its 95% interval ``[low, high]`` (NaN when n < 2)."""

    mean: float
    low: float
    high: float
    n: int

    def as_dict(self) -> dict[str, float | int]:
        """JSON-ready fields."""
        return {"mean": self.mean, "low": self.low, "high": self.high, "n": self.n}


def format_summary(summary: Mapping[str, Any], number: str = ".4f", empty: str = "n/a",
                   percent: bool = False) -> str:
    """``mean [low, high]`` of a summary.

    ``mean [low, high]`` of a :meth:`Summary.as_dict`, each number formatted by ``number``
    (``mean`` alone when n < 2, ``empty`` when n = 0; ``percent`` scales by 100 and adds %).

    Args:
        summary: A :meth:`Summary.as_dict`.
        number: The format of each number.
        empty: The text for no value.
        percent: Scale by 100 and add ``%``.

    Returns:
        The text.
    """
    scale, unit = (100.0, "%") if percent else (1.0, "")
    n = summary["n"]
    if n == 0:
        return empty
    mean = summary["mean"] * scale
    if n < 2:
        return f"{mean:{number}}{unit}"
    low, high = summary["low"] * scale, summary["high"] * scale
    return f"{mean:{number}}{unit} [{low:{number}}, {high:{number}}]"


def summarize(values: list[float] | np.ndarray) -> Summary:
    """Mean and 95% t-interval of the finite entries of ``values``.

    Args:
        values: The values, one per seed (NaN and infinities are left out).

    Returns:
        The summary: mean, interval and the number of finite values.
    """
    data = np.asarray(values, dtype=float)
    data = data[np.isfinite(data)]
    n = int(data.size)
    if n == 0:
        return Summary(math.nan, math.nan, math.nan, 0)
    mean = float(data.mean())
    if n < 2:
        return Summary(mean, math.nan, math.nan, n)
    half = float(stats.t.ppf(0.5 + CONFIDENCE / 2, n - 1) * data.std(ddof=1) / math.sqrt(n))
    return Summary(mean, mean - half, mean + half, n)


def paired_improvement(baseline: list[float], treatment: list[float]) -> Summary:
    """Relative improvement ``(baseline - treatment) / baseline`` per seed, summarised.

    Seeds where either run is missing (NaN: diverged) are dropped from both.

    Args:
        baseline: The baseline's values, one per seed.
        treatment: The treatment's values, on the same seeds.

    Returns:
        The summary of the per-seed relative improvements.
    """
    b = np.asarray(baseline, dtype=float)
    t = np.asarray(treatment, dtype=float)
    keep = np.isfinite(b) & np.isfinite(t) & (b != 0)
    return summarize((b[keep] - t[keep]) / b[keep])
