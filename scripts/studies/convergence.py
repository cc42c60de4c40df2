"""Strong convergence of the Euler-Maruyama loop: the error of x and theta at time T against a
fine-step reference on the same Brownian path, for a ladder of steps, and the order it implies.

    python3 scripts/studies/convergence.py            # T = 1 s, dt = 1e-3 .. 1.25e-5, 4 paths (a few minutes)
    python3 scripts/studies/convergence.py --short    # T = 0.05 s, 4 steps, 2 paths: the CI mode (seconds)

For each path a fine Wiener path is drawn once (NumPy, its own seed) at the reference step; the
increments of a coarser step are the sums of the fine increments it spans, so every step size
integrates the same Brownian path. The strong error at T is the mean over paths of
``|x_dt(T) - x_ref(T)|`` and ``|theta_dt(T) - theta_ref(T)|``; the order is the slope of
``log error`` against ``log dt`` (least squares). Every run is the paper preset with the same
initial weights (Kaiming, seed 0). S1 has no noise, so its order is the deterministic Euler order.
Writes ``convergence.md`` and ``convergence.png`` into ``--out``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import lylatherm_env as L
from lylatherm_env.outputs import atomic_directory, check_destination

FULL_STEPS = (1e-3, 5e-4, 2.5e-4, 1e-4, 5e-5, 2.5e-5, 1.25e-5)
SHORT_STEPS = (1e-3, 5e-4, 2.5e-4, 1e-4)


def at_time(case: str, dt: float, horizon: float, weights: np.ndarray, increments: np.ndarray) -> tuple:
    """``(x(T), theta(T))`` of one run, ``increments`` holding one row more than the run to T
    needs: theta from the run to T, x from the recording of the run one step longer (its row at
    step T / dt is the state after the run to T)."""
    steps = increments.shape[0] - 1
    to_t = L.simulate("paper", case, dt=dt, t_f=horizon, initial_weights=weights, increments=increments[:-1])
    longer = L.simulate("paper", case, dt=dt, t_f=horizon + dt, initial_weights=weights, increments=increments,
                        record_stride=steps)
    if to_t.diverged or longer.diverged:
        return None, None
    x = longer.trajectories.x[1]
    return x, np.asarray(to_t.final_weights)


def study(cases: list[str], steps: tuple[float, ...], horizon: float, paths: int, refinement: int) -> dict:
    """The strong errors per case and step, and the fitted orders."""
    weights = np.asarray(L.simulate("paper", "S1", t_f=0.001, seed=0).initial_weights)
    p = weights.size
    fine_dt = min(steps) / refinement
    fine_steps = round(horizon / fine_dt)
    errors = {case: {dt: {"x": [], "theta": []} for dt in steps} for case in cases}
    for path in range(paths):
        rng = np.random.default_rng(1000 + path)
        fine = np.zeros((fine_steps + 1, p))  # the last row only lets the recording reach T
        fine[:-1] = rng.standard_normal((fine_steps, p))
        fine[:-1] *= np.sqrt(fine_dt)
        for case in cases:
            x_ref, theta_ref = at_time(case, fine_dt, horizon, weights, fine)
            for dt in steps:
                block = round(dt / fine_dt)
                coarse = np.zeros((fine_steps // block + 1, p))
                coarse[:-1] = fine[:-1].reshape(fine_steps // block, block, p).sum(axis=1)
                x, theta = at_time(case, dt, horizon, weights, coarse)
                if x is None or x_ref is None:
                    errors[case][dt]["x"].append(np.nan)
                    errors[case][dt]["theta"].append(np.nan)
                    continue
                errors[case][dt]["x"].append(float(np.linalg.norm(x - x_ref)))
                errors[case][dt]["theta"].append(float(np.linalg.norm(theta - theta_ref)))
            print(f"path {path + 1}/{paths} {case} done", flush=True)
    table = {}
    for case in cases:
        row = {}
        for quantity in ("x", "theta"):
            means = np.array([np.nanmean(errors[case][dt][quantity]) for dt in steps])
            ok = np.isfinite(means) & (means > 0)
            order = float(np.polyfit(np.log(np.array(steps)[ok]), np.log(means[ok]), 1)[0]) if ok.sum() >= 2 else np.nan
            row[quantity] = {"errors": dict(zip(steps, means.tolist())), "order": order}
        table[case] = row
    return {"horizon": horizon, "paths": paths, "reference_dt": fine_dt, "steps": list(steps), "cases": table}


def markdown(result: dict) -> str:
    """The table: error of x and theta per step, and the fitted order."""
    steps = result["steps"]
    lines = [f"Strong error at T = {result['horizon']:g} s against dt = {result['reference_dt']:.4g} on the same "
             f"Brownian path, mean over {result['paths']} paths (paper preset, Kaiming weights of seed 0).", "",
             "| case | quantity | " + " | ".join(f"dt = {dt:g}" for dt in steps) + " | order |",
             "|---|---|" + "---|" * len(steps) + "---|"]
    for case, row in result["cases"].items():
        for quantity, entry in row.items():
            values = " | ".join(f"{entry['errors'][dt]:.3g}" for dt in steps)
            lines.append(f"| {case} | {'x' if quantity == 'x' else 'theta'} | {values} | {entry['order']:.2f} |")
    return "\n".join(lines) + "\n"


def figure(result: dict, path: Path) -> Path:
    """log-log error against dt per case, for x and theta, with slope-1/2 and slope-1 guides."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4), dpi=110)
    axes = fig.subplots(1, 2)
    steps = np.array(result["steps"])
    for ax, quantity in zip(axes, ("x", "theta")):
        for case, row in result["cases"].items():
            entry = row[quantity]
            ax.loglog(steps, [entry["errors"][dt] for dt in result["steps"]], "o-",
                      label=f"{case} (order {entry['order']:.2f})")
        for slope, style in ((0.5, ":"), (1.0, "--")):
            ax.loglog(steps, (steps / steps[0]) ** slope * ax.get_ylim()[1] * 0.5, "k" + style, lw=0.8,
                      label=f"slope {slope:g}")
        ax.set_xlabel("dt (s)")
        ax.set_ylabel(f"mean |{quantity}(T) - {quantity}_ref(T)|")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.suptitle(f"Strong convergence at T = {result['horizon']:g} s", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--short", action="store_true", help="T = 0.05 s, 4 steps, 2 paths (the CI mode)")
    parser.add_argument("--paths", type=int, default=None, help="Brownian paths (default 4, short 2)")
    parser.add_argument("--out", type=Path, default=Path("lylatherm-convergence"),
                        help="the output folder (default lylatherm-convergence)")
    args = parser.parse_args(argv)
    check_destination(args.out)
    horizon, steps = (0.05, SHORT_STEPS) if args.short else (1.0, FULL_STEPS)
    paths = args.paths or (2 if args.short else 4)
    result = study(list(L.CASES), steps, horizon, paths, refinement=4)
    table = markdown(result)
    with atomic_directory(args.out) as work:
        (work / "convergence.md").write_text(table)
        figure(result, work / "convergence.png")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
