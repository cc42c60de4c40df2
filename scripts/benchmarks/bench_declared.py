"""The inner step of plants declared as expressions (issue 47) against the compiled plants, in one run.

    python3 scripts/benchmarks/bench_declared.py [--rounds 10] [--t-f 2.0] [--clock cpu] [--figure PNG] [--short]

Each round runs, for S1 and S2 and every dimension, the compiled plant and the same plant
declared as expressions (``lylatherm_env.Plant``, the declarations of ``tests/test_own_plant.py``
and ``plant::expression::examples``) one right after the other, in alternating order, so that a
slow spell of the machine touches both alike. The dimensions: n = 1 (a scalar plant) and n = 2
(a damped pendulum), declared only; Lorenz (n = 3), the paper plant (n = 5) and the Van der Pol
rings (n = 4, 6, 10), each beside its compiled twin. Each figure is the median over the rounds
(ns per inner step through ``simulate``, seed 1), and each ratio the median of the rounds'
ratios declared / compiled. The clock is the process's CPU time (``--clock wall`` for the wall
time): a single run steps on one thread, and on a shared machine the CPU time leaves out the
spells spent waiting for a core. ``--figure`` draws the cost against the dimension; ``--short`` runs
one round of 0.05 s (for the test of the script).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import lylatherm_env as L

WIDE = 1e6


def paper() -> L.Plant:
    """The paper's plant, declared in the compiled plant's order of operations."""
    names = ("a1", "b1", "a2", "b2", "a3", "b3", "c3", "a4", "b4", "a5", "b5")
    defaults = (5.0, 50.0, 2.0, 20.0, 10.0, 25.0, 0.1, 2.0, 15.0, 5.0, 20.0)
    return L.Plant(
        "paper, declared",
        [f"x{i}" for i in range(1, 6)],
        [
            "a1 * tanh(b1 * x1) * x5 * x5 + cos(x4)",
            "cos(b2 * x3) + a2 * sin(x1 * x2) * sin(x4 * x5)",
            "a3 * exp(-b3 * x4 * x4) * x3 - c3 * x3 * x3 * x3",
            "a4 * sin(b4 * (x1 * x5 - x2 * x3))",
            "-x1 * x5 + a5 * tanh(b5 * (x2 - x4))",
        ],
        ["sin(2*t)", "-cos(t)", "sin(3*t) + cos(-2*t)", "sin(t) - cos(-0.5*t)", "sin(-t)"],
        [0.0, -1.0, 3.0, -3.0, 3.0],
        {name: (value, 0.0 if name == "b3" else -WIDE, WIDE) for name, value in zip(names, defaults)},
    )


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
        reference += [
            f"A * (sin(w * t) * ({c!r}) + cos(w * t) * ({s!r}))",
            f"A * w * (cos(w * t) * ({c!r}) - sin(w * t) * ({s!r}))",
        ]
        x0 += [2.0 * s + 0.1, 2.0 * c + 0.1]
    return L.Plant(
        f"vdp-ring-{n}, declared",
        states,
        drift,
        reference,
        x0,
        {"mu": (1.0, -WIDE, WIDE), "kappa": (1.0, -WIDE, WIDE), "A": (2.0, 0.0, WIDE), "w": (1.0, -WIDE, WIDE)},
    )


def scalar() -> L.Plant:
    """A scalar plant of none of the registered kinds (n = 1)."""
    return L.Plant(
        "scalar, declared",
        ["x"],
        ["-a * x + sin(x)"],
        ["r * sin(w * t)"],
        [0.5],
        {"a": (1.0, 0.0, 10.0), "r": (1.0, 0.0, 10.0), "w": (1.0, 0.0, 10.0)},
    )


def pendulum() -> L.Plant:
    """A damped pendulum (n = 2), none of the registered plants."""
    return L.Plant(
        "pendulum, declared",
        ["theta", "omega"],
        ["omega", "-(g / l) * sin(theta) - c * omega"],
        ["A * sin(w * t)", "A * w * cos(w * t)"],
        [0.2, 0.0],
        {
            "g": (9.81, 0.0, 100.0),
            "l": (1.0, 0.01, 100.0),
            "c": (0.5, 0.0, 10.0),
            "A": (1.0, 0.0, 3.0),
            "w": (1.0, 0.0, 10.0),
        },
    )


def lorenz() -> L.Plant:
    """The Lorenz system and its periodic orbit (its sigma named prandtl), declared."""
    return L.Plant(
        "lorenz, declared",
        ["x1", "x2", "x3"],
        ["prandtl * (x2 - x1)", "x1 * (rho - x3) - x2", "x1 * x2 - beta * x3"],
        ["r * sin(w * t)", "r * cos(w * t)", "h + 0.5 * r * sin(2 * w * t)"],
        [0.5, 5.5, 25.5],
        {
            "prandtl": (10.0, -WIDE, WIDE),
            "rho": (28.0, -WIDE, WIDE),
            "beta": (8.0 / 3.0, -WIDE, WIDE),
            "r": (5.0, 0.0, WIDE),
            "w": (1.0, -WIDE, WIDE),
            "h": (25.0, -WIDE, WIDE),
        },
    )


def nanoseconds_per_step(plant: object, case: str, t_f: float, clock: str) -> float:
    """One whole run's time over its steps (seed 1): the process's CPU time, or the wall time."""
    now = time.process_time if clock == "cpu" else time.perf_counter
    start = now()
    result = L.simulate("paper", case, plant=plant, seed=1, t_f=t_f)
    return (now() - start) / result.config.steps * 1e9


def plants() -> dict[int, tuple[str | None, L.Plant]]:
    """Each dimension's compiled plant (None where there is none) and declared plant."""
    return {
        1: (None, scalar()),
        2: (None, pendulum()),
        3: ("lorenz", lorenz()),
        4: ("vdp-ring-4", ring(4)),
        5: ("paper", paper()),
        6: ("vdp-ring-6", ring(6)),
        10: ("vdp-ring-10", ring(10)),
    }


