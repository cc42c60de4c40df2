"""Ray RLlib on the native batch: the env creator RLlib's env runners call, and PPO on N env runners.

RLlib's env runners are separate processes (on this machine or on a cluster's nodes). Each one
builds its environments from the env's name, in a process that has not imported this package, so a
plain ``"LyLATherm-v0"`` is unknown there. Two ways work:

- the module-qualified ID, ``config.environment("lylatherm_env:LyLATherm-v0")``, which makes
  Gymnasium import the package first;
- :func:`register_with_rllib`, which puts a creator for every registered ID (plain names) in Ray's
  registry. The creator lives in this module, so a runner that calls it imports the package.

Either way, with ``gym_env_vectorize_mode="vector_entry_point"`` each runner steps its
``num_envs_per_env_runner`` sub-environments as one native batch (:class:`LyLAThermVectorEnv`),
not as a Python loop of single environments.

Needs the ``rllib`` extra: ``pip install "lylatherm_env[rllib]"``.
"""

from __future__ import annotations

import functools
import math
import os
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym

from lylatherm_env._core import OutOfRangeError, UnknownNameError
from lylatherm_env._validation import as_count
from lylatherm_env.outputs import write_json
from lylatherm_env.registration import ENV_ID, ENV_IDS
from lylatherm_env.settings import HYPERPARAMETERS
from lylatherm_env.threads import apply_threads, plan_threads


def make_rllib_env(env_id: str, env_config: dict[str, Any]) -> gym.Env | gym.vector.VectorEnv:
    """The environment RLlib asks for: one env, or a native batch.

    The environment RLlib asks for: one env, or a native batch when ``env_config`` holds
    ``num_envs`` (RLlib's ``vector_entry_point`` mode adds it). Other keys are the task's
    keyword arguments (``gym.make(env_id, **kwargs)``). The env runner's torch (its policy's
    inference) gets one thread (:mod:`lylatherm_env.threads`).
    """
    apply_threads(plan_threads())
    kwargs = dict(env_config)
    num_envs = kwargs.pop("num_envs", None)
    if num_envs is None:
        return gym.make(env_id, **kwargs)
    return gym.make_vec(env_id, num_envs=int(num_envs), vectorization_mode="vector_entry_point", **kwargs)


def register_with_rllib(env_ids: tuple[str, ...] = ENV_IDS) -> None:
    """Registers every task ID in Ray's env registry.

    Registers each ID (plain, e.g. ``"LyLATherm-Noisy-v0"``) in Ray's env registry, so that
    ``config.environment("LyLATherm-Noisy-v0")`` works in every env runner, local or remote.
    """
    from ray.tune.registry import register_env

    for env_id in env_ids:
        register_env(env_id, functools.partial(make_rllib_env, env_id))


