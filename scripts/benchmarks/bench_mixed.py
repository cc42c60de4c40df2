"""A mixed batch against a uniform one (issue 48): env steps per second of
``LyLAThermVectorEnv(8)`` whose 8 slots hold 8 different parameter sets of the paper's plant
(``slot_configs``), against the same batch with one configuration in every slot.

    python3 scripts/benchmarks/bench_mixed.py [--rounds 6] [--steps 20] [--threads 2] [--gains]

Every round is a fresh interpreter that times, in turn, ``--blocks`` blocks of ``--steps`` batch
steps of each batch (uniform, mixed, uniform, mixed, ...), so both see the same spells of a noisy
machine (each round run by :func:`benchmarks.interleaved.measure`). Each env step is one default
control interval (0.1 s, 1,000 inner steps) at action -0.9 (``kT = 0.05 k_t_max`` of each slot's
own range, the S2 law: noise in every inner step). The mixed slots differ in every coefficient of
the paper's plant (``paper_a1`` .. ``paper_b5`` scaled by 0.8 .. 1.2), so each slot has its own
task and certifier (the admissible ``kT`` of the paper's plant does not depend on these
coefficients, so the ``kT`` ranges coincide); ``--gains`` also scales the adaptation gain
``gamma`` by 0.8 .. 1.2, which moves the admissible ``kT``, so that every slot has its own top of
the ``kT`` range. Printed: each round's figures, each side's fastest over the rounds, the
mixed batch's share of the uniform batch's rate (the target is 0.9 or more) and that share's
median and range over the rounds.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # scripts/, where benchmarks is a package
from benchmarks.interleaved import measure  # noqa: E402

#: The paper plant's coefficients, which the mixed slots scale.
COEFFICIENTS = ("paper_a1", "paper_b1", "paper_a2", "paper_b2", "paper_a3", "paper_b3", "paper_c3",
                "paper_a4", "paper_b4", "paper_a5", "paper_b5")

MEASURE = r"""
import json, time
import numpy as np
import lylatherm_env as L

n, steps, blocks, threads, gains = 8, {steps}, {blocks}, {threads}, {gains}
coefficients = {coefficients!r}
base = L.LyLAThermEnv().config
configs = [{{name: base[name] * (0.8 + 0.4 * ((i * 5 + j * 3) % 8) / 7) for j, name in enumerate(coefficients)}}
           for i in range(n)]
if gains:
    for i, config in enumerate(configs):
        config["gamma"] = base["gamma"] * (0.8 + 0.4 * i / 7)
assert len({{repr(sorted(c.items())) for c in configs}}) == n
action = np.full((n, 1), -0.9, np.float32)
envs = {{"uniform": L.LyLAThermVectorEnv(n, threads=threads),
        "mixed": L.LyLAThermVectorEnv(n, threads=threads, slot_configs=configs)}}
assert len({{id(envs["mixed"].task_of(i)) for i in range(n)}}) == n  # each slot its own task and certifier
assert len({{envs["mixed"].task_of(i).k_t_max for i in range(n)}}) == (n if gains else 1)
best = {{}}
for env in envs.values():
    env.reset(seed=0)
    env.step(action)
for _ in range(blocks):
    for side, env in envs.items():
        start = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(action)
            assert not terminated.any()
        best[side] = max(best.get(side, 0.0), n * steps / (time.perf_counter() - start))
print(json.dumps(best))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=6, help="interpreters, one after another")
    parser.add_argument("--blocks", type=int, default=3, help="timed blocks of each side per round")
    parser.add_argument("--steps", type=int, default=20, help="batch steps per timed block")
    parser.add_argument("--threads", type=int, default=2, help="the batches' worker threads")
    parser.add_argument("--gains", action="store_true",
                        help="also scale gamma per slot: every slot its own top of the kT range")
    args = parser.parse_args()
    code = MEASURE.format(steps=args.steps, blocks=args.blocks, threads=args.threads, gains=args.gains,
                          coefficients=COEFFICIENTS)
    tops = "8 tops of the kT range" if args.gains else "one top of the kT range"
    print(f"N = 8, {args.threads} threads, {tops}; env steps per second (higher is better)", flush=True)
    results = []
    for round_ in range(args.rounds):
        results.append(measure(sys.executable, code))
        r = results[-1]
        print(f"round {round_ + 1}/{args.rounds}: uniform {r['uniform']:.1f}, mixed {r['mixed']:.1f}, "
              f"mixed / uniform {r['mixed'] / r['uniform']:.3f}", flush=True)
    best = {side: max(r[side] for r in results) for side in ("uniform", "mixed")}
    ratios = sorted(r["mixed"] / r["uniform"] for r in results)
    print(f"mixed / uniform: {best['mixed'] / best['uniform']:.3f} of the fastest "
          f"(mixed {best['mixed']:.0f}, uniform {best['uniform']:.0f} env steps/s); "
          f"round by round median {float(np.median(ratios)):.3f}, range {ratios[0]:.3f}-{ratios[-1]:.3f}")

if __name__ == "__main__":
    main()
