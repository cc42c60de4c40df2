"""Long-run memory check: 10^6 env steps in one process, resident memory before and after.

    python3 scripts/tools/memory_soak.py [--steps 1000000] [--vector N]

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


def soak(label: str, step, count: int) -> float:  # type: ignore[no-untyped-def]
    """Calls ``step(k)`` for ``k < count``; prints and returns the memory growth (%) between
    the end of a 10% warm-up and the end."""
    start = time.perf_counter()
    rss_warm = 0
    for k in tqdm(range(count), desc=label, unit="step", mininterval=1.0):
        step(k)
        if k + 1 == count // 10:
            rss_warm = resident_bytes()
    rss_end = resident_bytes()
    growth = 100.0 * (rss_end - rss_warm) / rss_warm
    print(f"{label}: {count} steps in {time.perf_counter() - start:.1f} s; resident memory after "
          f"warm-up {rss_warm / 2**20:.1f} MiB, at the end {rss_end / 2**20:.1f} MiB: "
          f"growth {growth:+.3f}%")
    return growth


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--vector", type=int, default=0,
                        help="also step a native vector env of N sub-envs for the same count")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (1024, 1)).astype(np.float32)

    env = L.LyLAThermEnv(control_interval=1e-4)
    env.reset(seed=0)

    def single_step(k: int) -> None:
        _, _, terminated, truncated, _ = env.step(actions[k & 1023])
        if terminated or truncated:
            env.reset()

    growths = [soak("LyLAThermEnv (env steps)", single_step, args.steps)]
    if args.vector:
        n = args.vector
        envs = L.LyLAThermVectorEnv(n, control_interval=1e-4)
        envs.reset(seed=0)
        growths.append(soak(f"LyLAThermVectorEnv N = {n} (batch steps of {n} sub-env steps)",
                            lambda k: envs.step(np.tile(actions[k & 1023], (n, 1))),
                            args.steps // n))
    return 0 if max(growths) < 1.0 else 1


if __name__ == "__main__":
    sys.exit(main())