def draw(path: str, cost: dict[tuple[int, str, str], list[float]]) -> None:
    """ns per inner step against n, S1 and S2, declared and compiled."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=False)
    for axis, case in zip(axes, ("S1", "S2")):
        for side, marker, colour in (("compiled", "s", "tab:blue"), ("declared", "o", "tab:orange")):
            points = sorted((n, statistics.median(v)) for (n, c, s), v in cost.items() if c == case and s == side)
            axis.plot(
                [n for n, _ in points],
                [y for _, y in points],
                marker=marker,
                color=colour,
                linestyle="-" if side == "declared" else "none",
                label=f"{side} plant",
            )
        axis.set_title(f"{case}: median over the rounds")
        axis.set_xlabel("dimension n")
        axis.set_xticks([1, 2, 3, 4, 5, 6, 10])
        axis.set_ylim(bottom=0)
        axis.grid(alpha=0.3)
    axes[0].set_ylabel("ns per inner step")
    axes[0].legend(loc="lower right")
    figure.suptitle("Plants declared as expressions against compiled plants (bench_declared.py)", fontsize=10)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    print(f"wrote {path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=10)
    parser.add_argument("--t-f", type=float, default=2.0, help="seconds simulated per run")
    parser.add_argument(
        "--clock",
        choices=("cpu", "wall"),
        default="cpu",
        help="the process's CPU time (default: on a loaded machine, not the time spent waiting "
        "for a core) or the wall time",
    )
    parser.add_argument("--figure", help="where to draw the cost against the dimension (a PNG)")
    parser.add_argument("--short", action="store_true", help="one round of 0.05 s")
    args = parser.parse_args()
    rounds, t_f = (1, 0.05) if args.short else (args.rounds, args.t_f)
    table = plants()
    cost: dict[tuple[int, str, str], list[float]] = {}
    ratios: dict[tuple[int, str], list[float]] = {}
    for round_ in range(rounds):
        for n, (compiled, declared) in table.items():
            for case in ("S1", "S2"):
                sides = [("declared", declared)] + ([("compiled", compiled)] if compiled else [])
                if round_ % 2:
                    sides.reverse()
                figures = {side: nanoseconds_per_step(plant, case, t_f, args.clock) for side, plant in sides}
                for side, value in figures.items():
                    cost.setdefault((n, case, side), []).append(value)
                if compiled:
                    ratios.setdefault((n, case), []).append(figures["declared"] / figures["compiled"])
        print(f"round {round_ + 1}/{rounds} done", flush=True)
    print("\n| n | plant | case | compiled ns/step | declared ns/step | ratio (median of rounds) | ratio range |")
    print("|---|---|---|---|---|---|---|")
    for n, (compiled, _) in table.items():
        for case in ("S1", "S2"):
            b = statistics.median(cost[n, case, "declared"])
            if not compiled:
                print(f"| {n} | declared only | {case} | | {b:.0f} | | |")
                continue
            a, r = statistics.median(cost[n, case, "compiled"]), ratios[n, case]
            print(
                f"| {n} | {compiled} | {case} | {a:.0f} | {b:.0f} | {statistics.median(r):.3f} | "
                f"{min(r):.2f}-{max(r):.2f} |"
            )
    if args.figure:
        draw(args.figure, cost)


if __name__ == "__main__":
    main()
