#!/usr/bin/env python3
"""What the network learns: RMS ``|f - Phi|`` per time window over long horizons, a ``kT`` grid
(issue 46, item 5).

The network's update is ``theta' = gamma (Phi'^T e - sigma theta) + noise`` (``docs/model.md``,
section 1.4): its learning signal is the gradient ``Phi'^T e``, proportional to the tracking
error. The temperature gain ``kT`` also scales the Ito compensation in the control law, a gain
on ``e``: the larger ``kT``, the smaller ``|e|``, and the smaller the learning signal. This study
measures what is left: for each ``kT`` of a grid, the paper preset under the S2 law (the paper's
S1 is S2 at ``kT = 0``, bit for bit) run for ``t_f`` seconds on the held-out seeds, with

- ``rms_f`` per window: ``sqrt(mean |f(x) - Phi(x, theta)|^2)`` over the recorded samples (every
  ``record_stride`` steps, 0.1 s at the default) inside the window;
- ``rms_e`` per window: the same for the tracking error ``|e|`` (the learning signal's factor);
- ``learned``: ``rms_f`` of the first window minus that of the last, per seed (positive: the
  approximation improved), with a 95% Student-t interval.

and a reference without learning: the same loop at ``kT = --frozen-k-t`` with ``gamma = 1e-12``,
so the network stays at its initial weights; ``over frozen`` is its last window's ``rms_f`` minus
the learning network's, paired by seed (positive: the network learned something the frozen one
lacks).

The windows are the fractions 0, 1/30, 1/10, 1/3, 2/3, 1 of ``t_f`` (0-10, 10-30, 30-100,
100-200, 200-300 s at 300 s). A diverged run is counted and left out of the intervals.

    nice python3 scripts/studies/learning_curve.py [--seeds 16] [--t-f 300] [--k-t 0 0.03 0.1 0.3 1 2.2]
        [--frozen-k-t 0] [--reference-only] [--threads 1] [--cells results/learning_curve_cells]
        [--out docs/data/learning_curve] [--short]

Each run is cached in ``--cells`` (one JSON file per ``kT`` and seed, written atomically), so an
interrupted study resumes where it stopped; ``OUT/learning_curve.json``, ``.md`` and ``.png`` are
written together at the end (atomically). Seeds: the held-out seeds from 10000.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

import lylatherm_env as L
from lylatherm_env.outputs import atomic_directory, check_destination, write_json, write_json_atomically
from lylatherm_env.settings import FIRST_HELD_OUT_SEED
from lylatherm_env.statistics import format_summary, summarize

#: The windows' edges as fractions of ``t_f``.
WINDOW_FRACTIONS = (0.0, 1 / 30, 0.1, 1 / 3, 2 / 3, 1.0)
K_T_GRID = (0.0, 0.03, 0.1, 0.3, 1.0, 2.2)
RECORD_STRIDE = 1000
#: The reference without learning: the same loop with ``gamma`` this small, so the network stays
#: at its initial weights (``gamma`` must be positive; the weights move by about 1e-11).
FROZEN_GAMMA = 1e-12


def windows(t_f: float) -> list[tuple[float, float]]:
    edges = [round(f * t_f, 9) for f in WINDOW_FRACTIONS]
    return list(zip(edges[:-1], edges[1:]))


def window_rms(t: np.ndarray, values: np.ndarray, spans: list[tuple[float, float]]) -> list[float]:
    """RMS of ``values`` over the samples with ``low <= t < high`` (the last window closed)."""
    out = []
    for i, (low, high) in enumerate(spans):
        keep = (t >= low) & ((t < high) if i < len(spans) - 1 else (t <= high))
        out.append(float(np.sqrt(np.mean(values[keep] ** 2))) if keep.any() else float("nan"))
    return out


def measure(result: Any, spans: list[tuple[float, float]]) -> dict[str, Any]:
    """One run's per-window RMS of ``|f - Phi|`` and ``|e|``."""
    tr = result.trajectories
    t = np.asarray(tr.t)
    f_error = np.asarray(tr.f_error)
    e = np.linalg.norm(np.asarray(tr.e), axis=1)
    diverged = result.divergence is not None
    return {"diverged": diverged,
            "rms_f": [float("nan")] * len(spans) if diverged else window_rms(t, f_error, spans),
            "rms_e": [float("nan")] * len(spans) if diverged else window_rms(t, e, spans),
            "max_theta_norm": float(result.max_theta_norm),
            "final_theta_norm": float(np.asarray(tr.theta_norm)[-1]) if t.size else float("nan")}


