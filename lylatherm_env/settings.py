"""Every default of ``lylatherm train``, ``evaluate``, ``verdict`` and ``tasks``, written once.

The command line takes its defaults from here (``lylatherm train --help`` shows them),
:func:`lylatherm_env.learning.training.train` takes a :class:`TrainSettings`, and the verdict
reads a run's settings against these defaults to write the ``lylatherm train`` command that
trained it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from lylatherm_env._core import UnknownNameError

#: The algorithms ``lylatherm train`` offers: stable-baselines3's PPO and SAC, and PPO-Lagrangian
#: (:mod:`lylatherm_env.learning.lagrangian`: PPO holding the mean episode cost under
#: ``cost_limit``, the constrained formulation of ``docs/constrained.md``).
ALGORITHMS = ("ppo", "sac", "ppo-lag")

#: Where several runs go: one after another here (``local``, the default), or side by side as Ray tasks.
BACKENDS = ("local", "ray")
DEFAULT_BACKEND = BACKENDS[0]

#: The hyperparameters ``lylatherm train`` exposes, with their defaults (``n_steps`` None:
#: ``min(256, timesteps / num_envs)``; ``batch_size`` None: PPO 64, SAC 256; ``cost_limit`` and
#: ``multiplier_lr`` are PPO-Lagrangian's: the episode cost allowed and the dual step).
HYPERPARAMETERS: dict[str, Any] = {"learning_rate": 3e-4, "n_steps": None, "batch_size": None,
                                   "gamma": 0.99, "net_arch": (64, 64), "cost_limit": 5.0,
                                   "multiplier_lr": 0.05}

#: PPO's steps per env per update (``n_steps`` None): ``timesteps / num_envs``, between these.
N_STEPS_RANGE = (8, 256)

#: The minibatch sizes (``batch_size`` None).
BATCH_SIZES: Mapping[str, int] = MappingProxyType({"ppo": 64, "sac": 256})

#: The task ``lylatherm train`` trains on when none is named.
DEFAULT_TASK = "LyLATherm-v0"

#: The defaults of the environment options of ``lylatherm train`` (None: the task's own value).
ENV_OPTION_DEFAULTS: Mapping[str, Any] = MappingProxyType({
    "preset": "paper", "action_mode": "k_t", "case": None, "shield": "clip", "k_t_max": None,
    "t_f": None, "control_interval": 0.1, "noise_stream": None, "math_library": None})

#: The held-out seeds of an evaluation, a verdict and a task overview, and the first of them.
HELD_OUT_SEEDS, FIRST_HELD_OUT_SEED = 16, 10_000

#: The seeds the baselines are tuned on (the constant-``kT`` sweep, the hand schedules, the
#: robust modifications), and the first of them.
TUNING_SEEDS, FIRST_TUNING_SEED = 4, 20_000

#: The constant ``kT`` values of the sweep, both ends of the range included.
SWEEP_POINTS = 9

#: The verdict's bootstrap resamples.
BOOTSTRAP_REPS = 2000

#: The search budgets of the open-loop baselines (issue 50: the two-level step, the CMA-ES
#: piecewise-constant schedule, the refined decay; :mod:`lylatherm_env.learning.open_loop`), as
#: ``scripts/studies/open_loop_baselines.py`` tuned the committed ones: the constants of the
#: sweep, the pieces of the schedule, CMA-ES's evaluations in all, its generation size and initial
#: step, the two-level grid and the decay's finer grid; ``long``: the settings on top for a task
#: of more than 150 intervals an episode (the paper's task: 300).
OPEN_LOOP_PLAN: Mapping[str, Any] = MappingProxyType({
    "points": 9, "knots": 10, "cma_budget": 121, "popsize": 10, "cma_sigma0": 0.05,
    "two_level": {"points": 10, "refine": 4},
    "decay": {"taus": [0.5, 2**-0.5, 1.0, 2**0.5, 2.0], "floors": [0.7, 0.85, 1.0, 1.2]},
    "long": {"cma_budget": 41, "popsize": 8, "two_level": {"points": 6, "refine": 2, "ks": [0, 1, 2, 4]},
             "decay": {"taus": [0.5, 1.0, 2.0], "floors": [0.7, 1.0, 1.4]}}})

#: An episode of more than this many intervals is long (:data:`OPEN_LOOP_PLAN`'s ``long``).
LONG_EPISODE = 150


@dataclass(frozen=True)
class TrainSettings:
    """The settings of one training run: what ``lylatherm train`` sets, with its defaults.

    Attributes:
        algo: The algorithm, one of :data:`ALGORITHMS`.
        total_timesteps: The env steps to train for.
        num_envs: The environments stepped together.
        seed: The seed of the policy and of the training episodes.
        task: The registered task (recorded with the environment arguments).
        env_kwargs: The environment's full arguments (empty: the task's defaults).
        hyperparameters: The hyperparameters, on top of :data:`HYPERPARAMETERS`.
        checkpoint_every: The env steps between checkpoints.
        keep_checkpoints: How many of the newest checkpoints to keep (None: all).
        tensorboard: Whether to log to ``OUT/tensorboard``.
        progress: Whether to show a progress bar.
        threads: The batch's worker threads (None: every core).
        learner_threads: Torch's threads for the policy update (None: 1).
        backend: Where several seeds train, one of :data:`BACKENDS`.
        instances: The episodes' instances (issue 48): None (the task's own), ``"train"`` or
            ``"test"`` (the task's registered sets) or a CSV file's path; ``training.json``
            records the set itself, so a resumed run and its evaluation rebuild the same env.
    """

    algo: str = "ppo"
    total_timesteps: int = 60_000
    num_envs: int = 8
    seed: int = 0
    task: str = DEFAULT_TASK
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    hyperparameters: Mapping[str, Any] = field(default_factory=dict)
    checkpoint_every: int = 10_000
    keep_checkpoints: int | None = None
    tensorboard: bool = False
    progress: bool = True
    threads: int | None = None
    learner_threads: int | None = None
    backend: str = DEFAULT_BACKEND
    instances: Any = None

    def __post_init__(self) -> None:
        """Fills in the hyperparameters' defaults and refuses unknown ones."""
        hyper = {**HYPERPARAMETERS, **(self.hyperparameters or {})}
        unknown = sorted(set(hyper) - set(HYPERPARAMETERS))
        if unknown:
            raise UnknownNameError(f"unknown hyperparameter {unknown[0]!r}: allowed {', '.join(HYPERPARAMETERS)}")
        object.__setattr__(self, "hyperparameters", hyper)
        object.__setattr__(self, "env_kwargs", dict(self.env_kwargs or {}))

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The names of the settings.

        Returns:
            The field names, in order.
        """
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def of(cls, settings: TrainSettings | Mapping[str, Any] | None = None, **changes: Any) -> TrainSettings:
        """Settings from settings, a mapping of them, or nothing, with changes on top.

        Args:
            settings: A :class:`TrainSettings`, a mapping of some of its fields, or None (the defaults).
            **changes: Fields to change, by name.

        Returns:
            The settings.

        Raises:
            UnknownNameError: A name that is not a setting.
        """
        given = dataclasses.asdict(settings) if isinstance(settings, TrainSettings) else dict(settings or {})
        given.update(changes)
        unknown = sorted(set(given) - set(cls.names()))
        if unknown:
            raise UnknownNameError(f"unknown training setting {unknown[0]!r}: allowed {', '.join(cls.names())}")
        return cls(**given)

    def replace(self, **changes: Any) -> TrainSettings:
        """These settings with some changed.

        Args:
            **changes: Fields to change, by name.

        Returns:
            The new settings.
        """
        return TrainSettings.of(self, **changes)


__all__ = [
    "ALGORITHMS", "BACKENDS", "BATCH_SIZES", "BOOTSTRAP_REPS", "DEFAULT_BACKEND", "DEFAULT_TASK", "ENV_OPTION_DEFAULTS",
    "FIRST_HELD_OUT_SEED", "FIRST_TUNING_SEED", "HELD_OUT_SEEDS", "HYPERPARAMETERS", "LONG_EPISODE", "N_STEPS_RANGE",
    "OPEN_LOOP_PLAN", "SWEEP_POINTS", "TUNING_SEEDS", "TrainSettings",
]
