"""lylatherm_env: the LyLA-Therm adaptive controller, a Rust engine with a Python face.

- :func:`simulate` / :func:`simulate_many`: scripted whole runs (GIL released, parallel).
- :class:`LyLAThermEnv`, registered as ``LyLATherm-v0``: choose the temperature online; the
  family ``LyLATherm-Noisy-v0``, ``-Disturbed-v0``, ``-Changing-v0``, ``-Lorenz-v0``, ``-Ring-v0``
  (:mod:`lylatherm_env.tasks.registry`);
  :class:`LyLAThermVectorEnv`, its native batch (``gymnasium.make_vec``);
  ``lylatherm_env.integrations.sb3.LyLAThermVecEnv``, the batch as a stable-baselines3 ``VecEnv``.
- :func:`published_initial_weights` / :func:`published_increments`: the authors' data.
- :func:`certify`, :func:`admissible_k_t`: the Lyapunov certificate's margins and the
  admissible ``kT`` (``docs/model.md`` section 3; :mod:`lylatherm_env.certificate`).
- :class:`Plant`: a plant of your own and its reference, declared as expressions (strings or
  SymPy; ``plant=Plant(...)`` wherever a configuration field goes; ``docs/own_plant.md``);
  :func:`register_task`: a task of your own under your own ID.
- :class:`Config`: the engine's configuration, one typed field per row of the engine's table.
- :mod:`lylatherm_env.tasks`: the task both environments share (actions, reward, observation).
- :func:`standard_normals`: a Wiener stream's normals (``noise_stream="sequential"`` or
  ``"lanes"``), to check them; :func:`simd_level` / :func:`set_simd_level`: the engine's vector
  instructions (every level gives the same bits).
- ``lylatherm reproduce`` (:mod:`lylatherm_env.reproduce`): Table 1 and a Monte Carlo study.
"""

from __future__ import annotations

from importlib import metadata
from typing import Any

from lylatherm_env import _core
from lylatherm_env._core import (
    CONFIG_FIELDS,
    MATH_LIBRARIES,
    NOISE_STREAMS,
    Config,
    ExpressionError,
    LyLAThermError,
    OutOfRangeError,
    RunFinishedError,
    ShapeError,
    SnapshotError,
    UnknownNameError,
    WrongTypeError,
    set_simd_level,
    simd_level,
    standard_normals,
)
from lylatherm_env.certificate import admissible_k_t, certify
from lylatherm_env.envs.lylatherm import LyLAThermEnv
from lylatherm_env.envs.vector import LyLAThermVectorEnv
from lylatherm_env.limits import memory_limit, set_memory_limit
from lylatherm_env.plants import Plant
from lylatherm_env.presets import CASES, PAPER_K_T, PRESETS, case_action, law_tuple
from lylatherm_env.published import (
    published_increments,
    published_initial_weights,
    torch_available,
)
from lylatherm_env.registration import ENV_ID, ENV_IDS, register_envs, register_task
from lylatherm_env.rollout import SimulationResult, Trajectories, simulate, simulate_many


def resolve_config(preset: str = "paper", **overrides: Any) -> Config:
    """The validated configuration of a preset with overrides.

    The validated configuration a preset plus overrides resolves to (a typed ``Config``,
    also a read-only mapping: ``resolve_config()["dt"]``).

    Args:
        preset: ``"paper"`` or ``"published-code"``.
        **overrides: Configuration fields on top of the preset (``lylatherm_env.CONFIG_FIELDS``).

    Returns:
        The configuration.

    Raises:
        LyLAThermError: An unknown field or a value out of its range, named.
    """
    return _core.resolve_config(preset, overrides)


register_envs()

#: The installed package's version (its metadata).
__version__ = metadata.version("lylatherm_env")

__all__ = [
    "CASES", "CONFIG_FIELDS", "ENV_ID", "ENV_IDS", "MATH_LIBRARIES", "NOISE_STREAMS", "PAPER_K_T", "PRESETS",
    "Config", "ExpressionError", "LyLAThermEnv",
    "LyLAThermError", "LyLAThermVectorEnv", "OutOfRangeError", "Plant", "RunFinishedError", "ShapeError",
    "SimulationResult", "SnapshotError", "Trajectories", "UnknownNameError", "WrongTypeError",
    "__version__", "admissible_k_t", "case_action", "certify", "law_tuple", "memory_limit",
    "published_increments", "published_initial_weights", "register_task", "resolve_config", "set_memory_limit",
    "set_simd_level", "simd_level", "simulate", "simulate_many", "standard_normals", "torch_available",
]