def cell_path(cells: Path, case: str, k_t: float, seed: int, frozen: bool = False) -> Path:
    return cells / f"{case}_kT{k_t:g}{'_frozen' if frozen else ''}_seed{seed}.json"


def run_cells(case: str, arms: list[tuple[float, bool]], seeds: list[int], t_f: float, threads: int,
              cells: Path, stride: int = RECORD_STRIDE) -> None:
    """Every run (kT, frozen or not, seed) not yet in ``cells``, ``threads`` at a time, each cached
    on its own; seed by seed across the grid, so a partial study has every kT at about the same
    seed count."""
    spans = windows(t_f)
    cells.mkdir(parents=True, exist_ok=True)
    todo = []
    for seed in seeds:
        for k_t, frozen in arms:
            path = cell_path(cells, case, k_t, seed, frozen)
            if path.exists():
                cached = json.loads(path.read_text())
                if (cached.get("t_f"), cached.get("record_stride"), cached.get("windows")) == (
                        t_f, stride, [list(s) for s in spans]):
                    continue
            todo.append((k_t, frozen, seed))
    for start in range(0, len(todo), threads):
        chunk = todo[start:start + threads]
        results = L.simulate_many([{"preset": "paper", "case": case, "seed": s, "t_f": t_f, "k_t": k_t,
                                    "record_stride": stride, **({"gamma": FROZEN_GAMMA} if frozen else {})}
                                   for k_t, frozen, s in chunk], threads=threads)
        for (k_t, frozen, seed), result in zip(chunk, results):
            cell = {"case": case, "k_t": k_t, "frozen": frozen, "seed": seed, "t_f": t_f, "record_stride": stride,
                    "windows": [list(s) for s in spans], **measure(result, spans)}
            write_json_atomically(cell_path(cells, case, k_t, seed, frozen), cell)
        print(f"{case}: {start + len(chunk)}/{len(todo)} runs", file=sys.stderr, flush=True)


def collect(case: str, arms: list[tuple[float, bool]], seeds: list[int], t_f: float, cells: Path,
            stride: int = RECORD_STRIDE) -> dict[str, Any]:
    """The report from the cached runs: per kT and window, mean and 95% interval over the seeds;
    and, against the frozen network on the same seeds, what the learning network gained in the
    last window (frozen minus learning, paired)."""
    spans = windows(t_f)

    def per_seed(runs: list[dict[str, Any]], key: str) -> np.ndarray:
        return np.array([[np.nan] * len(spans) if r["diverged"] else
                         [np.nan if v is None else v for v in r[key]] for r in runs]).reshape(-1, len(spans))

    loaded = {arm: [json.loads(cell_path(cells, case, arm[0], s, arm[1]).read_text()) for s in seeds]
              for arm in arms}
    frozen = next((per_seed(runs, "rms_f") for (_, is_frozen), runs in loaded.items() if is_frozen), None)
    rows = []
    for (k_t, is_frozen), runs in loaded.items():
        rms_f, rms_e = per_seed(runs, "rms_f"), per_seed(runs, "rms_e")
        row = {"k_t": k_t, "frozen": is_frozen, "seeds": len(seeds), "diverged": sum(r["diverged"] for r in runs),
               "rms_f": [summarize(rms_f[:, i]).as_dict() for i in range(len(spans))],
               "rms_e": [summarize(rms_e[:, i]).as_dict() for i in range(len(spans))],
               "learned": summarize(rms_f[:, 0] - rms_f[:, -1]).as_dict(),
               "learned_relative": summarize((rms_f[:, 0] - rms_f[:, -1]) / rms_f[:, 0]).as_dict(),
               "final_theta_norm": summarize([r["final_theta_norm"] for r in runs if not r["diverged"]]).as_dict()}
        if frozen is not None and not is_frozen:
            row["gain_over_frozen"] = summarize(frozen[:, -1] - rms_f[:, -1]).as_dict()
        rows.append(row)
    return {"case": case, "t_f": t_f, "record_stride": stride, "windows": spans, "seeds": seeds,
            "frozen_gamma": FROZEN_GAMMA, "k_t_max": L.certify("paper", case=case).k_t_max, "rows": rows}


