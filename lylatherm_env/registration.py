"""Registers ``LyLATherm-v0`` and the task family with Gymnasium (done on ``import lylatherm_env``).

Each ID works plain (``gym.make("LyLATherm-Noisy-v0")``) once the package is imported, and
module-qualified (``gym.make("lylatherm_env:LyLATherm-Noisy-v0")``) wherever it is importable.
"""

from __future__ import annotations

import gymnasium as gym

from lylatherm_env.tasks.registry import FAMILY, PAPER

#: The paper's task.
ENV_ID = PAPER.id

#: Every registered ID: the paper's task and the family.
ENV_IDS = (ENV_ID, *(spec.id for spec in FAMILY))


def register_envs() -> None:
    """Registers the environments once; calling it again is harmless."""
    if ENV_ID not in gym.registry:
        gym.register(
            id=ENV_ID,
            entry_point="lylatherm_env.envs.lylatherm:LyLAThermEnv",
            vector_entry_point="lylatherm_env.envs.vector:LyLAThermVectorEnv",
        )
    for spec in FAMILY:
        if spec.id not in gym.registry:
            vector = spec.class_name.removesuffix("Env") + "VectorEnv"
            gym.register(
                id=spec.id,
                entry_point=f"lylatherm_env.envs.family:{spec.class_name}",
                vector_entry_point=f"lylatherm_env.envs.family:{vector}",
            )
