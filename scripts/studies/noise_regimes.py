#!/usr/bin/env python3
"""Where does the weight noise help? A search over regimes, at constant ``kT``, paired (the issue
"The RL verdict to research standard", item 3: "look for a regime where the noise does help").

LyLA-Therm's temperature does two things at once (``docs/model.md``, section 1): it scales the
Ito compensation gain ``kT/2 * ...`` in the control law, and it sets the size of the Langevin
noise ``sqrt(2 T) dW`` on the weights (eq. update law). ``weight_noise=False`` keeps the first
and drops the second: the deterministic loop with the same compensation gain. Every row below
runs the same seeds with the noise on and off and reports the paired difference, on minus off,
with a 95% Student-t interval, for the tracking error ``rms_e``, the approximation error on the
trajectory ``rms_f`` and off it ``off_rms`` (lower is better for all three):

1. scripted runs of the paper's plant under the S2 law (``simulate``), in regimes chosen because
   noise in the weights could matter there:
   - ``nominal``: the paper's setting (Kaiming-normal initial weights);
   - ``small init``: the initial weights scaled by 0.01, where the deep network's gradients
     through its 8 hidden layers all but vanish;
   - ``zero init``: initial weights all zero, a saddle the deterministic gradient flow cannot
     leave (every hidden weight's gradient is zero) and the noise can;
   - ``fast adaptation``: ``gamma`` 10 times the paper's, so the network learns within the run;
   - ``unvisited states``: the reference switches at random times (rate 0.3/s) to amplitudes up
     to 2.5 times the paper's, into states the loop has not visited;
   - ``zero init, fast adaptation``: both at once;
   and ``off_rms`` stands for a reward on the off-trajectory approximation;
2. the family's tasks (``LyLATherm-Changing-v0``, ``LyLATherm-Noisy-v0``,
   ``LyLATherm-Disturbed-v2``) at a constant ``kT``: the task's best constant (docs/results.md)
   and the top of its range, one episode per seed.

    python3 scripts/studies/noise_regimes.py [--seeds 32] [--t-f 10] [--out results/noise_regimes] [--short]
        [--reuse results/noise_regimes/noise_regimes.json]   (the tables and figure again, no runs)

Writes ``OUT/noise_regimes.json``, ``OUT/noise_regimes.md`` and ``OUT/noise_regimes.png``
(atomically, together). Seeds from 70000: disjoint from training, evaluation and the other studies.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

import lylatherm_env as L
from lylatherm_env.learning.controllers import ConstantKT
from lylatherm_env.learning.episodes import run_episodes
from lylatherm_env.outputs import atomic_directory, check_destination, write_json
from lylatherm_env.presets import LAW_FIELDS
from lylatherm_env.reproduce.statistics import format_summary, summarize
from lylatherm_env.tasks import Task
from lylatherm_env.tasks.registry import TASKS, task_kwargs

#: Seeds of this study (disjoint from training 0-9 and 100, evaluation 10000.., tuning 20000..
#: and the other studies' 50000.. and 60000..).
SEED_OFFSET = 70_000
METRICS = ("rms_e", "rms_f", "off_rms")
#: The scripted regimes: name, what the initial weights are scaled by, configuration overrides.
REGIMES: tuple[tuple[str, float, dict[str, Any]], ...] = (
    ("nominal", 1.0, {}),
    ("small init", 0.01, {}),
    ("zero init", 0.0, {}),
    ("fast adaptation", 1.0, {"gamma": 10.0}),
    ("unvisited states", 1.0, {"reference_switch_rate": 0.3, "reference_amplitude_range": (1.0, 2.5)}),
    ("zero init, fast adaptation", 0.0, {"gamma": 10.0}),
)
#: kT of the scripted regimes as fractions of the top of each regime's admissible range (the
#: paper's top is 2.209: 0.33, 1.1 and 2.209; ``gamma`` 10 times larger lowers the top tenfold).
SIMULATE_K_T_FRACTIONS = (0.15, 0.5, 1.0)
#: The family tasks and their best constant kT (docs/results.md, "The task family").
TASK_K_T = {"LyLATherm-Changing-v0": 0.823, "LyLATherm-Noisy-v0": 0.307, "LyLATherm-Disturbed-v2": 0.307}


def verdict(difference: dict[str, float]) -> str:
    """``helps`` (on minus off below 0 with 95% confidence), ``hurts`` (above) or ``nothing``."""
    if not np.isfinite(difference["high"]):
        return "n/a"
    return "helps" if difference["high"] < 0 else "hurts" if difference["low"] > 0 else "nothing"


def paired(on: list[float], off: list[float]) -> dict[str, Any]:
    """Each metric's means with the noise on and off, and on minus off per seed, summarised
    (over the seeds where both are finite)."""
    on_, off_ = np.asarray(on, float), np.asarray(off, float)
    keep = np.isfinite(on_) & np.isfinite(off_)
    on_, off_ = on_[keep], off_[keep]
    difference = summarize((on_ - off_).tolist()).as_dict()
    return {"on": summarize(on_.tolist()).as_dict(), "off": summarize(off_.tolist()).as_dict(),
            "on_minus_off": difference, "relative": difference["mean"] / float(np.nanmean(off_)),
            "verdict": verdict(difference)}


def count_divergences(row: dict[str, Any]) -> dict[str, Any]:
    """A row where the noise makes runs diverge that do not without it: every metric's verdict
    is ``hurts``, whatever the surviving seeds' pair says (they are the noise's survivors).
    """
    if row["diverged"]["on"] > row["diverged"]["off"]:
        for metric in METRICS:
            row[metric]["verdict"] = f"hurts ({row['diverged']['on']} of {row['seeds']} diverge)"
    return row


def scripted_regimes(seeds: list[int], t_f: float) -> list[dict[str, Any]]:
    """Part 1: the paper's plant, S2 law, each regime at each kT, noise on and off."""
    initial = {s: np.asarray(L.simulate("paper", "S2", seed=s, t_f=1e-3).initial_weights) for s in seeds}
    rows = []
    for name, scale, overrides in REGIMES:
        top = L.certify("paper", case="S2", **overrides).k_t_max
        for k_t in (fraction * top for fraction in SIMULATE_K_T_FRACTIONS):
            results = {noise: L.simulate_many(
                [{"preset": "paper", "case": "S2", "seed": s, "t_f": t_f, "k_t": k_t, "weight_noise": noise,
                  "initial_weights": scale * initial[s], **overrides} for s in seeds],
                progress=f"{name}, kT {k_t:.3g}, noise {'on' if noise else 'off'}") for noise in (True, False)}
            row: dict[str, Any] = {"regime": name, "k_t": k_t, "top": k_t == top, "seeds": len(seeds), "t_f": t_f,
                                   "max_theta_norm": {("on" if noise else "off"): float(np.median(
                                       [r.max_theta_norm for r in runs])) for noise, runs in results.items()},
                                   "diverged": {("on" if noise else "off"): int(sum(
                                       r.divergence is not None for r in runs)) for noise, runs in results.items()}}
            # A diverged run's metrics measure the blow-up: its seed is left out of both sides
            # of the pair, and the divergences are counted above.
            kept = [r_on.divergence is None and r_off.divergence is None
                    for r_on, r_off in zip(results[True], results[False])]
            for metric in METRICS:
                row[metric] = paired([getattr(r, metric) if k else np.nan for r, k in zip(results[True], kept)],
                                     [getattr(r, metric) if k else np.nan for r, k in zip(results[False], kept)])
            rows.append(count_divergences(row))
    return rows