def label(row: dict[str, Any]) -> str:
    return f"{row['k_t']:g}" + (" (frozen network)" if row.get("frozen") else "")


def markdown(report: dict[str, Any]) -> str:
    spans = report["windows"]
    head = " | ".join(f"{a:g}-{b:g} s" for a, b in spans)
    lines = [f"The paper preset, {report['case']} law, t_f = {report['t_f']:g} s, {len(report['seeds'])} seeds "
             f"(from {report['seeds'][0]}), samples every {report['record_stride']} steps; mean [95% interval] "
             "over the seeds (a diverged run is counted and left out).", "",
             "RMS |f - Phi| per window; learned = first window minus last, per seed; over frozen = the frozen "
             f"network's last window minus this one's, paired (gamma = {report['frozen_gamma']:g}: the network "
             "stays at its initial weights):", "",
             f"| kT | {head} | learned (relative) | over frozen | diverged |", "|---" * (len(spans) + 4) + "|"]
    for r in report["rows"]:
        cells = " | ".join(format_summary(s, ".3g") for s in r["rms_f"])
        over = format_summary(r["gain_over_frozen"], ".3g") if "gain_over_frozen" in r else "-"
        lines.append(f"| {label(r)} | {cells} | {format_summary(r['learned'], '.3g')} "
                     f"({format_summary(r['learned_relative'], '.2g', percent=True)}) | {over} | {r['diverged']} |")
    lines += ["", "RMS |e| per window (the learning signal Phi'^T e is proportional to e):", "",
              f"| kT | {head} |", "|---" * (len(spans) + 1) + "|"]
    for r in report["rows"]:
        lines.append(f"| {label(r)} | " + " | ".join(format_summary(s, ".2g") for s in r["rms_e"]) + " |")
    return "\n".join(lines) + "\n"


