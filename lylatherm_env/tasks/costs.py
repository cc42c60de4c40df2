"""The cost signal of the constrained formulation.

The cost signal of the constrained formulation (``docs/constrained.md``): named, weighted,
non-negative terms, in Safety-Gymnasium's sense (a per-step cost next to the reward, summed per
episode and held under a limit by a constrained learner).

The constraint is the certificate of the inner adaptive controller (``docs/model.md``, sections 3
and 8.4): stay inside its admissible set. Each term is read off the engine's interval report, a
float for one run and an array for a batch, so the single env, the native batch and the SB3
adapter give the same bits. ``info["cost"]`` is ``sum_k w_k term_k`` and
``info["cost_terms"]`` holds every term's value.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lylatherm_env._core import UnknownNameError
from lylatherm_env._validation import as_real
from lylatherm_env.tasks.compiled import weighted_terms


@dataclass(frozen=True)
class CostTerm:
    """One cost term.

    One term: its name, what it means in terms of the theorem, and its value as a Python
    expression over ``report`` (the interval report), ``limit`` (the largest admissible ``kT`` of
    the law that acted) and ``blown_up`` (``info["approximation_blown_up"]``), floats or arrays;
    :class:`Cost` compiles the terms into one function (:mod:`lylatherm_env.tasks.compiled`).
    """

    name: str
    meaning: str
    expression: str


def unit(flag: Any) -> Any:
    """1.0 where ``flag`` holds, else 0.0 (a float for one run, an array for a batch)."""
    return (1.0 if flag else 0.0) if isinstance(flag, (bool, np.bool_)) else np.asarray(flag) * 1.0


def inadmissible(shielded: Any, admissible: Any) -> Any:
    """1.0 where the shield lowered ``kT`` or the action acted outside the admissible set."""
    if isinstance(shielded, bool):
        return 1.0 if (shielded or not admissible) else 0.0
    return (np.asarray(shielded) | ~np.asarray(admissible)) * 1.0


def margin_violation(requested: Any, limit: Any) -> Any:
    """How far a requested ``kT`` is above the admissible one.

    ``requested / limit - 1`` where positive; ``1 + requested`` where no ``kT`` is admissible
    (``limit < 0``) and ``requested > 0``; 0 where nothing bounds ``kT`` (``limit`` infinite).
    """
    if isinstance(requested, float):
        if limit == np.inf:
            return 0.0
        return max(0.0, requested / limit - 1.0) if limit > 0 else (1.0 + requested if requested > 0 else 0.0)
    requested, limit = np.asarray(requested), np.asarray(limit)
    with np.errstate(divide="ignore", invalid="ignore"):
        excess = np.where(limit > 0, np.maximum(0.0, requested / np.where(limit > 0, limit, 1.0) - 1.0),
                          np.where(requested > 0, 1.0 + requested, 0.0))
    return np.where(np.isinf(limit), 0.0, excess)


#: Every cost term, in the order the cost sums them.
TERMS: tuple[CostTerm, ...] = (
    CostTerm("inadmissible", "1 when the requested action lies outside the certificate's admissible set "
             "(the shield lowered it, or it acted outside), else 0",
             "inadmissible(report.shielded, (report.gain_margin > 0) & (report.step_margin > 0))"),
    CostTerm("margin_violation", "how far outside: the requested kT over the largest admissible kT of its "
             "law, minus 1, when positive (1 + kT when no kT is admissible for the law)",
             "margin_violation(report.k_t_requested, limit)"),
    CostTerm("saturation", "the fraction of the interval's steps in which the actuator limit cut u (the "
             "theorem's unsaturated input assumption fails there)", "report.saturated_fraction"),
    CostTerm("approximation_blown_up", "1 when the interval's RMS of |f - Phi| is above the certificate's "
             "approximation limit, else 0", "unit(blown_up)"),
)

#: How many laws' admissible ``kT`` a :class:`Cost` keeps (held laws repeat; chosen ones rarely do).
LIMIT_CACHE_SIZE = 1024

#: The terms by name.
TERMS_BY_NAME = {t.name: t for t in TERMS}

#: The default weights: one unit of cost per interval that leaves the admissible set or blows the
#: approximation up, so an episode's cost counts such intervals.
DEFAULT_WEIGHTS = {"inadmissible": 1.0, "approximation_blown_up": 1.0}


class Cost:
    """``sum_k w_k term_k`` with checked, named, non-negative weights.

    Args:
        weights: ``{term: weight}`` (see :data:`TERMS`); None: :data:`DEFAULT_WEIGHTS`.
        admissible_k_t: the largest admissible ``kT`` of a law ``(c0, cx, ctheta, ce)``.
    """

    def __init__(self, weights: Mapping[str, float] | None,
                 admissible_k_t: Callable[[tuple[float, float, float, float]], float]) -> None:
        if weights is None:
            weights = DEFAULT_WEIGHTS
        elif not isinstance(weights, Mapping):
            raise UnknownNameError(f"cost_weights must be a dict of terms, got {weights!r}: "
                                   f"allowed terms {', '.join(TERMS_BY_NAME)}")
        unknown = sorted(set(weights) - set(TERMS_BY_NAME))
        if unknown:
            raise UnknownNameError(f"unknown cost term {unknown[0]!r}: allowed {', '.join(TERMS_BY_NAME)}")
        checked = {name: as_real(f"cost_weights[{name!r}]", w, 0.0, 1e12) for name, w in weights.items()}
        #: The weight of every term with a non-zero weight, in :data:`TERMS` order.
        self.weights = {t.name: checked[t.name] for t in TERMS if checked.get(t.name, 0.0) != 0.0}
        #: Every term's value (``cost_terms``) and their weighted sum (``cost``), in :data:`TERMS`
        #: order, from ``report``, ``limit`` and ``blown_up``.
        self.block = weighted_terms("cost", "cost", [(t.name, t.expression) for t in TERMS], self.weights,
                                    {"inadmissible": inadmissible, "margin_violation": margin_violation, "unit": unit})
        self._terms = self.block.function("cost_terms", ["report", "limit", "blown_up"])
        self._admissible_k_t = admissible_k_t
        self._limits: dict[tuple[float, float, float, float], float] = {}
        #: Each row's ``law_limit`` in a stacked batch (:meth:`stacked`); None: this cost's own.
        self._row_limits: tuple[Callable[[tuple[float, float, float, float]], float], ...] | None = None

    def stacked(self, costs: Sequence[Cost]) -> Cost:
        """This cost with row ``i``'s limit by ``costs[i]`` (``Task.stacked``).

        The slots of a batch with other configurations: each row's admissible ``kT`` is that of
        its own configuration. The weights are this cost's (the stacked costs' are equal).
        """
        out = copy.copy(self)
        out._row_limits = tuple(cost.law_limit for cost in costs)
        return out

    def limit(self, report: Any) -> Any:
        """The largest admissible ``kT`` of the law that acted (cached per law)."""
        law = (report.c0, report.cx, report.ctheta, report.ce)
        if isinstance(law[0], float):
            return self.law_limit(law)
        laws = zip(*(np.asarray(column).tolist() for column in law))
        if self._row_limits is not None:
            return np.array([limit(one) for limit, one in zip(self._row_limits, laws)])
        return np.array([self.law_limit(one) for one in laws])

    def law_limit(self, law: tuple[float, float, float, float]) -> float:
        """The largest admissible ``kT`` of one law (cached)."""
        limit = self._limits.get(law)
        if limit is None:
            if len(self._limits) >= LIMIT_CACHE_SIZE:  # "k_t+law" actions: a new law every step
                self._limits.clear()
            limit = self._limits[law] = self._admissible_k_t(law)
        return limit

    def __call__(self, report: Any, blown_up: Any) -> tuple[Any, dict[str, Any]]:
        """The cost of an interval report, and every term.

        The cost of an interval report (a float, or an array for a batch report) and every
        term's value (``info["cost_terms"]``); ``blown_up`` is ``info["approximation_blown_up"]``.
        """
        return self._terms.function(report, self.limit(report), blown_up)  # type: ignore[no-any-return]

    def describe(self) -> str:
        """The formula, e.g. ``1 inadmissible + 1 approximation_blown_up``."""
        return " + ".join(f"{w:g} {name}" for name, w in self.weights.items()) or "0"
