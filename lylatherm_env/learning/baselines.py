"""The baselines a temperature policy is judged against.

Tuned on tuning seeds as carefully as the policy is trained:

- **S1**: no temperature (``kT = 0``), in the task's own environment;
- **the paper's laws** mu2, mu3, mu4 at ``kT = 0.03``, unshielded (the paper's runs);
- **the best constant kT**, swept over a grid that always holds both ends of the range, 0 and
  ``k_t_max``;
- **the gain-matched deterministic controller**: S1 with ``k_e + 1/2 (p+1) gamma kT c0``, the
  feedback gain the best constant's Ito compensation adds, and no noise;
- **the best hand-designed schedule** of a small family: open-loop decays
  ``kT(t) = floor + (kT0 - floor) exp(-t / tau)``, the error-threshold rule and the
  effort-bounded feedback ``kT = clip((budget / |e| - k_e) / g, 0, kT_max)``;
- **the best constant with the best robust modification** (``docs/model.md``, section 8): the
  best constant's ``kT`` with each of the anti-windups (under an actuator limit), dead zones and
  e-modifications of :func:`robust_modifications`, the best of them on the tuning seeds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env.learning.controllers import (
    ConstantKT,
    Controller,
    DecaySchedule,
    EffortBounded,
    ErrorThreshold,
)
from lylatherm_env.learning.episodes import Episodes, run_episodes
from lylatherm_env.learning.instance_scoring import task_arguments
from lylatherm_env.presets import LAW_FIELDS, PAPER_K_T
from lylatherm_env.settings import SWEEP_POINTS
from lylatherm_env.tasks import Task
from lylatherm_env.tasks.actions import constant_grid


def constants(task: Task, points: int) -> list[ConstantKT]:
    """The constant-``kT`` controllers of the sweep."""
    law = dict(zip(LAW_FIELDS, task.default_law))
    return [ConstantKT(f"kT = {k:.4g}", k_t=k, law=law) for k in constant_grid(task.k_t_max, points)]


def hand_schedules(task: Task) -> list[Controller]:
    """The family of hand-designed schedules, scaled to the task's ``kT`` range."""
    top = task.k_t_max
    family: list[Controller] = []
    for k_t0 in (top, top / 2):
        for tau in (0.3, 1.0, 3.0):
            for floor in (0.05 * top, 0.15 * top, 0.3 * top):
                family.append(DecaySchedule(f"decay kT0 = {k_t0:.3g}, tau = {tau:g} s, floor = {floor:.3g}",
                                            k_t0=k_t0, tau=tau, floor=floor))
    for threshold in (0.02, 0.05, 0.1, 0.3):
        for low, high in ((0.05 * top, top / 2), (0.1 * top, top), (0.15 * top, top / 2)):
            family.append(ErrorThreshold(f"threshold norm(e) > {threshold:g}: {high:.3g} else {low:.3g}",
                                         threshold=threshold, low=low, high=high))
    budget = task.config.u_max if np.isfinite(task.config.u_max) else 100.0
    for factor in (0.1, 0.3, 1.0, 3.0):
        family.append(EffortBounded(f"effort-bounded, budget {factor * budget:.3g}", budget=factor * budget))
    return family


#: The anti-windup schemes of the robust baseline (under an actuator limit).
ANTI_WINDUPS = ("augmented", "freeze", "augmented-freeze")
#: Dead-zone widths of the robust baseline (the steady |e| of the family lies around 1e-2).
DEAD_ZONES = (0.005, 0.02, 0.05)
#: e-modification gains of the robust baseline.
E_MODIFICATIONS = (0.01, 0.1, 1.0)


def robust_modifications(task: Task) -> list[dict[str, Any]]:
    """The robust modifications a constant ``kT`` is combined with.

    The robust modifications a constant ``kT`` is combined with, as configuration fields: the
    anti-windups of :data:`ANTI_WINDUPS` under an actuator limit (other than the task's own), the dead zones of
    :data:`DEAD_ZONES` and the e-modifications of :data:`E_MODIFICATIONS`.
    """
    config = task.config
    modifications: list[dict[str, Any]] = []
    if math.isfinite(config.u_max):
        modifications += [{"anti_windup": scheme} for scheme in ANTI_WINDUPS if scheme != config.anti_windup]
    modifications += [{"dead_zone": w} for w in DEAD_ZONES]
    modifications += [{"e_modification": s} for s in E_MODIFICATIONS]
    return modifications


