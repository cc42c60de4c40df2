"""Gymnasium environments of lylatherm_env."""

from lylatherm_env.envs.lylatherm import LyLAThermEnv

__all__ = ["LyLAThermEnv"]
