"""What chooses the actions in an evaluation: a controller maps a batch of observations to a
batch of normalised actions.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from lylatherm_env.tasks import ActionMode


class Controller(Protocol):
    """Chooses actions ``(N, m)`` in ``[-1, 1]`` for observations ``(N, 3n + 4)``."""

    name: str

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """Actions for ``observations``."""
        ...


class ConstantKT:
    """Holds ``kT`` constant (with the law ``law`` where the action mode chooses one)."""

    def __init__(self, name: str, k_t: float, action_mode: ActionMode,
                 law: dict[str, float] | None = None) -> None:
        self.name = name
        self.k_t = k_t
        self._action = action_mode.encode(k_t, law or {})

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
