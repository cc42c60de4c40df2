"""``env.step`` with one inner step per step, the Python of a step against the engine's: the
fastest of 5 rounds of 20,000 steps, printed as ``<x> us/step`` (the figure
``scripts/benchmarks/paired_ab.sh`` compares). It uses only the API every version has, so it runs against
an older install too:

    scripts/benchmarks/paired_ab.sh 6 "PYTHONPATH=/tmp/old python3 scripts/benchmarks/bench_env_step.py" \\
                           "python3 scripts/benchmarks/bench_env_step.py"
"""

import time

import numpy as np

import lylatherm_env as L


def main() -> None:
    env = L.LyLAThermEnv(control_interval=1e-4, t_f=30.0)
    env.reset(seed=1)
    action = np.array([-1.0], np.float32)  # kT = 0
    for _ in range(2000):
        env.step(action)
    best = float("inf")
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(20000):
            env.step(action)
        best = min(best, (time.perf_counter() - start) / 20000)
    print(f"env.step with one inner step: {best * 1e6:.2f} us/step")


if __name__ == "__main__":
    main()
