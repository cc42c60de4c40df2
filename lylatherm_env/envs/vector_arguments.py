"""The vector env's arguments checked: its autoreset mode and its seeds."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from gymnasium.vector import AutoresetMode

from lylatherm_env import _core
from lylatherm_env.envs.lylatherm import check_seed


def autoreset_mode(value: AutoresetMode | str) -> AutoresetMode:
    """Gymnasium's enum, or its name in any case (``"same_step"``)."""
    try:
        if isinstance(value, str) and not isinstance(value, AutoresetMode):
            return AutoresetMode(AutoresetMode.__members__.get(value.upper(), value))
        return AutoresetMode(value)
    except ValueError:
        allowed = ", ".join(repr(m.value) for m in AutoresetMode)
        raise _core.UnknownNameError(f"unknown autoreset_mode {value!r}: allowed {allowed}") from None


def seeds(seed: int | Sequence[int | None] | None, n: int) -> list[int | None]:
    """One seed (or None) per sub-environment: None, ``seed + i``, or a list of ``n``."""
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        check_seed(seed)
        check_seed(int(seed) + n - 1, f"seed + {n - 1}")
        return [int(seed) + i for i in range(n)]
    if not isinstance(seed, (list, tuple, np.ndarray)):
        raise _core.OutOfRangeError(f"seed must be None, an integer or a list of them, got {seed!r}")
    listed = list(seed)
    if len(listed) != n:
        raise _core.ShapeError(f"seed has length {len(listed)}, expected num_envs = {n}")
    return [check_seed(s, f"seed[{i}]") for i, s in enumerate(listed)]
