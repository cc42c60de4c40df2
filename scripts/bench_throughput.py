"""Issue 19's two figures from one interleaved run: S2's time per inner step through
``simulate``, and the batch's env steps per second per core at N = 8 against N independent
single runs on the same core.

    python3 scripts/bench_throughput.py [--baseline-python /tmp/venv_old/bin/python] [--rounds 5]

Each round measures, in this interpreter and (when given) the baseline's, alternating so that
both see the same spells of a noisy machine:

- ``simulate("paper", "S2", t_f=3)``: microseconds per inner step (30,000 steps, one thread);
- one core's env steps per second: ``LyLAThermVectorEnv(8, threads=1)`` stepping 8 sub-envs,
  against 8 ``LyLAThermEnv`` stepped one after the other (S2 law, kT = 0.05, 0.1 s intervals
  of 1,000 inner steps), and their ratio (the target is 1.5 or more).

The fastest figure of each side over the rounds is printed. Only the public API is used, so
any version of the package can be the baseline.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

MEASURE = r"""
import json, time
import numpy as np
import lylatherm_env as L
start = time.perf_counter()
L.simulate("paper", "S2", seed=1, t_f=3.0)
s2 = (time.perf_counter() - start) / 30000 * 1e6
n, steps = 8, 10
action = np.full((n, 1), -0.95, np.float32)  # kT = 0.025 k_t_max: noise in every inner step
batch = L.LyLAThermVectorEnv(n, threads=1)
batch.reset(seed=0)
batch.step(action)
start = time.perf_counter()
for _ in range(steps):
    batch.step(action)
batched = n * steps / (time.perf_counter() - start)
singles = [L.LyLAThermEnv() for _ in range(n)]
for i, env in enumerate(singles):
    env.reset(seed=i)
    env.step(action[i])
start = time.perf_counter()
for _ in range(steps):
    for i, env in enumerate(singles):
        env.step(action[i])
single = n * steps / (time.perf_counter() - start)
print(json.dumps({"s2_us_per_inner_step": s2, "batch_env_steps_per_s_per_core": batched,
                  "single_env_steps_per_s_per_core": single, "batch_over_single": batched / single}))
"""

#: For each figure, whether larger is better (the fastest of the rounds is then the largest).
LARGER_IS_BETTER = {"s2_us_per_inner_step": False, "batch_env_steps_per_s_per_core": True,
                    "single_env_steps_per_s_per_core": True, "batch_over_single": True}


def measure(python: str) -> dict[str, float]:
    out = subprocess.run([python, "-c", MEASURE], capture_output=True, text=True, check=True, cwd="/")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-python", help="the interpreter of the baseline (optional)")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    pythons = {"this": sys.executable, **({"baseline": args.baseline_python} if args.baseline_python else {})}
    sides: dict[str, list[dict[str, float]]] = {side: [] for side in pythons}
    for round_ in range(args.rounds):
        for side, python in pythons.items():
            sides[side].append(measure(python))
        print(f"round {round_ + 1}/{args.rounds}: " + "; ".join(
            f"{side} " + ", ".join(f"{k} {v:.3f}" for k, v in results[-1].items())
            for side, results in sides.items()), flush=True)
    for side, results in sides.items():
        best = {k: (max if LARGER_IS_BETTER[k] else min)(r[k] for r in results) for k in results[0]}
        print(f"best, {side}: " + ", ".join(f"{k} {v:.3f}" for k, v in best.items()))


if __name__ == "__main__":
    main()
