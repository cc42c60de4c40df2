"""The Lyapunov certificate and the admissible set of actions (``docs/model.md``, section 3).

The stability theorem of the paper gives ultimate boundedness of ``(e, theta)`` in probability
when the gain condition

    b0 = min(ke/2 - gamma c2 (p+1) kT theta_bar, sigma/2) > b2,   c2 = 2 ctheta r,

holds (``r = sqrt(theta_bar^2 + eps)``, ``b2`` the chosen rate, ``certificate_rate``). The
Euler-Maruyama loop the engine runs adds its own condition: the error dynamics have the
effective gain ``g = ke + 1/2 (p+1) gamma kT c`` and are free of sign flips while ``dt g < 1``,
with the law coefficient ``c = c0 + cx |x|^2 + ctheta |theta|^2 + ce |e|^2`` bounded a priori by
``|x| <= state_bound``, ``|theta| <= r``.

What the certificate covers: an action ``(kT, law)`` with both margins positive, held or
switched among such actions, keeps the continuous-time guarantee and the discrete step's
sign-preservation. What it does not cover: the theorem's bound is on the continuous-time SDE, not
on a finite ``dt``; the a-priori bound on ``c`` is conservative (the paper's S3 at ``kT = 0.03``
fails it with ``state_bound = 1000`` although its runs stay small); and the paper's S4
(``ctheta = 0.01``, ``theta_bar = 100``) violates the gain condition for any ``kT > 2.4e-4``, so
the paper's S4 run is not covered by its own theorem.
"""

from __future__ import annotations

from typing import Any

from lylatherm_env import _core
from lylatherm_env._validation import as_real
from lylatherm_env.presets import PAPER_K_T, case_action, law_tuple


def certify(
    preset: str = "paper",
    *,
    k_t: float = PAPER_K_T,
    law: dict[str, float] | None = None,
    case: str | None = None,
    x_bound: float | None = None,
    **overrides: Any,
) -> _core.Certificate:
    """Margins of the gain condition and the discrete-step condition.

    Returns a ``Certificate`` (also a read-only mapping): ``b0``, ``gain_margin``,
    ``law_coefficient_bound``, ``step_margin``, ``k_t_max_gain``, ``k_t_max_step``,
    ``k_t_max``, ``reference_bound``, ``drift_bound``, ``approximation_limit`` and ``admissible``. ``case`` sets the law
    and ``kT`` of a paper run; ``x_bound`` replaces ``state_bound`` in the a-priori bound;
    ``overrides`` are configuration fields (``plant="lorenz"``, ``dt``, ...).
    """
    if case is not None:
        k_t, law = case_action(case, k_t)
    config = _core.resolve_config(preset, overrides)
    return _core.certify(config, as_real("k_t", k_t, 0.0, 1e12), law_tuple(law or {}), x_bound)


def admissible_k_t(
    preset: str = "paper",
    *,
    law: dict[str, float] | None = None,
    case: str | None = None,
    **overrides: Any,
) -> float:
    """The largest admissible ``kT`` for a law: the admissible range is ``[0, value]``.

    Infinite when no condition bounds ``kT`` (the zero law); negative when no ``kT`` at all is
    admissible (``dt ke >= 1``, or ``sigma/2 <= b2``).
    """
    if case is not None:
        law = case_action(case)[1]
    return _core.admissible_k_t_for(_core.resolve_config(preset, overrides), law_tuple(law or {}))
