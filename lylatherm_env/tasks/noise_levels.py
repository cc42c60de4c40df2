"""The per-episode draw of the sensor-noise level: an instance set of one field (issue 50).

A task given ``noise_levels`` (``LyLATherm-NoiseLevel-v0``) runs every episode on one instance:
its ``sensor_noise_std`` drawn uniformly from the levels (log-spaced levels: a discrete
log-uniform draw), laid over the task's configuration as ``reset(options={"config":
{"sensor_noise_std": s}})`` would lay it (:mod:`lylatherm_env.envs.instances`). As an instance
set it is ``{"sensor_noise_std": choice(levels)}``; the best ``kT`` differs between the levels,
and the agent sees the level only through the noise in what it observes.

The draw has its own generator, apart from the Gymnasium generator that seeds the run: a reset
with ``seed`` starts it from ``SeedSequence([seed, STREAM])``, a reset without one continues it
(a fresh, unseeded one at the first). So an episode of the task with seed ``s`` has the bits of
the same env with ``sensor_noise_std`` fixed at the drawn level, reset with ``s``.

``LyLATherm-NoiseLevel-v1`` is the same task on the instance machinery
(:mod:`lylatherm_env.envs.instance_selection`: the levels as an instance set, a random selector);
use it for new work. This module stays v0's, as it is, for v0's committed runs: on the instance
machinery v0 would need three things of its own there (the draw seeded from
``SeedSequence([seed, STREAM])`` rather than the instance stream's spawn key, ``info["instance"]``
a dict of the level rather than an index, and no selector state in ``get_state``), each a
special case in code every instance set runs, to keep bits that v1 gives new work anyway.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from lylatherm_env import _core

#: The configuration field the draw sets.
FIELD = "sensor_noise_std"

#: The draw's stream tag (a second entropy word beside the reset seed).
STREAM = 0x4E4F4953

#: The levels of ``LyLATherm-NoiseLevel-v0``: seven, log-spaced from 0.001 to 0.03.
LEVELS: tuple[float, ...] = tuple(float(v) for v in np.geomspace(0.001, 0.03, 7))

#: The largest level allowed (the engine's own check of ``sensor_noise_std`` is wider).
MAX_LEVEL = 1.0


def check_levels(levels: Any) -> tuple[float, ...] | None:
    """``noise_levels`` as a tuple of floats, or None.

    Raises:
        WrongTypeError: not a sequence of numbers.
        OutOfRangeError: empty, or a level outside ``(0, 1]``, naming the entry.
    """
    if levels is None:
        return None
    if isinstance(levels, (str, bytes, Mapping)) or not isinstance(levels, Sequence):
        raise _core.WrongTypeError(f"noise_levels must be a sequence of sensor_noise_std levels, got {levels!r}")
    if not levels:
        raise _core.OutOfRangeError("noise_levels is empty: allowed one level or more in (0, 1]")
    out = []
    for j, v in enumerate(levels):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise _core.WrongTypeError(f"noise_levels[{j}] = {v!r}: allowed a number in (0, {MAX_LEVEL:g}]")
        v = float(v)
        if not (math.isfinite(v) and 0.0 < v <= MAX_LEVEL):
            raise _core.OutOfRangeError(f"noise_levels[{j}] = {v!r} is out of range: allowed (0, {MAX_LEVEL:g}]")
        out.append(v)
    return tuple(out)


class NoiseLevelDraw:
    """One env's (or one sub-environment's) draw of the noise level, episode by episode.

    Args:
        levels: The levels (checked by :func:`check_levels`).
    """

    def __init__(self, levels: Sequence[float]) -> None:
        self.levels = tuple(levels)
        self._rng: np.random.Generator | None = None

    @staticmethod
    def seeded(seed: int) -> np.random.Generator:
        """The draw's generator for a reset with ``seed``."""
        return np.random.default_rng(np.random.SeedSequence([int(seed), STREAM]))

    def propose(self, seed: int | None) -> tuple[np.random.Generator, float]:
        """The next level, and the generator it leaves (not yet kept: see :meth:`commit`)."""
        if seed is not None:
            rng = self.seeded(seed)
        elif self._rng is None:
            rng = np.random.default_rng()
        else:
            rng = np.random.Generator(type(self._rng.bit_generator)())
            rng.bit_generator.state = self._rng.bit_generator.state
        return rng, self.levels[int(rng.integers(len(self.levels)))]

    def commit(self, rng: np.random.Generator) -> None:
        """Keeps ``rng`` (the reset that drew from it went through)."""
        self._rng = rng


def instance_of(level: float) -> dict[str, Any]:
    """The configuration of the instance at ``level`` (what ``info["instance"]`` holds)."""
    return {FIELD: float(level)}


def refuse_config(options: Mapping[str, Any]) -> None:
    """Refuses ``options['config']``: the task draws its instance itself."""
    if "config" in options:
        raise _core.OutOfRangeError(
            "options['config'] is not allowed: this task draws each episode's sensor_noise_std from its "
            "noise_levels; make the env with sensor_noise_std=... and without noise_levels for a fixed instance")


def draw_of(task: Any) -> NoiseLevelDraw | None:
    """The draw of a task whose episodes draw their level (``task.noise_levels``); else None."""
    levels = task.noise_levels
    return None if levels is None else NoiseLevelDraw(levels)


def commit_draw(draw: NoiseLevelDraw | None, drawn: tuple[np.random.Generator, float] | None,
                info: dict[str, Any]) -> dict[str, Any]:
    """Keeps the generator of a reset that went through, and names its level in ``info["instance"]``."""
    if draw is not None and drawn is not None:
        draw.commit(drawn[0])
        info["instance"] = instance_of(drawn[1])
    return info


def draw_options(draw: NoiseLevelDraw | None, options: dict[str, Any],
                 seed: int | None) -> tuple[np.random.Generator, float] | None:
    """For a task that draws: the level of this reset, set as ``options['config']``; else None.

    The generator it leaves is kept by :meth:`NoiseLevelDraw.commit` once the reset went through.
    """
    if draw is None:
        return None
    refuse_config(options)
    rng, level = draw.propose(seed)
    options["config"] = instance_of(level)
    return rng, level


def draw_slots(draws: list[NoiseLevelDraw] | None, options: dict[str, Any], seeds: Sequence[int | None],
               indices: Sequence[int], n: int) -> dict[int, tuple[np.random.Generator, float]]:
    """For a vector env that draws: each reset slot's level, set as ``options['config']``.

    Returns the generators and levels by slot (empty when the env does not draw), to commit once
    the reset went through.
    """
    if draws is None:
        return {}
    refuse_config(options)
    drawn = {i: draws[i].propose(seeds[i]) for i in indices}
    options["config"] = [instance_of(drawn[i][1]) if i in drawn else None for i in range(n)]
    return drawn


__all__ = ["FIELD", "LEVELS", "MAX_LEVEL", "STREAM", "NoiseLevelDraw", "check_levels", "draw_options",
           "draw_slots", "instance_of", "refuse_config"]
