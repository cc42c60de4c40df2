"""Action modes: how a normalised action in ``[-1, 1]^m`` becomes the temperature ``(kT, law)``.

One class per mode. Each has its action space, its checks and its decoding, and says what set
of actions the certificate's shield keeps it in. The engine applies the shield itself
(``docs/model.md``, section 3); the mode only decodes.

Decoding works on *columns*: one entry per action component, a float for one run or a
``(N,)`` array for a batch. The same formula then serves the single and the batched
environment, which is what keeps sub-environment ``i`` of a batch bit-identical to a single
environment.
"""

from __future__ import annotations

import copy
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from lylatherm_env._core import OutOfRangeError
from lylatherm_env._validation import as_float_array
from lylatherm_env.presets import LAW_FIELDS

#: Upper ends of the law coefficients in ``action_mode="k_t+law"`` (lower ends are 0).
LAW_MAXIMA = {"c0": 20.0, "cx": 0.1, "ctheta": 0.01, "ce": 1.0}

#: A temperature law ``(c0, cx, ctheta, ce)``: floats for one run, ``(N,)`` arrays for a batch.
Law = tuple[Any, Any, Any, Any]

#: The schedule a ``"schedule"`` episode holds: ``[kT0, tau, floor, chosen]``, shape (4,) for one
#: run or (N, 4) for a batch (``chosen`` is 1 once the episode's first action has fixed it).
Schedule = np.ndarray


def constant_grid(k_t_max: float, points: int) -> list[float]:
    """``points`` values of ``kT`` from 0 to ``k_t_max``, both ends included, geometric between."""
    if points < 2:
        raise ValueError("a sweep needs at least its two ends")
    inner = np.geomspace(1e-3 * k_t_max, k_t_max, points - 1) if points > 2 else np.array([k_t_max])
    return [0.0, *[float(k) for k in inner]]


def no_schedule(batch: int | None = None) -> Schedule:
    """The schedule state of an episode that has not chosen one yet."""
    return np.zeros(4) if batch is None else np.zeros((batch, 4))


