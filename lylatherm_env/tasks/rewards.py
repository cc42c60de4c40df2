"""The reward as named, weighted terms.

Each term is a per-interval value read off the engine's interval report (``IntervalReport``
for one run, ``BatchReport`` for a batch: the same attributes, floats or arrays), so one
formula serves both environments. The reward is ``-sum_k w_k term_k`` over the terms with a
non-zero weight, in the order of :data:`TERMS`; ``info["reward_terms"]`` holds every term's
value.

The reward is bounded: in the interval in which the loop diverged, the terms other than
``divergence`` measure the blow-up rather than the tracking, so together they count at most the
divergence penalty ``P``, and that step's reward lies in ``[-2P, -P]`` (by default
``[-200, -100]``; before this bound a diverging episode could score about -5000). The same cap
holds in an interval whose approximation blew up without the state diverging
(``info["approximation_blown_up"]``: the RMS of ``|f - Phi|`` above
``Task.approximation_limit``), whose reward lies in ``[-P, 0]`` (before, such a step could
return about -5e12). Every other step's reward is the plain sum, which is bounded there: the
state stays within ``state_bound`` and the approximation error within its limit.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from lylatherm_env._core import ShapeError, UnknownNameError
from lylatherm_env._validation import as_real
from lylatherm_env.tasks.compiled import weighted_terms


@dataclass(frozen=True)
class RewardTerm:
    """One reward term.

    One term: its name, its meaning and its value as a Python expression over ``report`` (the
    interval report) and ``dt`` (the engine's step, s); :class:`Reward` compiles the terms into
    one function (:mod:`lylatherm_env.tasks.compiled`).
    """

    name: str
    meaning: str
    expression: str


#: Every reward term, in the order the reward sums them.
TERMS: tuple[RewardTerm, ...] = (
    RewardTerm("tracking_rms", "sqrt(mean |e|^2) over the interval", "report.rms_e"),
    RewardTerm("approximation_rms", "sqrt(mean |f - Phi|^2) over the interval", "report.rms_f"),
    RewardTerm("tracking", "mean |e|^2 over the interval", "report.mean_e_sq"),
    RewardTerm("approximation", "mean |f - Phi|^2 over the interval", "report.mean_f_sq"),
    RewardTerm("effort", "mean |u|^2 over the interval", "report.mean_u_sq"),
    RewardTerm("chatter", "mean |(u_k - u_(k-1)) / dt|^2 over the interval", "report.mean_du_sq / (dt * dt)"),
    RewardTerm("divergence", "1 in the interval in which the loop diverged, else 0", "report.diverged * 1.0"),
)

#: The terms by name.
TERMS_BY_NAME = {t.name: t for t in TERMS}

#: The default weights: the reward ``-(rms_e + 0.01 rms_f)``, and 100 on divergence.
DEFAULT_WEIGHTS = {"tracking_rms": 1.0, "approximation_rms": 0.01}

#: The default weight of the ``divergence`` term.
DEFAULT_DIVERGENCE_PENALTY = 100.0


class Reward:
    """``-sum_k w_k term_k`` with checked, named weights.

    Args:
        weights: ``{term: weight}`` (see :data:`TERMS`), or the pair ``(w_e, w_f)`` of the
            ``tracking_rms`` and ``approximation_rms`` weights; None: :data:`DEFAULT_WEIGHTS`.
        divergence_penalty: the weight of ``divergence`` (default 100) when ``weights`` does
            not give it.
        dt: the engine's step (s), for the ``chatter`` term.
    """

    def __init__(self, weights: Mapping[str, float] | tuple[float, float] | None,
                 divergence_penalty: float | None, dt: float) -> None:
        if weights is None:
            weights = DEFAULT_WEIGHTS
        elif not isinstance(weights, Mapping):
            if len(weights) != 2:
                raise ShapeError(
                    f"reward_weights has length {len(weights)}, expected 2 (w_e, w_f) or a dict of terms"
                )
            weights = {"tracking_rms": weights[0], "approximation_rms": weights[1]}
        unknown = sorted(set(weights) - set(TERMS_BY_NAME))
        if unknown:
            raise UnknownNameError(
                f"unknown reward term {unknown[0]!r}: allowed {', '.join(TERMS_BY_NAME)}"
            )
        checked = {name: as_real(f"reward_weights[{name!r}]", w, 0.0, 1e12) for name, w in weights.items()}
        if "divergence" in checked and divergence_penalty is not None:
            raise UnknownNameError(
                "give the divergence penalty either as divergence_penalty or as "
                "reward_weights['divergence'], not both"
            )
        if "divergence" not in checked:
            penalty = DEFAULT_DIVERGENCE_PENALTY if divergence_penalty is None else divergence_penalty
            checked["divergence"] = as_real("divergence_penalty", penalty, 0.0, 1e12)
        #: The weight of every term with a non-zero weight, in :data:`TERMS` order.
        self.weights = {t.name: checked[t.name] for t in TERMS if checked.get(t.name, 0.0) != 0.0}
        self.dt = dt
        #: Every term's value (``reward_terms``) and their weighted sum (``reward_total``), in
        #: :data:`TERMS` order, from ``report``.
        self.block = weighted_terms("reward", "reward_total", [(t.name, t.expression) for t in TERMS], self.weights,
                                    {"dt": dt})
        self._terms = self.block.function("reward_terms", ["report"])

    def __call__(self, report: Any, capped: Any = False) -> tuple[Any, dict[str, Any]]:
        """The reward of an interval report, and every term.

        The reward of an interval report (a float, or an array for a batch report) and every
        term's value (what ``info["reward_terms"]`` holds). ``capped`` marks intervals (beyond
        the diverged ones) whose terms measure a blow-up: there too they count at most ``P``.
        """
        total, terms = self._terms.function(report)
        diverged = report.diverged | capped
        if diverged if isinstance(diverged, (bool, np.bool_)) else diverged.any():
            penalty = self.weights.get("divergence", 0.0)
            paid = penalty * terms["divergence"]  # P where the loop diverged, 0 where only the approximation blew up
            bounded = paid + np.fmin(total - paid, penalty)  # fmin: NaN counts as P
            total = float(bounded) if isinstance(diverged, (bool, np.bool_)) else np.where(diverged, bounded, total)
        return -total, terms

    def describe(self) -> str:
        """The formula, e.g. ``-(1 tracking_rms + 0.01 approximation_rms + 100 divergence)``."""
        return "-(" + " + ".join(f"{w:g} {name}" for name, w in self.weights.items()) + ")"
