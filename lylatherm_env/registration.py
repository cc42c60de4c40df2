"""Registers ``LyLATherm-v0`` with Gymnasium (done on ``import lylatherm_env``)."""

from __future__ import annotations

import gymnasium as gym

ENV_ID = "LyLATherm-v0"


def register_envs() -> None:
    """Registers the environments once; calling it again is harmless."""
    if ENV_ID not in gym.registry:
        gym.register(
            id=ENV_ID,
            entry_point="lylatherm_env.envs.lylatherm:LyLAThermEnv",
            vector_entry_point="lylatherm_env.envs.vector:LyLAThermVectorEnv",
        )
