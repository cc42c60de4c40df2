"""The learned constraint against the shield (docs/constrained.md, docs/results.md): three ways to
keep a temperature policy inside the certificate's admissible set, each trained with several
seeds and evaluated on the same held-out seeds.

- **PPO + shield**: PPO with ``shield="clip"`` (an inadmissible request is lowered before it acts);
- **PPO-Lagrangian**: ``lylatherm train --algo ppo-lag`` with ``shield="report"`` (the request acts
  as asked) under a cost limit on the episode cost;
- **PPO, unsafe**: PPO with ``shield="report"`` and no cost (the unsafe reference).

Every variant acts on the same range, ``kT`` in ``[0, 2 x the largest admissible kT]``, so there is
something to constrain. The best constant ``kT`` (tuned on tuning seeds under the shield) is the
reference line. Per variant: the held-out return, episode cost (intervals outside the admissible
set or with the approximation blown up), certificate violations (intervals whose applied action
was inadmissible), divergences, and the cost paid while learning (the training episodes' cost).
Intervals: a two-level bootstrap over training seeds and held-out seeds; differences against
PPO + shield are paired by held-out seed.

    python scripts/studies/constrained.py --runs runs/constrained --out results/constrained
    python scripts/studies/constrained.py --short        # two tiny runs per variant, for a smoke test

The training runs are ``lylatherm train`` run folders: re-running the script resumes an
interrupted one and skips a finished one; Ctrl-C stops cleanly between or inside runs.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

import lylatherm_env as L
from lylatherm_env.learning.baselines import constants, tune
from lylatherm_env.learning.controllers import Policy
from lylatherm_env.learning.episodes import Episodes, run_episodes
from lylatherm_env.learning.training import load, read_meta, train
from lylatherm_env.outputs import atomic_directory, check_destination, write_json
from lylatherm_env.tasks import Task
from lylatherm_env.tasks.registry import TASKS, task_kwargs

#: The variants: name, algorithm, shield.
VARIANTS = (("PPO + shield", "ppo", "clip"), ("PPO-Lagrangian", "ppo-lag", "report"),
            ("PPO, unsafe", "ppo", "report"))

#: What the table reports per held-out episode (see ``lylatherm_env.learning.episodes``).
METRICS = ("return", "cost", "violations", "rms_e", "steady_rms_e", "mean_k_t", "approximation_blown_up")


def slug(name: str) -> str:
    """A variant's folder name: ``"PPO + shield"`` -> ``ppo-shield``."""
    return "-".join("".join(c if c.isalnum() else " " for c in name.lower()).split())


def env_kwargs_of(task: str, shield: str, extra: dict[str, Any]) -> dict[str, Any]:
    """The task's arguments with the shield and the doubled kT range."""
    top = 2.0 * L.admissible_k_t("paper", case="S2")
    return task_kwargs(TASKS[task], {"shield": shield, "k_t_max": top, **extra})


def train_all(args: argparse.Namespace, extra: dict[str, Any]) -> dict[str, list[Path]]:
    """Trains (or resumes, or skips) every variant's runs; their folders per variant."""
    folders: dict[str, list[Path]] = {}
    for name, algo, shield in VARIANTS:
        folders[name] = []
        for seed in args.seeds:
            run = args.runs / f"{slug(name)}-s{seed}"
            folders[name].append(run)
            if (run / "training.json").exists() and read_meta(run)["status"] == "finished":
                continue
            print(f"training {name}, seed {seed} -> {run}", file=sys.stderr, flush=True)
            if (run / "training.json").exists():
                train(run, resume=True, total_timesteps=args.timesteps, progress=not args.no_progress)
                continue
            hyper = {"cost_limit": args.cost_limit} if algo == "ppo-lag" else {}
            train(run, algo=algo, total_timesteps=args.timesteps, seed=seed, task=args.task,
                  env_kwargs=env_kwargs_of(args.task, shield, extra), hyperparameters=hyper,
                  checkpoint_every=args.checkpoint_every, progress=not args.no_progress)
    return folders


