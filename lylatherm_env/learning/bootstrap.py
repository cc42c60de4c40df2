"""Rliable's bootstrap intervals, drawn from a given generator (``lylatherm verdict``'s statistics)."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np


class MissingRliableError(ImportError):
    """``lylatherm verdict`` needs rliable (``pip install 'lylatherm_env[rl]'``)."""


def rliable() -> tuple[Any, Any]:
    """Rliable's ``library`` and ``metrics``, or a :class:`MissingRliableError` saying how to install it."""
    try:
        from rliable import library, metrics
    except ImportError as error:
        raise MissingRliableError(f"lylatherm verdict needs rliable ({error}): pip install 'lylatherm_env[rl]' "
                                  "(rliable, and pandas < 3, which its arch dependency needs)") from None
    return library, metrics


def interval_estimates(library: Any, *args: Any, random_state: np.random.RandomState, **kwargs: Any) -> Any:
    """Rliable's bootstrap estimates, drawn from ``random_state``.

    The bootstrap estimates of rliable's ``get_interval_estimates``, drawn from
    ``random_state``. rliable (1.2) draws its bootstrap indices from NumPy's global generator
    (``np.random.choice`` in its bootstraps' ``update_indices``), whatever ``random_state`` it is
    handed, so the global generator is seeded from ``random_state`` for the call and put back
    after it: the same verdict gives the same intervals, and the caller's global stream is left
    as it was. Without the FutureWarning that arch (under rliable) raises about the seeded
    ``RandomState``.
    """
    saved = np.random.get_state()
    np.random.seed(int(random_state.randint(2**31)))
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
            return library.get_interval_estimates(*args, random_state=random_state, **kwargs)
    finally:
        np.random.set_state(saved)

