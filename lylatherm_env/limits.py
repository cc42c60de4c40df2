"""The machine's limits: the cores and the memory.

The machine's limits: the cores a process may use, and the memory limit of requests (a
recording, a batch of runs): above it a request is refused up front, naming its size, instead of
exhausting the machine.

The limit is 4 GiB, or the environment variable ``LYLATHERM_MEMORY_LIMIT`` (bytes) when set;
:func:`set_memory_limit` changes it for the process. Both take whole numbers of bytes in
``[1 MiB, 2**62]``; a bad ``LYLATHERM_MEMORY_LIMIT`` is reported with a warning and the default
kept, so that it never breaks ``import lylatherm_env`` (or ``lylatherm --help``).
"""

from __future__ import annotations

import math
import os
import warnings

from lylatherm_env._core import OutOfRangeError

#: The default limit: 4 GiB.
DEFAULT_MEMORY_LIMIT = 4 << 30

#: The smallest and the largest limit (the engine counts bytes in 64 bits).
MINIMUM_MEMORY_LIMIT, MAXIMUM_MEMORY_LIMIT = 1 << 20, 1 << 62

_limit = DEFAULT_MEMORY_LIMIT


def _parse(text: str) -> int:
    """``LYLATHERM_MEMORY_LIMIT``'s value as bytes (``4e9`` and ``4294967296`` both work)."""
    try:
        value = float(text)
    except ValueError:
        raise OutOfRangeError(f"LYLATHERM_MEMORY_LIMIT = {text!r} is not a number of bytes") from None
    if not math.isfinite(value) or not MINIMUM_MEMORY_LIMIT <= value <= MAXIMUM_MEMORY_LIMIT:
        raise OutOfRangeError(f"LYLATHERM_MEMORY_LIMIT = {text!r} is out of range: allowed "
                              f"[{MINIMUM_MEMORY_LIMIT}, 2**62] bytes")
    return int(value)


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS tells it).

    Returns:
        The number of cores, at least 1.
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def memory_limit() -> int:
    """The current limit in bytes.

    Returns:
        The limit in bytes.
    """
    return _limit


def set_memory_limit(nbytes: int) -> None:
    """Sets the limit: a whole number of bytes in ``[1 MiB, 2**62]``.

    Args:
        nbytes: The limit in bytes.

    Raises:
        OutOfRangeError: A limit outside ``[1 MiB, 2**62]``.
    """
    global _limit
    from lylatherm_env._validation import as_count

    _limit = as_count("memory limit (bytes)", nbytes, MINIMUM_MEMORY_LIMIT, MAXIMUM_MEMORY_LIMIT)


if os.environ.get("LYLATHERM_MEMORY_LIMIT"):
    try:
        set_memory_limit(_parse(os.environ["LYLATHERM_MEMORY_LIMIT"]))
    except OutOfRangeError as error:
        warnings.warn(f"{error}; using the default limit of {DEFAULT_MEMORY_LIMIT} bytes", RuntimeWarning,
                      stacklevel=2)
