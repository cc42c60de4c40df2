"""The shipped baselines as controllers, and the reference-score table (issue 48).

The baselines are the open-loop study's (:mod:`lylatherm_env.learning.open_loop`; its data in
``docs/data/open_loop_baselines``, shipped as ``lylatherm_env/learning/reference_baselines.json``,
written by ``scripts/tools/generate_reference_baselines.py``): per
task, the best constant ``kT``, the two-level step, the CMA-ES schedule and the refined decay,
each tuned on the tuning seeds, with its returns on the held-out seeds. The **normalised
score** of a controller on a task is

    score = (R - R_constant) / (R_strongest - R_constant)

with ``R`` a mean held-out return, ``R_constant`` the best constant ``kT``'s and ``R_strongest``
the strongest non-learned baseline's: the verdict's, one definition
(:func:`lylatherm_env.learning.strongest.strongest`: the best tuning mean among every baseline of
the verdict's table, the eight classic ones, tuned or run here on the same tuning seeds
(:func:`every_baseline`), and the study's three open-loop schedules, chosen on the tuning seeds
only): 0 is the best constant, 1 the strongest non-learned baseline. As ``lylatherm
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
from lylatherm_env.learning.baseline_table import FAMILIES, classic_rows
from lylatherm_env.learning.controllers import ConstantKT, Controller, DecaySchedule
from lylatherm_env.learning.open_loop_schedules import OpenLoop
from lylatherm_env.learning.strongest import score_scale, strongest
from lylatherm_env.settings import SWEEP_POINTS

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


@cache
def shipped_classic() -> dict[str, dict[str, Any]]:
    """Every shipped task's classic baselines (``reference_classic.json``: name, tuning mean, held-out returns)."""
    text = resources.files("lylatherm_env.learning").joinpath("reference_classic.json").read_text()
    return dict(json.loads(text)["tasks"])


@cache
def _classic_controllers(task_id: str) -> dict[str, Controller]:
    """The classic baselines' controllers, tuned again here (only to replay them elsewhere)."""
    entry = reference(task_id)
    _, rows = classic_rows(dict(entry["env_kwargs"]), list(entry["tuning_seeds"]), SWEEP_POINTS)
    return {r.key: r.controller for r in rows}


def every_baseline(task_id: str) -> dict[str, dict[str, Any]]:
    """Every baseline of the verdict's table for a shipped task: ``{key: {name, tuning_mean, returns, ...}}``.

    The study's four as shipped (their controllers as data); the classic ones of
    :func:`~lylatherm_env.learning.baseline_table.classic_rows`, tuned or run on the same tuning
    seeds, as ``reference_classic.json`` ships them (``scripts/tools/generate_reference_classic.py``;
    a test checks them); the best constant is the study's (the same sweep on the same seeds).
    """
    shipped_ones = dict(reference(task_id)["baselines"])
    classic = {k: {**v, "task": task_id} for k, v in shipped_classic().get(task_id, {}).items()}
    return {**{k: v for k, v in classic.items() if k not in shipped_ones}, **shipped_ones}


def strongest_key(task_id: str) -> str:
    """The strongest non-learned baseline of a shipped task (:func:`~lylatherm_env.learning.strongest.strongest`)."""
    return strongest({k: float(v["tuning_mean"]) for k, v in every_baseline(task_id).items()})


def held_out_returns(task_id: str, key: str) -> list[float]:
    """A baseline's shipped returns on the shipped held-out seeds."""
    return list(every_baseline(task_id)[key]["returns"])


def baseline_name(key: str) -> str:
    """A baseline's family name in tables."""
    return BASELINE_NAMES.get(key) or FAMILIES[key]


def controller_of(baseline: dict[str, Any], entry: dict[str, Any] | None = None) -> Controller:
    """A shipped baseline as its controller (the study's, bit for bit; a classic one tuned again, by name)."""
    if "controller" not in baseline:  # a classic one: tuned again here, checked by its name
        key = next(k for k, v in shipped_classic()[baseline["task"]].items() if v["name"] == baseline["name"])
        controller = _classic_controllers(baseline["task"])[key]
        if controller.name != baseline["name"]:
            raise _core.LyLAThermError(f"{baseline['task']}'s {key} tunes to {controller.name!r} here, "
                                       f"{baseline['name']!r} shipped (the task's behaviour changed)")
        return controller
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
    normalised, scale, gap = score_scale(constant, strongest)  # the verdict's rule, in one place
    return (gap["mean"] if normalised else 1.0), normalised, gap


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
    best = strongest_key(task_id)
    r_best = np.asarray(held_out_returns(task_id, best), float)
    scale, normalised, gap = scale_of(constant, r_best)
    r_constant = float(np.mean(constant))
    scores = {key: paired_score(base[key]["returns"], constant, scale) for key in BASELINES}
    rows = {}
    for label, row in entry["rows"].items():
        run_scores = [paired_score(r, constant, scale) for r in row["returns"]]
        rows[label] = {"runs": len(run_scores), "mean": float(np.mean(run_scores)), "low": min(run_scores),
                       "high": max(run_scores)}
    return {"task": task_id, "strongest": best, "normalised": normalised, "scale": scale, "gap": gap,
            "r_constant": r_constant, "r_strongest": float(np.mean(r_best)),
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
        cells = [f"`{task_id}`", f"{s['r_constant']:.4f}", baseline_name(s["strongest"]),
                 f"{gap['mean']:+.4f} [{gap['low']:+.4f}, {gap['high']:+.4f}]"
                 + ("" if s["normalised"] else " (not significant: raw differences)")]
        cells += [_number(s["baselines"][k], s["normalised"]) for k in BASELINES]
        for label in ROW_NAMES:
            row = s["rows"].get(label)
            cells.append("-" if row is None else f"{_number(row['mean'], s['normalised'])} "
                         f"({row['runs']} runs, {row['low']:.3f} to {row['high']:.3f})")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
