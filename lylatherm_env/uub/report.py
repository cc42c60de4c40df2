"""The UUB-p study as Markdown tables, a figure, and files (``uub.md``, ``uub.json``, ``uub.png``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lylatherm_env.outputs import atomic_directory, write_json


def _interval(cell: dict[str, Any]) -> str:
    return f"{cell['p']:.3f} [{cell['low']:.3f}, {cell['high']:.3f}]"


def _number(value: float | None) -> str:
    """A supremum, ``inf`` for a diverged run (None once read back from JSON)."""
    return "inf" if value is None else f"{value:.3g}"


def _bound(cell: dict[str, Any]) -> str:
    return (
        "not certified"
        if cell["p_lower"] is None and cell["reason"].startswith("not certified")
        else ("none" if cell["p_lower"] is None else f">= {cell['p_lower']:.3f}")
    )


def _groups(rows: list[dict[str, Any]]) -> list[list[dict[str, Any]]]:
    """Consecutive rows that share their levels."""
    groups: list[list[dict[str, Any]]] = []
    for row in rows:
        if groups and groups[-1][0]["levels"] == row["levels"]:
            groups[-1].append(row)
        else:
            groups.append([row])
    return groups


def _tables(rows: list[dict[str, Any]]) -> list[str]:
    """The tables of rows that share their levels: |e|, |z|'s bracket and the certified bound."""
    first = rows[0]
    cols = " | ".join(f"l = {lv:.3g}" for lv in first["levels"])
    rule = "---|" * len(first["levels"])
    lines = [
        f"Levels from the {first['levels_from']}; P(sup abs(e) <= l):",
        "",
        f"| kT | level | diverged | median sup abs(e) | {cols} |",
        f"|---|---|---|---|{rule}",
    ]
    for row in rows:
        lines.append(
            f"| {row['k_t']:.4g} | {row['certificate_level']} | {row['diverged']} | "
            f"{_number(row['sup_e_median'])} | " + " | ".join(_interval(c) for c in row["error"]) + " |"
        )
    lines += [
        "",
        "P(sup abs(z) <= l), z = (e, theta~): the measured P for the bound of abs(z) from above (true for "
        "every theta* in the ball) and from below (the most favourable theta*); the true P lies between:",
        "",
        f"| kT | {cols} |",
        f"|---|{rule}",
    ]
    for row in rows:
        cells = [f"[{a['p']:.3f}, {b['p']:.3f}]" for a, b in zip(row["z_upper"], row["z_lower"], strict=True)]
        lines.append(f"| {row['k_t']:.4g} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "The theorem's lower bound of P(sup abs(z) <= l), every term:",
        "",
        f"| kT | {cols} |",
        f"|---|{rule}",
    ]
    for row in rows:
        lines.append(f"| {row['k_t']:.4g} | " + " | ".join(_bound(c) for c in row["certified"]) + " |")
    return [*lines, ""]


def task_markdown(task: dict[str, Any], t0: float) -> list[str]:
    """The tables of one task or configuration."""
    rows = task["rows"]
    first = rows[0]
    lines = [
        f"### {task['task']}",
        "",
        f"Time constant alpha2/b2 = {first['time_constant']:.3g} s: the horizon [{t0:g}, {task['t_f']:g}] s "
        f"covers {first['horizon_time_constants']:.3g} of them (the theorem's horizon is infinite)."
        + (f" {task['notes']}." if task["notes"] else ""),
        "",
    ]
    for group in _groups(rows):
        lines += _tables(group)
    grid = [c["level"] for c in first["approximation"]]
    lines += [
        "P(sup abs(f - Phi) <= l), the approximation error along the trajectory (not part of z):",
        "",
        "| kT | " + " | ".join(f"l = {lv:g}" for lv in grid) + " |",
        "|---|" + "---|" * len(grid),
    ]
    for row in rows:
        lines.append(f"| {row['k_t']:.4g} | " + " | ".join(f"{c['p']:.3f}" for c in row["approximation"]) + " |")
    return [*lines, ""]


def markdown(report: dict[str, Any]) -> str:
    """The study as Markdown tables, one group per task or configuration."""
    lines = [
        f"UUB-p as the theorem states it: P(sup over [t0, t_f] of abs(z) <= l) with z = (e, theta~), "
        f"t0 = {report['t0']:g} s, {report['runs']} runs per point, Clopper-Pearson "
        f"{report['confidence']:.0%} intervals. A diverged run is a violation of every level (its "
        "supremum is inf). The levels are fixed before the runs.",
        "",
    ]
    for task in report["tasks"]:
        lines += task_markdown(task, report["t0"])
    return "\n".join(lines)


def _cdf(values: list[float], levels: np.ndarray) -> np.ndarray:
    sup = np.sort(np.asarray([np.inf if v is None else v for v in values], dtype=float))
    return np.searchsorted(sup, levels, side="right") / sup.size


def draw_figure(report: dict[str, Any]) -> Any:
    """Per task: ``P(sup <= l)`` against ``l`` for ``|e|`` and ``|z|``'s bracket, and the certified bound.

    At ``kT = 0`` and the largest ``kT``; the certified lower bound (where the configuration is
    certified) as a function of the level.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = report["tasks"]
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.2 * len(tasks), 4.2), squeeze=False)
    levels = np.geomspace(1e-4, 1e4, 400)
    for ax, task in zip(axes[0], tasks, strict=True):
        for row, color in ((task["rows"][0], "tab:blue"), (task["rows"][-1], "tab:red")):
            ax.plot(levels, _cdf(row["sup_e"], levels), color=color, label=f"|e|, kT = {row['k_t']:.3g}")
            ax.fill_between(
                levels,
                _cdf(row["sup_z_upper"], levels),
                _cdf(row["sup_z_lower"], levels),
                color=color,
                alpha=0.25,
                label=f"|z| (bracket), kT = {row['k_t']:.3g}",
            )
        for lv in task["rows"][-1]["levels"]:
            ax.axvline(lv, color="0.7", linewidth=0.6)
        certified = [c for c in task["rows"][-1]["certified"] if c["p_lower"] is not None]
        if certified:
            ax.plot(
                [c["level"] for c in certified],
                [c["p_lower"] for c in certified],
                "k^--",
                label="the theorem's lower bound",
            )
        else:
            ax.text(0.03, 0.5, "not certified:\nno lower bound", transform=ax.transAxes, fontsize=8)
        ax.set_xscale("log")
        ax.set_ylim(-0.03, 1.03)
        ax.set_title(task["task"], fontsize=10)
        ax.set_xlabel(f"l (grey: the levels); sup over [{report['t0']:g}, {task['t_f']:g}] s")
        ax.set_ylabel("P(sup <= l)")
        ax.legend(fontsize=6, loc="upper left")
    fig.suptitle("UUB-p measured: P(sup |e| <= l) and P(sup |z| <= l),\nbeside the theorem's lower bound", fontsize=10)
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
