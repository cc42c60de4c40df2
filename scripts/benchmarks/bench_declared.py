"""The inner step of plants declared as expressions (issue 47) against the compiled plants, in one run.

    python3 scripts/benchmarks/bench_declared.py [--rounds 5] [--t-f 2.0] [--short]

Each round runs, for S1 and S2, the compiled plant and the same plant declared as expressions
(``lylatherm_env.Plant``, the declarations of ``tests/test_own_plant.py`` and
``plant::expression::examples``), one after the other, so that a slow spell of the machine
touches both alike; each figure is the fastest of the rounds (µs per inner step through
``simulate``, seed 1). The pairs: the paper plant (n = 5) and the Van der Pol rings at n = 4, 6
and 10, which give the cost against the dimension. ``--short`` runs one round of 0.05 s (for
the test of the script).
"""

from __future__ import annotations

import argparse
import math
import time

import lylatherm_env as L

WIDE = 1e6


def paper() -> L.Plant:
    """The paper's plant, declared in the compiled plant's order of operations."""
    names = ("a1", "b1", "a2", "b2", "a3", "b3", "c3", "a4", "b4", "a5", "b5")
    defaults = (5.0, 50.0, 2.0, 20.0, 10.0, 25.0, 0.1, 2.0, 15.0, 5.0, 20.0)
    return L.Plant(
        "paper, declared", [f"x{i}" for i in range(1, 6)],
        ["a1 * tanh(b1 * x1) * x5 * x5 + cos(x4)", "cos(b2 * x3) + a2 * sin(x1 * x2) * sin(x4 * x5)",
         "a3 * exp(-b3 * x4 * x4) * x3 - c3 * x3 * x3 * x3", "a4 * sin(b4 * (x1 * x5 - x2 * x3))",
         "-x1 * x5 + a5 * tanh(b5 * (x2 - x4))"],
        ["sin(2*t)", "-cos(t)", "sin(3*t) + cos(-2*t)", "sin(t) - cos(-0.5*t)", "sin(-t)"],
        [0.0, -1.0, 3.0, -3.0, 3.0],
        {name: (value, 0.0 if name == "b3" else -WIDE, WIDE) for name, value in zip(names, defaults)})


def ring(n: int) -> L.Plant:
    """The ring of ``n / 2`` Van der Pol oscillators and its travelling wave, declared."""
    m = n // 2
    states, drift, reference, x0 = [], [], [], []
    for i in range(m):
        states += [f"q{i + 1}", f"p{i + 1}"]
    for i in range(m):
        k, before, after = i + 1, (i + m - 1) % m + 1, (i + 1) % m + 1
        drift += [f"p{k}", f"mu * (1 - q{k} * q{k}) * p{k} - q{k} + kappa * (q{before} - 2 * q{k} + q{after})"]
        c, s = math.cos(2 * math.pi * i / m), math.sin(2 * math.pi * i / m)
        reference += [f"A * (sin(w * t) * ({c!r}) + cos(w * t) * ({s!r}))",
                      f"A * w * (cos(w * t) * ({c!r}) - sin(w * t) * ({s!r}))"]
        x0 += [2.0 * s + 0.1, 2.0 * c + 0.1]
    return L.Plant(f"vdp-ring-{n}, declared", states, drift, reference, x0,
                   {"mu": (1.0, -WIDE, WIDE), "kappa": (1.0, -WIDE, WIDE), "A": (2.0, 0.0, WIDE),
                    "w": (1.0, -WIDE, WIDE)})


def microseconds_per_step(plant: object, case: str, t_f: float) -> float:
    """One whole run's wall time over its steps (seed 1)."""
    start = time.perf_counter()
    result = L.simulate("paper", case, plant=plant, seed=1, t_f=t_f)
    return (time.perf_counter() - start) / result.config.steps * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--t-f", type=float, default=2.0, help="seconds simulated per run")
    parser.add_argument("--short", action="store_true", help="one round of 0.05 s")
    args = parser.parse_args()
    rounds, t_f = (1, 0.05) if args.short else (args.rounds, args.t_f)
    pairs = {"paper (n = 5)": ("paper", paper())}
    pairs.update({f"vdp-ring-{n}": (f"vdp-ring-{n}", ring(n)) for n in (4, 6, 10)})
    best: dict[tuple[str, str, str], float] = {}
    for round_ in range(rounds):
        for label, (compiled, declared) in pairs.items():
            for case in ("S1", "S2"):
                for side, plant in (("compiled", compiled), ("declared", declared)):
                    cost = microseconds_per_step(plant, case, t_f)
                    best[label, case, side] = min(best.get((label, case, side), math.inf), cost)
        print(f"round {round_ + 1}/{rounds} done", flush=True)
    print("\n| plant | case | compiled µs/step | declared µs/step | ratio |\n|---|---|---|---|---|")
    for label in pairs:
        for case in ("S1", "S2"):
            a, b = best[label, case, "compiled"], best[label, case, "declared"]
            print(f"| {label} | {case} | {a:.3f} | {b:.3f} | {b / a:.3f} |")


if __name__ == "__main__":
    main()
