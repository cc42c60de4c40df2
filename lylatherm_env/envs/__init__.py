"""Gymnasium environments of lylatherm_env: the single env and the native batched one."""

from lylatherm_env.envs.lylatherm import LyLAThermEnv
from lylatherm_env.envs.vector import LyLAThermVectorEnv

__all__ = ["LyLAThermEnv", "LyLAThermVectorEnv"]
