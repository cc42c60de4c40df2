"""Training a temperature policy: PPO, SAC or PPO-Lagrangian over the native batched environments.

A run directory holds everything needed to evaluate or continue it:

- ``training.json``: algorithm, task, budget, seed, environment arguments, hyperparameters and a
  ``status`` (``"running"`` from the start, ``"finished"`` at the end), written before training
  begins, so even a killed run can be evaluated or resumed;
- ``model.zip`` and ``vecnormalize.npz`` (the observation and return normalisation statistics as
  plain arrays) at the end;
- ``checkpoints/``: the model and its statistics every ``checkpoint_every`` steps, each written
  under a temporary name and renamed, so a kill never leaves a half-written checkpoint (with
  ``keep_checkpoints``, only that many of the newest are kept: a run folder small enough to
  carry along, for instance in version control, and still resumable);
- ``monitor.csv``: one line per episode (return, length, time, the episode's RMS errors and its
  cost, ``docs/constrained.md``);
- for SAC, each checkpoint's replay buffer beside it (``<stem>.replay.npz``, plain arrays), so a
  run resumed on the same machine keeps the transitions it collected (the file is large and
  not kept in version control: a run resumed elsewhere continues with an empty buffer, and says
  so);
- for ``ppo-lag``, ``lagrangian.json``: the cost limit, the Lagrange multiplier and its history
  (each checkpoint carries the multiplier it was saved with, so a resumed run continues it).

``train(..., resume=True)`` continues a run from its latest checkpoint (policy, statistics and
step count); a run directory that already holds a run is refused unless ``resume`` or ``force``.
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from lylatherm_env import _core
from lylatherm_env._validation import as_count, as_real
from lylatherm_env.learning.threads import apply_threads, plan_threads
from lylatherm_env.outputs import atomic_write, check_destination, strict
from lylatherm_env.tasks import Task

#: The algorithms ``lylatherm train`` offers: stable-baselines3's PPO and SAC, and PPO-Lagrangian
#: (:mod:`lylatherm_env.learning.lagrangian`: PPO holding the mean episode cost under
#: ``cost_limit``, the constrained formulation of ``docs/constrained.md``).
ALGORITHMS = ("ppo", "sac", "ppo-lag")

#: The hyperparameters ``lylatherm train`` exposes, with their defaults (``cost_limit`` and
#: ``multiplier_lr`` are PPO-Lagrangian's: the episode cost allowed and the dual step).
HYPERPARAMETERS: dict[str, Any] = {"learning_rate": 3e-4, "n_steps": None, "batch_size": None,
                                   "gamma": 0.99, "net_arch": (64, 64), "cost_limit": 5.0,
                                   "multiplier_lr": 0.05}

#: The per-episode metrics written to ``monitor.csv`` (from the episode's last ``info``).
MONITOR_KEYS = ("episode_rms_e", "episode_rms_f", "episode_cost")


class RunFolderError(_core.LyLAThermError):
    """A run directory that cannot be used: missing, damaged or inconsistent files."""


class MissingDependencyError(_core.LyLAThermError):
    """An option that needs a package that is not installed (named with its extra)."""


def check_tensorboard(tensorboard: bool) -> None:
    """Refuses ``tensorboard=True`` without the tensorboard package, before anything is written."""
    import importlib.util

    if tensorboard and importlib.util.find_spec("tensorboard") is None:
        raise MissingDependencyError("--tensorboard needs the tensorboard package: "
                                     "pip install 'lylatherm_env[tensorboard]' (or pip install tensorboard)")


def write_meta(run: Path, meta: dict[str, Any]) -> None:
    """``training.json``, atomically."""
    atomic_write(run / "training.json", lambda p: p.write_text(json.dumps(strict(meta), indent=1)))


def as_recorded(value: Any) -> Any:
    """``value`` as ``training.json`` holds it (tuples as lists): what settings are compared as."""
    return json.loads(json.dumps(value))


def budget_of(meta: dict[str, Any]) -> int:
    """The env steps a run was asked for (``lylatherm train --timesteps``), which a finished run
    overshoots by less than one rollout: its ``budget``, or for a run finished before that was
    recorded, its steps rounded down to its checkpoint spacing (a rollout, 8 x 256 steps by
    default, is shorter than the default spacing of 10,000).
    """
    if "budget" in meta:
        return int(meta["budget"])
    if meta.get("status") != "finished":
        return int(meta["total_timesteps"])  # a running run's total is still the budget
    every = int(meta.get("checkpoint_every", 10_000))
    return max(int(meta["total_timesteps"]) // every * every, every)


def read_meta(run: Path) -> dict[str, Any]:
    """``training.json`` of a run directory, checked."""
    path = run / "training.json"
    if not path.exists():
        raise FileNotFoundError(f"{run} is not a training run: no training.json (run lylatherm train)")
    try:
        meta = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise RunFolderError(f"{path} is not valid JSON ({error})") from None
    missing = [k for k in ("algo", "env_kwargs", "total_timesteps", "num_envs") if k not in meta]
    if not isinstance(meta, dict) or missing:
        raise RunFolderError(f"{path} lacks {', '.join(missing) or 'its fields'}: not written by lylatherm train")
    if meta["algo"] not in ALGORITHMS:
        raise RunFolderError(f"{path}: unknown algorithm {meta['algo']!r} (allowed {', '.join(ALGORITHMS)})")
    return meta


def save_statistics(normalize: Any, path: Path) -> None:
    """The VecNormalize statistics as plain arrays (no pickle), atomically."""
    def write(p: Path) -> None:
        with p.open("wb") as handle:
            np.savez(handle, obs_mean=normalize.obs_rms.mean, obs_var=normalize.obs_rms.var,
                     obs_count=normalize.obs_rms.count, ret_mean=normalize.ret_rms.mean,
                     ret_var=normalize.ret_rms.var, ret_count=normalize.ret_rms.count,
                     clip_obs=normalize.clip_obs, clip_reward=normalize.clip_reward,
                     gamma=normalize.gamma, epsilon=normalize.epsilon)
    atomic_write(path, write)


#: The arrays of SB3's ``ReplayBuffer`` (``next_observations`` is None with
#: ``optimize_memory_usage``).
REPLAY_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def replay_buffer_path(model_path: Path) -> Path:
    """Where a checkpoint's replay buffer is kept (beside its model: ``<stem>.replay.npz``)."""
    return model_path.with_suffix(".replay.npz")


