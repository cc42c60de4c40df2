"""What chooses the actions in an evaluation.

A controller maps a batch of observations to a batch of normalised actions for its
environment, which is the task's environment with the controller's own ``env_overrides``
(an action mode, a gain) and ``reset_options``.

Besides the trained policy and constant ``kT``, hand-designed temperature schedules: an
open-loop decay, and two feedback rules on the measured tracking error ``|e|`` (the first ``n``
entries of the observation).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lylatherm_env.tasks import Task


@dataclass
class Controller:
    """A named rule from observations to actions; subclasses define :meth:`act`."""

    name: str
    env_overrides: dict[str, Any] = field(default_factory=dict, kw_only=True)
    reset_options: dict[str, Any] = field(default_factory=dict, kw_only=True)

    #: Whether the actions mean a ``kT`` in the units of the task handed to :meth:`act` (a
    #: baseline encodes its ``kT`` with ``task.action``): on instances whose top of the ``kT``
    #: range differs from the task's, :func:`~lylatherm_env.learning.episodes.run_episodes`
    #: re-encodes them for each slot's range (:meth:`~lylatherm_env.tasks.actions.ActionMode.rescaled`).
    #: False for a policy's actions, chosen in each slot's own normalised range.
    acts_in_k_t = True

    def __call__(self, observations: np.ndarray, task: Task) -> np.ndarray:
        """Actions ``(N, m)`` in ``[-1, 1]`` for observations ``(N, 3n + 4)``."""
        return self.act(observations, task)

    def act(self, observations: np.ndarray, task: Task) -> np.ndarray:
        """See :meth:`__call__`."""
        raise NotImplementedError


@dataclass
class ConstantKT(Controller):
    """Holds ``kT`` constant (with the law ``law`` where the action mode chooses one)."""

    k_t: float = 0.0
    law: dict[str, float] | None = None

    def act(self, observations: np.ndarray, task: Task) -> np.ndarray:
        """The constant action, once per observation."""
        return np.tile(task.action.encode(self.k_t, self.law or {}), (len(observations), 1))


@dataclass
class DecaySchedule(Controller):
    """The open-loop exponential decay of ``kT``.

    The open-loop schedule ``kT(t) = floor + (kT0 - floor) exp(-t / tau)``, run in the
    ``"schedule"`` action mode (the env applies it at every interval's start).
    """

    k_t0: float = 0.0
    tau: float = 1.0
    floor: float = 0.0

    def __post_init__(self) -> None:
        self.env_overrides = {"action_mode": "schedule", **self.env_overrides}

    def act(self, observations: np.ndarray, task: Task) -> np.ndarray:
        """The schedule's action (only the episode's first one counts)."""
        action = task.action.encode_schedule(self.k_t0, self.tau, self.floor)  # type: ignore[attr-defined]
        return np.tile(action, (len(observations), 1))


def error_norm(observations: np.ndarray, task: Task) -> np.ndarray:
    """``|e|`` of each observation (the measured tracking error)."""
    n = task.config.dimension
    return np.linalg.norm(observations[:, :n].astype(np.float64), axis=1)


def k_t_action(k_t: np.ndarray, task: Task) -> np.ndarray:
    """The ``"k_t"``-mode actions of ``kT`` values (clipped into the range)."""
    return np.clip(2.0 * k_t / task.k_t_max - 1.0, -1.0, 1.0).astype(np.float32)[:, None]


@dataclass
class ErrorThreshold(Controller):
    """Feedback on the measured error: ``kT = high`` while ``|e| > threshold``, else ``low``."""

    threshold: float = 0.05
    low: float = 0.0
    high: float = 0.0

    def act(self, observations: np.ndarray, task: Task) -> np.ndarray:
        """``high`` or ``low`` per observation."""
        return k_t_action(np.where(error_norm(observations, task) > self.threshold, self.high, self.low), task)


@dataclass
class EffortBounded(Controller):
    """The effort-bounded feedback on ``kT``.

    The effort-bounded feedback ``kT = clip((budget / |e| - k_e) / g, 0, kT_max)``, with
    ``g = 1/2 (p+1) gamma c0`` the feedback gain one unit of ``kT`` adds: the largest ``kT`` whose
    feedback term ``(k_e + g kT) |e|`` stays within the effort budget (``u_max`` where the task has
    one).
    """

    budget: float = 100.0

    def act(self, observations: np.ndarray, task: Task) -> np.ndarray:
        """The bounded ``kT`` per observation."""
        config = task.config
        g = 0.5 * (config.parameter_count + 1) * config.gamma * task.default_law[0]
        e = np.maximum(error_norm(observations, task), 1e-12)
        k_t = np.clip((self.budget / e - config.k_e) / max(g, 1e-12), 0.0, task.k_t_max)
        return k_t_action(k_t, task)


class Policy(Controller):
    """A trained SB3 policy behind its observation normalisation, acting deterministically."""

    acts_in_k_t = False

    def __init__(self, name: str, model: Any, normalize: Any) -> None:
        super().__init__(name)
        self._model = model
        self._normalize = normalize

    def act(self, observations: np.ndarray, task: Task) -> np.ndarray:
        """The policy's deterministic actions for the normalised observations."""
        actions, _ = self._model.predict(self._normalize.normalize_obs(observations), deterministic=True)
        return np.clip(np.asarray(actions, np.float32), -1.0, 1.0)


class Recorded(Controller):
    """Another controller, keeping every batch of actions it gives (one array per env step)."""

    def __init__(self, inner: Controller) -> None:
        super().__init__(inner.name, env_overrides=dict(inner.env_overrides), reset_options=dict(inner.reset_options))
        self.inner = inner
        self.acts_in_k_t = inner.acts_in_k_t
        #: The actions of every step, in order.
        self.actions: list[np.ndarray] = []

    def act(self, observations: np.ndarray, task: Task) -> np.ndarray:
        """The inner controller's actions, recorded."""
        actions = np.array(self.inner(observations, task), np.float32)
        self.actions.append(actions.copy())
        return actions


class Replay(Controller):
    """The actions a :class:`Recorded` controller gave, replayed.

    The actions a :class:`Recorded` controller gave, step by step, in its environment with
    ``env_overrides`` on top: with ``{"weight_noise": False}``, the deterministic loop under the
    same ``kT`` trajectory (the same Ito compensation gain, no weight noise). The same seeds must
    be run, in the same order.
    """

    def __init__(self, name: str, recorded: Recorded, env_overrides: dict[str, Any]) -> None:
        super().__init__(name, env_overrides={**recorded.env_overrides, **env_overrides},
                         reset_options=dict(recorded.reset_options))
        self._actions = recorded.actions
        self.acts_in_k_t = recorded.acts_in_k_t  # the recorded actions mean what the original's meant
        self._step = 0

    def act(self, observations: np.ndarray, task: Task) -> np.ndarray:
        """The recorded actions of this step.

        The recorded actions of this step (those of the last step once the record runs out:
        an episode the original run ended by divergence may run on here).
        """
        actions = self._actions[min(self._step, len(self._actions) - 1)]
        self._step += 1
        return actions