@dataclass(frozen=True)
class RLlibRun:
    """What :func:`ppo_config` builds: the task, the runners and PPO's batch sizes."""

    env_id: str = ENV_ID
    env_runners: int = 1
    envs_per_runner: int = 8
    train_batch_size: int = 2048
    minibatch_size: int = 256
    num_epochs: int = 10
    learning_rate: float = HYPERPARAMETERS["learning_rate"]
    gamma: float = HYPERPARAMETERS["gamma"]
    seed: int = 0

    def __post_init__(self) -> None:
        """Checks every setting before Ray starts (a ``ValueError`` naming the field and range)."""
        if self.env_id not in ENV_IDS:
            raise UnknownNameError(f"unknown env_id {self.env_id!r}: allowed {', '.join(ENV_IDS)}")
        lowest = {"env_runners": 0, "envs_per_runner": 1, "train_batch_size": 1, "minibatch_size": 1,
                  "num_epochs": 1, "seed": 0}
        for name, low in lowest.items():
            value = getattr(self, name)
            as_count(name, value, low=low)
        if self.minibatch_size > self.train_batch_size:
            raise OutOfRangeError(
                f"minibatch_size = {self.minibatch_size} is out of range: allowed [1, train_batch_size = "
                f"{self.train_batch_size}]"
            )
        if not (math.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise OutOfRangeError(f"learning_rate = {self.learning_rate!r} is out of range: allowed (0, inf)")
        if not (0 < self.gamma <= 1):
            raise OutOfRangeError(f"gamma = {self.gamma!r} is out of range: allowed (0, 1]")


def ppo_config(run: RLlibRun, **env_kwargs: Any) -> Any:
    """RLlib's ``PPOConfig`` for a run.

    RLlib's ``PPOConfig`` for ``run``: ``run.env_runners`` runners (0 samples in the driver),
    each stepping ``run.envs_per_runner`` sub-environments as one native batch.
    """
    from ray.rllib.algorithms.ppo import PPOConfig

    apply_threads(plan_threads())  # the driver's learner (and its sampling, with 0 runners)
    register_with_rllib((run.env_id,))
    return (
        PPOConfig()
        .environment(run.env_id, env_config=env_kwargs)
        .env_runners(
            num_env_runners=run.env_runners,
            num_envs_per_env_runner=run.envs_per_runner,
            gym_env_vectorize_mode="vector_entry_point",
            rollout_fragment_length="auto",
        )
        .training(
            train_batch_size_per_learner=run.train_batch_size,
            minibatch_size=run.minibatch_size,
            num_epochs=run.num_epochs,
            lr=run.learning_rate,
            gamma=run.gamma,
        )
        .debugging(seed=run.seed)
    )


@dataclass(frozen=True)
class Iteration:
    """One ``algo.train()``: its times and env steps.

    One ``algo.train()``: its wall time, the part of it spent sampling (RLlib's
    ``env_runner_sampling_timer``), the env steps it sampled and the mean episode return.
    """

    index: int
    seconds: float
    sampling_seconds: float
    env_steps: int
    episode_return_mean: float | None

    @property
    def env_steps_per_second(self) -> float:
        """Sampled env steps per second of the whole iteration (sampling and learning)."""
        return self.env_steps / self.seconds if self.seconds > 0 else math.nan

    @property
    def sampling_steps_per_second(self) -> float:
        """Sampled env steps per second of sampling (all runners together)."""
        return self.env_steps / self.sampling_seconds if self.sampling_seconds > 0 else math.nan


def train_iterations(algo: Any, iterations: int) -> Iterator[Iteration]:
    """Runs ``iterations`` training iterations of a built RLlib algorithm, yielding each one."""
    for index in range(iterations):
        start = time.perf_counter()
        result = algo.train()
        seconds = time.perf_counter() - start
        runners = result.get("env_runners", {})
        episode_return = runners.get("episode_return_mean")
        yield Iteration(
            index=index,
            seconds=seconds,
            sampling_seconds=float(result.get("timers", {}).get("env_runner_sampling_timer", math.nan)),
            env_steps=int(runners.get("num_env_steps_sampled", 0)),
            episode_return_mean=None if episode_return is None or not math.isfinite(episode_return)
            else float(episode_return),
        )


def throughput(iterations: list[Iteration], warmup: int = 1, sampling_only: bool = False) -> float:
    """Env steps per second over the iterations after the warm-up.

    Env steps per second over the iterations after the first ``warmup`` (start-up excluded):
    of the whole iterations, or of their sampling only.
    """
    counted = iterations[warmup:] or iterations
    seconds = sum(it.sampling_seconds if sampling_only else it.seconds for it in counted)
    return sum(it.env_steps for it in counted) / seconds if seconds > 0 else math.nan


def write_summary(path: Path, run: RLlibRun, iterations: list[Iteration], extra: dict[str, Any]) -> None:
    """Writes the run's settings, every iteration and the throughput as strict JSON, atomically."""
    summary = {
        "run": asdict(run),
        "iterations": [
            {**asdict(it), "env_steps_per_second": it.env_steps_per_second,
             "sampling_steps_per_second": it.sampling_steps_per_second}
            for it in iterations
        ],
        "env_steps_per_second": throughput(iterations),
        "sampling_steps_per_second": throughput(iterations, sampling_only=True),
        **extra,
    }
    partial = path.with_name(path.name + ".partial")
    write_json(partial, summary)
    os.replace(partial, path)


def report_line(iteration: Iteration) -> str:
    """One progress line for an iteration."""
    ret = "n/a" if iteration.episode_return_mean is None else f"{iteration.episode_return_mean:.4f}"
    return (
        f"iteration {iteration.index + 1}: {iteration.env_steps} env steps in {iteration.seconds:.1f} s "
        f"({iteration.env_steps_per_second:.0f}/s; sampling {iteration.sampling_steps_per_second:.0f}/s), "
        f"mean episode return {ret}"
    )


__all__ = [
    "Iteration", "RLlibRun", "make_rllib_env", "ppo_config", "register_with_rllib", "report_line",
    "throughput", "train_iterations", "write_summary",
]