def with_modifications(task: Task, constant: ConstantKT) -> list[ConstantKT]:
    """``constant`` with each of :func:`robust_modifications`."""
    return [ConstantKT(f"kT = {constant.k_t:.4g} + " + ", ".join(f"{k} = {v}" for k, v in m.items()),
                       k_t=constant.k_t, law=constant.law, env_overrides=m)
            for m in robust_modifications(task)]


def paper_laws() -> list[Controller]:
    """S1 and the paper's laws at ``kT = 0.03``, unshielded."""
    overrides = {"action_mode": "k_t", "shield": "off", "k_t_max": 2 * PAPER_K_T}
    out: list[Controller] = []
    for case, label in (("S2", "mu2, kT = 0.03"), ("S3", "mu3, kT = 0.03"), ("S4", "mu4, kT = 0.03")):
        out.append(ConstantKT(label, k_t=PAPER_K_T, env_overrides=overrides, reset_options={"case": case}))
    return out


def gain_matched(task: Task, k_t: float) -> ConstantKT:
    """S1 with the feedback gain of ``kT``'s Ito compensation.

    S1 with the feedback gain of ``kT``'s Ito compensation added to ``k_e`` (unshielded: the
    larger gain may leave no ``kT`` admissible, and this controller uses none).
    """
    config = task.config
    k_e = config.k_e + 0.5 * (config.parameter_count + 1) * config.gamma * k_t * task.default_law[0]
    return ConstantKT(f"gain-matched S1 (k_e = {k_e:.4g})", k_t=0.0,
                      env_overrides={"k_e": k_e, "shield": "off", "action_mode": "k_t"})


@dataclass
class Tuned:
    """A tuning: every candidate's mean return on the tuning seeds, and the best candidate."""

    scores: list[tuple[Controller, float]]
    best: Controller


def tune(candidates: Sequence[Controller], env_kwargs: dict[str, Any], seeds: list[int],
         bar: tqdm | None = None) -> Tuned:
    """Runs every candidate on the tuning seeds and keeps the best mean return."""
    scores = [(c, run_episodes(c, env_kwargs, seeds, bar=bar).mean("return")) for c in candidates]
    return Tuned(scores, max(scores, key=lambda item: item[1])[0])


@dataclass
class Baselines:
    """The tuned baselines of one task."""

    sweep: Tuned
    schedules: Tuned
    robust: Tuned
    controllers: list[Controller]


def tuned_baselines(env_kwargs: dict[str, Any], tuning_seeds: list[int], points: int = SWEEP_POINTS,
                    bar: tqdm | None = None) -> Baselines:
    """The baselines of a task, tuned on the tuning seeds.

    Sweeps the constants, tunes the hand schedules and the robust modifications at the best
    constant on ``tuning_seeds``; returns the baselines to run on held-out seeds, in this order:
    the best constant, the best hand schedule, the best constant with the best robust
    modification, the gain-matched S1, S1 and the paper's laws.
    """
    task = Task(**task_arguments(env_kwargs))
    sweep = tune(constants(task, points), env_kwargs, tuning_seeds, bar)
    schedules = tune(hand_schedules(task), env_kwargs, tuning_seeds, bar)
    best = sweep.best
    assert isinstance(best, ConstantKT)
    best_constant = ConstantKT(f"best constant kT = {best.k_t:.4g}", k_t=best.k_t, law=best.law)
    best_schedule = replace(schedules.best, name=f"best schedule: {schedules.best.name}")
    robust = tune(with_modifications(task, best), env_kwargs, tuning_seeds, bar)
    best_robust = replace(robust.best, name=f"best constant + robust: {robust.best.name}")
    s1 = ConstantKT("S1 (kT = 0)", k_t=0.0, law=best.law)
    controllers = [best_constant, best_schedule, best_robust, gain_matched(task, best.k_t), s1, *paper_laws()]
    return Baselines(sweep, schedules, robust, controllers)


def steps_of(env_kwargs: dict[str, Any]) -> int:
    """Environment steps of one episode of the task."""
    task = Task(**task_arguments(env_kwargs))
    return int(np.ceil(task.config.steps / task.inner_steps))


__all__ = ["Baselines", "Episodes", "Tuned", "constant_grid", "constants", "gain_matched",
           "hand_schedules", "paper_laws", "robust_modifications", "steps_of", "tune", "tuned_baselines",
           "with_modifications"]
