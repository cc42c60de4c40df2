"""Python-side speed: env.step overhead beyond the Rust inner steps, and simulate() of a whole
paper-preset run.

    python3 scripts/benchmarks/bench_python.py
"""

import time

import numpy as np

import lylatherm_env as L
from lylatherm_env import _core


def best(fn, repeat):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times), float(np.median(times))


def main():
    # env.step overhead: one inner step per env step isolates the Python part.
    # Action -1 is kT = 0: the same inner step as the Rust-only reference below.
    env = L.LyLAThermEnv(control_interval=1e-4, t_f=30.0)
    env.reset(seed=1)
    action = np.array([-1.0], np.float32)
    for _ in range(2000):
        env.step(action)
    n = 20000
    start = time.perf_counter()
    for _ in range(n):
        env.step(action)
    per_step = (time.perf_counter() - start) / n
    loop = _core.Simulation(L.resolve_config("paper"), 1)
    loop.advance(2000, 0.0, (9.0, 0.0, 0.0, 0.0))
    start = time.perf_counter()
    for _ in range(n):
        loop.advance(1, 0.0, (9.0, 0.0, 0.0, 0.0))
    per_advance = (time.perf_counter() - start) / n
    rust_only = loop.copy()
    start = time.perf_counter()
    rust_only.advance(n, 0.0, (9.0, 0.0, 0.0, 0.0))
    per_inner = (time.perf_counter() - start) / n
    print(f"env.step with 1 inner step: {per_step * 1e6:.2f} us; "
          f"Simulation.advance(1): {per_advance * 1e6:.2f} us; one inner step in Rust: {per_inner * 1e6:.2f} us")
    print(f"Python overhead of env.step beyond the inner step: {(per_step - per_inner) * 1e6:.2f} us")

    for case in ("S1", "S2"):
        fastest, median = best(lambda case=case: L.simulate("paper", case, seed=1), 3)
        print(f"simulate(paper, {case}), 300,000 steps: best {fastest:.3f} s, median {median:.3f} s")


if __name__ == "__main__":
    main()