class ActionMode:
    """How a normalised action maps to ``(kT, law)``; subclasses fix the components."""

    #: The ``action_mode`` name.
    name: ClassVar[str]
    #: What each component sets.
    components: ClassVar[tuple[str, ...]]
    #: What the shield keeps the actions in.
    admissible_set: ClassVar[str]
    #: The components that map onto ``[0, k_t_max]`` (a ``kT`` each).
    k_t_components: ClassVar[tuple[int, ...]] = (0,)

    def __init__(self, k_t_max: float, clip: bool = False) -> None:
        self.k_t_max = k_t_max
        #: Whether finite actions outside ``[-1, 1]`` are clipped into it (else they raise).
        self.clip = clip
        self.shape = (len(self.components),)
        self.space = spaces.Box(-1.0, 1.0, shape=self.shape, dtype=np.float32)

    def columns(self, actions: Any, batch: int | None = None) -> list[Any]:
        """The checked action components.

        Floats (``batch`` None: one action of shape (m,)) or ``(batch,)`` float64 arrays (a
        batch of shape (batch, m)).

        Raises:
            ShapeError: the wrong shape.
            OutOfRangeError: a non-real dtype, a NaN, or a value outside ``[-1, 1]`` (unless
                ``clip``: then only a NaN or an infinity); the message names the entry.
        """
        name = "action" if batch is None else "actions"
        shape = self.shape if batch is None else (batch, *self.shape)
        if type(actions) is np.ndarray and actions.shape == shape and actions.dtype.kind == "f":
            array = actions  # the common case, checked without the array machinery
        else:
            array = as_float_array(name, actions, shape)
        if self.clip:
            array = np.clip(as_float_array(name, array, shape), -1.0, 1.0)  # NaN and inf still raise
        if batch is None:
            values = array.tolist()
            for j, value in enumerate(values):
                if not -1.0 <= value <= 1.0:  # also rejects NaN
                    raise OutOfRangeError(f"action[{j}] = {value} is out of range: allowed [-1, 1]")
            return values
        outside = ~((array >= -1.0) & (array <= 1.0))
        if outside.any():
            i, j = (int(v) for v in np.argwhere(outside)[0])
            raise OutOfRangeError(f"actions[{i}, {j}] = {array[i, j]} is out of range: allowed [-1, 1]")
        wide = np.asarray(array, dtype=np.float64)
        return [np.ascontiguousarray(wide[:, j]) for j in range(self.shape[0])]

    def stacked(self, k_t_max: np.ndarray) -> ActionMode:
        """This mode decoding row ``i`` of a batch with ``k_t_max[i]`` (``Task.stacked``).

        The formulas are elementwise, so row ``i`` has the bits a mode of top ``k_t_max[i]``
        gives on its own. For decoding only: the action space is this mode's.
        """
        out = copy.copy(self)
        out.k_t_max = k_t_max  # type: ignore[assignment]
        return out

    def k_t(self, column: Any) -> Any:
        """``kT`` from its normalised component: ``[-1, 1]`` onto ``[0, k_t_max]``."""
        return (column + 1.0) * 0.5 * self.k_t_max

    def decode(self, columns: list[Any], held_law: Law, time: Any,
               schedule: Schedule) -> tuple[Any, Law, Schedule]:
        """``(kT, law, schedule)`` of checked columns at the interval's start ``time``.

        ``held_law`` is the law held when the action does not choose one, ``schedule`` the
        episode's schedule state (see :data:`Schedule`; unused outside ``"schedule"``).
        """
        raise NotImplementedError

    def encode(self, k_t: float, law: dict[str, float]) -> np.ndarray:
        """The normalised action that decodes to ``kT`` and ``law``.

        The normalised action (float32) that decodes to ``kT`` and ``law`` (clipped into the
        box): what a constant-action baseline sends.
        """
        raise NotImplementedError

    def rescaled(self, actions: np.ndarray, k_t_max: np.ndarray) -> np.ndarray:
        """Actions encoded for this mode's ``k_t_max``, re-encoded for each row's own ``k_t_max``.

        Each ``kT`` component (:attr:`k_t_components`) keeps its ``kT``, clipped into the row's
        range; the other components are unchanged. So a baseline that encodes a ``kT`` with a
        task's action mode means the same ``kT`` in a slot whose instance has another top of the
        range (float32 rounding apart: the re-encoded value is not always the bit a direct
        encoding for that range gives).

        Args:
            actions: ``(N, m)`` normalised actions.
            k_t_max: ``(N,)``, each row's top of the ``kT`` range.
        """
        out = np.array(actions, np.float32, copy=True)
        ratio = self.k_t_max / np.asarray(k_t_max, np.float64)
        for j in self.k_t_components:
            out[:, j] = np.clip((out[:, j].astype(np.float64) + 1.0) * ratio - 1.0, -1.0, 1.0)
        return out


class KTAction(ActionMode):
    """``action_mode="k_t"``: one component, ``kT``.

    ``action_mode="k_t"``: one component, ``kT`` in ``[0, k_t_max]``; the law is held (the
    env's ``law`` or ``case``, or ``reset(options={"law": ...})``).
    """

    name = "k_t"
    components = ("k_t",)
    admissible_set = "kT in [0, admissible kT of the held law]"

    def decode(self, columns: list[Any], held_law: Law, time: Any,
               schedule: Schedule) -> tuple[Any, Law, Schedule]:
        """``kT`` from the action, the held law unchanged."""
        return self.k_t(columns[0]), held_law, schedule

    def encode(self, k_t: float, law: dict[str, float]) -> np.ndarray:
        """``[2 kT / k_t_max - 1]``."""
        return np.clip(np.array([2.0 * k_t / self.k_t_max - 1.0], np.float32), -1.0, 1.0)


