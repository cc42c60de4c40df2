"""A scripted rollout: the paper's four cases over 10 s, the tracking error and the temperature plotted.

    python examples/scripted_rollout.py            # 10 s runs, figure in scripted_rollout.png
    python examples/scripted_rollout.py --short    # 1 s runs (what CI runs)

``lylatherm_env.simulate`` runs a whole closed loop in Rust (the GIL released) and returns the
paper's metrics; ``record_stride`` keeps every k-th inner step's state for plotting.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import lylatherm_env as L  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="1 s runs instead of 10 s (for CI)")
    parser.add_argument("--seed", type=int, default=0, help="the run's seed (default 0)")
    parser.add_argument("--out", type=Path, default=Path("scripted_rollout.png"), help="the figure's path")
    args = parser.parse_args()

    t_f = 1.0 if args.short else 10.0
    fig, (ax_e, ax_t) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True, constrained_layout=True)
    # S1: no weight noise; S2..S4: the temperature laws mu = e c(x, theta). One colour per case
    # in both panels (each axes would otherwise start its own colour cycle).
    for colour, case in enumerate(L.CASES):
        result = L.simulate("paper", case, seed=args.seed, t_f=t_f, record_stride=100)
        traj = result.trajectories
        print(f"{case}: rms_e = {result.rms_e:.5f}, rms_f = {result.rms_f:.4f}, diverged = {result.diverged}")
        ax_e.semilogy(traj.t, np.linalg.norm(traj.e, axis=1), label=case, lw=1, color=f"C{colour}")
        if case != "S1":  # S1 has no noise: T = 0
            ax_t.semilogy(traj.t, traj.T, label=case, lw=1, color=f"C{colour}")
    ax_e.set_ylabel("tracking error |e|")
    ax_t.set_ylabel("temperature T (S1: none)")
    ax_t.set_xlabel("time t (s)")
    ax_e.legend(ncol=4)
    ax_e.set_title(f"LyLA-Therm, paper preset, seed {args.seed}")
    fig.savefig(args.out, dpi=120)
    print(f"figure: {args.out}")


if __name__ == "__main__":
    main()
