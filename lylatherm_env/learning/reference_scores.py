"""The shipped baselines as controllers, and the reference-score table (issue 48).

The baselines are the open-loop study's (:mod:`lylatherm_env.learning.open_loop`; its data in
``docs/data/open_loop_baselines``, shipped as ``lylatherm_env/learning/reference_baselines.json``,
written by ``scripts/tools/generate_reference_baselines.py``): per
task, the best constant ``kT``, the two-level step, the CMA-ES schedule and the refined decay,
each tuned on the tuning seeds, with its returns on the held-out seeds. The **normalised
score** of a controller on a task is

    score = (R - R_constant) / (R_strongest - R_constant)

with ``R`` a mean held-out return, ``R_constant`` the best constant ``kT``'s and ``R_strongest``
the strongest baseline's (the best tuning mean, chosen on the tuning seeds only, as the study
chooses it): 0 is the best constant, 1 the strongest non-learned baseline. As ``lylatherm
verdict`` does, where the strongest baseline does not beat the constant significantly (the
paired 95% interval of its held-out difference includes 0), the scale is noise, and the score is
the raw return difference ``R - R_constant`` instead, marked "raw".

:func:`reference_table` is the table of ``docs/results.md`` ("Reference scores"): every
baseline's score and the committed learned runs', per task version.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from typing import Any

import numpy as np

from lylatherm_env import _core
from lylatherm_env.learning.controllers import ConstantKT, Controller, DecaySchedule
from lylatherm_env.learning.open_loop_schedules import OpenLoop
from lylatherm_env.statistics import summarize

#: The baselines, in the study's order, and their names in tables.
BASELINES = ("constant", "two_level", "cma", "decay")
BASELINE_NAMES = {"constant": "best constant kT", "two_level": "two-level step", "cma": "CMA-ES schedule",
                  "decay": "refined decay"}

#: The learned rows of the study, and their names in tables.
ROW_NAMES = {"ppo": "PPO", "ppo-gain": "PPO (gain)", "sac": "SAC", "sac-gain": "SAC (gain)"}


@cache
def shipped() -> dict[str, dict[str, Any]]:
    """Every task's shipped reference, by task ID (``reference_baselines.json``)."""
    text = resources.files("lylatherm_env.learning").joinpath("reference_baselines.json").read_text()
    return dict(json.loads(text)["tasks"])


def reference(task_id: str) -> dict[str, Any]:
    """The shipped reference of a task (its arguments, seeds, baselines and runs).

    Raises:
        UnknownNameError: a task without shipped baselines, naming those that have them.
    """
    if task_id not in shipped():
        raise _core.UnknownNameError(f"task {task_id!r} has no shipped baselines: allowed "
                                     f"{', '.join(repr(t) for t in shipped())}")
    return shipped()[task_id]


def controller_of(baseline: dict[str, Any], entry: dict[str, Any] | None = None) -> Controller:
    """A shipped baseline as its controller (the study's, bit for bit)."""
    spec = baseline["controller"]
    if spec["kind"] == "constant":
        return ConstantKT(baseline["name"], k_t=spec["k_t"], law=spec["law"])
    if spec["kind"] == "decay":
        return DecaySchedule(baseline["name"], k_t0=spec["k_t0"], tau=spec["tau"], floor=spec["floor"])
    values = tuple(float(v) for v, count in spec["runs"] for _ in range(int(count)))
    return OpenLoop(baseline["name"], k_t=values)


def scale_of(constant: np.ndarray, strongest: np.ndarray) -> tuple[float, bool, dict[str, Any]]:
    """``(scale, normalised, gap)``: the strongest baseline's paired gap over the constant.

    ``constant`` and ``strongest`` are returns paired entry by entry. The scale is the gap's mean
    where its 95% interval lies above 0 (``normalised``), else 1 (raw differences).
    """
    gap = summarize(np.asarray(strongest, float) - np.asarray(constant, float))
    normalised = bool(gap.low > 0)
    return (gap.mean if normalised else 1.0), normalised, gap.as_dict()


def paired_score(returns: Any, constant: Any, scale: float) -> float:
    """The mean of ``returns - constant`` (paired entry by entry) over ``scale``."""
    return float(np.mean(np.asarray(returns, float) - np.asarray(constant, float))) / scale


def reference_scores(task_id: str) -> dict[str, Any]:
    """A task's reference scores: every baseline's and every committed row's, on the held-out seeds.

    A score is the mean paired difference over the constant on the held-out seeds, over the scale
    (:func:`paired_score`); a row's is its runs' mean score, with the lowest and highest run's.
    """
    entry = reference(task_id)
    base = entry["baselines"]
    constant = np.asarray(base["constant"]["returns"], float)
    strongest = entry["strongest"]
    scale, normalised, gap = scale_of(constant, np.asarray(base[strongest]["returns"], float))
    r_constant = float(np.mean(constant))
    scores = {key: paired_score(base[key]["returns"], constant, scale) for key in BASELINES}
    rows = {}
    for label, row in entry["rows"].items():
        run_scores = [paired_score(r, constant, scale) for r in row["returns"]]
        rows[label] = {"runs": len(run_scores), "mean": float(np.mean(run_scores)), "low": min(run_scores),
                       "high": max(run_scores)}
    return {"task": task_id, "strongest": strongest, "normalised": normalised, "scale": scale, "gap": gap,
            "r_constant": r_constant, "r_strongest": float(np.mean(base[strongest]["returns"])),
            "baselines": scores, "rows": rows, "seeds": entry["held_out_seeds"]}


def _number(value: float, normalised: bool) -> str:
    return f"{value:.3f}" if normalised else f"{value:+.4f} raw"


def reference_table() -> str:
    """The reference-score table of ``docs/results.md``, one row per task version."""
    lines = ["| task | R best constant | strongest (tuning seeds) | R strongest - R constant [95%] | "
             + " | ".join(BASELINE_NAMES[k] for k in BASELINES) + " | "
             + " | ".join(ROW_NAMES.values()) + " |",
             "|---" * (4 + len(BASELINES) + len(ROW_NAMES)) + "|"]
    for task_id in shipped():
        s = reference_scores(task_id)
        gap = s["gap"]
        cells = [f"`{task_id}`", f"{s['r_constant']:.4f}", BASELINE_NAMES[s["strongest"]],
                 f"{gap['mean']:+.4f} [{gap['low']:+.4f}, {gap['high']:+.4f}]"
                 + ("" if s["normalised"] else " (not significant: raw differences)")]
        cells += [_number(s["baselines"][k], s["normalised"]) for k in BASELINES]
        for label in ROW_NAMES:
            row = s["rows"].get(label)
            cells.append("-" if row is None else f"{_number(row['mean'], s['normalised'])} "
                         f"({row['runs']} runs, {row['low']:.3f} to {row['high']:.3f})")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