def task_rows(seeds: list[int], extra: dict[str, Any]) -> list[dict[str, Any]]:
    """Part 2: the family's tasks at their best constant kT and at the top, noise on and off."""
    rows = []
    for task_id, best in TASK_K_T.items():
        kwargs = task_kwargs(TASKS[task_id], extra)
        task = Task(**kwargs)
        law = dict(zip(LAW_FIELDS, task.default_law))
        for k_t in (best, task.k_t_max):
            controller = ConstantKT(f"kT = {k_t:.4g}", k_t=k_t, law=law)
            on = run_episodes(controller, kwargs, seeds)
            off = run_episodes(controller, {**kwargs, "weight_noise": False}, seeds)
            row: dict[str, Any] = {"task": task_id, "k_t": k_t, "top": k_t == task.k_t_max, "episodes": len(seeds)}
            for metric in (*METRICS, "return"):
                row[metric] = paired(on.metrics[metric], off.metrics[metric])
            # The return is higher-better: its verdict reads the other way.
            ret = row["return"]["on_minus_off"]
            row["return"]["verdict"] = ("n/a" if not np.isfinite(ret["high"]) else "helps" if ret["low"] > 0
                                        else "hurts" if ret["high"] < 0 else "nothing")
            rows.append(row)
    return rows