def save_replay_buffer(model: Any, path: Path) -> None:
    """An off-policy model's replay buffer as plain arrays (its filled rows; no pickle),
    atomically, so that a resumed run continues with the transitions it had collected (all but
    those of the checkpoint's own step: the checkpoint is written in that step's callback,
    before SB3 stores them).
    """
    buffer = model.replay_buffer
    filled = buffer.buffer_size if buffer.full else buffer.pos
    arrays = {name: getattr(buffer, name)[:filled] for name in REPLAY_ARRAYS if getattr(buffer, name) is not None}

    def write(p: Path) -> None:
        with p.open("wb") as handle:
            np.savez(handle, pos=buffer.pos, full=buffer.full, **arrays)
    atomic_write(path, write)


def load_replay_buffer(model: Any, path: Path) -> bool:
    """Loads :func:`save_replay_buffer` arrays into ``model``'s buffer (checked against its
    shapes); False when there is no such file (the run then continues with an empty buffer).
    """
    if not path.exists():
        return False
    buffer = model.replay_buffer
    with np.load(path, allow_pickle=False) as data:
        for name in REPLAY_ARRAYS:
            target = getattr(buffer, name)
            if target is None:
                continue
            rows = data[name]
            if rows.shape[1:] != target.shape[1:] or len(rows) > len(target):
                raise RunFolderError(f"{path}: {name} has shape {rows.shape}, which does not fit the buffer's "
                                     f"{target.shape}")
            target[:len(rows)] = rows
        buffer.pos, buffer.full = int(data["pos"]), bool(data["full"])
    return True


