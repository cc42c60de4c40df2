"""The paper's runs S1..S4 and the temperature-law coefficients.

A temperature law is ``mu = e (c0 + cx |x|^2 + ctheta |theta|^2 + ce |e|^2)`` (eq. Temperature
law); the four runs of the paper's Simulation section are S1 (``kT = 0``, the deterministic
Lb-DNN), S2 ``mu2 = 9 e``, S3 ``mu3 = e (0.01 |x|^2 + 9)`` and S4 ``mu4 = e (0.01 |theta|^2 + 9)``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from lylatherm_env import _core
from lylatherm_env._core import OutOfRangeError, UnknownNameError
from lylatherm_env._validation import as_real

#: The two presets: "paper" and "published-code" (``docs/model.md``, sections 1 and 2).
PRESETS = ("paper", "published-code")

#: The law coefficient names, in the order the engine takes them.
LAW_FIELDS = ("c0", "cx", "ctheta", "ce")

#: The paper's gain ``kT`` for S2..S4.
PAPER_K_T: float = _core.PAPER_K_T

#: Law coefficients of the paper's four runs, read from the core (``law::Case``).
CASES: dict[str, dict[str, float]] = {name: dict(law) for name, law in _core.CASES.items()}


def case_action(case: str, k_t: float = PAPER_K_T) -> tuple[float, dict[str, float]]:
    """The ``(kT, law)`` of a paper case; S1 has ``kT = 0``.

    Args:
        case: ``"S1"`` to ``"S4"`` (any case).
        k_t: The gain of S2 to S4.

    Returns:
        ``(kT, law)``.

    Raises:
        UnknownNameError: Not one of the paper's cases.
    """
    if not isinstance(case, str):
        raise UnknownNameError(f"unknown case {case!r}: allowed {', '.join(CASES)}")
    key = case.upper()
    if key not in CASES:
        raise UnknownNameError(f"unknown case {case!r}: allowed {', '.join(CASES)}")
    return (0.0 if key == "S1" else k_t), dict(CASES[key])


def law_tuple(law: dict[str, Any]) -> tuple[float, float, float, float]:
    """A law dict as the ``(c0, cx, ctheta, ce)`` tuple the engine takes (missing keys are 0).

    Args:
        law: The coefficients by name (``c0``, ``cx``, ``ctheta``, ``ce``).

    Returns:
        The four coefficients, checked.
    """
    if not isinstance(law, Mapping):
        raise OutOfRangeError(
            f"law must be a dict of coefficients ({', '.join(LAW_FIELDS)}), got {law!r}"
        )
    unknown = set(law) - set(LAW_FIELDS)
    if unknown:
        raise UnknownNameError(
            f"unknown law coefficient {sorted(unknown)[0]!r}: allowed {', '.join(LAW_FIELDS)}"
        )
    return tuple(as_real(f"law.{k}", law.get(k, 0.0), 0.0, 1e12) for k in LAW_FIELDS)  # type: ignore[return-value]


def check_preset(preset: str) -> str:
    """Returns ``preset`` if it is one of :data:`PRESETS`."""
    if preset not in PRESETS and preset != "published_code":
        raise UnknownNameError(f"unknown preset {preset!r}: allowed {', '.join(PRESETS)}")
    return preset
