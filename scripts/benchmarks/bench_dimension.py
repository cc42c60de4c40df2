"""The engine's cost per inner step against the plant's dimension ``n``: the Van der Pol ring
(``plant="vdp-ring-<n>"``, every registered size), S1 and S2, through ``simulate``.

    python3 scripts/benchmarks/bench_dimension.py [--rounds 3] [--t-f 2.0]

The sizes are interleaved within each round (so that a slow spell of the machine touches every
size alike), and each figure is the fastest of the rounds. The network has ``p = 21 n + 890``
parameters (its input and output layers grow with ``n``, its nine hidden layers do not), so the
script fits ``cost = a + b n`` by least squares and prints the fit with the log-log slope
between the smallest and the largest ring.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import lylatherm_env as L

SIZES = (4, 6, 10, 20, 50)


def microseconds_per_step(n: int, case: str, t_f: float) -> float:
    """One whole run's wall time over its steps (seed 1)."""
    start = time.perf_counter()
    result = L.simulate("paper", case, plant=f"vdp-ring-{n}", seed=1, t_f=t_f)
    elapsed = time.perf_counter() - start
    return elapsed / result.config.steps * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--t-f", type=float, default=2.0, help="seconds simulated per run")
    args = parser.parse_args()
    best = {(n, case): np.inf for n in SIZES for case in ("S1", "S2")}
    for round_ in range(args.rounds):
        for n in SIZES:
            for case in ("S1", "S2"):
                best[n, case] = min(best[n, case], microseconds_per_step(n, case, args.t_f))
        print(f"round {round_ + 1}/{args.rounds} done", flush=True)
    print("\n| n | p | S1 us/step | S2 us/step |\n|---|---|---|---|")
    for n in SIZES:
        p = L.resolve_config("paper", plant=f"vdp-ring-{n}").parameter_count
        print(f"| {n} | {p} | {best[n, 'S1']:.2f} | {best[n, 'S2']:.2f} |")
    ns = np.array(SIZES, float)
    for case in ("S1", "S2"):
        cost = np.array([best[n, case] for n in SIZES])
        b, a = np.polyfit(ns, cost, 1)
        slope = np.log(cost[-1] / cost[0]) / np.log(ns[-1] / ns[0])
        print(f"{case}: cost = {a:.3f} + {b:.4f} n us per step; log-log slope {slope:.3f} "
              f"(n = {SIZES[0]} to {SIZES[-1]})")


if __name__ == "__main__":
    main()
