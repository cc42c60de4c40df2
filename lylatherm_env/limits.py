"""The memory limit of requests (a recording, a batch of runs): above it a request is refused up
front, naming its size, instead of exhausting the machine.

The limit is 4 GiB, or the environment variable ``LYLATHERM_MEMORY_LIMIT`` (bytes) when set;
:func:`set_memory_limit` changes it for the process.
"""

from __future__ import annotations

import os

from lylatherm_env._core import OutOfRangeError

#: The default limit: 4 GiB.
DEFAULT_MEMORY_LIMIT = 4 << 30

_limit = DEFAULT_MEMORY_LIMIT


def _parse(text: str) -> int:
    try:
        value = int(float(text))
    except ValueError:
        raise OutOfRangeError(f"LYLATHERM_MEMORY_LIMIT = {text!r} is not a number of bytes") from None
    return value


def memory_limit() -> int:
    """The current limit in bytes."""
    return _limit


def set_memory_limit(nbytes: int) -> None:
    """Sets the limit (bytes, at least 1 MiB)."""
    global _limit
    if isinstance(nbytes, bool) or not isinstance(nbytes, int) or nbytes < 1 << 20:
        raise OutOfRangeError(f"memory limit = {nbytes!r} is out of range: allowed an integer >= 1048576 bytes")
    _limit = nbytes


if os.environ.get("LYLATHERM_MEMORY_LIMIT"):
    set_memory_limit(_parse(os.environ["LYLATHERM_MEMORY_LIMIT"]))
