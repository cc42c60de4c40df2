"""Open-loop baselines: temperature schedules ``kT(t)`` that never look at the observation (issue 50).

Tuned on tuning seeds only ("Does feedback matter?"):

- **the two-level step**: the top of the admissible range (``k_t_max``) for the first ``k``
  control intervals, then a constant ``kT``; a grid over ``k`` and ``kT``, then a finer ``kT``
  grid around the best (:func:`tune_two_level`);
- **the best piecewise-constant schedule**: ``kT(t)`` constant on each of ``K`` pieces whose
  starts grow geometrically (:func:`knot_starts`: the first pieces one interval long, where the
  transient from ``x(0)`` is), found by CMA-ES (the ``cma`` package) from a warm start with a
  fixed number of schedule evaluations (:func:`cma_schedule`);
- **the decay grid, refined**: the hand decays ``kT(t) = floor + (kT0 - floor) exp(-t / tau)``
  of :func:`lylatherm_env.learning.baselines.hand_schedules`, then a finer ``tau`` x ``floor``
  grid around the best (:func:`refined_decay`).

Every candidate of a tuning runs its tuning seeds as sub-environments of one native batch
(:class:`Stacked` under :func:`lylatherm_env.learning.episodes.run_episodes`, the function the
verdict's baselines run on), so a score is the verdict's episode return, bit for bit: the
vectorised environment's sub-environment ``i`` is the single environment reset with its seed.
A candidate's score is its mean return over the tuning seeds, a diverged episode counting as
minus infinity (:meth:`Episodes.mean`), so a diverging schedule never wins.

Every tuning states its search budget: the number of candidate schedules evaluated, each on
every tuning seed (``evaluations``, ``episodes``).

The schedules, the batching and the tuning record are
:mod:`lylatherm_env.learning.open_loop_schedules`'s, re-exported here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env._core import OutOfRangeError
from lylatherm_env._validation import as_count, as_float_array, as_real, as_seed
from lylatherm_env.learning.baselines import constants
from lylatherm_env.learning.controllers import ConstantKT, Controller, DecaySchedule
from lylatherm_env.learning.open_loop_schedules import (
    BATCH,
    OpenLoop,
    Stacked,
    Tuning,
    episode_steps,
    interval_index,
    k_t_actions,
    knot_starts,
    mean_scores,
    piecewise_constant,
    returns_of,
    step_as_knots,
    task_of,
    tuning_of,
    two_level_step,
)
from lylatherm_env.tasks import Task
from lylatherm_env.tasks.actions import DECAY_TIMES


def best_constant(env_kwargs: dict[str, Any], seeds: Sequence[int], points: int = 9,
                  bar: tqdm | None = None) -> Tuning:
    """The best constant ``kT`` of the verdict's sweep, scored in one batch.

    The sweep is :func:`~lylatherm_env.learning.baselines.constants`: ``points`` values with both
    ends of the range.

    Args:
        env_kwargs: The environment's arguments.
        seeds: The tuning seeds.
        points: The constants of the sweep (at least 2).
        bar: A progress bar to advance by env steps.

    Returns:
        The tuning, its best renamed ``best constant kT = ...``.

    Raises:
        OutOfRangeError: ``points`` below 2.
    """
    candidates = constants(task_of(env_kwargs), as_count("points", points, low=2))
    scores = mean_scores(returns_of(candidates, env_kwargs, seeds, bar))
    tuning = tuning_of("constant kT", candidates, scores, list(seeds), {"grid": f"{points} constants"})
    best = tuning.best
    assert isinstance(best, ConstantKT)
    tuning.best = ConstantKT(f"best constant kT = {best.k_t:.4g}", k_t=best.k_t, law=best.law)
    return tuning


def _k_grid(task: Task, knots: int, count: int) -> list[int]:
    """The step lengths of the two-level grid: 0 (the constant) and the first knot starts.

    So every step of the grid is a schedule of :func:`cma_schedule`'s family.
    """
    return knot_starts(episode_steps(task), knots)[:count]


def tune_two_level(env_kwargs: dict[str, Any], seeds: Sequence[int], ks: Sequence[int] | None = None,
                   points: int = 12, low: float = 0.05, refine: int = 6, knots: int = 10,
                   bar: tqdm | None = None) -> Tuning:
    """The two-level step tuned on ``seeds``, on a grid of ``k`` by ``kT``, then finer in ``kT``.

    A grid of ``ks`` by ``points`` values of ``kT`` geometric from ``low * k_t_max`` to
    ``k_t_max``; then, at the best ``k``, ``refine`` values of ``kT`` between the best one's grid
    neighbours (geometric, the grid's ratio to the power of multiples of ``1 / (refine / 2 + 1)``).

    Args:
        env_kwargs: The environment's arguments.
        seeds: The tuning seeds.
        ks: The step lengths (None: the first 6 knot starts of :func:`knot_starts` with
            ``knots``, 0 included).
        points: The ``kT`` values of the grid (at least 2).
        low: The grid's lowest ``kT``, in units of ``k_t_max`` (in ``[1e-6, 1]``).
        refine: The finer ``kT`` values at the best ``k`` (at least 0).
        knots: The pieces whose starts give the default ``ks``.
        bar: A progress bar to advance by env steps.

    Returns:
        The tuning, its best renamed ``best two-level step: ...``.

    Raises:
        OutOfRangeError: an argument outside its range, naming it and the range.
    """
    task = task_of(env_kwargs)
    points = as_count("points", points, low=2)
    refine = as_count("refine", refine, low=0)
    low = as_real("low", low, 1e-6, 1.0)
    ks = _k_grid(task, knots, 6) if ks is None else [as_count("k", k, low=0, high=episode_steps(task)) for k in ks]
    grid = [float(v) for v in task.k_t_max * np.geomspace(low, 1.0, points)]
    candidates: list[Controller] = [two_level_step(task, k, v) for k in ks for v in grid]
    scores = mean_scores(returns_of(candidates, env_kwargs, seeds, bar))
    best = int(np.argmax(scores))
    best_k, best_k_t = ks[best // points], grid[best % points]
    ratio = grid[1] / grid[0]
    half = refine // 2
    steps = [j / (half + 1) for j in range(-half, half + 1) if j != 0]
    finer = [min(best_k_t * ratio ** s, task.k_t_max) for s in steps]
    extra: list[Controller] = [two_level_step(task, best_k, v) for v in finer]
    if extra:
        candidates += extra
        scores = np.concatenate([scores, mean_scores(returns_of(extra, env_kwargs, seeds, bar))])
    budget = {"k": list(ks), "k_t": grid, "refined_k_t": finer,
              "grid": f"{len(ks)} k x {points} kT, then {len(finer)} kT at the best k"}
    tuning = tuning_of("two-level step", candidates, scores, list(seeds), budget)
    tuning.best = OpenLoop(f"best two-level step: {tuning.best.name.removeprefix('two-level step: ')}",
                           k_t=tuning.best.k_t)  # type: ignore[attr-defined]
    return tuning


class MissingCmaError(ImportError):
    """The CMA-ES schedule needs the ``cma`` package (``pip install 'lylatherm_env[rl]'``)."""


def _cma() -> Any:
    try:
        import cma
    except ImportError as error:
        raise MissingCmaError(f"the CMA-ES schedule needs cma ({error}): pip install 'lylatherm_env[rl]'") from None
    return cma


def cma_schedule(env_kwargs: dict[str, Any], seeds: Sequence[int], knots: int = 10, budget: int = 121,
                 seed: int = 0, x0: Sequence[float] | None = None, sigma0: float = 0.15,
                 popsize: int | None = None, bar: tqdm | None = None) -> Tuning:
    """The best piecewise-constant schedule with ``knots`` pieces found by CMA-ES on ``seeds``.

    The pieces are :func:`knot_starts`'s. ``budget`` schedule evaluations in all: the warm start
    ``x0``, then generations of ``popsize`` while a whole one fits in what is left. Each
    generation runs in one batch. The search works on ``kT / k_t_max`` in ``[0, 1]`` (CMA-ES's
    bound transform) with initial step ``sigma0`` in those units. The result is the best schedule
    evaluated, the warm start included, so it is never worse on ``seeds`` than ``x0``.

    Deterministic for a given ``seed``: CMA-ES draws from NumPy's global generator, which is
    seeded for the search (with ``seed + 1``: ``cma`` reads 0 as "seed from the clock") and put
    back as it was after it.

    Args:
        env_kwargs: The environment's arguments.
        seeds: The tuning seeds.
        knots: The pieces.
        budget: The schedule evaluations in all, the warm start included.
        seed: The search's seed.
        x0: The warm start, the ``kT`` of each piece (None: ``k_t_max / 2`` throughout).
        sigma0: CMA-ES's initial step, in units of ``k_t_max``.
        popsize: The schedules of a generation (None: CMA-ES's own, ``4 + floor(3 ln K)``).
        bar: A progress bar to advance by env steps.

    Returns:
        The tuning, its best renamed ``best CMA-ES schedule (...)``; its budget holds the search's
        settings, its history and the best schedule's ``kT`` per piece (``best_k_t``).

    Raises:
        MissingCmaError: ``cma`` is not installed.
        OutOfRangeError: ``knots`` outside ``[1, intervals of an episode]``, ``budget`` below 1,
            ``popsize`` below 2, ``sigma0`` outside ``(0, 1]``, a warm start of the wrong length or
            outside ``[0, k_t_max]``, naming the argument and the range.
    """
    cma = _cma()
    task = task_of(env_kwargs)
    steps = episode_steps(task)
    knots = as_count("knots", knots, low=1, high=steps)
    budget = as_count("budget", budget, low=1)
    seed = as_seed("seed", seed)
    sigma0 = as_real("sigma0", sigma0, 1e-9, 1.0)
    default_popsize = 4 + int(3 * math.log(knots)) if knots > 1 else 4
    popsize = default_popsize if popsize is None else as_count("popsize", popsize, low=2)
    top = task.k_t_max
    start = np.full(knots, 0.5 * top) if x0 is None else as_float_array("x0", list(x0), (knots,))
    for j, v in enumerate(start):
        as_real(f"x0[{j}]", float(v), 0.0, top)
    starts = knot_starts(steps, knots)
    seeds = list(seeds)

    def schedule(x: np.ndarray, label: str) -> OpenLoop:
        values = np.clip(np.asarray(x, float), 0.0, 1.0) * top
        return piecewise_constant(task, values, starts, name=f"{label}: " + ", ".join(f"{v:.3g}" for v in values))

    candidates: list[Controller] = [schedule(start / top, "CMA-ES warm start")]
    scores = list(mean_scores(returns_of(candidates, env_kwargs, seeds, bar)))
    history = [{"generation": 0, "evaluations": 1, "best": float(scores[0])}]
    saved = np.random.get_state()
    try:
        if knots > 1 and budget - 1 >= popsize:
            options = {"seed": seed + 1, "bounds": [0.0, 1.0], "popsize": popsize, "verbose": -9,
                       "verb_log": 0, "verb_disp": 0, "maxfevals": budget - 1, "tolfun": 0.0, "tolx": 0.0,
                       "tolflatfitness": 10**9, "tolstagnation": 10**9}
            es = cma.CMAEvolutionStrategy(list(start / top), sigma0, options)
            generation = 0
            while len(candidates) + popsize <= budget:
                xs = es.ask()
                generation += 1
                batch = [schedule(x, f"CMA-ES generation {generation}") for x in xs]
                got = mean_scores(returns_of(batch, env_kwargs, seeds, bar))
                candidates += batch
                scores += [float(s) for s in got]
                # CMA-ES minimises; a diverged schedule gets a large finite cost.
                es.tell(xs, [float(-s) if math.isfinite(s) else 1e12 for s in got])
                history.append({"generation": generation, "evaluations": len(candidates), "best": max(scores)})
    finally:
        np.random.set_state(saved)
    budget_info = {"knots": knots, "starts": starts, "budget": budget, "popsize": popsize, "sigma0": sigma0,
                   "seed": seed, "x0": [float(v) for v in start], "generations": len(history) - 1,
                   "history": history}
    tuning = tuning_of("piecewise-constant schedule (CMA-ES)", candidates, np.asarray(scores), seeds, budget_info)
    best = tuning.best
    assert isinstance(best, OpenLoop)
    knot_values = [best.k_t[s] for s in starts]
    tuning.best = OpenLoop("best CMA-ES schedule (kT from interval " + ", ".join(
        f"{s}: {v:.3g}" for s, v in zip(starts, knot_values)) + ")", k_t=best.k_t)
    tuning.budget["best_k_t"] = knot_values
    return tuning


def refined_decay(env_kwargs: dict[str, Any], seeds: Sequence[int], taus: Sequence[float] = (0.5, 2**-0.5, 1.0,
                  2**0.5, 2.0), floors: Sequence[float] = (0.5, 0.7, 0.85, 1.0, 1.2, 1.4),
                  bar: tqdm | None = None) -> Tuning:
    """The hand decays, then a finer grid of ``tau`` by floor around the best.

    The hand decays of :func:`~lylatherm_env.learning.baselines.hand_schedules` (``kT0`` in
    {top, top / 2}, ``tau`` in {0.3, 1, 3} s, floor in {0.05, 0.15, 0.3} top), then at the best
    one's ``kT0`` a grid of ``tau`` times ``taus`` by floor times ``floors`` (clipped into the
    ranges; the best itself is not run twice).

    Args:
        env_kwargs: The environment's arguments.
        seeds: The tuning seeds.
        taus: The factors on the best decay's ``tau``.
        floors: The factors on the best decay's floor.
        bar: A progress bar to advance by env steps.

    Returns:
        The tuning, its best renamed ``best refined decay: ...``.
    """
    task = task_of(env_kwargs)
    coarse = hand_decays(task)
    scores = mean_scores(returns_of(coarse, env_kwargs, seeds, bar))
    best = coarse[int(np.argmax(scores))]
    assert isinstance(best, DecaySchedule)
    fine = finer_decays(task, best, taus, floors)
    candidates = coarse + fine
    if fine:
        scores = np.concatenate([scores, mean_scores(returns_of(fine, env_kwargs, seeds, bar))])
    budget = {"grid": f"{len(coarse)} hand decays, then {len(fine)} around the best (tau x "
                      + ", ".join(f"{a:.3g}" for a in taus) + "; floor x " + ", ".join(f"{b:.3g}" for b in floors)
                      + ")"}
    tuning = tuning_of("decay, refined", candidates, scores, list(seeds), budget)
    tuning.best = best_decay(tuning.best)
    return tuning


def hand_decays(task: Task) -> list[Controller]:
    """The hand decays :func:`refined_decay` starts from (``kT0`` x ``tau`` x floor, 18)."""
    top = task.k_t_max
    return [DecaySchedule(f"decay kT0 = {k_t0:.3g}, tau = {tau:g} s, floor = {floor:.3g}", k_t0=k_t0, tau=tau,
                          floor=floor)
            for k_t0 in (top, top / 2) for tau in (0.3, 1.0, 3.0) for floor in (0.05 * top, 0.15 * top, 0.3 * top)]


def finer_decays(task: Task, best: DecaySchedule, taus: Sequence[float], floors: Sequence[float]) -> list[Controller]:
    """The finer decays of :func:`refined_decay` around ``best`` (``best`` itself left out)."""
    fine: list[Controller] = []
    for a in taus:
        for b in floors:
            if a == 1.0 and b == 1.0:
                continue
            tau = float(np.clip(best.tau * a, *DECAY_TIMES))
            floor = float(np.clip(best.floor * b, 0.0, task.k_t_max))
            fine.append(DecaySchedule(f"decay kT0 = {best.k_t0:.3g}, tau = {tau:.3g} s, floor = {floor:.3g}",
                                      k_t0=best.k_t0, tau=tau, floor=floor))
    return fine


def best_decay(chosen: Controller) -> DecaySchedule:
    """The decay :func:`refined_decay` chose, renamed ``best refined decay: ...``."""
    assert isinstance(chosen, DecaySchedule)
    return DecaySchedule(f"best refined decay: {chosen.name.removeprefix('decay ')}", k_t0=chosen.k_t0,
                         tau=chosen.tau, floor=chosen.floor)


@dataclass
class OpenLoopBaselines:
    """The tuned open-loop baselines of one task, each a :class:`Tuning`.

    In the order ``constant``, ``two_level``, ``cma``, ``decay``.
    """

    constant: Tuning
    two_level: Tuning
    cma: Tuning
    decay: Tuning

    @property
    def tunings(self) -> list[Tuning]:
        """The four tunings, in order."""
        return [self.constant, self.two_level, self.cma, self.decay]

    @property
    def controllers(self) -> list[Controller]:
        """The best of each tuning, in order."""
        return [t.best for t in self.tunings]


def open_loop_baselines(env_kwargs: dict[str, Any], seeds: Sequence[int], points: int = 9, knots: int = 10,
                        cma_budget: int = 121, cma_seed: int = 0, cma_sigma0: float = 0.05,
                        two_level: dict[str, Any] | None = None,
                        decay: dict[str, Any] | None = None, popsize: int | None = None,
                        bar: tqdm | None = None) -> OpenLoopBaselines:
    """The four open-loop baselines of a task, all tuned on ``seeds``.

    The best constant (the verdict's sweep of ``points``), the two-level step
    (:func:`tune_two_level`), the CMA-ES schedule with ``knots`` pieces warm-started at the best
    two-level step (whose ``k`` is a knot start: the step is in the family, so the schedule is at
    least as good on ``seeds``) and the refined decay (:func:`refined_decay`).

    Args:
        env_kwargs: The environment's arguments.
        seeds: The tuning seeds.
        points: The constants of the sweep.
        knots: The pieces of the CMA-ES schedule (the two-level grid's ``k`` are their starts).
        cma_budget: The CMA-ES schedule evaluations in all.
        cma_seed: The CMA-ES search's seed.
        cma_sigma0: CMA-ES's initial step, in units of ``k_t_max`` (small: the warm start is
            already good).
        two_level: More options of :func:`tune_two_level`.
        decay: More options of :func:`refined_decay`.
        popsize: The CMA-ES generation size (None: CMA-ES's own).
        bar: A progress bar to advance by env steps.

    Returns:
        The four tunings.

    Raises:
        OutOfRangeError: ``seeds`` empty, or an option outside its range.
    """
    seeds = list(seeds)
    if not seeds:
        raise OutOfRangeError("seeds is empty: a tuning needs at least one tuning seed")
    constant = best_constant(env_kwargs, seeds, points, bar)
    step = tune_two_level(env_kwargs, seeds, knots=knots, bar=bar, **(two_level or {}))
    task = task_of(env_kwargs)
    assert isinstance(step.best, OpenLoop)
    x0 = step_as_knots(step.best, knot_starts(episode_steps(task), knots))
    schedule = cma_schedule(env_kwargs, seeds, knots=knots, budget=cma_budget, seed=cma_seed, x0=x0,
                            sigma0=cma_sigma0, popsize=popsize, bar=bar)
    decays = refined_decay(env_kwargs, seeds, bar=bar, **(decay or {}))
    return OpenLoopBaselines(constant, step, schedule, decays)


__all__ = ["BATCH", "MissingCmaError", "OpenLoop", "OpenLoopBaselines", "Stacked", "Tuning", "best_constant",
           "best_decay", "cma_schedule", "episode_steps", "finer_decays",
           "hand_decays", "interval_index", "k_t_actions", "knot_starts", "mean_scores",
           "open_loop_baselines", "piecewise_constant", "refined_decay", "returns_of", "step_as_knots",
           "task_of", "tune_two_level", "tuning_of", "two_level_step"]
