"""Long-run memory check: 10^6 env steps in one process, resident memory before and after.

    python3 scripts/memory_soak.py [--steps 1000000] [--vector N]

Each env step is one inner step (``control_interval = dt``) so that a million steps take
seconds; episodes are the full 30 s (300,000 steps), so the run also goes through resets.
Prints the resident set size after a warm-up of 10% of the steps and at the end, and the growth
in percent (the target is under 1%). Exit status 1 when the growth is 1% or more.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
from tqdm import tqdm

import lylatherm_env as L


def resident_bytes() -> int:
    """Current resident set size of this process."""
    try:
        import psutil

        return int(psutil.Process(os.getpid()).memory_info().rss)
    except ImportError:
        with open("/proc/self/statm") as handle:
            return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--vector", type=int, default=0,
                        help="also step a native vector env of N sub-envs for the same count")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (1024, 1)).astype(np.float32)
    warmup = args.steps // 10
    worst = 0.0

    env = L.LyLAThermEnv(control_interval=1e-4)
    env.reset(seed=0)
    start = time.perf_counter()
    episodes, rss_warm = 0, 0
    for k in tqdm(range(args.steps), desc="LyLAThermEnv", unit="step", mininterval=1.0):
        _, _, terminated, truncated, _ = env.step(actions[k & 1023])
        if terminated or truncated:
            env.reset()
            episodes += 1
        if k + 1 == warmup:
            rss_warm = resident_bytes()
    rss_end = resident_bytes()
    growth = 100.0 * (rss_end - rss_warm) / rss_warm
    worst = max(worst, growth)
    print(f"LyLAThermEnv: {args.steps} env steps ({episodes} episodes ended) in "
          f"{time.perf_counter() - start:.1f} s; resident memory after warm-up "
          f"{rss_warm / 2**20:.1f} MiB, at the end {rss_end / 2**20:.1f} MiB: growth {growth:+.3f}%")

    if args.vector:
        n = args.vector
        envs = L.LyLAThermVectorEnv(n, control_interval=1e-4)
        envs.reset(seed=0)
        batch_steps = args.steps // n
        start = time.perf_counter()
        for k in tqdm(range(batch_steps), desc=f"vector env N = {n}", unit="batch", mininterval=1.0):
            envs.step(np.tile(actions[k & 1023], (n, 1)))
            if k + 1 == batch_steps // 10:
                rss_warm = resident_bytes()
        rss_end = resident_bytes()
        growth = 100.0 * (rss_end - rss_warm) / rss_warm
        worst = max(worst, growth)
        print(f"LyLAThermVectorEnv(N = {n}): {batch_steps * n} sub-env steps in "
              f"{time.perf_counter() - start:.1f} s; resident memory after warm-up "
              f"{rss_warm / 2**20:.1f} MiB, at the end {rss_end / 2**20:.1f} MiB: growth {growth:+.3f}%")
    growth = worst
    return 0 if growth < 1.0 else 1


if __name__ == "__main__":
    sys.exit(main())
