#!/usr/bin/env python3
"""Anti-windup under actuator limits, measured (``docs/model.md``, section 8.1; the issue "The
guarantee where the learning is", its "done when"):

1. ``simulate("paper", "S2", t_f=2, k_t=0.3, u_max=300)`` and ``(k_t=0.03, u_max=100)`` over
   held-out seeds, with ``anti_windup`` off, ``"freeze"`` and ``"augmented"``, beside the loop
   without a limit: how many runs blow the approximation up, ``max |theta|``, ``rms_f`` against
   the unsaturated loop's, and tracking, paired, with 95% Student-t intervals;
2. ``LyLATherm-Disturbed-v1`` (the augmented anti-windup) and ``LyLATherm-Disturbed-v2`` (the
   same task with ``anti_windup="augmented-freeze"``), each against the task with
   ``anti_windup="off"``, at constant ``kT`` over the range (0, 0.03, 0.1, the v0 task's best
   constant 0.307, the top), one episode per seed, paired.

    python3 scripts/studies/anti_windup.py [--seeds 200] [--out results/anti_windup]
        [--reuse-simulate results/anti_windup/anti_windup.json]
    python3 scripts/studies/anti_windup.py --short    # 3 seeds, 0.2 s runs, 1 s episodes (CI)
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

import lylatherm_env as L
from lylatherm_env.learning.controllers import ConstantKT
from lylatherm_env.learning.episodes import run_episodes
from lylatherm_env.outputs import atomic_directory, write_json
from lylatherm_env.presets import LAW_FIELDS
from lylatherm_env.reproduce.statistics import format_summary, summarize
from lylatherm_env.tasks import Task
from lylatherm_env.tasks.registry import TASKS, task_kwargs

#: Seeds of this study (disjoint from training, evaluation and the UUB-p study).
SEED_OFFSET = 60_000
SCHEMES = ("off", "freeze", "augmented", "augmented-freeze")
#: The schemes of part 2: Disturbed-v1's, Disturbed-v2's, and the reference (no anti-windup) last.
DISTURBED_SCHEMES = ("augmented", "augmented-freeze", "off")
#: The task of each scheme of part 2 (the reference is v1 with ``anti_windup="off"``).
DISTURBED_TASKS = {"augmented": "LyLATherm-Disturbed-v1", "augmented-freeze": "LyLATherm-Disturbed-v2",
                   "off": "LyLATherm-Disturbed-v1"}
#: The constant ``kT`` of part 2 besides the top of the range: the low end, and the v0 task's
#: best constant (docs/results.md).
DISTURBED_K_T = (0.0, 0.03, 0.1, 0.307)


def simulate_cases(seeds: list[int], t_f: float) -> list[dict[str, Any]]:
    """Part 1: the scripted runs."""
    rows = []
    for k_t, u_max in ((0.3, 300.0), (0.03, 100.0)):
        common = dict(preset="paper", case="S2", k_t=k_t, t_f=t_f)
        free = L.simulate_many([{**common, "seed": s} for s in seeds], progress=f"free kT={k_t}")
        limit = L.certify("paper", case="S2", k_t=k_t).approximation_limit
        results = {scheme: L.simulate_many([{**common, "seed": s, "u_max": u_max, "anti_windup": scheme}
                                            for s in seeds], progress=f"{scheme} u_max={u_max}")
                   for scheme in SCHEMES}
        free_f = np.array([r.rms_f for r in free])
        row: dict[str, Any] = {"k_t": k_t, "u_max": u_max, "t_f": t_f, "seeds": len(seeds),
                               "free": {"rms_e": summarize([r.rms_e for r in free]).as_dict(),
                                        "max_theta_norm_max": float(max(r.max_theta_norm for r in free))}}
        rms_e = {}
        for scheme, runs in results.items():
            rms_f = np.array([r.rms_f for r in runs])
            rms_e[scheme] = np.array([r.rms_e for r in runs])
            row[scheme] = {
                "blown_up": int(sum(not (r.rms_f <= limit) for r in runs)),
                "diverged": int(sum(r.divergence is not None for r in runs)),
                "max_theta_norm_max": float(max(r.max_theta_norm for r in runs)),
                "max_theta_norm_median": float(np.median([r.max_theta_norm for r in runs])),
                "rms_f_ratio_median": float(np.median(rms_f / free_f)),
                "rms_f_ratio_max": float(np.max(rms_f / free_f)),
                "rms_e": summarize(rms_e[scheme].tolist()).as_dict(),
            }
        row["augmented_minus_off_rms_e"] = summarize((rms_e["augmented"] - rms_e["off"]).tolist()).as_dict()
        row["augmented_minus_freeze_rms_e"] = summarize((rms_e["augmented"] - rms_e["freeze"]).tolist()).as_dict()
        row["augmented_freeze_minus_off_rms_e"] = summarize(
            (rms_e["augmented-freeze"] - rms_e["off"]).tolist()).as_dict()
        rows.append(row)
    return rows


def disturbed_episodes(seeds: list[int], t_f: float | None = None) -> list[dict[str, Any]]:
    """Part 2: Disturbed-v1 and Disturbed-v2 against v1 without the anti-windup, at constant kT
    (``t_f``: the episodes' length, default the task's)."""
    user = {} if t_f is None else {"t_f": t_f}
    kwargs = {scheme: {**task_kwargs(TASKS[task_id], user), "anti_windup": scheme}
              for scheme, task_id in DISTURBED_TASKS.items()}
    task = Task(**kwargs["augmented"])
    rows = []
    law = dict(zip(LAW_FIELDS, task.default_law))
    for k_t in (*DISTURBED_K_T, task.k_t_max):
        controller = ConstantKT(f"kT = {k_t:.4g}", k_t=k_t, law=law)
        episodes = {scheme: run_episodes(controller, kwargs[scheme], seeds) for scheme in DISTURBED_SCHEMES}
        off = episodes["off"]
        row: dict[str, Any] = {"k_t": k_t, "episodes": len(seeds)}
        for name, eps in episodes.items():
            row[name] = {m: summarize([v for v in eps.metrics[m]]).as_dict()
                         for m in ("return", "rms_e", "steady_rms_e", "rms_f", "max_theta_norm")}
            row[name]["blown_up"] = int(np.nansum(eps.metrics["approximation_blown_up"]))
            row[name]["diverged"] = int(sum(eps.diverged))
            row[name]["max_theta_norm_max"] = float(np.nanmax(eps.metrics["max_theta_norm"]))
        for scheme in DISTURBED_SCHEMES[:-1]:
            for metric in ("rms_e", "steady_rms_e", "return"):
                diff = np.array(episodes[scheme].metrics[metric]) - np.array(off.metrics[metric])
                row[f"{scheme.replace('-', '_')}_minus_off_{metric}"] = summarize(diff.tolist()).as_dict()
        rows.append(row)
    return rows


def label(scheme: str) -> str:
    """A scheme of part 2 as its task: ``v2 (augmented-freeze)``; ``off`` as it is."""
    return scheme if scheme == "off" else f"{DISTURBED_TASKS[scheme].rsplit('-', 1)[1]} ({scheme})"


def markdown(report: dict[str, Any]) -> str:
    """The two tables."""
    fmt = lambda s: format_summary(s, ".4g")  # noqa: E731
    lines = [f"Scripted runs, paper S2, t_f = {report['simulate'][0]['t_f']:g} s, "
             f"{report['simulate'][0]['seeds']} held-out seeds (from {SEED_OFFSET}); rms_f ratio = "
             "rms_f over the same seed's unsaturated loop's.", "",
             "| kT, u_max | anti_windup | blown up | max abs(theta) (max / median) "
             "| rms_f ratio (median / max) | rms_e |",
             "|---|---|---|---|---|---|"]
    for row in report["simulate"]:
        lines.append(f"| {row['k_t']:g}, inf | (no limit) | - | {row['free']['max_theta_norm_max']:.4g} | 1 | "
                     f"{fmt(row['free']['rms_e'])} |")
        for scheme in SCHEMES:
            r = row[scheme]
            lines.append(f"| {row['k_t']:g}, {row['u_max']:g} | {scheme} | {r['blown_up']} | "
                         f"{r['max_theta_norm_max']:.4g} / {r['max_theta_norm_median']:.4g} | "
                         f"{r['rms_f_ratio_median']:.3g} / {r['rms_f_ratio_max']:.3g} | {fmt(r['rms_e'])} |")
        lines.append(f"| {row['k_t']:g}, {row['u_max']:g} | augmented - off, paired | | | | "
                     f"{fmt(row['augmented_minus_off_rms_e'])} |")
        lines.append(f"| {row['k_t']:g}, {row['u_max']:g} | augmented - freeze, paired | | | | "
                     f"{fmt(row['augmented_minus_freeze_rms_e'])} |")
        lines.append(f"| {row['k_t']:g}, {row['u_max']:g} | augmented-freeze - off, paired | | | | "
                     f"{fmt(row['augmented_freeze_minus_off_rms_e'])} |")
    lines += ["", "LyLATherm-Disturbed-v1 (anti_windup = \"augmented\") and LyLATherm-Disturbed-v2 "
              "(\"augmented-freeze\"), each against v1 with anti_windup = \"off\", "
              f"{report['disturbed'][0]['episodes']} episodes, paired.", "",
              "| kT | anti_windup | blown up | max abs(theta) | return | rms_e | steady rms_e | rms_f |",
              "|---|---|---|---|---|---|---|---|"]
    for row in report["disturbed"]:
        schemes = [name for name in DISTURBED_SCHEMES if name in row]  # an older report has no freeze row
        for name in schemes:
            r = row[name]
            lines.append(f"| {row['k_t']:.4g} | {label(name)} | {r['blown_up']} | {r['max_theta_norm_max']:.4g} | "
                         f"{fmt(r['return'])} | {fmt(r['rms_e'])} | {fmt(r['steady_rms_e'])} | {fmt(r['rms_f'])} |")
        for name in schemes[:-1]:
            key = f"{name.replace('-', '_')}_minus_off"
            lines.append(f"| {row['k_t']:.4g} | {label(name)} - off | | | {fmt(row[key + '_return'])} | "
                         f"{fmt(row[key + '_rms_e'])} | {fmt(row[key + '_steady_rms_e'])} | |")
    return "\n".join(lines) + "\n"


#: ``--short``: seeds, the scripted runs' t_f and the episodes' t_f (seconds to run).
SHORT = (3, 0.2, 1.0)


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments, run both parts, write the report."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=200)
    parser.add_argument("--t-f", type=float, default=2.0, help="the scripted runs' t_f (default 2)")
    parser.add_argument("--short", action="store_true",
                        help=f"the CI mode: {SHORT[0]} seeds, {SHORT[1]:g} s runs, {SHORT[2]:g} s episodes")
    parser.add_argument("--out", type=Path, default=Path("results/anti_windup"))
    parser.add_argument("--reuse-simulate", type=Path, default=None,
                        help="take the scripted runs' part from this earlier anti_windup.json (same seeds)")
    parser.add_argument("--reuse-disturbed", type=Path, default=None,
                        help="take the episodes' part from this earlier anti_windup.json (same seeds)")
    args = parser.parse_args(argv)
    episode_t_f = None
    if args.short:
        args.seeds, args.t_f, episode_t_f = SHORT
    seeds = list(range(SEED_OFFSET, SEED_OFFSET + args.seeds))
    if args.reuse_simulate is not None:
        simulated = json.loads(args.reuse_simulate.read_text())["simulate"]
    else:
        simulated = simulate_cases(seeds, args.t_f)
    if args.reuse_disturbed is not None:
        disturbed = json.loads(args.reuse_disturbed.read_text())["disturbed"]
    else:
        disturbed = disturbed_episodes(seeds, episode_t_f)
    report = {"simulate": simulated, "disturbed": disturbed}
    text = markdown(report)
    with atomic_directory(args.out) as work:
        write_json(work / "anti_windup.json", report)
        (work / "anti_windup.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
