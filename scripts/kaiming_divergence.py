"""How often a Kaiming draw makes the paper preset's S1 diverge in its initial transient.

    python3 scripts/kaiming_divergence.py [--seeds 1000]

Runs S1 for the first 10 ms (divergence, when it happens, comes within about 5 ms) under seeds
0..N-1 at dt = 1e-4 and dt = 1e-5 and prints the share that diverged, with a 95% Wilson
interval, and how many of the draws that diverge at 1e-4 survive at 1e-5.
"""

from __future__ import annotations

import argparse
import math

import lylatherm_env as L


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson score interval of a proportion k / n."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=1000)
    args = parser.parse_args()
    diverged = {}
    for dt in (1e-4, 1e-5):
        runs = [{"preset": "paper", "case": "S1", "seed": s, "t_f": 0.01, "dt": dt}
                for s in range(args.seeds)]
        results = L.simulate_many(runs)
        diverged[dt] = {s for s, r in enumerate(results) if r.diverged}
        k = len(diverged[dt])
        low, high = wilson(k, args.seeds)
        print(f"dt = {dt:g}: {k} of {args.seeds} Kaiming draws diverge in the first 10 ms "
              f"({100 * k / args.seeds:.1f}%, 95% interval {100 * low:.1f}-{100 * high:.1f}%)")
    survive = len(diverged[1e-4] - diverged[1e-5])
    print(f"{survive} of the {len(diverged[1e-4])} draws that diverge at dt = 1e-4 survive at dt = 1e-5")


if __name__ == "__main__":
    main()
