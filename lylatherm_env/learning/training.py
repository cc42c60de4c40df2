"""One training run: PPO, SAC or PPO-Lagrangian over the native batched environments.

:func:`train` writes a run folder (its format: :mod:`lylatherm_env.learning.run_folder`) from a
:class:`~lylatherm_env.settings.TrainSettings`; ``train(..., resume=True)`` continues a run from
its latest checkpoint (policy, statistics and step count); a run directory that already holds a
run is refused unless ``resume`` or ``force``. Several seeds: :mod:`lylatherm_env.learning.seeds`.
"""

from __future__ import annotations

import dataclasses
import shutil
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from lylatherm_env import _core
from lylatherm_env._validation import as_count, as_real
from lylatherm_env.learning.instance_options import record_of, recorded_set
from lylatherm_env.learning.run_folder import (
    MONITOR_KEYS,
    REPLAY_ARRAYS,
    RunFolderError,
    as_recorded,
    budget_of,
    checkpoints,
    latest_checkpoint,
    load,
    load_final_model,
    load_latest_checkpoint,
    load_replay_buffer,
    load_statistics,
    prune_checkpoints,
    read_meta,
    replay_buffer_path,
    save_replay_buffer,
    save_statistics,
    steps_done,
    trim_monitor,
    write_meta,
)
from lylatherm_env.outputs import atomic_write, check_destination
from lylatherm_env.settings import (
    ALGORITHMS,
    BATCH_SIZES,
    DEFAULT_TASK,
    HYPERPARAMETERS,
    N_STEPS_RANGE,
    TrainSettings,
)
from lylatherm_env.tasks import Task
from lylatherm_env.threads import apply_threads, plan_threads


class MissingDependencyError(_core.LyLAThermError):
    """An option that needs a package that is not installed (named with its extra)."""


def check_tensorboard(tensorboard: bool) -> None:
    """Refuses ``tensorboard=True`` without the tensorboard package, before anything is written."""
    import importlib.util

    if tensorboard and importlib.util.find_spec("tensorboard") is None:
        raise MissingDependencyError("--tensorboard needs the tensorboard package: "
                                     "pip install 'lylatherm_env[tensorboard]' (or pip install tensorboard)")


def make_training_env(num_envs: int, env_kwargs: dict[str, Any], monitor: Path | None = None,
                      threads: int | None = None, task: str = DEFAULT_TASK,
                      append: bool = False, cost_penalty: bool = False,
                      instances: Any = None):  # type: ignore[no-untyped-def]
    """The SB3 adapter wrapped for training.

    The SB3 adapter, with the episode's cost in the last info (``EpisodeCost``), VecMonitor
    (episode returns, RMS errors and cost), for ``cost_penalty`` the Lagrangian's penalised
    reward (``CostPenalty``, the monitor still records the true return), and VecNormalize around
    it; ``append`` continues an existing ``monitor.csv``.
    """
    from stable_baselines3.common.monitor import ResultsWriter
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from lylatherm_env.integrations.sb3 import LyLAThermVecEnv
    from lylatherm_env.learning.lagrangian import CostPenalty, EpisodeCost

    extra = {} if instances is None else {"instances": instances}
    venv = EpisodeCost(LyLAThermVecEnv(num_envs, threads=threads, **env_kwargs, **extra))
    monitored = VecMonitor(venv, None, info_keywords=MONITOR_KEYS)
    if monitor is not None:
        monitored.results_writer = ResultsWriter(str(monitor), header={"t_start": monitored.t_start, "env_id": task},
                                                 extra_keys=MONITOR_KEYS, override_existing=not append)
    inner = CostPenalty(monitored) if cost_penalty else monitored
    return VecNormalize(inner, norm_obs=True, norm_reward=True, clip_obs=10.0)


def cost_penalty_of(env: Any) -> Any:
    """The ``CostPenalty`` inside a training env, or None."""
    from lylatherm_env.learning.lagrangian import CostPenalty

    inner = env.venv
    return inner if isinstance(inner, CostPenalty) else None


