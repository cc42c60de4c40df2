"""The run folder's format: what ``lylatherm train`` writes, and how it is read back.

A run directory holds everything needed to evaluate or continue it:

- ``training.json``: algorithm, task, budget, seed, environment arguments, hyperparameters and a
  ``status`` (``"running"`` from the start, ``"finished"`` at the end), written before training
  begins, so even a killed run can be evaluated or resumed;
- ``model.zip`` and ``vecnormalize.npz`` (the observation and return normalisation statistics as
  plain arrays) at the end;
- ``checkpoints/``: the model and its statistics every ``checkpoint_every`` steps, each written
  under a temporary name and renamed, so a kill never leaves a half-written checkpoint (with
  ``keep_checkpoints``, only that many of the newest are kept: a run folder small enough to
  carry along, for instance in version control, and still resumable; a finished run without
  them is extended from its ``model.zip`` and ``vecnormalize.npz``);
- ``monitor.csv``: one line per episode (return, length, time, the episode's RMS errors and its
  cost, ``docs/constrained.md``);
- for SAC, each checkpoint's replay buffer beside it (``<stem>.replay.npz``, plain arrays), so a
  run resumed on the same machine keeps the transitions it collected (the file is large and
  not kept in version control: a run resumed elsewhere continues with an empty buffer, and says
  so);
- for ``ppo-lag``, ``lagrangian.json``: the cost limit, the Lagrange multiplier and its history
  (each checkpoint carries the multiplier it was saved with, so a resumed run continues it).

:func:`load` gives a run's model back without unpickling anything.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from lylatherm_env import _core
from lylatherm_env.outputs import atomic_write, strict
from lylatherm_env.settings import ALGORITHMS, HYPERPARAMETERS, TrainSettings

#: The per-episode metrics written to ``monitor.csv`` (from the episode's last ``info``).
MONITOR_KEYS = ("episode_rms_e", "episode_rms_f", "episode_cost")


class RunFolderError(_core.LyLAThermError):
    """A run directory that cannot be used: missing, damaged or inconsistent files."""


def write_meta(run: Path, meta: dict[str, Any]) -> None:
    """``training.json``, atomically."""
    atomic_write(run / "training.json", lambda p: p.write_text(json.dumps(strict(meta), indent=1)))


def as_recorded(value: Any) -> Any:
    """``value`` as ``training.json`` holds it (tuples as lists): what settings are compared as."""
    return json.loads(json.dumps(value))


def budget_of(meta: dict[str, Any]) -> int:
    """The env steps a run was asked for.

    The env steps a run was asked for (``lylatherm train --timesteps``), which a finished run
    overshoots by less than one rollout: its ``budget``, or for a run finished before that was
    recorded, its steps rounded down to its checkpoint spacing (a rollout, 8 x 256 steps by
    default, is shorter than the default spacing of 10,000).
    """
    if "budget" in meta:
        return int(meta["budget"])
    if meta.get("status") != "finished":
        return int(meta["total_timesteps"])  # a running run's total is still the budget
    every = int(meta.get("checkpoint_every", TrainSettings.checkpoint_every))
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
    """Saves an off-policy model's replay buffer.

    An off-policy model's replay buffer as plain arrays (its filled rows; no pickle),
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
    """Loads a replay buffer saved by :func:`save_replay_buffer`.

    Loads :func:`save_replay_buffer` arrays into ``model``'s buffer (checked against its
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
    """Drops the episodes of a ``monitor.csv`` after a step count.

    Drops the episodes of a ``monitor.csv`` that ended after ``steps`` env steps (by the running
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
    """The newest checkpoint that loads.

    The newest checkpoint that loads: ``(model, statistics, steps)``, its statistics loaded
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


def steps_done(run: Path) -> int:
    """The env steps a run folder holds.

    The env steps a run folder holds: all of them once it has finished, else its latest
    checkpoint's, else its ``model.zip``'s (a finished run being extended; 0 for none of them, or
    for no run at all).
    """
    if not (run / "training.json").exists():
        return 0
    meta = read_meta(run)
    if meta["status"] == "finished":
        return int(meta["total_timesteps"])
    latest = latest_checkpoint(run)
    return latest[2] if latest is not None else final_model_steps(run) or 0


def final_model_steps(run: Path) -> int | None:
    """The env steps of a run's ``model.zip`` (its own ``num_timesteps``), None without a readable one."""
    import zipfile

    try:
        with zipfile.ZipFile(run / "model.zip") as archive:
            return int(json.loads(archive.read("data"))["num_timesteps"])
    except (OSError, zipfile.BadZipFile, KeyError, TypeError, ValueError):
        return None


def load_final_model(run: Path, algo: str, env: Any, meta: dict[str, Any]) -> tuple[Any, Path, int]:
    """A run's final model to continue: ``(model, statistics, steps)``.

    The run's ``model.zip`` loaded onto ``env`` (a VecNormalize) with its ``vecnormalize.npz``
    loaded into it, and the steps it was trained for: what a finished run whose checkpoints are
    gone is extended from. A missing or damaged file raises a one-line :class:`RunFolderError`.
    """
    statistics = run / "vecnormalize.npz"
    load_statistics(env, statistics)
    model = _load_model(algo, run / "model.zip", env, meta=meta)
    return model, statistics, int(model.num_timesteps)


def pickle_free_objects(algo: str, path: Path, env_kwargs: dict[str, Any],
                        hyper: dict[str, Any]) -> dict[str, Any]:
    """SB3's ``custom_objects`` that leave nothing to unpickle.

    SB3's ``custom_objects`` that replace every cloudpickled entry of ``path``'s ``data``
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
    """The model of an algorithm at a path.

    The ``algo`` model at ``path``, or a one-line :class:`RunFolderError`. With the run's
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
    """The trained model of a run, its statistics and its ``training.json``.

    The trained model of a run, its normalisation statistics and its ``training.json``: the
    final model, or the latest checkpoint of a run that did not finish. Every damaged or missing
    file raises a one-line :class:`RunFolderError` naming it.

    Args:
        run: The run folder.

    Returns:
        ``(model, normalize, meta)``: the SB3 model, its ``VecNormalize`` (not training) and the
        run's ``training.json`` (for a checkpoint, its step count and path).

    Raises:
        RunFolderError: A damaged or missing file, named.
    """
    from stable_baselines3.common.vec_env import VecNormalize

    from lylatherm_env.integrations.sb3 import LyLAThermVecEnv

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

