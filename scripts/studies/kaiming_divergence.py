"""How often a Kaiming draw makes the paper preset's S1 (or another case) diverge in its initial
transient, with the fixed step and with the adaptive step (``adaptive_substeps``).

    python3 scripts/studies/kaiming_divergence.py [--seeds 1000] [--case S1] [--depth 12]
    python3 scripts/studies/kaiming_divergence.py --short    # 200 draws (CI, seconds)

Runs the case for the first 10 ms (divergence, when it happens, comes within about 5 ms) under
seeds 0..N-1 at dt = 1e-4 and dt = 1e-5, each with the fixed step and with the adaptive step,
and prints the share that diverged (95% Wilson interval), how many runs and steps the adaptive
step split, and the wall time per step. A draw that still diverges with the adaptive step is
run again with a fixed step 1024 times finer: if it diverges there too, the divergence is the
system's, not the integrator's.
"""

from __future__ import annotations

import argparse
import math
import time

import lylatherm_env as L


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson score interval of a proportion k / n."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


#: ``--short``: the Kaiming draws of the CI mode.
SHORT_SEEDS = 200


def main(argv: list[str] | None = None) -> dict[tuple[float, int], set[int]]:
    """Parse the arguments, run the study, print it; returns the diverged seeds per
    ``(dt, adaptive_substeps)``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=1000, help="Kaiming draws (seeds 0..N-1)")
    parser.add_argument("--short", action="store_true", help=f"the CI mode: {SHORT_SEEDS} draws")
    parser.add_argument("--case", default="S1", choices=L.CASES, help="the paper's case (default S1)")
    parser.add_argument("--depth", type=int, default=12, help="adaptive_substeps of the adaptive runs")
    args = parser.parse_args(argv)
    if args.short:
        args.seeds = SHORT_SEEDS
    diverged: dict[tuple[float, int], set[int]] = {}
    for dt in (1e-4, 1e-5):
        for depth in (0, args.depth):
            runs = [{"preset": "paper", "case": args.case, "seed": s, "t_f": 0.01, "dt": dt,
                     "adaptive_substeps": depth} for s in range(args.seeds)]
            start = time.perf_counter()
            results = L.simulate_many(runs, threads=1)
            seconds = time.perf_counter() - start
            diverged[dt, depth] = {s for s, r in enumerate(results) if r.diverged}
            k = len(diverged[dt, depth])
            low, high = wilson(k, args.seeds)
            steps = sum(r.steps for r in results)
            split = sum(r.split_steps for r in results)
            substeps = sum(r.substeps for r in results)
            split_runs = sum(r.split_steps > 0 for r in results)
            print(f"dt = {dt:g}, adaptive_substeps = {depth}: {k} of {args.seeds} draws diverge "
                  f"({100 * k / args.seeds:.1f}%, 95% interval {100 * low:.1f}-{100 * high:.1f}%); "
                  f"{split_runs} runs split, {split} of {steps} steps ({100 * split / max(steps, 1):.2f}%) "
                  f"into {substeps} sub-steps; {1e6 * seconds / max(steps, 1):.2f} us per step (one thread)")
        survive = len(diverged[dt, 0] - diverged[dt, args.depth])
        print(f"  {survive} of the {len(diverged[dt, 0])} draws that diverge with the fixed step survive "
              f"with the adaptive step")
        left = sorted(diverged[dt, args.depth])
        if left:
            fine = L.simulate_many([{"preset": "paper", "case": args.case, "seed": s, "t_f": 0.01,
                                     "dt": dt / 1024} for s in left])
            real = [s for s, r in zip(left, fine) if r.diverged]
            print(f"  left with the adaptive step: {left}; {len(real)} of them also diverge at dt / 1024 "
                  f"(the system's own divergence): {real}")
    gone = len(diverged[1e-4, 0] - diverged[1e-5, 0])
    print(f"{gone} of the {len(diverged[1e-4, 0])} draws that diverge at dt = 1e-4 survive at dt = 1e-5 "
          f"with the fixed step")
    return diverged


if __name__ == "__main__":
    main()