def _model(algo: str, env, seed: int, tensorboard: Path | None, n_steps: int,  # type: ignore[no-untyped-def]
           hyper: dict[str, Any]):
    from stable_baselines3 import PPO, SAC

    common: dict[str, Any] = dict(seed=seed, device="cpu", verbose=0, gamma=hyper["gamma"],
                                  learning_rate=hyper["learning_rate"],
                                  policy_kwargs={"net_arch": list(hyper["net_arch"])},
                                  tensorboard_log=None if tensorboard is None else str(tensorboard))
    if algo in ("ppo", "ppo-lag"):
        return PPO("MlpPolicy", env, n_steps=hyper["n_steps"] or n_steps,
                   batch_size=hyper["batch_size"] or BATCH_SIZES["ppo"], n_epochs=5, **common)
    return SAC("MlpPolicy", env, learning_starts=min(1000, 10 * n_steps),
               batch_size=hyper["batch_size"] or BATCH_SIZES["sac"],
               train_freq=1, gradient_steps=1, **common)


def _checkpoint_callback(run: Path, algo: str, every: int,  # type: ignore[no-untyped-def]
                         lagrangian: Any = None, keep: int | None = None):
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpoint(BaseCallback):  # type: ignore[misc]
        """The model and its statistics every ``every`` steps.

        The model and its statistics every ``every`` steps, each renamed into place (and the
        Lagrangian's state beside them, ``lagrangian``: a ``LagrangianState``); with ``keep``,
        the older ones beyond the ``keep`` newest are removed once the new one is in place.
        """

        def __init__(self) -> None:
            super().__init__()
            self.last = 0

        def _on_training_start(self) -> None:
            # A resumed run continues the schedule: its next checkpoint is at the next multiple
            # of ``every``, not at its first step.
            self.last = self.num_timesteps // every * every

        def _on_step(self) -> bool:
            if self.num_timesteps - self.last >= every:
                self.last = self.num_timesteps
                folder = run / "checkpoints"
                folder.mkdir(exist_ok=True)
                stem = f"{algo}_{self.num_timesteps}_steps"
                atomic_write(folder / f"{stem}.zip", lambda p: self.model.save(p))
                save_statistics(self.model.get_env(), folder / f"{stem}.npz")
                if getattr(self.model, "replay_buffer", None) is not None:  # off-policy: SAC
                    save_replay_buffer(self.model, replay_buffer_path(folder / f"{stem}.zip"))
                if lagrangian is not None:
                    lagrangian.save(folder / f"{stem}.json")
                if keep is not None:
                    prune_checkpoints(run, keep)
            return True

    return Checkpoint()


def resume_point(run: Path, meta: dict[str, Any]) -> str:
    """Where a resumed run continues from, checked before anything is written.

    Args:
        run: The run folder.
        meta: Its ``training.json``.

    Returns:
        ``"checkpoint"`` (its latest checkpoint that loads; the final model when none does),
        ``"final"`` (no checkpoint: the final ``model.zip`` and ``vecnormalize.npz``, as a
        finished run whose checkpoints were dropped keeps them) or ``"start"`` (a run stopped
        before its first checkpoint: it starts again from step 0, and says so).

    Raises:
        RunFolderError: A run with neither a checkpoint nor both final files, naming what is missing.
    """
    if latest_checkpoint(run) is not None:
        return "checkpoint"
    final = [name for name in ("model.zip", "vecnormalize.npz") if (run / name).exists()]
    if len(final) == 2:
        return "final"
    if final or meta["status"] == "finished":
        missing = " and ".join(name for name in ("model.zip", "vecnormalize.npz") if name not in final)
        raise RunFolderError(f"{run} cannot be resumed: it has no checkpoint in {run / 'checkpoints'} and no "
                             f"{missing} to continue from (start over with --force)")
    print(f"lylatherm: {run}: no checkpoint yet: starting from step 0", file=sys.stderr)
    return "start"