def markdown(report: dict[str, Any]) -> str:
    """The two tables."""
    fmt = lambda s: format_summary(s, ".3g")  # noqa: E731
    first = report["scripted"][0]
    lines = [f"Part 1: the paper's plant, S2 law, t_f = {first['t_f']:g} s, {first['seeds']} seeds (from "
             f"{SEED_OFFSET}), noise on minus off per seed (95% interval; a seed where either run "
             "diverged is left out of the pair and counted in the last column); lower is better.", "",
             "| regime | kT | rms_e on - off | rms_f on - off (relative) | off_rms on - off (relative) "
             "| median max abs(theta) on / off | diverged on / off |", "|---|---|---|---|---|---|---|"]
    for r in report["scripted"]:
        k_t = f"{r['k_t']:.3g}" + (" (top)" if r["top"] else "")
        cells = [f"{fmt(r[m]['on_minus_off'])} ({100 * r[m]['relative']:+.2g}%): **{r[m]['verdict']}**"
                 for m in METRICS]
        lines.append(f"| {r['regime']} | {k_t} | {' | '.join(cells)} | "
                     f"{r['max_theta_norm']['on']:.3g} / {r['max_theta_norm']['off']:.3g} | "
                     f"{r['diverged']['on']} / {r['diverged']['off']} |")
    tasks = report["tasks"]
    lines += ["", f"Part 2: the family's tasks at a constant kT, {tasks[0]['episodes']} episodes each, "
              "noise on minus off, paired (return: higher is better).", "",
              "| task | kT | return | rms_e | rms_f | off_rms |", "|---|---|---|---|---|---|"]
    for r in tasks:
        k_t = f"{r['k_t']:.3g}" + (" (top)" if r["top"] else " (best constant)")
        cells = [f"{fmt(r[m]['on_minus_off'])}: **{r[m]['verdict']}**" for m in ("return", *METRICS)]
        lines.append(f"| {r['task']} | {k_t} | {' | '.join(cells)} |")
    return "\n".join(lines) + "\n"


def figure(report: dict[str, Any], path: Path) -> None:
    """The relative paired difference (on minus off, over off's mean) per regime and kT."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.4), sharey=False)
    regimes = [name for name, *_ in REGIMES]
    for ax, metric in zip(axes, METRICS):
        for i, regime in enumerate(regimes):
            rows = [r for r in report["scripted"] if r["regime"] == regime]
            x = np.arange(len(rows)) + (i - len(regimes) / 2) * 0.1
            mean_off = [r[metric]["off"]["mean"] for r in rows]
            d = [r[metric]["on_minus_off"] for r in rows]
            y = [100 * s["mean"] / m for s, m in zip(d, mean_off)]
            err = [[100 * (s["mean"] - s["low"]) / m for s, m in zip(d, mean_off)],
                   [100 * (s["high"] - s["mean"]) / m for s, m in zip(d, mean_off)]]
            line = ax.errorbar(x, y, yerr=err, fmt="o", capsize=3, label=regime)
            for xi, yi, r in zip(x, y, rows):  # hollow: the noise made runs diverge (survivors' pair)
                if r["diverged"]["on"] > r["diverged"]["off"]:
                    ax.plot(xi, yi, "o", ms=11, mfc="white", mec=line[0].get_color(), mew=2)
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xticks(range(len(SIMULATE_K_T_FRACTIONS)), [f"{k:g}" for k in SIMULATE_K_T_FRACTIONS])
        ax.set_xlabel("kT / top of the admissible range")
        ax.set_ylabel(f"{metric}: noise on - off, % of off")
        ax.set_title(metric)
    axes[0].legend(fontsize=7)
    fig.suptitle("Does the weight noise help? Paired over seeds, 95% intervals (below 0: it helps; "
                 "hollow: the noise made runs diverge, the survivors' pair)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=32, help="seeds per cell (default 32)")
    parser.add_argument("--t-f", type=float, default=10.0, help="scripted runs' length in s (default 10)")
    parser.add_argument("--out", type=Path, default=Path("results/noise_regimes"))
    parser.add_argument("--short", action="store_true", help="2 seeds, 0.2 s runs and episodes (a smoke test)")
    parser.add_argument("--reuse", type=Path, default=None, metavar="JSON",
                        help="render the tables and the figure from a saved noise_regimes.json (no runs)")
    args = parser.parse_args()
    if args.short:
        args.seeds, args.t_f = 2, 0.2
    if args.seeds < 2:
        parser.error(f"--seeds {args.seeds}: at least 2 (a paired interval needs two seeds)")
    if not (0 < args.t_f <= 1e4):
        parser.error(f"--t-f {args.t_f}: allowed (0, 1e4] s")
    check_destination(args.out)
    seeds = list(range(SEED_OFFSET, SEED_OFFSET + args.seeds))
    try:
        if args.reuse is not None:
            report = json.loads(args.reuse.read_text())
            report["scripted"] = [count_divergences(row) for row in report["scripted"]]
        else:
            report = {"seeds": seeds, "scripted": scripted_regimes(seeds, args.t_f),
                      "tasks": task_rows(seeds, {"t_f": 0.5} if args.short else {})}
    except KeyboardInterrupt:
        print("interrupted: nothing written", file=sys.stderr)
        return 130
    with atomic_directory(args.out) as work:
        write_json(work / "noise_regimes.json", report)
        (work / "noise_regimes.md").write_text(markdown(report))
        figure(report, work / "noise_regimes.png")
    print(markdown(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
