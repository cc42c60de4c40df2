"""Safety-Gymnasium's step signature for the LyLA-Therm environments (``docs/constrained.md``).

Safety-Gymnasium's tasks return ``(obs, reward, cost, terminated, truncated, info)``; constrained
learners (OmniSafe's PPO-Lagrangian, CPO, ...) read the cost from there. The environments here
keep Gymnasium's 5-tuple (so stable-baselines3 and RLlib work unchanged) and put the cost in
``info["cost"]`` (:mod:`lylatherm_env.tasks.costs`); these wrappers move it into the tuple:

    env = SafetyGymnasiumWrapper(gymnasium.make("LyLATherm-Disturbed-v2", shield="report"))
    obs, reward, cost, terminated, truncated, info = env.step(action)

    envs = SafetyVectorWrapper(gymnasium.make_vec("LyLATherm-Disturbed-v2", num_envs=8))
    obs, rewards, costs, terminated, truncated, infos = envs.step(actions)

The vector wrapper keeps the cost across autoresets in every mode: with ``SAME_STEP`` the cost of
an episode's last step is read from ``info["final_info"]`` (the step's own info then shows the
new episode's reset), with ``NEXT_STEP`` the step that only resets costs 0 (it takes no
transition), and with ``DISABLED`` nothing resets.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


def vector_cost(info: dict[str, Any], num_envs: int) -> np.ndarray:
    """The per-env cost of one vector step.

    The per-env cost of one vector step from its ``info`` (0 where an env only reset; the
    last step's cost from ``final_info`` where an episode ended in a ``SAME_STEP`` step).
    """
    cost = np.zeros(num_envs)
    if "cost" in info:
        shown = np.asarray(info.get("_cost", np.ones(num_envs, bool)), dtype=bool)
        cost = np.where(shown, np.asarray(info["cost"], dtype=np.float64), 0.0)
    final = info.get("final_info")
    if isinstance(final, dict) and "cost" in final:
        ended = np.asarray(final.get("_cost", np.ones(num_envs, bool)), dtype=bool)
        ended &= np.asarray(info.get("_final_info", np.ones(num_envs, bool)), dtype=bool)
        cost = np.where(ended, np.asarray(final["cost"], dtype=np.float64), cost)
    return cost


class SafetyGymnasiumWrapper(gym.Wrapper):
    """A single env with Safety-Gymnasium's ``step``.

    A single env with Safety-Gymnasium's ``step``: ``(obs, reward, cost, terminated,
    truncated, info)``, the cost being ``info["cost"]``.
    """

    def step(self, action: Any) -> tuple[Any, float, float, bool, bool, dict[str, Any]]:  # type: ignore[override]
        """One step, the cost beside the reward."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, float(reward), float(info["cost"]), terminated, truncated, info


class SafetyVectorWrapper(gym.vector.VectorWrapper):
    """A vector env with Safety-Gymnasium's ``step``.

    A vector env with Safety-Gymnasium's ``step``: ``(obs, rewards, costs, terminated,
    truncated, infos)``; the cost survives every autoreset mode (see :func:`vector_cost`).
    """

    def step(self, actions: Any) -> tuple[Any, Any, np.ndarray, Any, Any, dict[str, Any]]:  # type: ignore[override]
        """One step of every env, the costs beside the rewards."""
        obs, rewards, terminated, truncated, info = self.env.step(actions)
        return obs, rewards, vector_cost(info, self.num_envs), terminated, truncated, info


__all__ = ["SafetyGymnasiumWrapper", "SafetyVectorWrapper", "vector_cost"]
