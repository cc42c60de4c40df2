"""lylatherm_env: the LyLA-Therm adaptive controller, a Rust engine with a Python face.

- :func:`simulate` / :func:`simulate_many`: scripted whole runs (GIL released, parallel).
- :class:`LyLAThermEnv`, registered as ``LyLATherm-v0``: choose the temperature online;
  :class:`LyLAThermVectorEnv`, its native batch (``gymnasium.make_vec``);
  ``lylatherm_env.sb3.LyLAThermVecEnv``, the batch as a stable-baselines3 ``VecEnv``.
- :func:`published_initial_weights` / :func:`published_increments`: the authors' data.
- :func:`certify`: the Lyapunov certificate's margins and admissible ``kT`` (SPEC section 3).
"""

from __future__ import annotations

from typing import Any

from lylatherm_env import _core
from lylatherm_env._core import (
    CONFIG_FIELDS,
    LyLAThermError,
    OutOfRangeError,
    RunFinishedError,
    ShapeError,
    UnknownNameError,
)
from lylatherm_env.envs.lylatherm import LyLAThermEnv
from lylatherm_env.envs.vector import LyLAThermVectorEnv
from lylatherm_env.presets import CASES, PAPER_K_T, PRESETS, case_action, law_tuple
from lylatherm_env.published import (
    published_increments,
    published_initial_weights,
    torch_available,
)
from lylatherm_env.registration import ENV_ID, register_envs
from lylatherm_env.rollout import SimulationResult, Trajectories, simulate, simulate_many


def resolve_config(preset: str = "paper", **overrides: Any) -> dict[str, Any]:
    """The validated configuration a preset plus overrides resolves to."""
    return _core.resolve_config(preset, overrides)


def certify(
    preset: str = "paper",
    *,
    k_t: float = PAPER_K_T,
    law: dict[str, float] | None = None,
    case: str | None = None,
    x_bound: float | None = None,
    **overrides: Any,
) -> dict[str, Any]:
    """Margins of the gain condition and the discrete-step condition (SPEC section 3).

    Returns ``b0``, ``gain_margin``, ``law_coefficient_bound``, ``step_margin``,
    ``k_t_max_gain``, ``k_t_max_step``, ``k_t_max`` and ``admissible``.
    """
    if case is not None:
        k_t, law = case_action(case, k_t)
    return _core.certify(preset, overrides, float(k_t), law_tuple(law or {}), x_bound)


register_envs()

__all__ = [
    "CASES", "CONFIG_FIELDS", "ENV_ID", "PAPER_K_T", "PRESETS", "LyLAThermEnv", "LyLAThermError", "LyLAThermVectorEnv",
    "OutOfRangeError", "RunFinishedError", "ShapeError", "SimulationResult", "Trajectories",
    "UnknownNameError", "certify", "published_increments", "published_initial_weights",
    "resolve_config", "simulate", "simulate_many", "torch_available",
]
