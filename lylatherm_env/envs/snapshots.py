"""Snapshots of an environment's evolving state.

What ``get_state`` returns and ``set_state`` restores (and what pickling carries).

A sub-environment's state is a plain dict: the run (``_core.Simulation`` snapshot bytes, or None
before the first reset), the Gymnasium generator's state (the source of the next run seeds),
the law held in ``"k_t"`` mode, the schedule of a ``"schedule"`` episode, the last applied
``kT``, the last interval's temperature and the render history. Every field is checked before
any of it is applied; a state that does not pass raises ``SnapshotError`` naming what is wrong.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lylatherm_env import _core
from lylatherm_env.presets import LAW_FIELDS, law_tuple

#: Format version of the dicts below.
STATE_VERSION = 2

#: The keys of one sub-environment's state.
STATE_KEYS = ("version", "run", "np_random", "law", "schedule", "k_t", "temperature", "history")


def generator_state(generator: np.random.Generator | None) -> dict[str, Any] | None:
    """The bit generator's state dict (None before the first reset)."""
    return None if generator is None else dict(generator.bit_generator.state)


def generator_from(state: dict[str, Any] | None) -> np.random.Generator | None:
    """A ``numpy.random.Generator`` continuing from ``state`` (checked)."""
    if state is None:
        return None
    if not isinstance(state, dict) or "bit_generator" not in state:
        raise _core.SnapshotError("state['np_random'] must be a bit generator state dict or None")
    name = state["bit_generator"]
    bit_generator_type = getattr(np.random, str(name), None)
    if not (isinstance(bit_generator_type, type) and issubclass(bit_generator_type, np.random.BitGenerator)):
        raise _core.SnapshotError(f"unknown bit generator {name!r} in state['np_random']")
    bit_generator = bit_generator_type()
    try:
        bit_generator.state = state
    except (TypeError, ValueError, KeyError) as error:
        raise _core.SnapshotError(f"state['np_random'] is not a valid {name} state: {error}") from None
    return np.random.Generator(bit_generator)


def pack(run: _core.Simulation | None, generator: np.random.Generator | None, law: tuple[float, ...],
         schedule: np.ndarray, k_t: float, temperature: float,
         history: list[tuple[float, float, float, float]]) -> dict[str, Any]:
    """One sub-environment's state dict."""
    return {
        "version": STATE_VERSION,
        "run": None if run is None else run.to_snapshot(),
        "np_random": generator_state(generator),
        "law": dict(zip(LAW_FIELDS, law)),
        "schedule": [float(v) for v in schedule],
        "k_t": float(k_t),
        "temperature": float(temperature),
        "history": [tuple(map(float, h)) for h in history],
    }


def unpack(state: Any, config: _core.Config) -> tuple[
        _core.Simulation | None, np.random.Generator | None, tuple[float, float, float, float], np.ndarray,
        float, float, list[tuple[float, float, float, float]]]:
    """Checks a state dict against the env's configuration and returns its parts."""
    if not isinstance(state, dict):
        raise _core.SnapshotError(f"state must be a dict from get_state(), got {type(state).__name__}")
    missing = [k for k in STATE_KEYS if k not in state]
    unknown = sorted(set(state) - set(STATE_KEYS))
    if missing or unknown:
        raise _core.SnapshotError(
            f"state has missing keys {missing} / unknown keys {unknown}: expected {', '.join(STATE_KEYS)}")
    if state["version"] != STATE_VERSION:
        raise _core.SnapshotError(
            f"state['version'] = {state['version']!r}: this package reads {STATE_VERSION}")
    run = None
    if state["run"] is not None:
        if not isinstance(state["run"], (bytes, bytearray)):
            raise _core.SnapshotError("state['run'] must be bytes from get_state() or None")
        run = _core.simulation_from_snapshot(bytes(state["run"]))
        if run.config != config:
            raise _core.SnapshotError("state['run'] was taken from an env with a different configuration")
    generator = generator_from(state["np_random"])
    try:
        law = law_tuple(state["law"])
    except _core.LyLAThermError as error:
        raise _core.SnapshotError(f"state['law'] is not a law: {error}") from None
    schedule = np.asarray(state["schedule"], dtype=np.float64) if isinstance(state["schedule"], list) else None
    if schedule is None or schedule.shape != (4,) or not np.all(np.isfinite(schedule)):
        raise _core.SnapshotError("state['schedule'] must be a list of 4 finite numbers (kT0, tau, floor, chosen)")
    numbers = []
    for key in ("k_t", "temperature"):
        value = state[key]
        real = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not real or not math.isfinite(value) or value < 0:
            raise _core.SnapshotError(f"state[{key!r}] = {value!r} is out of range: allowed [0, inf)")
        numbers.append(float(value))
    history = []
    for row in state["history"]:
        if len(row) != 4:
            raise _core.SnapshotError("state['history'] rows must have 4 entries (t, rms_e, kT, T)")
        history.append(tuple(float(v) for v in row))
    return run, generator, law, schedule, numbers[0], numbers[1], history  # type: ignore[return-value]

#: The keys of a vector env's state (``LyLAThermVectorEnv.get_state``).
BATCH_KEYS = frozenset({"version", "sub_envs", "started", "autoreset", "episode_steps", "observations"})


def unpack_batch(state: Any, n: int, config: Any,
                 observations_shape: tuple[int, ...]) -> tuple[list[Any], np.ndarray, np.ndarray]:
    """A vector env's state, checked, in parts; nothing is changed before all of it is checked.

    Args:
        state: A dict from ``LyLAThermVectorEnv.get_state``.
        n: The vector env's number of sub-environments.
        config: The task's configuration, which every run must have, or a list of each slot's.
        observations_shape: The shape of the batch's observations.

    Returns:
        Each sub-environment's :func:`unpack` parts, the observations and the episodes' step counts.

    Raises:
        SnapshotError: Not such a dict, or step counts that are not integers >= 0.
        ShapeError: Another number of sub-environments, or observations of another shape.
    """
    if not isinstance(state, dict) or not BATCH_KEYS <= set(state) <= BATCH_KEYS | {"configs"}:
        raise _core.SnapshotError("state must be a dict from LyLAThermVectorEnv.get_state()")
    if any(len(state[key]) != n for key in ("sub_envs", "started", "autoreset", "episode_steps")):
        raise _core.ShapeError(f"state holds {len(state['sub_envs'])} sub-environments, expected {n}")
    configs = config if isinstance(config, list) else [config] * n
    parts = [unpack(sub, c) for sub, c in zip(state["sub_envs"], configs)]
    observations = np.asarray(state["observations"], dtype=np.float32)
    if observations.shape != observations_shape:
        raise _core.ShapeError(f"state['observations'] has shape {observations.shape}, "
                               f"expected {observations_shape}")
    try:
        episode_steps = np.array(state["episode_steps"], dtype=np.int64)
    except (TypeError, ValueError, OverflowError):
        raise _core.SnapshotError("state['episode_steps'] must hold integers") from None
    if (episode_steps < 0).any():
        raise _core.SnapshotError("state['episode_steps'] must hold integers >= 0")
    return parts, observations, episode_steps