def training_cost(run: Path) -> tuple[float, float]:
    """The training episodes' total cost and mean cost per episode (``monitor.csv``)."""
    with (run / "monitor.csv").open() as handle:
        handle.readline()
        costs = [float(r["episode_cost"]) for r in csv.DictReader(handle)]
    return float(np.sum(costs)), float(np.mean(costs)) if costs else float("nan")


def bootstrap(groups: list[np.ndarray], against: list[np.ndarray] | None, resamples: int,
              rng: np.random.Generator) -> tuple[float, float, float]:
    """Mean over training runs of each run's held-out mean (minus ``against``'s, paired by
    held-out seed), with a 95% percentile interval of a two-level bootstrap: training runs of
    each variant resampled independently, held-out seeds jointly.
    """
    data = np.asarray(groups)  # (runs, seeds)
    other = None if against is None else np.asarray(against)
    point = data.mean() - (0.0 if other is None else other.mean())
    seeds = data.shape[1]
    draws = np.empty(resamples)
    for b in range(resamples):
        s = rng.integers(0, seeds, seeds)
        value = data[rng.integers(0, len(data), len(data))][:, s].mean()
        if other is not None:
            value -= other[rng.integers(0, len(other), len(other))][:, s].mean()
        draws[b] = value
    low, high = np.percentile(draws, [2.5, 97.5])
    return float(point), float(low), float(high)


def evaluate_all(args: argparse.Namespace, folders: dict[str, list[Path]], extra: dict[str, Any]
                 ) -> dict[str, Any]:
    """Every run on the held-out seeds, the best constant beside them, and the aggregate."""
    held_out = list(range(args.first_seed, args.first_seed + args.held_out))
    tuning = list(range(20_000, 20_000 + args.tuning_seeds))
    shielded = env_kwargs_of(args.task, "clip", extra)
    episodes: dict[str, list[Episodes]] = {}
    with tqdm(desc="evaluate", unit="step", disable=args.no_progress) as bar:
        best = tune(constants(Task(**shielded), 9), shielded, tuning, bar).best
        episodes["best constant kT"] = [run_episodes(best, shielded, held_out, bar=bar)]
        for name, runs in folders.items():
            episodes[name] = []
            for run in runs:
                model, normalize, meta = load(run)
                policy = Policy(name, model, normalize)
                episodes[name].append(run_episodes(policy, meta["env_kwargs"], held_out, bar=bar))
    rng = np.random.default_rng(0)
    table: dict[str, Any] = {}
    reference = episodes["PPO + shield"]
    for name, runs in episodes.items():
        values = {m: [np.asarray(e.metrics[m], float) for e in runs] for m in METRICS}
        row: dict[str, Any] = {"runs": len(runs), "diverged": int(sum(sum(e.diverged) for e in runs)),
                               "episodes": len(runs) * len(held_out)}
        for m in METRICS:
            row[m] = bootstrap(values[m], None, args.resamples, rng)
            if name != "PPO + shield":
                row[f"{m} minus PPO + shield"] = bootstrap(
                    values[m], [np.asarray(e.metrics[m], float) for e in reference], args.resamples, rng)
        row["per_run"] = [{m: float(np.mean(e.metrics[m])) for m in METRICS} | {"diverged": int(sum(e.diverged))}
                          for e in runs]
        if name in folders:
            row["training_cost"] = [training_cost(run) for run in folders[name]]
            row["per_run_folder"] = [str(run) for run in folders[name]]
        if name == "best constant kT":
            row["k_t"] = best.k_t
        table[name] = row
    return {"task": args.task, "timesteps": args.timesteps, "training_seeds": args.seeds,
            "held_out_seeds": held_out, "tuning_seeds": tuning, "cost_limit": args.cost_limit,
            "k_t_max": shielded["k_t_max"], "admissible_k_t": L.admissible_k_t("paper", case="S2"),
            "cost": Task(**shielded).cost.describe(), "resamples": args.resamples, "table": table,
            "command": " ".join(["python", "scripts/studies/constrained.py", *sys.argv[1:]])}


