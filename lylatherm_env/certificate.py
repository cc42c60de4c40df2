"""The Lyapunov certificate and the admissible set of actions (``docs/model.md``, section 3).

The stability theorem of the paper gives ultimate boundedness of ``(e, theta)`` in probability
when its whole gain condition holds:

    b0 >= b2 + rho(sqrt(alpha2/alpha1 (|z(0)|^2 + b1/b2))),   rho(s) = rho0(s + x_d_bar) s,

with ``b0 = min(ke/2 - 1/2 gamma c2 (p+1) kT (theta_bar + r), sigma/2)``, ``c2 = 2 ctheta r``,
``r = sqrt(theta_bar^2 + eps)``, ``b2`` the chosen rate (``certificate_rate``) and ``rho0`` the
bound of the network's Taylor remainder, computed from the architecture and the weight ball
(section 3.1). The Euler-Maruyama loop the engine runs adds its own condition: the error dynamics
have the effective gain ``g = ke + 1/2 (p+1) gamma kT c`` and are free of sign flips while
``dt g < 1``, with the law coefficient ``c = c0 + cx |x|^2 + ctheta |theta|^2 + ce |e|^2`` bounded
a priori by ``|x| <= state_bound``, ``|theta| <= r``.

``certify(...).level`` names which of three levels holds (section 3.2):

- ``"certified"``: the whole theorem holds (under the assumed approximation bound ``eps_bar``, a
  configuration field, default 0, assumed and not fitted), with ``certified_radius`` and
  ``certified_probability``;
- ``"necessary-only"``: ``b0 > b2`` and the step condition hold, so the action is *admissible*
  (the shield's set), but the whole condition fails by ``-whole_margin``, blocked by
  ``blocking_term``: nothing is guaranteed;
- ``"inadmissible"``.

At the paper preset every action is at most ``"necessary-only"``: the remainder's term is of
order ``2e42`` against ``b0 - b2 <= 2.5e-4``. The shield keeps acting on the necessary condition.
What else it does not cover: the theorem's bound is on the continuous-time SDE, not on a finite
``dt``; the a-priori bound on ``c`` is conservative (the paper's S3 at ``kT = 0.03`` fails it with
``state_bound = 1000`` although its runs stay small); and the paper's S4 (``ctheta = 0.01``,
``theta_bar = 100``) violates even the necessary condition for any ``kT > 2.34e-4``.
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
    """Margins of the gain condition and the discrete-step condition, and the level that holds.

    Returns a ``Certificate`` (also a read-only mapping): ``b0``, ``gain_margin``,
    ``law_coefficient_bound``, ``step_margin``, ``k_t_max_gain``, ``k_t_max_step``,
    ``k_t_max``, ``reference_bound``, ``drift_bound``, ``approximation_limit``, ``admissible``
    (the necessary part only), ``level`` (``"certified"``, ``"necessary-only"`` or
    ``"inadmissible"``), the whole condition's ``whole_margin``, ``set_margin``,
    ``blocking_term`` and the remainder's ``remainder_a0..a2``, and the rest of the
    extension's fields. ``case`` sets the law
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


#: The names of ``info["certificate_level"]``'s codes 0, 1, 2.
LEVELS = ("inadmissible", "necessary-only", "certified")
