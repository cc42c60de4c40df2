"""The observation: what the agent sees of the closed loop, declared entry by entry.

Each :class:`ObservationEntry` says what it is, how many numbers it takes for a plant of
dimension ``n``, its bounds and how its value is read off the loop; :data:`ENTRIES` lists them in
the observation's order, and :class:`ObservationLayout` (the slices, the ``Box`` and the float32
vector) and the table in the env's docstring (``LyLAThermEnv``, "Observation Space";
``scripts/tools/generate_stubs.py`` writes it, ``tests/test_stubs.py`` checks it) are built from that
list. For a plant of dimension ``n`` the observation has ``3 n + 4`` float32 entries.

``x_d_bar`` is the reference's bound. The formula works on one run (vectors ``(n,)`` and
floats) and on a batch (``(N, n)`` and ``(N,)`` arrays) alike.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from lylatherm_env._core import IntervalReport
from lylatherm_env.tasks.compiled import Block, Compiled, compile_function

#: Upper end of the ``log1p(T)`` entry.
LOG_TEMPERATURE_MAX = 100.0

#: float32's largest finite value: no bound or observation entry goes past it.
FLOAT32_MAX = float(np.finfo(np.float32).max)


def at_most_one(value: Any) -> Any:
    """``min(value, 1)`` for a float or every entry of an array."""
    return min(value, 1.0) if isinstance(value, float) else np.minimum(value, 1.0)


def at_most_one_of_one(value: float) -> float:
    """``min(value, 1)`` of one float."""
    return min(value, 1.0)


def log_temperature_of_one(temperature: float) -> float:
    """``min(log1p(max(T, 0)), 100)`` of one float, by ``math.log1p``."""
    return min(math.log1p(max(temperature, 0.0)), LOG_TEMPERATURE_MAX)


def log_temperature(temperature: Any) -> Any:
    """The log temperature of a float or an array.

    :func:`log_temperature_of_one` of a float, or of every entry of an array (the same libm
    call for one run and for every entry of a batch, so that both give the same bits).
    """
    if isinstance(temperature, np.ndarray):
        return np.array([log_temperature_of_one(t) for t in temperature.tolist()])
    return log_temperature_of_one(temperature)


#: What an entry's expression may name: what the observation is read from (the state ``x`` as
#: measured and ``x_d``, ``(n,)`` or ``(N, n)``; the applied ``kT`` and largest temperature of the
#: last interval, ``|theta|`` and the time, floats or ``(N,)`` arrays) ...
INPUTS = ("x", "x_d", "k_t", "temperature", "theta_norm", "time")

#: The report's field each of them is (``IntervalReport``, ``BatchReport``).
REPORT_FIELDS = {"x": "x_measured", "x_d": "x_d", "k_t": "k_t", "temperature": "max_temperature",
                 "theta_norm": "theta_norm", "time": "time"}

#: ... the layout's constants ...
CONSTANTS = ("state_bound", "reference_bound", "k_t_max", "theta_bar", "eps_rel", "t_f")

#: ... and these helpers: each as it works on a float or an array, and as it works on a float
#: only (the one-run observation's fast path binds that).
HELPERS: dict[str, tuple[Callable[[Any], Any], Callable[[float], float]]] = {
    "at_most_one": (at_most_one, at_most_one_of_one),
    "log_temperature": (log_temperature, log_temperature_of_one),
}


@dataclass(frozen=True)
class ObservationEntry:
    """One entry of the observation.

    Attributes:
        name: its key in :attr:`ObservationLayout.slices`.
        meaning: what it is (the docstring tables).
        bounds: its bounds as a formula (the docstring tables).
        per_dimension: whether it takes ``n`` numbers (else one).
        signed: whether its box is ``[-high, high]`` (else ``[0, high]``).
        high: the upper bound, given the layout.
        expression: its value as a Python expression over :data:`INPUTS`, :data:`CONSTANTS` and
            :data:`HELPERS`: an ``n``-vector (or ``(N, n)``) when ``per_dimension``, else a
            float (or ``(N,)``). :class:`ObservationLayout` compiles the entries into one function.
    """

    name: str
    meaning: str
    bounds: str
    per_dimension: bool
    signed: bool
    high: Callable[[ObservationLayout], float]
    expression: str


#: Every entry, in the observation's order.
ENTRIES: tuple[ObservationEntry, ...] = (
    ObservationEntry("e", "tracking error ``e = x - x_d``", "``±(state_bound + x_d_bar)``", True, True,
                     lambda layout: layout.state_bound + layout.reference_bound, "x - x_d"),
    ObservationEntry("x", "plant state ``x`` as measured (what the controller sees)",
                     "``±state_bound``", True, True, lambda layout: layout.state_bound, "x"),
    ObservationEntry("x_d", "desired state ``x_d``", "``±x_d_bar``", True, True,
                     lambda layout: layout.reference_bound, "x_d"),
    ObservationEntry("k_t", "applied ``kT / k_t_max`` over the last interval", "``[0, 1]``", False, False,
                     lambda layout: 1.0, "k_t / k_t_max"),
    ObservationEntry("log_temperature", "``log1p(T)``, the last interval's largest ``T``",
                     "``[0, 100]`` (clipped)", False, False, lambda layout: LOG_TEMPERATURE_MAX,
                     "log_temperature(temperature)"),
    ObservationEntry("theta_norm", "``|theta| / theta_bar``", "``[0, sqrt(1 + eps_rel)]``", False, False,
                     lambda layout: math.sqrt(1.0 + layout.eps_rel), "theta_norm / theta_bar"),
    ObservationEntry("time", "``t / t_f``", "``[0, 1]``", False, False, lambda layout: 1.0,
                     "at_most_one(time / t_f)"),
)


def _values_function(constants: dict[str, Any]) -> Compiled:
    """Every entry's value as a tuple, from :data:`INPUTS`, with these :data:`CONSTANTS`."""
    return compile_function(
        "observation_values", INPUTS, [f"return ({''.join(f'{e.expression}, ' for e in ENTRIES)})"],
        {**constants, **{name: many for name, (many, _) in HELPERS.items()}})


