"""Environment steps per second of the batched LyLATherm-v0, against Gymnasium's and SB3's
generic vectorisation of the single env.

    python3 scripts/benchmarks/bench_vector.py [--sizes 1 8 64] [--steps 6]

Every env step is one default control interval (0.1 s, 1,000 inner steps) with kT = 0.05 under
the default law (S2, so the 995 Wiener draws are in every inner step). Printed: env steps per
second (sub-environment steps, i.e. batch steps x N) for each implementation and N, the best
of three timings of each (the machine this was written on is a shared VM).
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium as gym
import numpy as np

import lylatherm_env as L
from lylatherm_env.envs.vector import LyLAThermVectorEnv

REPEATS = 3


def rate(envs, n, steps, sb3=False):
    """Best of ``REPEATS`` timings (this machine is shared: the best is the least disturbed)."""
    action = np.zeros((n, 1), np.float32)
    if sb3:
        envs.seed(0)
        envs.reset()
        envs.step(action)
    else:
        envs.reset(seed=0)
        envs.step(action)
    best = 0.0
    for _ in range(REPEATS):
        start = time.perf_counter()
        for _ in range(steps):
            envs.step(action)
        best = max(best, n * steps / (time.perf_counter() - start))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 8, 64])
    parser.add_argument("--steps", type=int, default=4, help="timed batch steps per timing")
    parser.add_argument("--no-async", action="store_true", help="skip AsyncVectorEnv/SubprocVecEnv")
    args = parser.parse_args()
    print(f"cores: {os.cpu_count()}; env steps per second (higher is better)")
    header = (f"{'N':>4} {'native 1 thr':>13} {'native':>10} {'x 1 thr':>8} {'Sync':>9} "
              f"{'x Sync':>7} {'Async':>9}")
    try:
        from stable_baselines3.common.vec_env import DummyVecEnv

        from lylatherm_env.sb3 import LyLAThermVecEnv

        have_sb3 = True
        header += f" {'SB3 adapter':>12} {'DummyVecEnv':>12}"
    except ImportError:
        have_sb3 = False
    print(header)
    for n in args.sizes:
        steps = max(2, args.steps if n >= 8 else args.steps * 4)
        one = rate(LyLAThermVectorEnv(n, threads=1), n, steps)
        native = rate(LyLAThermVectorEnv(n), n, steps)
        sync = rate(gym.vector.SyncVectorEnv([lambda: L.LyLAThermEnv()] * n), n, max(2, steps // 2))
        line = f"{n:>4} {one:>13.0f} {native:>10.0f} {native / one:>8.2f} {sync:>9.0f} {native / sync:>7.2f}"
        if args.no_async:
            line += f" {'-':>9}"
        else:
            async_envs = gym.vector.AsyncVectorEnv([lambda: L.LyLAThermEnv()] * n)
            line += f" {rate(async_envs, n, max(2, steps // 2)):>9.0f}"
            async_envs.close()
        if have_sb3:
            adapter = rate(LyLAThermVecEnv(n), n, steps, sb3=True)
            dummy = rate(DummyVecEnv([lambda: L.LyLAThermEnv()] * n), n, max(2, steps // 2), sb3=True)
            line += f" {adapter:>12.0f} {dummy:>12.0f}"
        print(line, flush=True)


if __name__ == "__main__":
    main()