def train(out: Path | str, settings: TrainSettings | Mapping[str, Any] | None = None, *, resume: bool = False,
          force: bool = False, **changes: Any) -> Path:
    """Trains a policy and writes the run directory (:mod:`lylatherm_env.learning.run_folder`).

    Args:
        out: The run folder.
        settings: The run's settings (None: the defaults of :class:`~lylatherm_env.settings.TrainSettings`).
        resume: Continue the run in ``out`` from its latest checkpoint, or from its final
            ``model.zip`` and ``vecnormalize.npz`` when it has none (:func:`resume_point`; SAC
            then starts with an empty replay buffer, and says so), with the settings its
            ``training.json`` records; only ``total_timesteps`` (when given and not 0: the new
            total, else the run's own), ``progress``, ``tensorboard``, ``threads`` and
            ``learner_threads`` are taken from ``settings`` and ``changes`` (the instances too
            come from ``training.json``).
        force: Start over in a folder that already holds a run.
        **changes: Settings by name on top of ``settings`` (``algo=``, ``total_timesteps=``,
            ``num_envs=``, ...: the keyword signature of earlier versions). ``threads`` (the
            batch's workers, default every core) and ``learner_threads`` (torch's, default 1) are
            chosen together by :func:`lylatherm_env.threads.plan_threads`.

    Returns:
        The run folder.

    Raises:
        UnknownNameError: An unknown algorithm, hyperparameter or setting.
        OutOfRangeError: A count or hyperparameter out of its range (named, with the range).
        RunFolderError: A folder that already holds a run (without ``resume`` or ``force``), or
            a run to resume with nothing that loads to continue from (named).
    """
    out = Path(out)
    given = {**(dataclasses.asdict(settings) if isinstance(settings, TrainSettings) else dict(settings or {})),
             **changes}
    run = TrainSettings.of(given)
    source = "start"
    if resume:
        meta = read_meta(out)
        source = resume_point(out, meta)
        run = run.replace(algo=meta["algo"], task=meta.get("task", run.task), num_envs=meta["num_envs"],
                          seed=meta.get("seed", 0), env_kwargs=meta["env_kwargs"],
                          hyperparameters=meta.get("hyperparameters", {}),
                          checkpoint_every=meta.get("checkpoint_every", run.checkpoint_every),
                          keep_checkpoints=meta.get("keep_checkpoints", run.keep_checkpoints),
                          total_timesteps=given.get("total_timesteps") or meta["total_timesteps"],
                          instances=meta.get("instances"))
    elif run.algo not in ALGORITHMS:
        raise _core.UnknownNameError(f"unknown algorithm {run.algo!r}: allowed {', '.join(ALGORITHMS)}")
    algo, total_timesteps, num_envs, seed, task = run.algo, run.total_timesteps, run.num_envs, run.seed, run.task
    hyper, checkpoint_every, keep_checkpoints = dict(run.hyperparameters), run.checkpoint_every, run.keep_checkpoints
    env_kwargs, tensorboard, progress = run.env_kwargs, run.tensorboard, run.progress
    threads, learner_threads = run.threads, run.learner_threads
    for name, value, low in (("total_timesteps", total_timesteps, 1), ("num_envs", num_envs, 1),
                             ("checkpoint_every", checkpoint_every, 1), ("seed", seed, 0)):
        as_count(name, value, low=low)
    if keep_checkpoints is not None:
        as_count("keep_checkpoints", keep_checkpoints, low=1)
    if algo == "ppo-lag":
        as_real("cost_limit", hyper["cost_limit"], 0.0, 1e12)
        as_real("multiplier_lr", hyper["multiplier_lr"], 0.0, 1e6)
    env_kwargs = dict(env_kwargs or {})
    Task(**env_kwargs)  # every environment argument checked before anything is written
    instances = record_of(run.instances, task)  # the set itself, checked before anything is written
    instance_set = recorded_set(instances)
    check_tensorboard(tensorboard)
    plan = plan_threads(learner=learner_threads, env=threads)
    check_destination(out)
    if not resume and out.exists() and any(out.iterdir()):
        if not force:
            raise RunFolderError(f"{out} already holds a run: give --resume to continue it or --force to start over")
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    meta = {"status": "running", "algo": algo, "task": task, "total_timesteps": total_timesteps,
            "num_envs": num_envs, "seed": seed, "env_kwargs": env_kwargs, "hyperparameters": hyper,
            "checkpoint_every": checkpoint_every, "keep_checkpoints": keep_checkpoints,
            "threads": {"learner": plan.learner, "env": plan.env}}
    if instances is not None:
        meta["instances"] = instances
    write_meta(out, meta)
    apply_threads(plan)
    resuming = resume and source != "start"
    env = make_training_env(num_envs, env_kwargs, monitor=out / "monitor.csv", threads=plan.env, task=task,
                            append=resuming, cost_penalty=algo == "ppo-lag", instances=instance_set)
    env.seed(seed)
    n_steps = max(N_STEPS_RANGE[0], min(N_STEPS_RANGE[1], total_timesteps // num_envs))
    checkpoint = load_latest_checkpoint(out, algo, env, meta) if source == "checkpoint" else None
    from_final = resuming and checkpoint is None and (out / "model.zip").exists()
    if from_final:
        checkpoint = load_final_model(out, algo, env, meta)
    if resuming and checkpoint is None:
        raise RunFolderError(f"{out / 'checkpoints'} holds no checkpoint that loads: start over with --force")
    lagrangian = None
    if algo == "ppo-lag":
        from lylatherm_env.learning.lagrangian import LagrangianState

        lagrangian = LagrangianState(cost_penalty_of(env), hyper["cost_limit"], hyper["multiplier_lr"])
        if checkpoint is not None:
            lagrangian.load(out / "lagrangian.json" if from_final else checkpoint[1].with_suffix(".json"))
    if checkpoint is not None:
        model, statistics, done = checkpoint
        model.num_timesteps = done
        trim_monitor(out / "monitor.csv", done)
        if getattr(model, "replay_buffer", None) is not None and from_final:
            print(f"lylatherm: {out}: continued from its final model.zip, which has no replay buffer beside it "
                  "(a finished run keeps none): continuing with an empty one", file=sys.stderr)
        elif getattr(model, "replay_buffer", None) is not None and not load_replay_buffer(
                model, replay_buffer_path(statistics.with_suffix(".zip"))):
            print(f"lylatherm: {out}: no replay buffer beside the checkpoint (another machine?): "
                  "continuing with an empty one", file=sys.stderr)
    else:
        done = 0
        model = _model(algo, env, seed, out / "tensorboard" if tensorboard else None, n_steps, hyper)
    callbacks = [_checkpoint_callback(out, algo, checkpoint_every, lagrangian, keep_checkpoints)]
    if lagrangian is not None:
        callbacks.insert(0, lagrangian.callback())
    start = time.perf_counter()
    model.learn(total_timesteps=max(total_timesteps - done, 0), callback=callbacks,
                progress_bar=progress, reset_num_timesteps=checkpoint is None)
    elapsed = time.perf_counter() - start
    atomic_write(out / "model.zip", lambda p: model.save(p))
    save_statistics(env, out / "vecnormalize.npz")
    if lagrangian is not None:
        lagrangian.save(out / "lagrangian.json")
    steps = int(model.num_timesteps)
    write_meta(out, {**meta, "status": "finished", "total_timesteps": steps, "budget": total_timesteps,
                     "elapsed_s": elapsed,
                     "resumed_from": done if checkpoint is not None else None,
                     "env_steps_per_s": (steps - done) / elapsed if elapsed > 0 else None})
    return out



#: The names this module held before the run folder's format and the seeds moved out
#: (:mod:`~lylatherm_env.learning.run_folder`, :mod:`~lylatherm_env.learning.seeds`), still
#: importable from here.
_MOVED_TO_SEEDS = ("differing_settings", "measured_speed", "planned_step", "seed_step", "train_seeds")


def __getattr__(name: str) -> Any:
    """The names of :mod:`lylatherm_env.learning.seeds`, read from their old home."""
    if name in _MOVED_TO_SEEDS:
        from lylatherm_env.learning import seeds

        return getattr(seeds, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "ALGORITHMS", "HYPERPARAMETERS", "MONITOR_KEYS", "REPLAY_ARRAYS", "MissingDependencyError", "RunFolderError",
    "as_recorded", "budget_of", "check_tensorboard", "checkpoints", "cost_penalty_of", "latest_checkpoint", "load",
    "load_final_model", "load_latest_checkpoint", "load_replay_buffer", "load_statistics", "make_training_env",
    "prune_checkpoints", "read_meta", "replay_buffer_path", "resume_point", "save_replay_buffer", "save_statistics",
    "steps_done", "train", "trim_monitor", "write_meta",
]