def fmt(entry: tuple[float, float, float], number: str = ".4g") -> str:
    """``mean [low, high]``."""
    return f"{entry[0]:{number}} [{entry[1]:{number}}, {entry[2]:{number}}]"


def markdown(report: dict[str, Any]) -> str:
    """The study as Markdown."""
    lines = [f"# The learned constraint against the shield: {report['task']}", "",
             f"{len(report['training_seeds'])} training seeds per variant "
             f"({', '.join(map(str, report['training_seeds']))}), "
             f"{report['timesteps']} env steps each; {len(report['held_out_seeds'])} held-out seeds; kT range "
             f"[0, {report['k_t_max']:.4g}] (the admissible maximum is {report['admissible_k_t']:.4g}); cost "
             f"`{report['cost']}` per interval, cost limit {report['cost_limit']:g} per episode. Mean over "
             "training runs of the held-out means, [95% interval] of a two-level bootstrap.", "",
             "| controller | return | episode cost | violations | steady rms_e | mean kT | diverged | "
             "training cost per episode |", "|---|---|---|---|---|---|---|---|"]
    for name, row in report["table"].items():
        training = ", ".join(f"{mean:.3g}" for _, mean in row.get("training_cost", [])) or "-"
        lines.append(f"| {name} | {fmt(row['return'])} | {fmt(row['cost'], '.3g')} | {fmt(row['violations'], '.3g')} | "
                     f"{fmt(row['steady_rms_e'], '.3g')} | {fmt(row['mean_k_t'], '.3g')} | "
                     f"{row['diverged']}/{row['episodes']} | {training} |")
    lines += ["", "Against PPO + shield, paired by held-out seed:", "",
              "| controller | return | episode cost | violations | steady rms_e |", "|---|---|---|---|---|"]
    for name, row in report["table"].items():
        if "return minus PPO + shield" in row:
            lines.append(f"| {name} | " + " | ".join(fmt(row[f"{m} minus PPO + shield"], ".3g")
                                                     for m in ("return", "cost", "violations", "steady_rms_e")) + " |")
    lines += ["", "Per training run (held-out means):", "",
              "| controller | run | return | cost | violations | mean kT |", "|---|---|---|---|---|---|"]
    for name, row in report["table"].items():
        for i, run in enumerate(row["per_run"]):
            lines.append(f"| {name} | {i} | {run['return']:.4g} | {run['cost']:.3g} | {run['violations']:.3g} | "
                         f"{run['mean_k_t']:.3g} |")
    lines += ["", f"Command: `{report['command']}`"]
    return "\n".join(lines) + "\n"


