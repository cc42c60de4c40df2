"""What both environments share: render settings, the Ctrl-C message, seed and thread checks."""

from __future__ import annotations

from typing import Any

from lylatherm_env import _core
from lylatherm_env._validation import as_seed

#: Samples of recent history kept for ``render``.
RENDER_HISTORY = 300

#: The render modes both environments offer.
RENDER_MODES = ("rgb_array",)

#: Why an env whose step Ctrl-C stopped part-way refuses to go on.
INTERRUPTED = ("the last step was interrupted (Ctrl-C) part-way through its control interval, so the "
               "episode no longer lines up with its intervals: call reset()")


def one_thread_per_env(error: RuntimeError) -> RuntimeError:
    """One env stepped by two threads, said plainly.

    PyO3's "Already borrowed" when two threads step one env, said plainly (other errors
    unchanged).
    """
    if "borrowed" in str(error):
        return RuntimeError("this environment is being stepped by another thread: an environment "
                            "is stepped by one thread at a time (use one environment per thread, or "
                            "the batched LyLAThermVectorEnv)")
    return error


def check_render_mode(render_mode: str | None) -> str | None:
    """``render_mode`` if it is None or one of :data:`RENDER_MODES`."""
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise _core.UnknownNameError(f"unknown render_mode {render_mode!r}: allowed None, 'rgb_array'")
    return render_mode


def check_seed(seed: Any, name: str = "seed") -> int | None:
    """``seed`` if it is None or an integer in ``[0, 2**64)`` (what ``reset`` accepts)."""
    return None if seed is None else as_seed(name, seed)