def _position(a: int, b: int) -> str:
    """The index ``a n + b`` as text: ``"0"``, ``"n-1"``, ``"3n"``, ``"3n + 1"``."""
    head = "" if a == 0 else "n" if a == 1 else f"{a}n"
    if not head:
        return str(b)
    return head if b == 0 else f"{head} + {b}" if b > 0 else f"{head}{b}"


def observation_table() -> str:
    """The Markdown table of :data:`ENTRIES` (the env's docstring holds it)."""
    rows = ["| index | name | observation | bounds |", "|---|---|---|---|"]
    start = (0, 0)
    for entry in ENTRIES:
        a, b = start
        index = f"{_position(a, b)} .. {_position(a + 1, b - 1)}" if entry.per_dimension else _position(a, b)
        rows.append(f"| {index} | `{entry.name}` | {entry.meaning} | {entry.bounds} |")
        start = (start[0] + 1, start[1]) if entry.per_dimension else (start[0], start[1] + 1)
    return "\n".join(rows)


class ObservationLayout:
    """The observation of a plant of ``dimension`` n, laid out from :data:`ENTRIES`."""

    def __init__(self, dimension: int, state_bound: float, reference_bound: float, k_t_max: float,
                 theta_bar: float, eps_rel: float, t_f: float) -> None:
        n = self.dimension = dimension
        self.state_bound: float = state_bound
        self.reference_bound: float = reference_bound
        self.k_t_max: float = k_t_max
        self.theta_bar: float = theta_bar
        self.eps_rel: float = eps_rel
        self.t_f: float = t_f
        #: Where each entry sits.
        self.slices: dict[str, slice] = {}
        high: list[float] = []
        signed: list[bool] = []
        for entry in ENTRIES:
            size = n if entry.per_dimension else 1
            self.slices[entry.name] = slice(len(high), len(high) + size)
            high += [entry.high(self)] * size
            signed += [entry.signed] * size
        self.size = len(high)
        #: Where each entry of :data:`ENTRIES` goes: a slice of ``n``, or the index of a one-number
        #: entry (so a float and an ``(N,)`` column both assign without reshaping).
        self._places = tuple(self.slices[e.name] if e.per_dimension else self.slices[e.name].start for e in ENTRIES)
        constants = {name: getattr(self, name) for name in CONSTANTS}
        #: Every entry's value, as a tuple (floats and arrays, for a batch or a clipped layout).
        self._values = _values_function(constants)
        #: One run's float32 observation (``observation``) from its report: the entries'
        #: float64 values gathered into one list and cast at once (the same rounding as writing
        #: them into place).
        self.one_run_block = Block(
            (*(f"{name} = report.{field}" for name, field in REPORT_FIELDS.items()),
             "observation = array([" + ", ".join(f"*({e.expression}).tolist()" if e.per_dimension else e.expression
                                                 for e in ENTRIES) + "], dtype=float32)"),
            "observation",
            {**constants, **{name: one for name, (_, one) in HELPERS.items()}, "array": np.array,
             "float32": np.float32})
        self._one = self.one_run_block.function("observation_of_one_run", ["report"])
        wide = np.array(high)
        #: Whether the bounds reach past float32 (``state_bound`` above 3.4e38): the bounds and
        #: the observations are then clipped to float32's largest finite value, so both stay finite.
        self.clipped = bool(wide.max() >= FLOAT32_MAX)
        top = np.minimum(wide, FLOAT32_MAX).astype(np.float32)
        self.space = spaces.Box(np.where(signed, -top, np.float32(0.0)).astype(np.float32), top, dtype=np.float32)

    def stacked(self, layouts: Sequence[ObservationLayout]) -> ObservationLayout:
        """This layout observing row ``i`` of a batch with ``layouts[i]``'s constants (``Task.stacked``).

        The layouts have this one's entries and dimension; their constants (:data:`CONSTANTS`)
        become arrays with one entry per row. The entries are elementwise, so row ``i`` has the
        bits ``layouts[i]`` gives on its own. For a batch only: the space is this layout's.
        """
        out = copy.copy(self)
        constants = {name: np.array([getattr(layout, name) for layout in layouts]) for name in CONSTANTS}
        for name, values in constants.items():
            setattr(out, name, values)
        out._values = _values_function(constants)
        return out

    def of_report(self, report: Any) -> np.ndarray:
        """The observations after an interval, from its report.

        The observation(s) after an interval, from its report (``IntervalReport`` or
        ``BatchReport``): the measured state (under sensor noise the agent sees what the
        controller sees), the reference, the applied ``kT``, the largest temperature, ``|theta|``
        and the time.
        """
        if not self.clipped and type(report) is IntervalReport:  # one run: its compiled function
            return self._one.function(report)  # type: ignore[no-any-return]
        return self(*(getattr(report, field) for field in REPORT_FIELDS.values()))

    def __call__(self, x: Any, x_d: Any, k_t: Any, temperature: Any, theta_norm: Any,
                 time: Any) -> np.ndarray:
        """The float32 observation(s): ``(3n + 4,)`` for one run, ``(N, 3n + 4)`` for a batch.

        ``k_t`` is the applied ``kT`` over the last interval and ``temperature`` its largest
        ``T`` (both 0 at reset). ``|x| <= state_bound`` holds by the divergence check, so
        nothing needs clipping.
        """
        # Every entry's float64 value cast to float32 as it is written into place (the same
        # rounding as one cast of the whole vector); in float64 and clipped first where the
        # bounds reach past float32.
        out = np.empty((*np.shape(x)[:-1], self.size), dtype=np.float64 if self.clipped else np.float32)
        for value, place in zip(self._values.function(x, x_d, k_t, temperature, theta_norm, time), self._places):
            out[..., place] = value
        if self.clipped:
            return np.clip(out, -FLOAT32_MAX, FLOAT32_MAX).astype(np.float32)
        return out
