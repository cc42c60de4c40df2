"""Where a PPO iteration's time goes: the batch's env steps (rollout collection, including the
policy's inference) against the learner's update, from stable-baselines3 callbacks, and the
env's own rate with no learner at all.

    python3 scripts/benchmarks/profile_training.py [--timesteps 8192] [--learner-threads 1] [--task LyLATherm-v0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=8192)
    parser.add_argument("--num-envs", type=int, default=8)
    parser.add_argument("--learner-threads", type=int, default=None)
    parser.add_argument("--task", default="LyLATherm-v0")
    args = parser.parse_args()

    from lylatherm_env.learning.threads import apply_threads, plan_threads

    plan = plan_threads(learner=args.learner_threads)
    apply_threads(plan)
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    from lylatherm_env.sb3 import LyLAThermVecEnv

    venv = LyLAThermVecEnv(args.num_envs, threads=plan.env, seed=0, env_id=args.task)
    actions = np.zeros((args.num_envs, 1), np.float32)
    venv.reset()
    start = time.perf_counter()
    for _ in range(64):
        venv.step(actions)
    env_only = 64 * args.num_envs / (time.perf_counter() - start)

    class Split(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.collecting = 0.0
            self._began = 0.0

        def _on_rollout_start(self) -> None:
            self._began = time.perf_counter()

        def _on_rollout_end(self) -> None:
            self.collecting += time.perf_counter() - self._began

        def _on_step(self) -> bool:
            return True

    env = VecNormalize(LyLAThermVecEnv(args.num_envs, threads=plan.env, seed=0, env_id=args.task))
    model = PPO("MlpPolicy", env, n_steps=256, batch_size=64, n_epochs=5, seed=0, device="cpu", verbose=0)
    split = Split()
    start = time.perf_counter()
    model.learn(args.timesteps, callback=split)
    total = time.perf_counter() - start
    steps = model.num_timesteps
    print(f"threads: learner {plan.learner}, env {plan.env}")
    print(f"env alone (zero actions, no learner): {env_only:.0f} env steps/s")
    print(f"PPO: {steps / total:.0f} env steps/s; collection {split.collecting:.1f} s "
          f"({100 * split.collecting / total:.0f}%), update {total - split.collecting:.1f} s "
          f"({100 * (total - split.collecting) / total:.0f}%) of {total:.1f} s")


if __name__ == "__main__":
    main()
