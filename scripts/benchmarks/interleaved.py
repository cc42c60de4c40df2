"""Interleaved A/B rounds, shared by the benchmark scripts: run a measuring snippet in several
interpreters in turn, round after round, so that every side sees the same spells of a noisy
machine, and report each side's best figure.

The snippet prints one JSON object of figures on its last line; ``larger_is_better`` names the
figures whose best is the largest (for the others it is the smallest).
"""

from __future__ import annotations

import json
import subprocess


def measure(python: str, code: str) -> dict[str, float]:
    """The figures ``code`` prints when run by ``python`` (from ``/``, so the installed package
    is imported)."""
    out = subprocess.run([python, "-c", code], capture_output=True, text=True, check=True, cwd="/")
    return json.loads(out.stdout.strip().splitlines()[-1])


def rounds(code: str, pythons: dict[str, str], count: int,
           larger_is_better: frozenset[str] = frozenset()) -> dict[str, dict[str, float]]:
    """Runs ``count`` interleaved rounds, printing each, and returns each side's best figures."""
    sides: dict[str, list[dict[str, float]]] = {side: [] for side in pythons}
    for round_ in range(count):
        for side, python in pythons.items():
            sides[side].append(measure(python, code))
        print(f"round {round_ + 1}/{count}: " + "; ".join(
            f"{side} " + ", ".join(f"{k} {v:.3f}" for k, v in results[-1].items())
            for side, results in sides.items()), flush=True)
    best = {}
    for side, results in sides.items():
        best[side] = {k: (max if k in larger_is_better else min)(r[k] for r in results) for k in results[0]}
        print(f"best, {side}: " + ", ".join(f"{k} {v:.3f}" for k, v in best[side].items()))
    return best
