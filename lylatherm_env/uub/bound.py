"""The theorem's lower bound of ``P(sup_{s >= t} |z(s)| <= l)``, its levels, and the check.

The check: that a measurement does not contradict the bound (``docs/model.md``, section 8.5).

The paper's theorem, for ``z(0)`` in ``S`` and ``lambda`` in ``[alpha2 b1 / b2, lambda_max]``
(``lambda_max = alpha1 rho^-1(b0 - b2)^2``):

    P( sup_{s >= t} |z(s)| <= sqrt(lambda / alpha1) ) >= 1 - theta,
    theta = V(z(0)) / lambda_max + V(z(0)) exp(-b2 t / alpha2) / lambda + alpha2 b1 / (lambda b2),

the first term the risk of escaping the domain ``D``, the exponential with Lemma 1's rate
``b2 / alpha2`` (section 3.2), ``b1 = eps_bar^2 / (2 ke) + b1_known`` whole. ``V(z(0))`` is
bounded a priori for every run: ``1/2 |e(0)|^2 + |theta~(0)|^2 / (2 gamma)`` with
``|e(0)| <= |x0| + x0_spread sqrt(n) + x_d_bar`` and ``|theta~(0)| <= theta_bar + r``. Since
``|e| <= |z|`` the same bound holds for ``P(sup |e| <= l)``.
"""

from __future__ import annotations

import math
from typing import Any

from scipy import stats

from lylatherm_env import _core
from lylatherm_env.uub.settings import CONFIDENCE, LAMBDA_FRACTIONS

#: What the bound says where the theorem does not apply (``None`` in the reports).
NOT_CERTIFIED = "not certified"


