"""stable-baselines3 PPO on the native batch, with VecNormalize and SB3's callbacks.

    python examples/sb3_ppo.py                 # 100k steps on LyLATherm-Noisy-v0, 8 sub-envs
    python examples/sb3_ppo.py --short         # 512 steps (what CI runs)

``LyLAThermVecEnv`` is the Rust batch behind SB3's ``VecEnv`` interface (sub-env i is
bit-identical to ``gym.make(task)`` reset with ``seed + i``). Wrapped in ``VecMonitor`` and
``VecNormalize`` as usual; an ``EvalCallback`` scores the policy on held-out seeds while
``CheckpointCallback`` saves it as it trains; the normalisation statistics are saved at the end as plain
arrays (``vecnormalize.npz``, no pickle), as ``lylatherm train`` saves them. The full
experiment with baselines and paired statistics is ``lylatherm train`` / ``lylatherm evaluate``.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from lylatherm_env.integrations.sb3 import LyLAThermVecEnv
from lylatherm_env.learning.training import save_statistics
from lylatherm_env.threads import apply_threads, plan_threads


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="512 steps, tiny batches (for CI)")
    parser.add_argument("--task", default="LyLATherm-Noisy-v0", help="a registered task ID")
    parser.add_argument("--timesteps", type=int, default=100_000, help="env steps to train for")
    parser.add_argument("--out", type=Path, default=None,
                        help="folder for the model, statistics and checkpoints (default runs/sb3_ppo; "
                             "with --short a temporary folder)")
    args = parser.parse_args()
    if args.out is None:
        args.out = Path(tempfile.mkdtemp(prefix="sb3_ppo_")) if args.short else Path("runs/sb3_ppo")
    timesteps, n_steps, batch = (512, 32, 64) if args.short else (args.timesteps, 256, 256)

    apply_threads(plan_threads())  # one torch thread for the small policy; the batch takes the cores
    env = VecNormalize(VecMonitor(LyLAThermVecEnv(num_envs=8, seed=0, env_id=args.task)), norm_obs=True,
                       norm_reward=True, clip_obs=10.0)
    # Held-out seeds for evaluation (training uses 0..7); normalisation statistics are shared.
    eval_env = VecNormalize(VecMonitor(LyLAThermVecEnv(num_envs=2, seed=10_000, env_id=args.task)),
                            training=False, norm_reward=False)
    eval_env.obs_rms = env.obs_rms

    callbacks = CallbackList([
        CheckpointCallback(save_freq=max(timesteps // (8 * 4), 1), save_path=str(args.out / "checkpoints"),
                           save_vecnormalize=False),
        EvalCallback(eval_env, n_eval_episodes=2, eval_freq=max(timesteps // (8 * 2), 1),
                     best_model_save_path=str(args.out / "best"), verbose=1),
    ])
    model = PPO("MlpPolicy", env, n_steps=n_steps, batch_size=batch, seed=0, verbose=0)
    model.learn(timesteps, callback=callbacks, progress_bar=False)
    model.save(args.out / "model.zip")
    save_statistics(env, args.out / "vecnormalize.npz")  # plain arrays, no pickle (lylatherm train's format)
    print(f"trained {model.num_timesteps} steps; model and statistics in {args.out}")


if __name__ == "__main__":
    main()
