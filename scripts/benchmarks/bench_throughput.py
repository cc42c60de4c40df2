"""Issue 19's two figures from one interleaved run: S2's time per inner step through
``simulate``, and the batch's env steps per second per core at N = 8 against N independent
single runs on the same core.

    python3 scripts/benchmarks/bench_throughput.py [--baseline-python /tmp/venv_old/bin/python] [--rounds 5]

Each round measures, in this interpreter and (when given) the baseline's, alternating so that
both see the same spells of a noisy machine:

- ``simulate("paper", "S2", t_f=10)``: microseconds per inner step (100,000 steps, one thread);
- one core's env steps per second: ``LyLAThermVectorEnv(8, threads=1)`` stepping 8 sub-envs,
  against 8 ``LyLAThermEnv`` stepped one after the other (S2 law, kT = 0.05, 0.1 s intervals
  of 1,000 inner steps, 30 batch steps), and their ratio (the target is 1.5 or more).

With an engine that has the lanes stream, the same figures follow with
``noise_stream="lanes"`` (the ``lanes_`` rows). The fastest figure of each side over the rounds
is printed. Only the public API is used, so any version of the package can be the baseline.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/, where benchmarks is a package
from benchmarks.interleaved import rounds  # noqa: E402

MEASURE = r"""
import json, time
import numpy as np
import lylatherm_env as L

def s2_us(**stream):
    start = time.perf_counter()
    L.simulate("paper", "S2", seed=1, t_f=10.0, **stream)
    return (time.perf_counter() - start) / 100000 * 1e6

def per_core(**stream):
    n, steps = 8, 30
    action = np.full((n, 1), -0.95, np.float32)  # kT = 0.025 k_t_max: noise in every inner step
    batch = L.LyLAThermVectorEnv(n, threads=1, **stream)
    batch.reset(seed=0)
    batch.step(action)
    start = time.perf_counter()
    for _ in range(steps):
        batch.step(action)
    batched = n * steps / (time.perf_counter() - start)
    singles = [L.LyLAThermEnv(**stream) for _ in range(n)]
    for i, env in enumerate(singles):
        env.reset(seed=i)
        env.step(action[i])
    start = time.perf_counter()
    for _ in range(steps):
        for i, env in enumerate(singles):
            env.step(action[i])
    single = n * steps / (time.perf_counter() - start)
    return batched, single

out = {"s2_us_per_inner_step": s2_us()}
out["batch_env_steps_per_s_per_core"], out["single_env_steps_per_s_per_core"] = per_core()
out["batch_over_single"] = out["batch_env_steps_per_s_per_core"] / out["single_env_steps_per_s_per_core"]
if hasattr(L, "standard_normals"):  # an engine with the lanes stream
    lanes = {"noise_stream": "lanes"}
    out["lanes_s2_us_per_inner_step"] = s2_us(**lanes)
    out["lanes_batch_env_steps_per_s_per_core"], out["lanes_single_env_steps_per_s_per_core"] = per_core(**lanes)
    out["lanes_batch_over_single"] = (out["lanes_batch_env_steps_per_s_per_core"]
                                      / out["lanes_single_env_steps_per_s_per_core"])
print(json.dumps(out))
"""

#: The figures whose best is the largest.
LARGER_IS_BETTER = frozenset(f"{prefix}{name}" for prefix in ("", "lanes_") for name in (
    "batch_env_steps_per_s_per_core", "single_env_steps_per_s_per_core", "batch_over_single"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-python", help="the interpreter of the baseline (optional)")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    pythons = {"this": sys.executable, **({"baseline": args.baseline_python} if args.baseline_python else {})}
    rounds(MEASURE, pythons, args.rounds, LARGER_IS_BETTER)


if __name__ == "__main__":
    main()
