"""What chooses the actions in an evaluation: a controller maps a batch of observations to a
batch of normalised actions.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np


class Controller(Protocol):
    """Chooses actions ``(N, n)`` in ``[-1, 1]`` for observations ``(N, 19)``."""

    name: str

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """Actions for ``observations``."""
        ...


class ConstantKT:
    """Holds ``kT`` constant (the law is the environment's)."""

    def __init__(self, name: str, k_t: float, k_t_max: float, action_dim: int = 1,
                 law_action: np.ndarray | None = None) -> None:
        self.name = name
        self.k_t = k_t
        action = np.full(action_dim, -1.0, np.float32)
        action[0] = np.float32(2.0 * k_t / k_t_max - 1.0)
        if law_action is not None:
            action[1:] = law_action
        self._action = np.clip(action, -1.0, 1.0)

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """The constant action, once per observation."""
        return np.tile(self._action, (len(observations), 1))


class Policy:
    """A trained SB3 policy behind its observation normalisation, acting deterministically."""

    def __init__(self, name: str, model: Any, normalize: Any) -> None:
        self.name = name
        self._model = model
        self._normalize = normalize

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """The policy's deterministic actions for the normalised observations."""
        actions, _ = self._model.predict(self._normalize.normalize_obs(observations), deterministic=True)
        return np.clip(np.asarray(actions, np.float32), -1.0, 1.0)
