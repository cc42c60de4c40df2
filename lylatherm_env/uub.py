"""UUB-p, measured: P(sup |e| <= l) after t0, per task, over a ``kT`` grid.

UUB-p, measured (``docs/model.md``, section 8.5): per task and over a ``kT`` grid, the
probability that the error stays inside a bound ``l`` after a time ``t0``,

    P( sup_{t0 <= s <= T} |e(s)| <= l ),

from independent runs with Clopper-Pearson 95% intervals, beside the certificate's bound where
it is computable (section 8.4), and the same for the approximation error ``|f - Phi|``.

    lylatherm uub [--task ID ...] [--runs 200] [--points 5] [--t0 1] [--t-f 3] [--out DIR]

The supremum is over every inner step (the engine's ``max_e_norm`` of the interval ``[t0, T]``),
not a sampled trace. A run that diverges counts as leaving every bound. The levels ``l`` are the
quartiles of the supremum pooled over the task's ``kT`` grid (a diverged run counting as an
infinite supremum), so they are the same for every ``kT``; the table reports the probability at
each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats
from tqdm import tqdm

from lylatherm_env import _core
from lylatherm_env._validation import as_count, as_real
from lylatherm_env.limits import available_cores
from lylatherm_env.outputs import atomic_directory, write_json
from lylatherm_env.tasks import Task
from lylatherm_env.tasks.actions import constant_grid
from lylatherm_env.tasks.registry import TASKS, task_kwargs

#: The tasks of the default study: the paper's (nominal), sensor noise (does P fall with kT?),
#: and the disturbed task without and with the anti-windup (does it restore P?).
DEFAULT_TASKS = ("LyLATherm-v0", "LyLATherm-Noisy-v0", "LyLATherm-Disturbed-v0", "LyLATherm-Disturbed-v1")

#: The study's defaults: runs per ``kT``, ``kT`` values, and the span of the supremum (s).
RUNS, POINTS, T0, T_F = 200, 5, 1.0, 3.0

#: Runs of the study use seeds from here on (disjoint from training and the evaluation's seeds).
SEED_OFFSET = 50_000

#: Coverage of the Clopper-Pearson intervals.
CONFIDENCE = 0.95

#: The levels: these quantiles of the pooled supremum.
LEVEL_QUANTILES = (0.25, 0.5, 0.75)


def clopper_pearson(successes: int, trials: int) -> tuple[float, float]:
    """The exact (Clopper-Pearson) 95% interval of a binomial proportion."""
    interval = stats.binomtest(successes, trials).proportion_ci(CONFIDENCE, method="exact")
    return float(interval.low), float(interval.high)


def certified_lower_bound(certificate: Any, config: Any, level: float, t0: float) -> float:
    """The certificate's lower bound of the probability.

    The certificate's lower bound of ``P(sup_{s >= t0} |e(s)| <= level)`` (section 8.4),
    without the approximation term ``eps_bar`` and the escape term, with ``V(z(0))`` bounded a
    priori: ``|e(0)| <= |x0| + x0_spread sqrt(n) + x_d_bar``, ``|theta~(0)| <= r + theta_bar``.
    0 where it says nothing.
    """
    n = config.dimension
    e0 = math.sqrt(sum(v * v for v in config.x0)) + config.x0_spread * math.sqrt(n) + certificate.reference_bound
    r = math.sqrt(config.theta_bar**2 * (1 + config.eps_rel))
    v0 = 0.5 * e0**2 + (r + config.theta_bar) ** 2 / (2 * config.gamma)
    b2, alpha2 = config.certificate_rate, certificate.alpha2
    risk = (2 * v0 * math.exp(-b2 * t0 / alpha2) + 2 * alpha2 * certificate.b1_known / b2) / level**2
    return max(0.0, 1.0 - risk)


@dataclass
class Point:
    """The runs of one task at one ``kT``: the suprema over ``[t0, T]`` (inf for a diverged run)."""

    k_t: float
    sup_e: np.ndarray
    sup_f: np.ndarray

    def probability(self, sup: np.ndarray, level: float) -> dict[str, float]:
        """``P(sup <= level)`` with its Clopper-Pearson interval."""
        inside = int(np.sum(sup <= level))
        low, high = clopper_pearson(inside, sup.size)
        return {"p": inside / sup.size, "low": low, "high": high, "inside": inside, "runs": int(sup.size)}


def levels_of(pooled: np.ndarray) -> list[float]:
    """The levels ``l`` of the study.

    The levels: the quartiles of the pooled suprema, a diverged run counting as an infinite
    supremum, to two significant digits; a quartile that falls among the diverged runs is the
    largest finite supremum (NaN when every run diverged).
    """
    finite = pooled[np.isfinite(pooled)]
    if finite.size == 0:
        return [math.nan] * len(LEVEL_QUANTILES)
    levels = []
    for q in LEVEL_QUANTILES:
        with np.errstate(invalid="ignore"):
            level = float(np.quantile(pooled, q))
        levels.append(float(f"{level if math.isfinite(level) else finite.max():.2g}"))
    return levels


def measure_task(task_id: str, runs: int, points: int, t0: float, t_f: float, threads: int,
                 bar: tqdm | None = None) -> dict[str, Any]:
    """The study of one task.

    The study of one task: ``runs`` runs at each ``kT`` of its grid (0 and ``points - 1``
    geometric values up to ``k_t_max``), under the task's configuration with ``t_f``.
    """
    spec = TASKS[task_id]
    kwargs = task_kwargs(spec, {"t_f": t_f})
    task = Task(**{k: v for k, v in kwargs.items() if k != "render_mode"})
    config = task.config
    t0_steps = round(t0 / config.dt)
    rest = config.steps - t0_steps
    law = np.tile(np.asarray(task.default_law, dtype=np.float64), (runs, 1))
    grid = constant_grid(task.k_t_max, points)
    results: list[Point] = []
    for k_t in grid:
        batch = _core.SimulationBatch(config, runs, threads)
        for i in range(runs):
            batch.reset(i, SEED_OFFSET + i)
        k_ts = np.full(runs, k_t)
        mask = np.ones(runs, dtype=bool)
        first = batch.advance(t0_steps, k_ts, law, mask, task.shield)
        alive = ~np.asarray(first.diverged)
        second = batch.advance(rest, k_ts, law, alive, task.shield)
        diverged = ~alive | np.asarray(second.diverged)
        sup_e = np.where(diverged, np.inf, np.asarray(second.max_e_norm))
        sup_f = np.where(diverged, np.inf, np.asarray(second.max_f_norm))
        results.append(Point(float(k_t), sup_e, sup_f))
        if bar is not None:
            bar.update(1)
    levels_e = levels_of(np.concatenate([p.sup_e for p in results]))
    levels_f = levels_of(np.concatenate([p.sup_f for p in results]))
    rows = []
    for point in results:
        certificate = _core.certify(config, point.k_t, task.default_law, None)
        rows.append({
            "k_t": point.k_t,
            "diverged": int(np.sum(np.isinf(point.sup_e))),
            "sup_e_median": float(np.median(point.sup_e)),
            "sup_e_q90": float(np.quantile(point.sup_e, 0.9, method="higher")),
            "error": [{"level": lv, **point.probability(point.sup_e, lv)} for lv in levels_e],
            "approximation": [{"level": lv, **point.probability(point.sup_f, lv)} for lv in levels_f],
            "ultimate_error_bound": certificate.ultimate_error_bound,
            "covered": certificate.covered,
            "not_covered": sorted(certificate.not_covered),
            "certified": [{"level": lv, "p_lower": certified_lower_bound(certificate, config, lv, t0)}
                          for lv in (*levels_e, certificate.ultimate_error_bound * 10)],
            "sup_e": point.sup_e.tolist(),
            "sup_f": point.sup_f.tolist(),
        })
    return {"task": task_id, "runs": runs, "t0": t0, "t_f": t_f, "levels_e": levels_e,
            "levels_f": levels_f, "k_t_max": task.k_t_max, "rows": rows}


def study(task_ids: list[str], runs: int = RUNS, points: int = POINTS, t0: float = T0, t_f: float = T_F,
          threads: int | None = None, progress: bool = True) -> dict[str, Any]:
    """The UUB-p study of every task in ``task_ids`` (see the module's docstring).

    Args:
        task_ids: The registered tasks.
        runs: Runs per ``kT``.
        points: ``kT`` values: 0 and ``points - 1`` up to ``k_t_max``.
        t0: Where the supremum starts (s).
        t_f: Where it ends (s).
        threads: Engine threads (None: one per core).
        progress: Show a progress bar.

    Returns:
        The study as a JSON-ready dict.
    """
    runs = as_count("runs", runs, low=2)
    points = as_count("points", points, low=2)
    t_f = as_real("t_f", t_f, 1e-6, 1e7)
    t0 = as_real("t0", t0, 0.0, t_f)
    threads = available_cores() if threads is None else as_count("threads", threads, low=1)
    for task_id in task_ids:
        if task_id not in TASKS:
            raise _core.UnknownNameError(f"unknown task {task_id!r}: allowed {', '.join(TASKS)}")
    with tqdm(total=len(task_ids) * points, desc="uub", unit="point", disable=not progress) as bar:
        tasks = [measure_task(t, runs, points, t0, t_f, threads, bar) for t in task_ids]
    return {"runs": runs, "points": points, "t0": t0, "t_f": t_f, "seed_offset": SEED_OFFSET,
            "confidence": CONFIDENCE, "tasks": tasks}


def markdown(report: dict[str, Any]) -> str:
    """The study as Markdown tables, one per task."""
    lines = [f"UUB-p, measured: P(sup over [{report['t0']:g}, {report['t_f']:g}] s of |e| <= l), "
             f"{report['runs']} runs per point, Clopper-Pearson 95% intervals. A diverged run is "
             "outside every bound.", ""]
    for task in report["tasks"]:
        levels = task["levels_e"]
        lines += [f"### {task['task']}", "",
                  "| kT | diverged | median sup abs(e) | " + " | ".join(f"P(l = {lv:g})" for lv in levels)
                  + f" | P(sup abs(f - Phi) <= {task['levels_f'][1]:g})"
                  + " | certified bound of abs(e) | not covered |",
                  "|---|---|---|" + "---|" * len(levels) + "---|---|---|"]
        for row in task["rows"]:
            cells = [f"{c['p']:.3f} [{c['low']:.3f}, {c['high']:.3f}]" for c in row["error"]]
            f = row["approximation"][1]
            lines.append(f"| {row['k_t']:.4g} | {row['diverged']} | {row['sup_e_median']:.3g} | "
                         + " | ".join(cells) + f" | {f['p']:.3f} [{f['low']:.3f}, {f['high']:.3f}] | "
                         f">= {row['ultimate_error_bound']:.3g} | {', '.join(row['not_covered']) or 'none'} |")
        lines.append("")
    return "\n".join(lines)


def draw_figure(report: dict[str, Any]) -> Any:
    """Per task: P(sup |e| <= l) against kT.

    Per task: P(sup |e| <= l) against kT at the three levels (with intervals), and the
    empirical distribution of sup |e| beside the certificate's lower bound.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = report["tasks"]
    fig, axes = plt.subplots(2, len(tasks), figsize=(4.2 * len(tasks), 7), squeeze=False)
    for j, task in enumerate(tasks):
        top, bottom = axes[0][j], axes[1][j]
        k_ts = np.array([row["k_t"] for row in task["rows"]])
        shown = np.where(k_ts > 0, k_ts, k_ts[k_ts > 0].min() / 3 if (k_ts > 0).any() else 1e-3)
        for i, level in enumerate(task["levels_e"]):
            p = np.array([row["error"][i]["p"] for row in task["rows"]])
            low = np.array([row["error"][i]["low"] for row in task["rows"]])
            high = np.array([row["error"][i]["high"] for row in task["rows"]])
            top.errorbar(shown, p, yerr=[p - low, high - p], marker="o", capsize=3, label=f"l = {level:g}")
        top.set_xscale("log")
        top.set_ylim(-0.03, 1.03)
        top.set_title(task["task"], fontsize=10)
        top.set_xlabel("kT (kT = 0 drawn at the left edge)")
        top.set_ylabel(f"P(sup |e| <= l), t in [{report['t0']:g}, {report['t_f']:g}] s")
        top.legend(fontsize=8)
        levels = np.geomspace(1e-3, 1e4, 300)
        for row in task["rows"][:: max(1, len(task["rows"]) // 3)]:
            sup = np.sort(np.asarray(row["sup_e"], dtype=float))
            cdf = np.searchsorted(sup, levels, side="right") / sup.size
            bottom.plot(levels, cdf, label=f"measured, kT = {row['k_t']:.3g}")
        row = task["rows"][-1]
        bound = float(row["ultimate_error_bound"])
        bottom.axvline(bound, color="k", linestyle=":", label=f"certified ultimate bound >= {bound:.3g}")
        bottom.set_xscale("log")
        bottom.set_ylim(-0.03, 1.03)
        bottom.set_xlabel("l")
        bottom.set_ylabel("fraction of runs with sup |e| <= l")
        bottom.legend(fontsize=7, loc="center right")
    fig.suptitle("UUB-p measured (top) and the distribution of sup |e| beside the certificate's bound (bottom)")
    fig.tight_layout()
    return fig


def write(report: dict[str, Any], out: Path) -> None:
    """``uub.md``, ``uub.json`` and ``uub.png`` into ``out`` (written beside it, renamed into place)."""
    import matplotlib.pyplot as plt

    with atomic_directory(out) as work:
        (work / "uub.md").write_text(markdown(report))
        write_json(work / "uub.json", report)
        fig = draw_figure(report)
        fig.savefig(work / "uub.png", dpi=110)
        plt.close(fig)
