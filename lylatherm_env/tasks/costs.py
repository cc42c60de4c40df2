"""The cost signal of the constrained formulation (``docs/constrained.md``): named, weighted,
non-negative terms, in Safety-Gymnasium's sense (a per-step cost next to the reward, summed per
episode and held under a limit by a constrained learner).

The constraint is the certificate of the inner adaptive controller (``docs/model.md``, sections 3
and 8.4): stay inside its admissible set. Each term is read off the engine's interval report, a
float for one run and an array for a batch, so the single env, the native batch and the SB3
adapter give the same bits. ``info["cost"]`` is ``sum_k w_k term_k`` and
``info["cost_terms"]`` holds every term's value.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from lylatherm_env._core import UnknownNameError
from lylatherm_env._validation import as_real


@dataclass(frozen=True)
class CostTerm:
    """One term: its name, what it means in terms of the theorem, and how it is read off a
    report given the largest admissible ``kT`` of the law that acted (float or array).
    """

    name: str
    meaning: str
    value: Callable[[Any, Any, Any], Any]


def _inadmissible(report: Any, limit: Any, blown: Any) -> Any:
    if isinstance(report.shielded, bool):
        return 1.0 if (report.shielded or not report.admissible) else 0.0
    return (np.asarray(report.shielded) | ~np.asarray(report.admissible)) * 1.0


def _margin_violation(report: Any, limit: Any, blown: Any) -> Any:
    # Where no kT is admissible for the law (limit < 0), any positive kT is outside by 1 + kT.
    requested = report.k_t_requested
    if isinstance(requested, float):
        if limit == np.inf:
            return 0.0
        return max(0.0, requested / limit - 1.0) if limit > 0 else (1.0 + requested if requested > 0 else 0.0)
    requested, limit = np.asarray(requested), np.asarray(limit)
    with np.errstate(divide="ignore", invalid="ignore"):
        excess = np.where(limit > 0, np.maximum(0.0, requested / np.where(limit > 0, limit, 1.0) - 1.0),
                          np.where(requested > 0, 1.0 + requested, 0.0))
    return np.where(np.isinf(limit), 0.0, excess)


def _saturation(report: Any, limit: Any, blown: Any) -> Any:
    return report.saturated_fraction


def _approximation_blown_up(report: Any, limit: Any, blown: Any) -> Any:
    return float(blown) if isinstance(blown, (bool, np.bool_)) else np.asarray(blown) * 1.0


#: Every cost term, in the order the cost sums them.
TERMS: tuple[CostTerm, ...] = (
    CostTerm("inadmissible", "1 when the requested action lies outside the certificate's admissible set "
             "(the shield lowered it, or it acted outside), else 0", _inadmissible),
    CostTerm("margin_violation", "how far outside: the requested kT over the largest admissible kT of its "
             "law, minus 1, when positive (1 + kT when no kT is admissible for the law)", _margin_violation),
    CostTerm("saturation", "the fraction of the interval's steps in which the actuator limit cut u (the "
             "theorem's unsaturated input assumption fails there)", _saturation),
    CostTerm("approximation_blown_up", "1 when the interval's RMS of |f - Phi| is above the certificate's "
             "approximation limit, else 0", _approximation_blown_up),
)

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
        self._weighted = tuple(self.weights.items())
        self._admissible_k_t = admissible_k_t
        self._limits: dict[tuple[float, float, float, float], float] = {}

    def limit(self, report: Any) -> Any:
        """The largest admissible ``kT`` of the law that acted (cached per law)."""
        if isinstance(report.c0, float):
            return self._limit((report.c0, report.cx, report.ctheta, report.ce))
        laws = zip(np.asarray(report.c0).tolist(), np.asarray(report.cx).tolist(),
                   np.asarray(report.ctheta).tolist(), np.asarray(report.ce).tolist())
        return np.array([self._limit(law) for law in laws])

    def _limit(self, law: tuple[float, float, float, float]) -> float:
        if law not in self._limits:
            self._limits[law] = self._admissible_k_t(law)
        return self._limits[law]

    def __call__(self, report: Any, blown_up: Any) -> tuple[Any, dict[str, Any]]:
        """The cost of an interval report (a float, or an array for a batch report) and every
        term's value (``info["cost_terms"]``); ``blown_up`` is ``info["approximation_blown_up"]``.
        """
        limit = self.limit(report)
        terms = {t.name: t.value(report, limit, blown_up) for t in TERMS}
        total: Any = 0.0
        for name, weight in self._weighted:
            total = total + weight * terms[name]
        return total, terms

    def describe(self) -> str:
        """The formula, e.g. ``1 inadmissible + 1 approximation_blown_up``."""
        return " + ".join(f"{w:g} {name}" for name, w in self.weights.items()) or "0"
