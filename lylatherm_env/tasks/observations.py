"""The observation: what the agent sees of the closed loop, laid out from the plant's dimension.

For a plant of dimension ``n`` the observation has ``3 n + 4`` float32 entries:

| entries          | what                               | bounds                            |
|------------------|------------------------------------|-----------------------------------|
| ``0 .. n-1``     | tracking error ``e = x - x_d``     | ``±(state_bound + x_d_bar)``      |
| ``n .. 2n-1``    | plant state ``x``                  | ``±state_bound``                  |
| ``2n .. 3n-1``   | desired state ``x_d``              | ``±x_d_bar``                      |
| ``3n``           | applied ``kT / k_t_max``           | ``[0, 1]``                        |
| ``3n + 1``       | ``log1p(T)``, ``T`` the interval's largest temperature | ``[0, 100]`` (clipped) |
| ``3n + 2``       | ``|theta| / theta_bar``            | ``[0, sqrt(1 + eps_rel)]``        |
| ``3n + 3``       | ``t / t_f``                        | ``[0, 1]``                        |

``x_d_bar`` is the reference's bound. The formula works on one run (vectors ``(n,)`` and
floats) and on a batch (``(N, n)`` and ``(N,)`` arrays) alike.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

#: Upper end of the ``log1p(T)`` entry.
LOG_TEMPERATURE_MAX = 100.0

#: float32's largest finite value: no bound or observation entry goes past it.
FLOAT32_MAX = float(np.finfo(np.float32).max)


def at_most_one(value: Any) -> Any:
    """``min(value, 1)`` for a float or every entry of an array."""
    return min(value, 1.0) if isinstance(value, float) else np.minimum(value, 1.0)


def log_temperature(temperature: Any) -> Any:
    """``min(log1p(max(T, 0)), 100)`` by ``math.log1p`` per entry (the same libm call for one
    run and for every entry of a batch, so that both give the same bits).
    """
    if isinstance(temperature, np.ndarray):
        return np.array([min(math.log1p(max(t, 0.0)), LOG_TEMPERATURE_MAX) for t in temperature.tolist()])
    return min(math.log1p(max(temperature, 0.0)), LOG_TEMPERATURE_MAX)


class ObservationLayout:
    """The observation of a plant of ``dimension`` n (see the module documentation)."""

    def __init__(self, dimension: int, state_bound: float, reference_bound: float, k_t_max: float,
                 theta_bar: float, eps_rel: float, t_f: float) -> None:
        n = self.dimension = dimension
        self.size = 3 * n + 4
        self.k_t_max, self.theta_bar, self.t_f = k_t_max, theta_bar, t_f
        #: Where each part sits.
        self.slices = {
            "e": slice(0, n), "x": slice(n, 2 * n), "x_d": slice(2 * n, 3 * n),
            "k_t": slice(3 * n, 3 * n + 1), "log_temperature": slice(3 * n + 1, 3 * n + 2),
            "theta_norm": slice(3 * n + 2, 3 * n + 3), "time": slice(3 * n + 3, 3 * n + 4),
        }
        wide = np.array(
            [state_bound + reference_bound] * n + [state_bound] * n + [reference_bound] * n
            + [1.0, LOG_TEMPERATURE_MAX, math.sqrt(1.0 + eps_rel), 1.0]
        )
        #: Whether the bounds reach past float32 (``state_bound`` above 3.4e38): the bounds and
        #: the observations are then clipped to float32's largest finite value, so both stay finite.
        self.clipped = bool(wide.max() >= FLOAT32_MAX)
        high = np.minimum(wide, FLOAT32_MAX).astype(np.float32)
        low = -high
        low[3 * n:] = 0.0
        self.space = spaces.Box(low, high, dtype=np.float32)

    def __call__(self, x: Any, x_d: Any, k_t: Any, temperature: Any, theta_norm: Any,
                 time: Any) -> np.ndarray:
        """The float32 observation(s): ``(3n + 4,)`` for one run, ``(N, 3n + 4)`` for a batch.

        ``k_t`` is the applied ``kT`` over the last interval and ``temperature`` its largest
        ``T`` (both 0 at reset). ``|x| <= state_bound`` holds by the divergence check, so
        nothing needs clipping.
        """
        extras = np.array([
            k_t / self.k_t_max,
            log_temperature(temperature),
            theta_norm / self.theta_bar,
            at_most_one(time / self.t_f),
        ]).T
        if self.clipped:
            wide = np.concatenate((x - x_d, x, x_d, extras), axis=-1)
            return np.clip(wide, -FLOAT32_MAX, FLOAT32_MAX).astype(np.float32)
        return np.concatenate((x - x_d, x, x_d, extras), axis=-1, dtype=np.float32)