def load_statistics(normalize: Any, path: Path) -> None:
    """Loads :func:`save_statistics` arrays into a VecNormalize (checked)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            normalize.obs_rms.mean, normalize.obs_rms.var = data["obs_mean"], data["obs_var"]
            normalize.obs_rms.count = float(data["obs_count"])
            normalize.ret_rms.mean, normalize.ret_rms.var = data["ret_mean"], data["ret_var"]
            normalize.ret_rms.count = float(data["ret_count"])
            normalize.clip_obs, normalize.clip_reward = float(data["clip_obs"]), float(data["clip_reward"])
            normalize.gamma, normalize.epsilon = float(data["gamma"]), float(data["epsilon"])
    except FileNotFoundError:
        raise RunFolderError(f"{path} is missing") from None
    except Exception as error:  # a truncated or foreign file: zipfile, KeyError, ValueError, ...
        raise RunFolderError(f"{path} is damaged or not a statistics file ({type(error).__name__}: {error})") from None
    if normalize.obs_rms.mean.shape != normalize.observation_space.shape:
        raise RunFolderError(f"{path} holds statistics of observations {normalize.obs_rms.mean.shape}, "
                             f"the environment has {normalize.observation_space.shape}")


def trim_monitor(path: Path, steps: int) -> int:
    """Drops the episodes of a ``monitor.csv`` that ended after ``steps`` env steps (by the running
    sum of their lengths, ``l``): those of the stretch after the checkpoint a resumed run starts
    from, which it trains again, so the file stays the history of the policy it holds. Truncates
    the file in place (one ``truncate``: the monitor's append-mode writer keeps writing at the new
    end); returns the number of episodes dropped.
    """
    if not path.exists():
        return 0
    with path.open("rb") as handle:
        lines = handle.readlines()
    kept, total, header = 0, 0, None
    for i, line in enumerate(lines):
        if line.startswith(b"#"):
            continue
        if header is None:
            header = line.decode().strip().split(",")
            kept = i + 1
            continue
        total += int(float(line.decode().split(",")[header.index("l")]))
        if total > steps:
            break
        kept = i + 1
    offset = sum(len(line) for line in lines[:kept])
    dropped = sum(1 for line in lines[kept:] if line.strip())
    if dropped:
        with path.open("r+b") as handle:
            handle.truncate(offset)
    return dropped


def make_training_env(num_envs: int, env_kwargs: dict[str, Any], monitor: Path | None = None,
                      threads: int | None = None, task: str = "LyLATherm-v0",
                      append: bool = False, cost_penalty: bool = False):  # type: ignore[no-untyped-def]
    """The SB3 adapter, with the episode's cost in the last info (``EpisodeCost``), VecMonitor
    (episode returns, RMS errors and cost), for ``cost_penalty`` the Lagrangian's penalised
    reward (``CostPenalty``, the monitor still records the true return), and VecNormalize around
    it; ``append`` continues an existing ``monitor.csv``.
    """
    from stable_baselines3.common.monitor import ResultsWriter
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from lylatherm_env.learning.lagrangian import CostPenalty, EpisodeCost
    from lylatherm_env.sb3 import LyLAThermVecEnv

    venv = EpisodeCost(LyLAThermVecEnv(num_envs, threads=threads, **env_kwargs))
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
        return PPO("MlpPolicy", env, n_steps=hyper["n_steps"] or n_steps, batch_size=hyper["batch_size"] or 64,
                   n_epochs=5, **common)
    return SAC("MlpPolicy", env, learning_starts=min(1000, 10 * n_steps), batch_size=hyper["batch_size"] or 256,
               train_freq=1, gradient_steps=1, **common)


def _algorithm(algo: str) -> Any:
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC, "ppo-lag": PPO}[algo]


def checkpoints(run: Path) -> list[tuple[Path, Path, int]]:
    """The run's checkpoints that have both files, newest first: ``(model, statistics, steps)``."""
    found = []
    for model in (run / "checkpoints").glob("*_steps.zip"):
        count = model.stem.rsplit("_", 2)[-2]
        statistics = model.with_suffix(".npz")
        if count.isdigit() and statistics.exists():
            found.append((int(count), model, statistics))
    return [(model, statistics, steps) for steps, model, statistics in sorted(found, reverse=True)]


def latest_checkpoint(run: Path) -> tuple[Path, Path, int] | None:
    """The newest checkpoint of a run that has both files: ``(model, statistics, steps)``."""
    found = checkpoints(run)
    return found[0] if found else None


