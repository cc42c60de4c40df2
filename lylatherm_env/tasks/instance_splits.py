"""The registered train and test instances of the family's tasks (issue 48), as data.

An instance is a dict of fields laid over a task's own arguments (configuration fields,
``lylatherm_env.CONFIG_FIELDS``; :mod:`lylatherm_env.envs.instances`). Each task below varies one
field; its train and test values lie in disjoint ranges, the test set beyond the train set, so
scoring on the test instances asks a policy to extrapolate. ``ranges`` is each varied field's
allowed range, train and test together: an instance outside it is refused, and
``obs_context`` normalises the field by it. The task's own value lies in the train range, and
a task made without ``instances`` runs its own arguments unchanged.

Read by :func:`lylatherm_env.envs.instance_sets.registered`; the task IDs are those of
:mod:`lylatherm_env.tasks.registry`, which this module leaves as it is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from lylatherm_env.tasks.noise_levels import LEVELS


@dataclass(frozen=True)
class InstanceSplit:
    """A task's registered instances: the varied field's train and test values, and its range."""

    task_id: str
    field: str
    train: tuple[float, ...]
    test: tuple[float, ...]
    low: float
    high: float
    why: str

    def instances(self, split: str) -> list[dict[str, Any]]:
        """The field dicts of ``"train"`` or ``"test"``."""
        return [{self.field: value} for value in (self.train if split == "train" else self.test)]

    @property
    def ranges(self) -> dict[str, tuple[float, float]]:
        """The varied field's allowed range, train and test together."""
        return {self.field: (self.low, self.high)}


#: Every task's registered instances, by task ID.
SPLITS: dict[str, InstanceSplit] = {split.task_id: split for split in (
    InstanceSplit("LyLATherm-Noisy-v0", "sensor_noise_std", (0.005, 0.0075, 0.01, 0.0125, 0.015),
                  (0.0175, 0.02, 0.0225), 0.005, 0.0225,
                  "the sensor noise level: test noise up to 2.25 times the task's 0.01 (at 0.03 the "
                  "CMA-ES schedule tuned at 0.01 diverges in some episodes)"),
    InstanceSplit("LyLATherm-NoiseLevel-v1", "sensor_noise_std", LEVELS[:5], LEVELS[5:], LEVELS[0], LEVELS[-1],
                  "the sensor-noise level: the task's seven levels, the five lowest (0.001 to 0.00965) to "
                  "train on and the two highest (0.017, 0.03) to test on"),
    InstanceSplit("LyLATherm-Changing-v0", "change_rate", (0.1, 0.175, 0.25, 0.325, 0.4),
                  (0.6, 0.8, 1.0), 0.1, 1.0,
                  "how often the plant changes (jumps per second): test rates up to three times the task's 0.3"),
    InstanceSplit("LyLATherm-Lorenz-v0", "lorenz_rho", (22.0, 25.0, 28.0, 31.0, 34.0),
                  (38.0, 42.0, 46.0), 22.0, 46.0,
                  "the Lorenz system's rho: test values past the train range (the task's 28)"),
    InstanceSplit("LyLATherm-Ring-v0", "vdp_coupling", (0.5, 0.75, 1.0, 1.25, 1.5),
                  (2.0, 2.5, 3.0), 0.5, 3.0,
                  "the coupling of the Van der Pol ring: test couplings up to three times the task's 1"),
)}
