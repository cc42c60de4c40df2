"""Training a temperature policy: PPO or SAC over the native batched LyLATherm-v0.

Everything a run needs to be evaluated later is written to its directory: ``model.zip``, the
normalisation statistics ``vecnormalize.pkl``, ``training.json`` (algorithm, budget, seed and the
environment arguments), the monitor CSV ``monitor.csv`` and ``checkpoints/``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from lylatherm_env import _core

#: The algorithms ``lylatherm train`` offers.
ALGORITHMS = ("ppo", "sac")


def make_training_env(num_envs: int, env_kwargs: dict[str, Any], monitor: Path | None = None,
                      threads: int | None = None):  # type: ignore[no-untyped-def]
    """The SB3 adapter, with VecMonitor (episode returns) and VecNormalize around it."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from lylatherm_env.sb3 import LyLAThermVecEnv

    monitored = VecMonitor(LyLAThermVecEnv(num_envs, threads=threads, **env_kwargs),
                           None if monitor is None else str(monitor), info_keywords=("rms_e", "rms_f"))
    return VecNormalize(monitored, norm_obs=True, norm_reward=True, clip_obs=10.0)


#: The hyperparameters ``lylatherm train`` exposes, with their defaults.
HYPERPARAMETERS: dict[str, Any] = {"learning_rate": 3e-4, "n_steps": None, "batch_size": None,
                                   "gamma": 0.99, "net_arch": (64, 64)}


def _model(algo: str, env, seed: int, tensorboard: Path | None, n_steps: int,  # type: ignore[no-untyped-def]
           hyper: dict[str, Any]):
    from stable_baselines3 import PPO, SAC

    common: dict[str, Any] = dict(seed=seed, device="cpu", verbose=0, gamma=hyper["gamma"],
                                  learning_rate=hyper["learning_rate"],
                                  policy_kwargs={"net_arch": list(hyper["net_arch"])},
                                  tensorboard_log=None if tensorboard is None else str(tensorboard))
    if algo == "ppo":
        return PPO("MlpPolicy", env, n_steps=hyper["n_steps"] or n_steps, batch_size=hyper["batch_size"] or 64,
                   n_epochs=5, **common)
    return SAC("MlpPolicy", env, learning_starts=min(1000, 10 * n_steps), batch_size=hyper["batch_size"] or 256,
               train_freq=1, gradient_steps=1, **common)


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
) -> Path:
    """Trains a policy and writes the run directory (see the module documentation).

    ``env_kwargs`` are the environment's full arguments (``task`` is recorded with them).
    """
    from stable_baselines3.common.callbacks import CheckpointCallback

    if algo not in ALGORITHMS:
        raise _core.UnknownNameError(f"unknown algorithm {algo!r}: allowed {', '.join(ALGORITHMS)}")
    for name, value, low in (("total_timesteps", total_timesteps, 1), ("num_envs", num_envs, 1),
                             ("checkpoint_every", checkpoint_every, 1), ("seed", seed, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise _core.OutOfRangeError(f"{name} = {value!r} is out of range: allowed [{low}, inf)")
    env_kwargs = dict(env_kwargs or {})
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    env = make_training_env(num_envs, env_kwargs, monitor=out / "monitor.csv", threads=threads)
    env.seed(seed)
    n_steps = max(8, min(256, total_timesteps // num_envs))
    hyper = {**HYPERPARAMETERS, **(hyperparameters or {})}
    unknown = sorted(set(hyper) - set(HYPERPARAMETERS))
    if unknown:
        raise _core.UnknownNameError(f"unknown hyperparameter {unknown[0]!r}: allowed {', '.join(HYPERPARAMETERS)}")
    model = _model(algo, env, seed, out / "tensorboard" if tensorboard else None, n_steps, hyper)
    checkpoints = CheckpointCallback(save_freq=max(1, checkpoint_every // num_envs),
                                     save_path=str(out / "checkpoints"), name_prefix=algo,
                                     save_vecnormalize=True)
    start = time.perf_counter()
    model.learn(total_timesteps=total_timesteps, callback=checkpoints, progress_bar=progress)
    elapsed = time.perf_counter() - start
    model.save(out / "model.zip")
    env.save(str(out / "vecnormalize.pkl"))
    (out / "training.json").write_text(json.dumps({
        "algo": algo, "task": task, "total_timesteps": int(model.num_timesteps), "num_envs": num_envs,
        "seed": seed, "env_kwargs": env_kwargs, "hyperparameters": {k: v for k, v in hyper.items()},
        "elapsed_s": elapsed,
        "env_steps_per_s": model.num_timesteps / elapsed if elapsed > 0 else None,
    }, indent=1))
    return out


def load(run: Path | str):  # type: ignore[no-untyped-def]
    """The trained model, its normalisation statistics and its ``training.json``."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import VecNormalize

    from lylatherm_env.sb3 import LyLAThermVecEnv

    run = Path(run)
    meta_path = run / "training.json"
    if not meta_path.exists():
        raise FileNotFoundError(f"{run} is not a training run: no training.json (run lylatherm train)")
    meta = json.loads(meta_path.read_text())
    algo: Any = {"ppo": PPO, "sac": SAC}[meta["algo"]]
    model = algo.load(run / "model.zip", device="cpu")
    normalize = VecNormalize.load(str(run / "vecnormalize.pkl"), LyLAThermVecEnv(1, **meta["env_kwargs"]))
    normalize.training = False
    normalize.norm_reward = False
    return model, normalize, meta