def load_latest_checkpoint(run: Path, algo: str, env: Any, meta: dict[str, Any]) -> tuple[Any, Path, int] | None:
    """The newest checkpoint that loads: ``(model, statistics, steps)``, its statistics loaded
    into ``env`` (a VecNormalize). A damaged one (a truncated zip or npz) is skipped with a
    line on stderr naming it and why, and the next older one is tried; None when there is none.
    """
    for model_path, statistics, steps in checkpoints(run):
        try:
            load_statistics(env, statistics)
            model = _load_model(algo, model_path, env, meta=meta)
        except RunFolderError as error:
            print(f"lylatherm: skipped the damaged checkpoint {model_path.name}: {error}", file=sys.stderr)
            continue
        return model, statistics, steps
    return None


def prune_checkpoints(run: Path, keep: int) -> None:
    """Removes all but the ``keep`` newest checkpoints of a run (each one's files together)."""
    for model, statistics, _ in checkpoints(run)[keep:]:
        for path in (model, statistics, statistics.with_suffix(".json"), replay_buffer_path(model)):
            path.unlink(missing_ok=True)


def _checkpoint_callback(run: Path, algo: str, every: int,  # type: ignore[no-untyped-def]
                         lagrangian: Any = None, keep: int | None = None):
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpoint(BaseCallback):  # type: ignore[misc]
        """The model and its statistics every ``every`` steps, each renamed into place (and the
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


def train(
    out: Path | str,
    algo: str = "ppo",
    total_timesteps: int = 50_000,
    num_envs: int = 8,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    checkpoint_every: int = 10_000,
    tensorboard: bool = False,
    progress: bool = True,
    threads: int | None = None,
    task: str = "LyLATherm-v0",
    hyperparameters: dict[str, Any] | None = None,
    resume: bool = False,
    force: bool = False,
    learner_threads: int | None = None,
    keep_checkpoints: int | None = None,
) -> Path:
    """Trains a policy and writes the run directory (see the module documentation).

    ``env_kwargs`` are the environment's full arguments (``task`` is recorded with them). With
    ``resume``, the run's own settings are read from its ``training.json`` and training
    continues from its latest checkpoint up to ``total_timesteps`` in all (0: the run's own
    total). ``threads`` (the batch's workers, default every core) and ``learner_threads``
    (torch's, default 1) are chosen together by :func:`lylatherm_env.learning.threads.plan_threads`.
    ``keep_checkpoints`` (default: all) keeps only that many of the newest checkpoints.
    """
    out = Path(out)
    if resume:
        meta = read_meta(out)
        algo, task, num_envs, seed = meta["algo"], meta.get("task", task), meta["num_envs"], meta.get("seed", 0)
        env_kwargs, hyper = meta["env_kwargs"], {**HYPERPARAMETERS, **meta.get("hyperparameters", {})}
        checkpoint_every = meta.get("checkpoint_every", checkpoint_every)
        keep_checkpoints = meta.get("keep_checkpoints", keep_checkpoints)
        total_timesteps = total_timesteps or meta["total_timesteps"]
    else:
        if algo not in ALGORITHMS:
            raise _core.UnknownNameError(f"unknown algorithm {algo!r}: allowed {', '.join(ALGORITHMS)}")
        hyper = {**HYPERPARAMETERS, **(hyperparameters or {})}
        unknown = sorted(set(hyper) - set(HYPERPARAMETERS))
        if unknown:
            raise _core.UnknownNameError(f"unknown hyperparameter {unknown[0]!r}: allowed {', '.join(HYPERPARAMETERS)}")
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
    write_meta(out, meta)
    apply_threads(plan)
    resuming = resume and latest_checkpoint(out) is not None
    env = make_training_env(num_envs, env_kwargs, monitor=out / "monitor.csv", threads=plan.env, task=task,
                            append=resuming, cost_penalty=algo == "ppo-lag")
    env.seed(seed)
    n_steps = max(8, min(256, total_timesteps // num_envs))
    checkpoint = load_latest_checkpoint(out, algo, env, meta) if resuming else None
    if resuming and checkpoint is None:
        raise RunFolderError(f"{out / 'checkpoints'} holds no checkpoint that loads: start over with --force")
    lagrangian = None
    if algo == "ppo-lag":
        from lylatherm_env.learning.lagrangian import LagrangianState

        lagrangian = LagrangianState(cost_penalty_of(env), hyper["cost_limit"], hyper["multiplier_lr"])
        if checkpoint is not None:
            lagrangian.load(checkpoint[1].with_suffix(".json"))
    if checkpoint is not None:
        model, statistics, done = checkpoint
        model.num_timesteps = done
        trim_monitor(out / "monitor.csv", done)
        if getattr(model, "replay_buffer", None) is not None and not load_replay_buffer(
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


def seed_step(run: Path, settings: dict[str, Any], force: bool) -> str:
    """What the run of one seed needs (see :func:`train_seeds`): ``"start"`` (no run there, or
    ``force``), ``"skip"`` (finished at the requested budget) or ``"resume"``.
    """
    if not (run / "training.json").exists() or force:
        return "start"
    meta = read_meta(run)
    finished = meta["status"] == "finished" and meta["total_timesteps"] >= settings["total_timesteps"]
    return "skip" if finished else "resume"


def _train_seed(run: Path, seed: int, settings: dict[str, Any], force: bool) -> str:
    """Trains, resumes or skips the run of one seed (:func:`seed_step`); what it did."""
    step = seed_step(run, settings, force)
    if step == "skip":
        return "finished, skipped"
    if step == "resume":
        train(run, total_timesteps=settings["total_timesteps"], resume=True, progress=settings.get("progress", True),
              threads=settings.get("threads"), learner_threads=settings.get("learner_threads"))
        return "resumed"
    train(run, seed=seed, force=force, **settings)
    return "trained"


def differing_settings(meta: dict[str, Any], settings: dict[str, Any]) -> list[str]:
    """What a run folder's ``training.json`` and :func:`train_seeds`' ``settings`` set apart (the
    algorithm, task, batch size, environment arguments and hyperparameters), as ``name: folder's
    value, settings' value`` lines; empty when the run is the one these settings train.
    """
    ours = {"algo": settings.get("algo", "ppo"), "task": settings.get("task", "LyLATherm-v0"),
            "num_envs": settings.get("num_envs", 8), **{f"env_kwargs.{k}": v for k, v in
                                                         (settings.get("env_kwargs") or {}).items()},
            **{f"hyperparameters.{k}": v for k, v in
               {**HYPERPARAMETERS, **(settings.get("hyperparameters") or {})}.items()}}
    theirs = {"algo": meta["algo"], "task": meta.get("task", "LyLATherm-v0"), "num_envs": meta["num_envs"],
              **{f"env_kwargs.{k}": v for k, v in meta["env_kwargs"].items()},
              **{f"hyperparameters.{k}": v for k, v in
                 {**HYPERPARAMETERS, **meta.get("hyperparameters", {})}.items()}}
    return [f"{name}: {as_recorded(theirs.get(name))!r} in the folder, {as_recorded(ours.get(name))!r} here"
            for name in sorted(set(ours) | set(theirs)) if as_recorded(ours.get(name)) != as_recorded(theirs.get(name))]


def measured_speed(runs: list[Path]) -> float | None:
    """The median training speed (env steps/s, from ``training.json``) of the finished runs among
    ``runs``, or None when none has finished: what a dry run's time estimate goes by (the speed
    of a machine as loaded as when they trained). Folders without a run are left out.
    """
    speeds = []
    for run in runs:
        if (run / "training.json").exists():
            meta = read_meta(run)
            if meta["status"] == "finished" and meta.get("env_steps_per_s"):
                speeds.append(float(meta["env_steps_per_s"]))
    return float(np.median(speeds)) if speeds else None


def planned_step(run: Path, settings: dict[str, Any], force: bool) -> tuple[str, int]:
    """What :func:`_train_seed` would do with ``run`` (:func:`seed_step`), without doing it: a
    line saying so, and the env steps it would train (from the latest checkpoint of an unfinished
    run).
    """
    budget = int(settings["total_timesteps"])
    step = seed_step(run, settings, force)
    if step == "start":
        return f"would start: {budget:,} steps", budget
    if step == "skip":
        return f"finished at {read_meta(run)['total_timesteps']:,} steps, would skip", 0
    done = steps_done(run)
    return f"would resume at {done:,} of {budget:,} steps ({done / budget:.0%})", max(budget - done, 0)


def steps_done(run: Path) -> int:
    """The env steps a run folder holds: all of them once it has finished, else its latest
    checkpoint's (0 for none, or for no run at all).
    """
    if not (run / "training.json").exists():
        return 0
    meta = read_meta(run)
    if meta["status"] == "finished":
        return int(meta["total_timesteps"])
    latest = latest_checkpoint(run)
    return latest[2] if latest is not None else 0


def train_seeds(out: Path | str, seeds: list[int], settings: dict[str, Any], force: bool = False,
                backend: str = "local", address: str | None = None, dry_run: bool = False) -> list[Path]:
    """One run folder per training seed, ``out/seed-<s>``, with :func:`train`'s ``settings``
    (everything but ``out``, ``seed`` and ``force``). A run finished at the requested budget is
    skipped, and an unfinished one, or one finished at a smaller budget, is resumed up to it: the
    same call again continues where it stopped, and a larger ``total_timesteps`` extends every run
    from its latest checkpoint. ``force`` starts every run over. ``backend="local"`` trains them
    one after another; ``"ray"`` as Ray tasks side by side (``address`` joins a cluster; each
    task asks for the batch's threads as its CPUs). Every seed and setting is checked before any run starts.
    A folder holding a run with other settings (:func:`differing_settings`) is refused unless
    ``force``. ``dry_run`` trains nothing: it says what each run would do (:func:`planned_step`) and how many
    env steps are left.
    """
    out = Path(out)
    checked = [as_count(f"seeds[{i}]", s) for i, s in enumerate(seeds)]
    if not checked:
        raise _core.OutOfRangeError("seeds is empty: give at least one training seed")
    if len(set(checked)) != len(checked):
        raise _core.OutOfRangeError(f"seeds {' '.join(map(str, checked))} repeats a seed")
    if backend not in ("local", "ray"):
        raise _core.UnknownNameError(f"unknown backend {backend!r}: allowed local, ray")
    Task(**dict(settings.get("env_kwargs") or {}))
    check_destination(out)
    runs = [out / f"seed-{seed}" for seed in checked]
    refused = {}
    for run in runs:  # a folder trained otherwise is not resumed or skipped as if it were this run
        if (run / "training.json").exists() and not force:
            differ = differing_settings(read_meta(run), settings)
            if differ:
                refused[run] = (f"holds a run with other settings ({'; '.join(differ)}): give the folder's "
                                "settings to resume it, or --force to start it over")
    if refused and not dry_run:
        run, why = next(iter(refused.items()))
        raise RunFolderError(f"{run} {why}")
    if dry_run:
        left = 0
        for run in runs:
            if run in refused:
                print(f"{run}: would refuse: it {refused[run]}", file=sys.stderr, flush=True)
                continue
            line, steps = planned_step(run, settings, force)
            left += steps
            print(f"{run}: {line}", file=sys.stderr, flush=True)
        # The folder's finished runs measure the speed, the seeds asked for or not (they share
        # their settings), so a dry run of one seed has an estimate too.
        speed = measured_speed(sorted(out.glob("seed-*")))
        estimate = (f", about {left / speed / 3600:.1f} h at the {speed:,.0f} env steps/s its finished runs "
                    "measured" if left and speed else "")
        print(f"{out}: {left:,} of {len(runs) * int(settings['total_timesteps']):,} env steps left{estimate}",
              file=sys.stderr, flush=True)
        return runs
    if backend == "local":
        for run, seed in zip(runs, checked):
            print(f"{run}: {_train_seed(run, seed, settings, force)}", file=sys.stderr, flush=True)
        return runs
    try:
        import ray
    except ImportError as error:
        raise MissingDependencyError("--backend ray needs Ray: pip install 'lylatherm_env[ray]'") from error
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False, configure_logging=False)
    cpus = settings.get("threads") or 1
    task = ray.remote(num_cpus=cpus)(_train_seed)
    quiet = {**settings, "progress": False}
    pending = {task.remote(run, seed, quiet, force): run for run, seed in zip(runs, checked)}
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            print(f"{pending.pop(ref)}: {ray.get(ref)}", file=sys.stderr, flush=True)
    return runs


def pickle_free_objects(algo: str, path: Path, env_kwargs: dict[str, Any],
                        hyper: dict[str, Any]) -> dict[str, Any]:
    """SB3's ``custom_objects`` that replace every cloudpickled entry of ``path``'s ``data``
    (read as JSON, which runs no code) with an object built here: the spaces from the task's
    arguments, the policy, buffer and schedule classes SB3 itself uses for what ``lylatherm
    train`` builds, and nothing for the rest (the last observations and episode buffers, which
    SB3 rebuilds). SB3 then unpickles nothing: its tensors load with ``weights_only=True``.
    """
    import zipfile

    from stable_baselines3.common.buffers import ReplayBuffer, RolloutBuffer
    from stable_baselines3.common.utils import FloatSchedule

    from lylatherm_env.tasks.task import Task

    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
    task = Task(**env_kwargs)
    known: dict[str, Any] = {
        "policy_class": _algorithm(algo).policy_aliases["MlpPolicy"],
        "observation_space": task.observation_space,
        "action_space": task.action_space,
        "rollout_buffer_class": RolloutBuffer,
        "replay_buffer_class": ReplayBuffer,
        "clip_range": FloatSchedule(0.2),  # PPO's default, which lylatherm train keeps
        "lr_schedule": FloatSchedule(hyper.get("learning_rate", HYPERPARAMETERS["learning_rate"])),
        "train_freq": 1,  # SAC's default, which lylatherm train keeps
    }
    serialized = [k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v]
    return {k: known.get(k) for k in serialized}


def _load_model(algo: str, path: Path, env: Any = None, meta: dict[str, Any] | None = None) -> Any:
    """The ``algo`` model at ``path``, or a one-line :class:`RunFolderError`. With the run's
    ``meta`` (its ``training.json``), nothing in the file is unpickled
    (:func:`pickle_free_objects`).
    """
    if not path.exists():
        raise RunFolderError(f"{path} is missing")
    if path.stat().st_size == 0:
        raise RunFolderError(f"{path} is empty")
    try:
        custom = None
        if meta is not None:
            hyper = {**HYPERPARAMETERS, **meta.get("hyperparameters", {})}
            custom = pickle_free_objects(algo, path, meta["env_kwargs"], hyper)
        model = _algorithm(algo).load(path, env=env, device="cpu", custom_objects=custom)
    except Exception as error:  # a truncated zip, a foreign file, another algorithm's model
        raise RunFolderError(f"{path} cannot be loaded as a {algo.upper()} model "
                             f"({type(error).__name__}: {error})") from None
    if type(model) is not _algorithm(algo):
        raise RunFolderError(f"{path} holds a {type(model).__name__} model, training.json says {algo.upper()}")
    return model


def load(run: Path | str):  # type: ignore[no-untyped-def]
    """The trained model of a run, its normalisation statistics and its ``training.json``: the
    final model, or the latest checkpoint of a run that did not finish. Every damaged or missing
    file raises a one-line :class:`RunFolderError` naming it.
    """
    from stable_baselines3.common.vec_env import VecNormalize

    from lylatherm_env.sb3 import LyLAThermVecEnv

    run = Path(run)
    meta = read_meta(run)
    model_path, statistics = run / "model.zip", run / "vecnormalize.npz"
    normalize = VecNormalize(LyLAThermVecEnv(1, **meta["env_kwargs"]), training=False, norm_reward=False)
    if not model_path.exists():
        checkpoint = load_latest_checkpoint(run, meta["algo"], normalize, meta)
        if checkpoint is None:
            raise RunFolderError(f"{run} has no model.zip and no checkpoint that loads in {run / 'checkpoints'}")
        model, statistics, steps = checkpoint
        normalize.training = False
        normalize.norm_reward = False
        return model, normalize, {**meta, "total_timesteps": steps, "checkpoint": str(statistics.with_suffix(".zip"))}
    model = _load_model(meta["algo"], model_path, meta=meta)
    legacy = run / "vecnormalize.pkl"
    if not statistics.exists() and legacy.exists():  # run folders written before the arrays
        try:
            normalize = VecNormalize.load(str(legacy), LyLAThermVecEnv(1, **meta["env_kwargs"]))
        except Exception as error:
            raise RunFolderError(f"{legacy} is damaged ({type(error).__name__}: {error})") from None
    else:
        load_statistics(normalize, statistics)
    normalize.training = False
    normalize.norm_reward = False
    return model, normalize, meta
