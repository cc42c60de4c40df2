"""``python -m lylatherm_env``: Table 1 row S1 from the published code, and the paper preset's
S1..S4 over a few seeds, printed as tables (the full ``reproduce`` command is planned).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from tqdm import tqdm

import lylatherm_env as L

TABLE_1 = {
    "S1": (0.0734, 7.2575, 5.7432),
    "S2": (0.0586, 5.7656, 5.0960),
    "S3": (0.0587, 5.7743, 5.0937),
    "S4": (0.0582, 5.7412, 5.3619),
}


def main(argv: list[str] | None = None) -> int:
    """Runs the reproduction and prints its tables."""
    parser = argparse.ArgumentParser(prog="python -m lylatherm_env", description=__doc__)
    parser.add_argument("--seeds", type=int, default=4, help="paper-preset seeds (default 4)")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error(f"--seeds = {args.seeds} is out of range: allowed [1, inf)")

    s1 = L.simulate("published-code", "S1", initial_weights=L.published_initial_weights())
    got = (s1.final_e, s1.final_f, s1.off_rms)
    print("Table 1 row S1, published-code preset, shipped initial weights")
    print("| | e | f - Phi | off-trajectory |\n|---|---|---|---|")
    print("| paper  | " + " | ".join(f"{v:.4f}" for v in TABLE_1["S1"]) + " |")
    print("| engine | " + " | ".join(f"{v:.4f}" for v in got) + " |")
    match = tuple(round(v, 4) for v in got) == TABLE_1["S1"]
    print("matches to the printed digits" if match else "DOES NOT MATCH")

    cases = ("S1", "S2", "S3", "S4")
    runs = [{"preset": "paper", "case": c, "seed": s} for s in range(args.seeds) for c in cases]
    results = []
    for start in tqdm(range(0, len(runs), 4), desc="paper preset runs", unit="seed"):
        results.extend(L.simulate_many(runs[start:start + 4]))
    print(f"\nPaper preset (dt = 1e-4, t_f = 30 s), mean over {args.seeds} seeds (diverged runs excluded)")
    print("| case | rms_e | rms_f | off_rms | diverged |\n|---|---|---|---|---|")
    for c in cases:
        rs = [r for spec, r in zip(runs, results) if spec["case"] == c]
        ok = [r for r in rs if not r.diverged]
        mean = [np.mean([getattr(r, k) for r in ok]) if ok else float("nan")
                for k in ("rms_e", "rms_f", "off_rms")]
        print(f"| {c} | {mean[0]:.4f} | {mean[1]:.4f} | {mean[2]:.4f} | {len(rs) - len(ok)}/{len(rs)} |")
    return 0 if match else 1


if __name__ == "__main__":
    sys.exit(main())
