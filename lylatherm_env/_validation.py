"""Input checks shared by the Python entry points.

Every check raises one of the engine's exception classes (all subclasses of ``ValueError``) with
the name of the field, the value and the allowed range, before anything has changed.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lylatherm_env._core import OutOfRangeError, ShapeError, WrongTypeError


def readable(number: float) -> str:
    """A number in at most 7 significant digits.

    ``number`` in at most 7 significant digits (``1e+12``, not ``1000000000000.0``), as
    the core's messages print it.
    """
    return f"{number:.7g}"


def as_float_array(name: str, value: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    """Returns ``value`` as a C-contiguous float64 array of ``shape`` (None: any length).

    Raises:
        ShapeError: wrong number of dimensions or wrong length.
        WrongTypeError: a non-real dtype.
        OutOfRangeError: a NaN or infinite entry.
    """
    array = np.asarray(value)
    if array.dtype.kind not in "fiu":  # a bool is no number here: True is not an action of 1.0
        raise WrongTypeError(f"{name} must hold real numbers, got dtype {array.dtype}")
    if array.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(array.shape, shape)
    ):
        expected = "(" + ", ".join("m" if s is None else str(s) for s in shape) + ")"
        raise ShapeError(f"{name} has shape {array.shape}, expected {expected}")
    array = np.ascontiguousarray(array, dtype=np.float64)
    if not np.all(np.isfinite(array)):
        flat = int(np.flatnonzero(~np.isfinite(array.ravel()))[0])
        index = ", ".join(str(int(i)) for i in np.unravel_index(flat, array.shape))
        raise OutOfRangeError(f"{name}[{index}] = {readable(array.ravel()[flat])} is not finite")
    return array


def as_real(name: str, value: Any, low: float, high: float) -> float:
    """A value checked as a float in ``[low, high]``.

    Returns ``value`` as a float in ``[low, high]``; a non-number raises ``WrongTypeError``,
    a number outside the range ``OutOfRangeError``.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise WrongTypeError(f"{name} must be a real number, got {value!r}")
    number = float(value)
    if not (math.isfinite(number) and low <= number <= high):
        raise OutOfRangeError(
            f"{name} = {readable(number)} is out of range: allowed [{readable(low)}, {readable(high)}]")
    return number


def as_seed(name: str, value: Any) -> int:
    """A value checked as a seed in ``[0, 2**64)``.

    Returns ``value`` as a seed in ``[0, 2**64)``; a non-integer raises ``WrongTypeError``,
    an integer outside the range ``OutOfRangeError``.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise WrongTypeError(f"{name} must be an integer, got {value!r}")
    seed = int(value)
    if not 0 <= seed < 2**64:
        raise OutOfRangeError(f"{name} = {seed} is out of range: allowed [0, 2**64)")
    return seed


def as_count(name: str, value: Any, low: int = 0, high: int | None = None) -> int:
    """A value checked as an ``int`` in ``[low, high]``.

    Returns ``value`` as an ``int`` in ``[low, high]`` (``high`` None: no upper bound). Python
    and NumPy integers are accepted; a bool, a float or anything else raises ``WrongTypeError``,
    an integer outside the range ``OutOfRangeError``.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise WrongTypeError(f"{name} must be an integer, got {value!r}")
    count = int(value)
    if count < low or (high is not None and count > high):
        allowed = f"[{low}, {'inf' if high is None else high})" if high is None else f"[{low}, {high}]"
        raise OutOfRangeError(f"{name} = {count} is out of range: allowed {allowed}")
    return count