def figure(report: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spans = report["windows"]
    mid = np.array([(a + b) / 2 for a, b in spans])
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.6))
    for r in report["rows"]:
        for ax, key in zip(axes, ("rms_f", "rms_e")):
            m = np.array([s["mean"] for s in r[key]])
            low = np.array([s["low"] for s in r[key]])
            high = np.array([s["high"] for s in r[key]])
            ax.errorbar(mid, m, yerr=[m - low, high - m], fmt="o", capsize=3, label=f"kT = {label(r)}",
                        ls="--" if r.get("frozen") else "-")
        if "gain_over_frozen" in r:
            e_last, gain = r["rms_e"][-1], r["gain_over_frozen"]
            axes[2].errorbar([e_last["mean"]], [gain["mean"]], xerr=[[e_last["mean"] - e_last["low"]],
                             [e_last["high"] - e_last["mean"]]], yerr=[[gain["mean"] - gain["low"]],
                             [gain["high"] - gain["mean"]]], fmt="o", capsize=3, label=f"kT = {label(r)}")
    for ax, key in zip(axes, ("RMS |f - Phi| per window", "RMS |e| per window")):
        ax.set_xscale("log")
        ax.set_xlabel("window centre (s)")
        ax.set_ylabel(key)
        ax.set_title(key)
    axes[1].set_yscale("log")
    axes[0].legend(fontsize=8)
    last = f"{spans[-1][0]:g}-{spans[-1][1]:g} s"
    axes[2].axhline(0, color="k", lw=0.8)
    axes[2].set(xscale="log", xlabel=f"RMS |e| in the last window ({last})",
                ylabel=f"RMS |f - Phi| ({last}): frozen minus learning, paired",
                title="What was learned, against the learning signal's |e|")
    fig.suptitle(f"What the network learns: paper preset, {report['case']}, {len(report['seeds'])} seeds, "
                 "95% intervals")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=16, help="seeds per kT (default 16)")
    parser.add_argument("--t-f", type=float, default=300.0, help="run length in s (default 300)")
    parser.add_argument("--k-t", type=float, nargs="+", default=list(K_T_GRID), help="the kT grid")
    parser.add_argument("--frozen-k-t", type=float, default=0.0,
                        help="kT of the frozen-network reference (default 0; negative: none)")
    parser.add_argument("--reference-only", action="store_true",
                        help="run only the frozen-network reference's runs into --cells (no report)")
    parser.add_argument("--case", default="S2", choices=("S2", "S3", "S4"), help="the law (default S2)")
    parser.add_argument("--threads", type=int, default=1, help="runs side by side (default 1)")
    parser.add_argument("--cells", type=Path, default=Path("results/learning_curve_cells"),
                        help="the cache of single runs (resume from it)")
    parser.add_argument("--out", type=Path, default=Path("results/learning_curve"))
    parser.add_argument("--record-stride", type=int, default=RECORD_STRIDE,
                        help=f"record every this many steps (default {RECORD_STRIDE}: 0.1 s)")
    parser.add_argument("--short", action="store_true",
                        help="2 seeds, 3 s runs, kT 0 and 2.2, samples every 100 steps (a smoke test)")
    args = parser.parse_args()
    if args.short:
        args.seeds, args.t_f, args.k_t, args.record_stride = 2, 3.0, [0.0, 2.2], 100
    if args.seeds < 2:
        parser.error(f"--seeds {args.seeds}: at least 2 (an interval needs two seeds)")
    if not (0 < args.t_f <= 1e4):
        parser.error(f"--t-f {args.t_f}: allowed (0, 1e4] s")
    if not (1 <= args.record_stride <= 10**6):
        parser.error(f"--record-stride {args.record_stride}: allowed 1 to 1000000")
    if not (1 <= args.threads <= 64):
        parser.error(f"--threads {args.threads}: allowed 1 to 64")
    top = L.certify("paper", case=args.case).k_t_max
    for k_t in [*args.k_t, *([args.frozen_k_t] if args.frozen_k_t >= 0 else [])]:
        if not (0 <= k_t <= top):
            parser.error(f"--k-t {k_t}: allowed [0, {top:.6g}] (the admissible range of {args.case})")
    check_destination(args.out)
    seeds = list(range(FIRST_HELD_OUT_SEED, FIRST_HELD_OUT_SEED + args.seeds))
    try:
        reference = [(args.frozen_k_t, True)] if args.frozen_k_t >= 0 else []
        arms = reference if args.reference_only else [(k, False) for k in args.k_t] + reference
        run_cells(args.case, arms, seeds, args.t_f, args.threads, args.cells, args.record_stride)
        if args.reference_only:
            return 0
    except KeyboardInterrupt:
        print("interrupted: the finished runs are kept in --cells", file=sys.stderr)
        return 130
    report = collect(args.case, arms, seeds, args.t_f, args.cells, args.record_stride)
    with atomic_directory(args.out) as work:
        write_json(work / "learning_curve.json", report)
        (work / "learning_curve.md").write_text(markdown(report))
        figure(report, work / "learning_curve.png")
    print(markdown(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
