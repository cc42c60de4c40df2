"""Open-loop schedules as controllers, and their scores on tuning seeds in one batch (issue 50).

The pieces :mod:`lylatherm_env.learning.open_loop` tunes its baselines with: :class:`OpenLoop`,
a ``kT(t)`` that never looks at the observation; the schedule families (:func:`two_level_step`,
:func:`piecewise_constant` on the pieces of :func:`knot_starts`); :class:`Stacked`, several
candidates as sub-environments of one native batch, and :func:`returns_of` and
:func:`mean_scores`, their returns and scores; :class:`Tuning`, a tuning's record.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env._core import OutOfRangeError
from lylatherm_env._validation import as_count, as_float_array, as_real
from lylatherm_env.learning.controllers import Controller
from lylatherm_env.learning.episodes import run_episodes
from lylatherm_env.learning.instance_scoring import task_arguments
from lylatherm_env.tasks import Task

#: The most sub-environments one tuning batch holds (candidates x tuning seeds).
BATCH = 256


def task_of(env_kwargs: dict[str, Any]) -> Task:
    """The task of ``env_kwargs`` (without the render mode and the instances: the task's own instance)."""
    return Task(**task_arguments(env_kwargs))


def episode_steps(task: Task) -> int:
    """Control intervals (env steps) of one episode of ``task``."""
    return int(math.ceil(task.config.steps / task.inner_steps))


def interval_index(observations: np.ndarray, task: Task) -> np.ndarray:
    """The index of the control interval each observation starts.

    Read off the observation's ``time`` entry (``t / t_f``), so an open-loop controller needs no
    state of its own and serves any number of episodes.

    Args:
        observations: A batch of observations ``(N, 3n + 4)`` of ``task``.
        task: The task the observations come from.

    Returns:
        The interval indices ``(N,)``, as integers.
    """
    column = task.observation.slices["time"].start
    time = observations[:, column].astype(np.float64) * task.config.t_f
    return np.rint(time / task.control_interval).astype(np.int64)


def k_t_actions(k_t: np.ndarray, task: Task) -> np.ndarray:
    """The ``"k_t"``-mode actions of ``kT`` values.

    Each action is the bits :meth:`~lylatherm_env.tasks.actions.KTAction.encode` gives its ``kT``
    (what :class:`~lylatherm_env.learning.controllers.ConstantKT` sends).

    Args:
        k_t: The ``kT`` values ``(N,)``.
        task: The task whose ``k_t_max`` scales the action.

    Returns:
        The actions ``(N, 1)``, float32 in ``[-1, 1]``.
    """
    top = task.action.k_t_max
    return np.clip((2.0 * np.asarray(k_t, np.float64) / top - 1.0).astype(np.float32), -1.0, 1.0)[:, None]


@dataclass
class OpenLoop(Controller):
    """The open-loop schedule: ``kT`` of interval ``i`` is ``k_t[i]`` (the last entry past the end).

    It runs in the ``"k_t"`` action mode with the task's law held.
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
    """Several controllers in one batch, each on ``repeats`` consecutive sub-environments.

    The first ``repeats`` sub-environments are the first controller's, the next ``repeats`` the
    second's, and so on. The controllers must share their environment (``env_overrides`` and
    ``reset_options``).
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
        kinds = {c.acts_in_k_t for c in self.controllers}
        if len(kinds) > 1:
            raise ValueError("a stack of controllers acting in kT and of policies acting in each slot's own range")
        self.acts_in_k_t = kinds.pop()

    def act(self, observations: np.ndarray, task: Task) -> np.ndarray:
        """Each controller's actions for its own sub-environments."""
        chunks = np.split(observations, len(self.controllers))
        return np.concatenate([np.asarray(c(chunk, task), np.float32) for c, chunk in zip(self.controllers, chunks)])


def returns_of(candidates: Sequence[Controller], env_kwargs: dict[str, Any], seeds: Sequence[int],
               bar: tqdm | None = None) -> np.ndarray:
    """Every candidate's return on every seed, the candidates stacked into batches.

    A batch holds at most :data:`BATCH` sub-environments; consecutive candidates that share an
    environment share a batch.

    Args:
        candidates: The controllers to score.
        env_kwargs: The environment's arguments.
        seeds: One episode per seed and candidate.
        bar: A progress bar to advance by env steps.

    Returns:
        The returns ``(candidates, seeds)`` (NaN: diverged).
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
    """A tuning on the tuning seeds.

    The candidates' names and mean returns in the order they were evaluated, the best candidate
    and its score, and the search budget spent.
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


def tuning_of(family: str, candidates: Sequence[Controller], scores: np.ndarray, seeds: list[int],
              budget: dict[str, Any]) -> Tuning:
    """The :class:`Tuning` of scored candidates, the best the first of the highest scores.

    Args:
        family: The family's name.
        candidates: The candidates, in the order they were evaluated.
        scores: Their mean returns, in the same order.
        seeds: The tuning seeds.
        budget: The search budget spent.

    Returns:
        The tuning.
    """
    best = int(np.argmax(scores))  # the first of equal scores, as baselines.tune keeps
    return Tuning(family, candidates[best], float(scores[best]), [c.name for c in candidates],
                  [float(s) for s in scores], list(seeds), budget)


def two_level_step(task: Task, k: int, k_t: float) -> OpenLoop:
    """The schedule ``kT = k_t_max`` over the first ``k`` intervals, then ``k_t``.

    Args:
        task: The task (its episode length and ``k_t_max``).
        k: The intervals at ``k_t_max``.
        k_t: The ``kT`` after them.

    Returns:
        The schedule, one ``kT`` per interval.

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
    """The first interval of each of ``knots`` pieces of an episode of ``steps`` intervals.

    Piece ``j`` starts near ``steps ** (j / knots) - 1``, one interval at least after the piece
    before (so the first pieces are single intervals, where the transient is, and the last ones
    long). For 100 intervals and 10 knots: 0, 1, 2, 3, 5, 9, 14, 24, 38, 62.

    Args:
        steps: The intervals of an episode.
        knots: The pieces.

    Returns:
        The pieces' first intervals, increasing from 0.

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

    Args:
        task: The task (its episode length and ``k_t_max``).
        values: The ``kT`` of each piece.
        starts: The first interval of each piece.
        name: The schedule's name (None: its values and starts).

    Returns:
        The schedule, one ``kT`` per interval.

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


def step_as_knots(schedule: OpenLoop, starts: Sequence[int]) -> list[float]:
    """The ``kT`` of each piece of a schedule that is constant on the pieces.

    Such a schedule is a two-level step whose ``k`` is a knot start: the warm start of
    :func:`~lylatherm_env.learning.open_loop.cma_schedule`.

    Args:
        schedule: The schedule.
        starts: The first interval of each piece.

    Returns:
        The ``kT`` of each piece.

    Raises:
        ValueError: a schedule that is not constant on the pieces.
    """
    values = [schedule.k_t[min(s, len(schedule.k_t) - 1)] for s in starts]
    ends = [*starts[1:], len(schedule.k_t)]
    for s, e, v in zip(starts, ends, values):
        if any(x != v for x in schedule.k_t[s:e]):
            raise ValueError(f"{schedule.name} is not constant on the pieces {list(starts)}")
    return values


__all__ = ["BATCH", "OpenLoop", "Stacked", "Tuning", "episode_steps", "interval_index", "k_t_actions",
           "knot_starts", "mean_scores", "piecewise_constant", "returns_of", "step_as_knots", "task_of",
           "tuning_of", "two_level_step"]