class KTLawAction(ActionMode):
    """``action_mode="k_t+law"``: ``kT`` and the four law coefficients.

    ``action_mode="k_t+law"``: ``kT`` and the four law coefficients, each mapped onto
    ``[0, max]`` (``LAW_MAXIMA``).
    """

    name = "k_t+law"
    components = ("k_t", *LAW_FIELDS)
    admissible_set = "kT in [0, admissible kT of the chosen law], the law in the box"

    def decode(self, columns: list[Any], held_law: Law, time: Any,
               schedule: Schedule) -> tuple[Any, Law, Schedule]:
        """``kT`` and the law from the action."""
        law = tuple((c + 1.0) * 0.5 * LAW_MAXIMA[k] for c, k in zip(columns[1:], LAW_FIELDS))
        return self.k_t(columns[0]), law, schedule  # type: ignore[return-value]

    def encode(self, k_t: float, law: dict[str, float]) -> np.ndarray:
        """``[2 kT / k_t_max - 1, 2 c / c_max - 1, ...]``."""
        values = [2.0 * k_t / self.k_t_max - 1.0]
        values += [2.0 * law.get(k, 0.0) / LAW_MAXIMA[k] - 1.0 for k in LAW_FIELDS]
        return np.clip(np.array(values, np.float32), -1.0, 1.0)


#: The range of the schedule's decay time ``tau`` (s), mapped log-uniformly.
DECAY_TIMES = (0.05, 100.0)


class ScheduleAction(ActionMode):
    """``action_mode="schedule"``: the first action fixes a temperature schedule.

    ``action_mode="schedule"``: the episode's first action fixes a temperature schedule
    ``kT(t) = floor + (kT0 - floor) exp(-t / tau)``, evaluated at the start of every interval;
    later actions are ignored. ``kT0`` and ``floor`` map onto ``[0, k_t_max]``, ``tau`` onto
    ``[0.05, 100]`` s log-uniformly. The law is held as in ``"k_t"`` mode. This is a schedule in
    the RL sense: one choice per episode, so schedules can be learned and compared.
    """

    name = "schedule"
    components = ("k_t0", "decay_time", "floor")
    k_t_components = (0, 2)
    admissible_set = "kT(t) in [0, admissible kT of the held law] at every interval (shielded per interval)"

    def decode(self, columns: list[Any], held_law: Law, time: Any,
               schedule: Schedule) -> tuple[Any, Law, Schedule]:
        """The schedule's ``kT`` at ``time``; the first action of an episode fixes it."""
        low, high = np.log(DECAY_TIMES[0]), np.log(DECAY_TIMES[1])
        chosen = np.asarray([self.k_t(columns[0]), np.exp(low + (columns[1] + 1.0) * 0.5 * (high - low)),
                             self.k_t(columns[2]), np.ones_like(np.asarray(columns[0], float))]).T
        schedule = np.where(schedule[..., 3:] > 0.0, schedule, chosen)
        k_t0, tau, floor = schedule[..., 0], schedule[..., 1], schedule[..., 2]
        k_t = floor + (k_t0 - floor) * np.exp(-np.asarray(time) / tau)
        return (float(k_t) if k_t.ndim == 0 else k_t), held_law, schedule

    def encode(self, k_t: float, law: dict[str, float]) -> np.ndarray:
        """The constant schedule ``kT(t) = kT`` (``kT0 = floor = kT``)."""
        a = 2.0 * k_t / self.k_t_max - 1.0
        return np.clip(np.array([a, 1.0, a], np.float32), -1.0, 1.0)

    def encode_schedule(self, k_t0: float, tau: float, floor: float) -> np.ndarray:
        """The action that fixes the schedule ``(kT0, tau, floor)``."""
        low, high = np.log(DECAY_TIMES[0]), np.log(DECAY_TIMES[1])
        values = [2.0 * k_t0 / self.k_t_max - 1.0, 2.0 * (np.log(tau) - low) / (high - low) - 1.0,
                  2.0 * floor / self.k_t_max - 1.0]
        return np.clip(np.array(values, np.float32), -1.0, 1.0)


#: Every action mode by name.
ACTION_MODES: dict[str, type[ActionMode]] = {m.name: m for m in (KTAction, KTLawAction, ScheduleAction)}