def clopper_pearson(successes: int, trials: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The exact (Clopper-Pearson) interval of a binomial proportion, two-sided at ``confidence``."""
    interval = stats.binomtest(successes, trials).proportion_ci(confidence, method="exact")
    return float(interval.low), float(interval.high)


def initial_energy(config: Any, certificate: Any) -> float:
    """The a-priori bound of ``V(z(0))`` for every run of ``config`` (the certificate's ``|z(0)|``)."""
    n = config.dimension
    e0 = math.sqrt(sum(v * v for v in config.x0)) + config.x0_spread * math.sqrt(n) + certificate.reference_bound
    r = math.sqrt(config.theta_bar**2 * (1 + config.eps_rel))
    return 0.5 * e0**2 + (config.theta_bar + r) ** 2 / (2 * config.gamma)


def network_bound(config: Any, radius: float) -> float:
    """``sup |Phi(x, theta)|`` over ``|x| <= radius`` and ``|theta| <= theta_bar``, a priori.

    With ``|act(y)| <= |y|`` (swish, tanh) and ``|A^T v| <= |A|_F |v|``, every layer's weights
    at most ``theta_bar``: ``|u_0| <= radius + 1``, ``|u_(j+1)| <= theta_bar |u_j| + 1``, and
    ``|Phi| <= theta_bar |u_k|``.
    """
    u = radius + 1.0
    for _ in range(config.hidden_layers):
        u = config.theta_bar * u + 1.0
    return config.theta_bar * u


def sound_eps_bar(config: Any, k_t: float, law: tuple[float, float, float, float]) -> float:
    """A bound of ``eps_bar = sup over Omega of |f(x) - Phi(x, theta*)|`` for every ``theta*`` in the ball.

    ``sup |f| + sup |Phi|`` over ``Omega = {|x| <= rho^-1(b0 - b2) + x_d_bar}`` (``Omega`` does
    not depend on ``eps_bar``), the plant's a-priori drift bound (``drift_bound``) and
    :func:`network_bound`. NaN when ``b0 <= b2`` (no domain).
    """
    certificate = _core.certify(config, k_t, law, None)
    radius = certificate.domain_radius + certificate.reference_bound
    if not math.isfinite(radius):
        return math.nan
    return _core.certify(config, k_t, law, radius).drift_bound + network_bound(config, radius)


def lambda_range(certificate: Any, config: Any) -> tuple[float, float]:
    """The theorem's allowed ``lambda``: ``[alpha2 b1 / b2, alpha1 rho^-1(b0 - b2)^2]``."""
    return certificate.alpha2 * certificate.b1 / config.certificate_rate, certificate.lambda_max


def certified_levels(certificate: Any, config: Any) -> list[float]:
    """The levels ``l = sqrt(lambda / alpha1)`` at :data:`LAMBDA_FRACTIONS` of the ``lambda`` range."""
    low, high = lambda_range(certificate, config)
    return [math.sqrt((low + f * (high - low)) / certificate.alpha1) for f in LAMBDA_FRACTIONS]


def certified_lower_bound(certificate: Any, config: Any, level: float, t0: float) -> dict[str, Any]:
    """The theorem's lower bound of ``P(sup_{s >= t0} |z(s)| <= level)``, every term included.

    Returns ``{"p_lower", "lambda", "escape", "transient", "ultimate", "reason"}``: ``p_lower``
    is None (with the ``reason``) where the configuration is not certified or ``level`` lies
    below the theorem's range; above it, the bound at ``lambda_max`` (the event only grows).
    """
    none = {"p_lower": None, "lambda": None, "escape": None, "transient": None, "ultimate": None}
    if certificate.level != "certified":
        blocked = certificate.blocking_term or "the necessary condition fails"
        uncovered = f"; not covered: {', '.join(sorted(certificate.not_covered))}" if certificate.not_covered else ""
        return {**none, "reason": f"{NOT_CERTIFIED}: {certificate.level} ({blocked}{uncovered})"}
    low, high = lambda_range(certificate, config)
    lam = certificate.alpha1 * level**2
    if lam < low:
        return {**none, "reason": f"level below the theorem's range (lambda {lam:.3g} < {low:.3g})"}
    lam = min(lam, high)
    v0, b2, alpha2 = initial_energy(config, certificate), config.certificate_rate, certificate.alpha2
    escape = v0 / high
    transient = v0 * math.exp(-b2 * t0 / alpha2) / lam
    ultimate = alpha2 * certificate.b1 / (lam * b2)
    return {
        "p_lower": max(0.0, 1.0 - escape - transient - ultimate),
        "lambda": lam,
        "escape": escape,
        "transient": transient,
        "ultimate": ultimate,
        "reason": "",
    }


def contradicts(inside: int, runs: int, p_lower: float | None, confidence: float = CONFIDENCE) -> bool:
    """Whether ``inside`` of ``runs`` lies below the lower bound ``p_lower`` beyond its interval.

    The measured probability contradicts the bound when even the upper end of its
    Clopper-Pearson interval is below ``p_lower``. Measure it with an over-estimate of the
    theorem's probability (a finite horizon, a lower bound of ``|z|``), so a contradiction is real.
    """
    if p_lower is None:
        return False
    return clopper_pearson(inside, runs, confidence)[1] < p_lower


def contradictions(row: dict[str, Any]) -> list[dict[str, Any]]:
    """The cells of a study row where a measured over-estimate lies below the certified bound.

    The over-estimates: ``P(sup |e| <= l)`` and ``P(sup |z|_low <= l)`` with ``|z|_low`` a lower
    bound of ``|z|`` (``docs/model.md``, section 8.5), each over the finite horizon.
    """
    found = []
    for quantity in ("error", "z_lower"):
        for cell, bound in zip(row[quantity], row["certified"], strict=True):
            if contradicts(cell["inside"], cell["runs"], bound["p_lower"]):
                found.append(
                    {
                        "quantity": quantity,
                        "level": cell["level"],
                        "p": cell["p"],
                        "high": cell["high"],
                        "p_lower": bound["p_lower"],
                    }
                )
    return found
