"""Interleaved A/B timing of the Python-facing speed: this interpreter's lylatherm_env against
another interpreter's (for example a venv holding the previous commit), alternating runs so that
both see the same spells of a noisy machine.

    python3 scripts/benchmarks/bench_ab.py --baseline-python /tmp/venv_old/bin/python [--rounds 5]

Each round runs, in each interpreter, ``env.step`` with one inner step (kT = 0; the fastest of
seven timings of 10,000 steps) and a whole ``simulate("paper", "S1")`` / ``"S2"`` run; the
script prints the fastest figure of each side over the rounds. Only the public API is used, so
any version of the package can be the baseline.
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
env = L.LyLAThermEnv(control_interval=1e-4, t_f=300.0)
env.reset(seed=1)
action = np.array([-1.0], np.float32)
for _ in range(3000):
    env.step(action)
step = 1e9
for _ in range(7):
    start = time.perf_counter()
    for _ in range(10000):
        env.step(action)
    step = min(step, (time.perf_counter() - start) / 10000)
runs = {}
for case in ("S1", "S2"):
    start = time.perf_counter()
    L.simulate("paper", case, seed=1)
    runs[case] = time.perf_counter() - start
print(json.dumps({"env_step_us": step * 1e6, "simulate_S1_s": runs["S1"], "simulate_S2_s": runs["S2"]}))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-python", required=True, help="the interpreter of the baseline")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    rounds(MEASURE, {"this": sys.executable, "baseline": args.baseline_python}, args.rounds)


if __name__ == "__main__":
    main()