def figure(report: dict[str, Any], folders: dict[str, list[Path]], path: Path) -> None:
    """Held-out return and cost per training run, and the cost paid while learning."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 4), dpi=110)
    axes = fig.subplots(1, 3)
    names = list(report["table"])
    for i, name in enumerate(names):
        row = report["table"][name]
        # Minus the return on a log axis: the runs whose approximation blew up (returns of -1e6)
        # and the ones near the best constant (-9) stay visible together.
        for ax, m, sign in ((axes[0], "return", -1.0), (axes[1], "cost", 1.0)):
            runs = [sign * r[m] for r in row["per_run"]]
            mean = sign * row[m][0]
            low, high = sorted((sign * row[m][1], sign * row[m][2]))
            ax.plot(runs, [i] * len(runs), "o", color=f"C{i}", alpha=0.7)
            ax.errorbar([mean], [i], xerr=[[max(mean - low, 0.0)], [max(high - mean, 0.0)]], fmt="k|", ms=14,
                        capsize=3)
    axes[0].set_xscale("log")
    for ax, label in zip(axes[:2], ("-return on the held-out seeds (log; dots: training runs;\n"
                                    "bar: mean and 95% interval)", "held-out episode cost")):
        ax.set_yticks(range(len(names)), names, fontsize=8)
        ax.invert_yaxis()
        ax.set_xlabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[1].axvline(report["cost_limit"], color="k", ls=":", lw=1, label="cost limit")
    axes[1].legend(fontsize=7)
    for i, name in enumerate(names):
        for j, run in enumerate(folders.get(name, [])):
            with (run / "monitor.csv").open() as handle:
                handle.readline()
                rows = list(csv.DictReader(handle))
            steps = np.cumsum([float(r["l"]) for r in rows])
            total = np.cumsum([float(r["episode_cost"]) for r in rows])
            axes[2].plot(steps, total, color=f"C{i}", lw=1, label=name if j == 0 else None)
    axes[2].set_xlabel("env steps of training", fontsize=8)
    axes[2].ticklabel_format(axis="x", style="sci", scilimits=(3, 3))
    axes[2].set_ylabel("cumulative training cost", fontsize=8)
    axes[2].grid(alpha=0.3)
    axes[2].legend(fontsize=7)
    fig.suptitle(f"{report['task']}: the learned constraint against the shield, "
                 f"{len(report['training_seeds'])} training seeds x {report['timesteps']} steps", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="LyLATherm-Disturbed-v1", choices=tuple(TASKS))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 5, 10],
                        help="training seeds (default 0 5 10, OmniSafe's first three)")
    parser.add_argument("--timesteps", type=int, default=200_000, help="env steps per run (default 200000)")
    parser.add_argument("--cost-limit", type=float, default=5.0, help="PPO-Lagrangian's episode cost limit")
    parser.add_argument("--held-out", type=int, default=32, help="held-out seeds (default 32, from 10000)")
    parser.add_argument("--first-seed", type=int, default=10_000)
    parser.add_argument("--tuning-seeds", type=int, default=4, help="tuning seeds of the best constant")
    parser.add_argument("--checkpoint-every", type=int, default=20_000)
    parser.add_argument("--resamples", type=int, default=2000, help="bootstrap resamples (default 2000)")
    parser.add_argument("--runs", type=Path, default=Path("runs/constrained"), help="the run folders' parent")
    parser.add_argument("--out", type=Path, default=Path("results/constrained"), help="the report folder")
    parser.add_argument("--short", action="store_true", help="tiny runs on 1 s episodes (a smoke test)")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--replot", action="store_true", help="only redraw the figure from OUT/constrained.json")
    args = parser.parse_args()
    if args.replot:
        report = json.loads((args.out / "constrained.json").read_text())
        folders = {name: [Path(p) for p in row["per_run_folder"]] for name, row in report["table"].items()
                   if "per_run_folder" in row}
        figure(report, folders, args.out / "constrained.png")
        return 0
    extra: dict[str, Any] = {}
    if args.short:
        extra = {"t_f": 1.0}
        args.seeds, args.timesteps, args.held_out, args.tuning_seeds, args.resamples = [0, 5], 256, 4, 1, 200
        args.checkpoint_every = 128
        if args.runs == Path("runs/constrained"):
            args.runs = Path(tempfile.mkdtemp(prefix="constrained_runs_"))
    check_destination(args.out)
    try:
        folders = train_all(args, extra)
        report = evaluate_all(args, folders, extra)
    except KeyboardInterrupt:
        print("interrupted: re-run the same command to continue (finished runs are kept)", file=sys.stderr)
        return 130
    with atomic_directory(args.out) as work:
        write_json(work / "constrained.json", report)
        (work / "constrained.md").write_text(markdown(report))
        figure(report, folders, work / "constrained.png")
    print(markdown(report))
    print(f"written to {args.out}/ (constrained.md, constrained.json, constrained.png)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
