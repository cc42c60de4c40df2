"""Open-loop baselines: temperature schedules ``kT(t)`` that never look at the observation, tuned
on tuning seeds only (issue 50, "Does feedback matter?"):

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
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env._core import OutOfRangeError
from lylatherm_env._validation import as_count, as_float_array, as_real, as_seed
from lylatherm_env.learning.baselines import constants
from lylatherm_env.learning.controllers import ConstantKT, Controller, DecaySchedule
from lylatherm_env.learning.episodes import run_episodes
from lylatherm_env.tasks import Task
from lylatherm_env.tasks.actions import DECAY_TIMES

#: The most sub-environments one tuning batch holds (candidates x tuning seeds).
BATCH = 256


def task_of(env_kwargs: dict[str, Any]) -> Task:
    """The task of ``env_kwargs`` (without the render mode)."""
    return Task(**{k: v for k, v in env_kwargs.items() if k != "render_mode"})


def episode_steps(task: Task) -> int:
    """Control intervals (env steps) of one episode of ``task``."""
    return int(math.ceil(task.config.steps / task.inner_steps))


def interval_index(observations: np.ndarray, task: Task) -> np.ndarray:
    """The index of the control interval each observation starts: read off its ``time`` entry
    (``t / t_f``), so an open-loop controller needs no state of its own and serves any number of
    episodes.
    """
    column = task.observation.slices["time"].start
    time = observations[:, column].astype(np.float64) * task.config.t_f
    return np.rint(time / task.control_interval).astype(np.int64)


def k_t_actions(k_t: np.ndarray, task: Task) -> np.ndarray:
    """The ``"k_t"``-mode actions ``(N, 1)`` of ``kT`` values, each the bits
    :meth:`~lylatherm_env.tasks.actions.KTAction.encode` gives it (what :class:`ConstantKT` sends).
    """
    top = task.action.k_t_max
    return np.clip((2.0 * np.asarray(k_t, np.float64) / top - 1.0).astype(np.float32), -1.0, 1.0)[:, None]


@dataclass
class OpenLoop(Controller):
    """The open-loop schedule ``kT`` of interval ``i`` = ``k_t[i]`` (the last entry past the end),
    in the ``"k_t"`` action mode with the task's law held.
    """

    k_t: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not self.k_t:
            raise OutOfRangeError("k_t is empty: an open-loop schedule needs at least one interval's kT")
        self.k_t = tuple(float(v) for v in as_float_array("k_t", list(self.k_t), (None,)))
        self.env_overrides = {"action_mode": "k_t", **self.env_overrides}

    def act(self, observations: np.ndarray, task: Task) -> np.ndarray:
        """The schedule's ``kT`` at each observation's interval."""
        index = np.clip(interval_index(observations, task), 0, len(self.k_t) - 1)
        return k_t_actions(np.asarray(self.k_t)[index], task)


class Stacked(Controller):
    """Several controllers in one batch: the first ``repeats`` sub-environments are the first
    controller's, the next ``repeats`` the second's, and so on. They must share their
    environment (``env_overrides`` and ``reset_options``).
    """

    def __init__(self, controllers: Sequence[Controller], repeats: int) -> None:
        if not controllers:
            raise OutOfRangeError("a stack needs at least one controller")
        first = controllers[0]
        for c in controllers[1:]:
            if c.env_overrides != first.env_overrides or c.reset_options != first.reset_options:
                raise ValueError(f"{c.name!r} and {first.name!r} run in different environments: they cannot share "
                                 "a batch")
        super().__init__(f"{len(controllers)} controllers", env_overrides=dict(first.env_overrides),
                         reset_options=dict(first.reset_options))
        self.controllers = list(controllers)
        self.repeats = as_count("repeats", repeats, low=1)

    def act(self, observations: np.ndarray, task: Task) -> np.ndarray:
        """Each controller's actions for its own sub-environments."""
        chunks = np.split(observations, len(self.controllers))
        return np.concatenate([np.asarray(c(chunk, task), np.float32) for c, chunk in zip(self.controllers, chunks)])


