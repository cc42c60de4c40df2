"""A recorded open-loop tuning, rebuilt into the schedule it chose and checked (issue 50).

A tuning's record (:meth:`~lylatherm_env.learning.open_loop.Tuning.as_dict`: its budget and every
candidate's mean return) is what the committed files and the cache of
:mod:`lylatherm_env.learning.strongest` hold. :func:`rebuild` turns it back into the schedule it
chose, by the same grids the tuning ran; :func:`checked` runs the rebuilt schedules on the tuning
episodes and accepts them only where each scores the recorded tuning mean.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env.learning.controllers import Controller, DecaySchedule
from lylatherm_env.learning.open_loop import (
    OpenLoop,
    best_decay,
    finer_decays,
    hand_decays,
    mean_scores,
    piecewise_constant,
    returns_of,
    task_of,
    two_level_step,
)

#: The open-loop baselines, in the order of the reports, and their names.
KEYS = ("two_level", "cma", "decay")
NAMES = {"two_level": "two-level step", "cma": "CMA-ES schedule", "decay": "refined decay"}


def _scores(tuning: dict[str, Any]) -> np.ndarray:
    return np.asarray([-math.inf if c["mean_return"] is None else float(c["mean_return"])
                       for c in tuning["candidates"]], float)


def rebuild(env_kwargs: dict[str, Any], key: str, tuning: dict[str, Any], settings: dict[str, Any]) -> Controller:
    """The schedule a recorded tuning chose, rebuilt from its record.

    The two-level step from its grid (``budget``'s ``k``, ``k_t`` and ``refined_k_t``, in the order
    they were evaluated), the CMA-ES schedule from its pieces' ``kT`` (``best_k_t``), the decay from
    the same candidates :func:`~lylatherm_env.learning.open_loop.refined_decay` runs; in each, the
    first of the highest tuning means, as the tuning keeps.

    Args:
        env_kwargs: The environment's arguments.
        key: One of :data:`KEYS`.
        tuning: The tuning's record (:meth:`~lylatherm_env.learning.open_loop.Tuning.as_dict`).
        settings: The search settings it was tuned with (the decay's finer grid).

    Returns:
        The chosen schedule, named as the tuning named it.

    Raises:
        ValueError: a record that does not rebuild to the schedule it names.
    """
    task = task_of(env_kwargs)
    scores, budget = _scores(tuning), tuning["budget"]
    best = int(np.argmax(scores))
    controller: Controller
    if key == "two_level":
        ks, grid, finer = list(budget["k"]), list(budget["k_t"]), list(budget["refined_k_t"])
        first = len(ks) * len(grid)
        if len(scores) != first + len(finer):
            raise ValueError(f"the two-level record holds {len(scores)} candidates, its grid {first + len(finer)}")
        k_best = ks[int(np.argmax(scores[:first])) // len(grid)]
        k, k_t = (ks[best // len(grid)], grid[best % len(grid)]) if best < first else (k_best, finer[best - first])
        step = two_level_step(task, k, k_t)
        controller = OpenLoop(f"best two-level step: {step.name.removeprefix('two-level step: ')}", k_t=step.k_t)
    elif key == "cma":
        controller = piecewise_constant(task, budget["best_k_t"], budget["starts"], name=tuning["best"])
    elif key == "decay":
        coarse = hand_decays(task)
        chosen = coarse[int(np.argmax(scores[:len(coarse)]))]
        assert isinstance(chosen, DecaySchedule)
        decay = settings.get("decay", {})
        candidates = coarse + finer_decays(task, chosen, decay.get("taus", ()), decay.get("floors", ()))
        if len(candidates) != len(scores):
            raise ValueError(f"the decay record holds {len(scores)} candidates, the grid {len(candidates)}")
        controller = best_decay(candidates[best])
    else:
        raise ValueError(f"open-loop baseline {key!r}: allowed {', '.join(KEYS)}")
    if controller.name != tuning["best"]:
        raise ValueError(f"the {NAMES[key]} record rebuilds to {controller.name!r}, not {tuning['best']!r}")
    return controller


def checked(env_kwargs: dict[str, Any], seeds: list[int], tunings: dict[str, dict[str, Any]],
            settings: dict[str, Any], bar: tqdm | None = None) -> tuple[dict[str, Controller] | None, str]:
    """The recorded tunings' schedules, if they rebuild and score their tuning means on ``seeds``.

    Returns:
        The schedules by key, or None and why not.
    """
    try:
        controllers = {key: rebuild(env_kwargs, key, tunings[key], settings) for key in KEYS}
    except (KeyError, ValueError, TypeError) as error:
        return None, f"its record does not rebuild ({error})"
    got = mean_scores(returns_of(list(controllers.values()), env_kwargs, seeds, bar))
    for (key, _), score in zip(controllers.items(), got):
        recorded = float(tunings[key]["best_score"])
        if not math.isclose(float(score), recorded, rel_tol=1e-12, abs_tol=1e-12):
            return None, (f"its {NAMES[key]} scores {float(score):.10g} on the tuning seeds here, {recorded:.10g} "
                          "recorded (the task's behaviour changed)")
    return controllers, ""


__all__ = ["KEYS", "NAMES", "checked", "rebuild"]