def returns_of(candidates: Sequence[Controller], env_kwargs: dict[str, Any], seeds: Sequence[int],
               bar: tqdm | None = None) -> np.ndarray:
    """Every candidate's return on every seed, ``(candidates, seeds)`` (NaN: diverged), the
    candidates stacked into batches of at most :data:`BATCH` sub-environments (consecutive
    candidates that share an environment share a batch).
    """
    seeds = list(seeds)
    per_batch = max(1, BATCH // len(seeds))
    out = np.full((len(candidates), len(seeds)), np.nan)
    start = 0
    while start < len(candidates):
        stop = start + 1
        while (stop < len(candidates) and stop - start < per_batch
               and candidates[stop].env_overrides == candidates[start].env_overrides
               and candidates[stop].reset_options == candidates[start].reset_options):
            stop += 1
        group = candidates[start:stop]
        episodes = run_episodes(Stacked(group, len(seeds)), env_kwargs, seeds * len(group), bar=bar)
        out[start:stop] = np.asarray(episodes.metrics["return"], float).reshape(len(group), len(seeds))
        start = stop
    return out


def mean_scores(returns: np.ndarray) -> np.ndarray:
    """Each row's mean return, a diverged episode (NaN) counting as minus infinity."""
    return np.mean(np.nan_to_num(np.asarray(returns, float), nan=-np.inf), axis=-1)


@dataclass
class Tuning:
    """A tuning on the tuning seeds: the candidates' names and mean returns in the order they
    were evaluated, the best candidate and its score, and the search budget spent.
    """

    family: str
    best: Controller
    best_score: float
    names: list[str]
    scores: list[float]
    seeds: list[int]
    budget: dict[str, Any] = field(default_factory=dict)

    @property
    def evaluations(self) -> int:
        """Candidate schedules evaluated (each on every tuning seed)."""
        return len(self.scores)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields."""
        return {"family": self.family, "best": self.best.name, "best_score": self.best_score,
                "evaluations": self.evaluations, "episodes": self.evaluations * len(self.seeds),
                "tuning_seeds": self.seeds, "budget": self.budget,
                "candidates": [{"name": n, "mean_return": s} for n, s in zip(self.names, self.scores)]}


def _tuning(family: str, candidates: Sequence[Controller], scores: np.ndarray, seeds: list[int],
            budget: dict[str, Any]) -> Tuning:
    best = int(np.argmax(scores))  # the first of equal scores, as baselines.tune keeps
    return Tuning(family, candidates[best], float(scores[best]), [c.name for c in candidates],
                  [float(s) for s in scores], list(seeds), budget)


def best_constant(env_kwargs: dict[str, Any], seeds: Sequence[int], points: int = 9,
                  bar: tqdm | None = None) -> Tuning:
    """The best constant ``kT`` of the verdict's sweep (:func:`baselines.constants`, ``points``
    values with both ends of the range), scored in one batch.
    """
    candidates = constants(task_of(env_kwargs), as_count("points", points, low=2))
    scores = mean_scores(returns_of(candidates, env_kwargs, seeds, bar))
    tuning = _tuning("constant kT", candidates, scores, list(seeds), {"grid": f"{points} constants"})
    best = tuning.best
    assert isinstance(best, ConstantKT)
    tuning.best = ConstantKT(f"best constant kT = {best.k_t:.4g}", k_t=best.k_t, law=best.law)
    return tuning


def two_level_step(task: Task, k: int, k_t: float) -> OpenLoop:
    """The schedule ``kT = k_t_max`` over the first ``k`` intervals, then ``k_t``.

    Raises:
        OutOfRangeError: ``k`` outside ``[0, intervals of an episode]`` or ``k_t`` outside
            ``[0, k_t_max]``, naming the argument and the range.
    """
    steps = episode_steps(task)
    k = as_count("k", k, low=0, high=steps)
    k_t = as_real("k_t", k_t, 0.0, task.k_t_max)
    values = (task.k_t_max,) * k + (k_t,) * (steps - k)
    return OpenLoop(f"two-level step: kT_max for {k} interval{'s' if k != 1 else ''}, then kT = {k_t:.4g}",
                    k_t=values)


def knot_starts(steps: int, knots: int) -> list[int]:
    """The first interval of each of ``knots`` pieces of an episode of ``steps`` intervals: piece
    ``j`` starts near ``steps ** (j / knots) - 1``, one interval at least after the piece before
    (so the first pieces are single intervals, where the transient is, and the last ones long).
    For 100 intervals and 10 knots: 0, 1, 2, 3, 5, 9, 14, 24, 38, 62.

    Raises:
        OutOfRangeError: ``knots`` outside ``[1, steps]``.
    """
    steps = as_count("steps", steps, low=1)
    knots = as_count("knots", knots, low=1, high=steps)
    starts = [0]
    for j in range(1, knots):
        start = max(starts[-1] + 1, math.floor(steps ** (j / knots)) - 1)
        starts.append(min(start, steps - (knots - j)))
    return starts


def piecewise_constant(task: Task, values: Sequence[float], starts: Sequence[int], name: str | None = None) -> OpenLoop:
    """The open-loop schedule holding ``values[j]`` from interval ``starts[j]`` to the next start.

    Raises:
        OutOfRangeError: a value outside ``[0, k_t_max]``, or starts that do not begin at 0 and
            increase within the episode, naming the entry.
    """
    steps = episode_steps(task)
    values = list(as_float_array("values", list(values), (len(starts),)))
    for j, v in enumerate(values):
        as_real(f"values[{j}]", v, 0.0, task.k_t_max)
    if not starts or starts[0] != 0 or any(b <= a for a, b in zip(starts, starts[1:])) or starts[-1] >= steps:
        raise OutOfRangeError(f"starts = {list(starts)}: allowed increasing interval indices from 0, below {steps}")
    lengths = np.diff([*starts, steps])
    per_interval = tuple(float(v) for v in np.repeat(values, lengths))
    label = name or "piecewise-constant kT: " + ", ".join(f"{v:.3g} from {s}" for v, s in zip(values, starts))
    return OpenLoop(label, k_t=per_interval)


def _k_grid(task: Task, knots: int, count: int) -> list[int]:
    """The step lengths of the two-level grid: 0 (the constant) and the first knot starts, so
    that every step of the grid is a schedule of :func:`cma_schedule`'s family.
    """
    return knot_starts(episode_steps(task), knots)[:count]


def tune_two_level(env_kwargs: dict[str, Any], seeds: Sequence[int], ks: Sequence[int] | None = None,
                   points: int = 12, low: float = 0.05, refine: int = 6, knots: int = 10,
                   bar: tqdm | None = None) -> Tuning:
    """The two-level step tuned on ``seeds``: a grid of ``ks`` (default: the first 6 knot starts
    of :func:`knot_starts` with ``knots``, 0 included) by ``points`` values of ``kT`` geometric
    from ``low * k_t_max`` to ``k_t_max``; then, at the best ``k``, ``refine`` values of ``kT``
    between the best one's grid neighbours (geometric, the grid's ratio to the power of
    multiples of ``1 / (refine / 2 + 1)``).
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
    tuning = _tuning("two-level step", candidates, scores, list(seeds), budget)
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
    """The best piecewise-constant schedule with ``knots`` pieces (:func:`knot_starts`) found by
    CMA-ES on ``seeds``, with ``budget`` schedule evaluations in all: the warm start ``x0`` (the
    ``kT`` of each piece; default: ``k_t_max / 2`` throughout), then generations of ``popsize``
    (default: CMA-ES's own, ``4 + floor(3 ln K)``) while a whole one fits in what is left. Each
    generation runs in one batch. The search works on ``kT / k_t_max`` in ``[0, 1]`` (CMA-ES's
    bound transform) with initial step ``sigma0`` in those units. The result is the best schedule
    evaluated, the warm start included, so it is never worse on ``seeds`` than ``x0``.

    Deterministic for a given ``seed``: CMA-ES draws from NumPy's global generator, which is
    seeded for the search (with ``seed + 1``: ``cma`` reads 0 as "seed from the clock") and put
    back as it was after it.

    Raises:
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
    tuning = _tuning("piecewise-constant schedule (CMA-ES)", candidates, np.asarray(scores), seeds, budget_info)
    best = tuning.best
    assert isinstance(best, OpenLoop)
    knot_values = [best.k_t[s] for s in starts]
    tuning.best = OpenLoop("best CMA-ES schedule (kT from interval " + ", ".join(
        f"{s}: {v:.3g}" for s, v in zip(starts, knot_values)) + ")", k_t=best.k_t)
    tuning.budget["best_k_t"] = knot_values
    return tuning


def step_as_knots(schedule: OpenLoop, starts: Sequence[int]) -> list[float]:
    """The ``kT`` of each piece of a schedule that is constant on the pieces (a two-level step
    whose ``k`` is a knot start): the warm start of :func:`cma_schedule`.
    """
    values = [schedule.k_t[min(s, len(schedule.k_t) - 1)] for s in starts]
    ends = [*starts[1:], len(schedule.k_t)]
    for s, e, v in zip(starts, ends, values):
        if any(x != v for x in schedule.k_t[s:e]):
            raise ValueError(f"{schedule.name} is not constant on the pieces {list(starts)}")
    return values


def refined_decay(env_kwargs: dict[str, Any], seeds: Sequence[int], taus: Sequence[float] = (0.5, 2**-0.5, 1.0,
                  2**0.5, 2.0), floors: Sequence[float] = (0.5, 0.7, 0.85, 1.0, 1.2, 1.4),
                  bar: tqdm | None = None) -> Tuning:
    """The hand decays of :func:`baselines.hand_schedules` (``kT0`` in {top, top / 2}, ``tau`` in
    {0.3, 1, 3} s, floor in {0.05, 0.15, 0.3} top), then at the best one's ``kT0`` a grid of
    ``tau`` times ``taus`` by floor times ``floors`` (clipped into the ranges; the best itself is
    not run twice).
    """
    task = task_of(env_kwargs)
    top = task.k_t_max
    coarse: list[Controller] = [
        DecaySchedule(f"decay kT0 = {k_t0:.3g}, tau = {tau:g} s, floor = {floor:.3g}", k_t0=k_t0, tau=tau, floor=floor)
        for k_t0 in (top, top / 2) for tau in (0.3, 1.0, 3.0) for floor in (0.05 * top, 0.15 * top, 0.3 * top)]
    scores = mean_scores(returns_of(coarse, env_kwargs, seeds, bar))
    best = coarse[int(np.argmax(scores))]
    assert isinstance(best, DecaySchedule)
    fine: list[Controller] = []
    for a in taus:
        for b in floors:
            if a == 1.0 and b == 1.0:
                continue
            tau = float(np.clip(best.tau * a, *DECAY_TIMES))
            floor = float(np.clip(best.floor * b, 0.0, top))
            fine.append(DecaySchedule(f"decay kT0 = {best.k_t0:.3g}, tau = {tau:.3g} s, floor = {floor:.3g}",
                                      k_t0=best.k_t0, tau=tau, floor=floor))
    candidates = coarse + fine
    if fine:
        scores = np.concatenate([scores, mean_scores(returns_of(fine, env_kwargs, seeds, bar))])
    budget = {"grid": f"{len(coarse)} hand decays, then {len(fine)} around the best (tau x "
                      + ", ".join(f"{a:.3g}" for a in taus) + "; floor x " + ", ".join(f"{b:.3g}" for b in floors)
                      + ")"}
    tuning = _tuning("decay, refined", candidates, scores, list(seeds), budget)
    chosen = tuning.best
    assert isinstance(chosen, DecaySchedule)
    tuning.best = DecaySchedule(f"best refined decay: {chosen.name.removeprefix('decay ')}", k_t0=chosen.k_t0,
                                tau=chosen.tau, floor=chosen.floor)
    return tuning


@dataclass
class OpenLoopBaselines:
    """The tuned open-loop baselines of one task (each a :class:`Tuning`), in the order
    ``constant``, ``two_level``, ``cma``, ``decay``.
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
    """The best constant (the verdict's sweep of ``points``), the two-level step
    (:func:`tune_two_level`, options ``two_level``), the CMA-ES schedule with ``knots`` pieces
    warm-started at the best two-level step (whose ``k`` is a knot start: the step is in the
    family, so the schedule is at least as good on ``seeds``; initial step ``cma_sigma0`` in units
    of ``k_t_max``, small: the warm start is already good) and the refined decay (options
    ``decay``), all tuned on ``seeds``.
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
           "cma_schedule", "episode_steps", "interval_index", "k_t_actions", "knot_starts", "mean_scores",
           "open_loop_baselines", "piecewise_constant", "refined_decay", "returns_of", "step_as_knots",
           "task_of", "tune_two_level", "two_level_step"]
