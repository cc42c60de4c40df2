"""A small hyperparameter search on tuning seeds only, before the training runs of a verdict.

    python scripts/studies/hyperparameter_search.py --task LyLATherm-Changing-v0 --algo ppo \
        --grid learning_rate=1e-4,3e-4,1e-3 n_steps=128,256 --timesteps 100000 \
        --out runs/ppo-LyLATherm-Changing-v0/search

Every combination of the grid trains one run (``lylatherm train``'s run folder, ``OUT/<combination>``)
with the tuning training seed (``--train-seed``, default 100: never one of the verdict's training
seeds 0-9) and is scored by its deterministic policy's mean return on the tuning episode seeds
(20000.., never the held-out 10000..). Writes ``OUT/search.json`` and ``OUT/search.md`` with every
combination's score and the best one (``train_flags``: the best combination as ``lylatherm
train`` flags), and prints the ``lylatherm train --seeds`` line that trains the verdict's runs
with it. Re-running resumes unfinished runs and skips finished ones (a grid grown by a value
trains that value only); the scores are cached in each run folder. ``--dry-run`` trains nothing:
it says what each combination would do and how many env steps are left.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from lylatherm_env.learning.controllers import Policy
from lylatherm_env.learning.episodes import run_episodes
from lylatherm_env.learning.options import overrides_from
from lylatherm_env.learning.training import HYPERPARAMETERS, load, read_meta, steps_done, train
from lylatherm_env.outputs import atomic_directory, check_destination, write_json, write_json_atomically
from lylatherm_env.tasks.registry import TASKS, task_kwargs

#: The hyperparameters a grid may name, with their types.
TYPES: dict[str, Any] = {"learning_rate": float, "n_steps": int, "batch_size": int, "gamma": float,
                         "cost_limit": float, "multiplier_lr": float}


def parse_grid(items: list[str]) -> dict[str, list[Any]]:
    """``["learning_rate=1e-4,3e-4", "n_steps=128"]`` as ``{name: values}`` (checked names)."""
    grid: dict[str, list[Any]] = {}
    for item in items:
        name, _, values = item.partition("=")
        if name not in TYPES:
            raise SystemExit(f"--grid {item!r}: unknown hyperparameter {name!r} (allowed {', '.join(TYPES)})")
        try:
            grid[name] = [TYPES[name](v) for v in values.split(",") if v]
        except ValueError:
            raise SystemExit(f"--grid {item!r}: expected NAME=V1,V2,... with {TYPES[name].__name__} values") from None
        if not grid[name]:
            raise SystemExit(f"--grid {item!r}: no values")
    return grid


def slug(combination: dict[str, Any]) -> str:
    """A folder name: ``learning_rate-0.0003_n_steps-128``."""
    return "_".join(f"{k}-{v:g}" if isinstance(v, float) else f"{k}-{v}" for k, v in combination.items())


def score(run: Path, seeds: list[int]) -> float:
    """The mean return of the run's deterministic policy on ``seeds`` (cached in the run folder)."""
    meta = read_meta(run)
    cache = run / "search_score.json"
    key = {"timesteps": meta["total_timesteps"], "seeds": seeds}
    if cache.exists():
        saved = json.loads(cache.read_text())
        if saved.get("key") == key:
            return float(saved["mean_return"])
    model, normalize, meta = load(run)
    episodes = run_episodes(Policy("policy", model, normalize), meta["env_kwargs"], seeds)
    mean = episodes.mean("return")
    write_json_atomically(cache, {"key": key, "mean_return": mean, "returns": episodes.metrics["return"]})
    return mean


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="LyLATherm-Changing-v0", choices=tuple(TASKS))
    parser.add_argument("--algo", default="ppo", choices=("ppo", "sac", "ppo-lag"))
    parser.add_argument("--grid", nargs="+", default=["learning_rate=1e-4,3e-4,1e-3", "n_steps=128,256"],
                        metavar="NAME=V1,V2", help="the grid (default learning_rate=1e-4,3e-4,1e-3 n_steps=128,256)")
    parser.add_argument("--timesteps", type=int, default=100_000, help="env steps per combination (default 100000)")
    parser.add_argument("--train-seed", type=int, default=100, help="the tuning training seed (default 100)")
    parser.add_argument("--tuning-seeds", type=int, default=8, help="tuning episode seeds, from 20000 (default 8)")
    parser.add_argument("--out", type=Path, required=True, help="the search folder")
    parser.add_argument("--set", nargs="+", default=[], metavar="FIELD=VALUE", dest="overrides",
                        help="engine fields on top of the task's, as lylatherm train --set (e.g. weight_noise=false: "
                             "the search for the runs trained on the gain)")
    parser.add_argument("--short", action="store_true", help="tiny runs on 0.5 s episodes (a smoke test)")
    parser.add_argument("--dry-run", action="store_true",
                        help="train nothing: what each combination would do, and the env steps left")
    args = parser.parse_args()
    grid = parse_grid(args.grid)
    extra = {**({"t_f": 0.5} if args.short else {}), **overrides_from(args.overrides)}
    if args.short:
        args.timesteps, args.tuning_seeds = 64, 2
    env_kwargs = task_kwargs(TASKS[args.task], extra)
    seeds = list(range(20_000, 20_000 + args.tuning_seeds))
    check_destination(args.out)
    if args.dry_run:
        left = 0
        for values in itertools.product(*grid.values()):
            run = args.out / slug(dict(zip(grid, values)))
            done = steps_done(run)
            left += max(args.timesteps - done, 0)
            said = "done" if done >= args.timesteps else f"would train from {done:,} steps"
            print(f"{run}: {said}", file=sys.stderr)
        print(f"{args.out}: {left:,} env steps left", file=sys.stderr)
        return 0
    rows = []
    try:
        for values in itertools.product(*grid.values()):
            combination = dict(zip(grid, values))
            run = args.out / slug(combination)
            finished = (run / "training.json").exists() and read_meta(run)["status"] == "finished"
            if not finished:
                print(f"{run}: training", file=sys.stderr, flush=True)
                if (run / "training.json").exists():
                    train(run, resume=True, total_timesteps=args.timesteps, progress=not args.short)
                else:
                    train(run, algo=args.algo, total_timesteps=args.timesteps, seed=args.train_seed, task=args.task,
                          env_kwargs=env_kwargs, hyperparameters=combination, progress=not args.short,
                          num_envs=2 if args.short else 8, checkpoint_every=32 if args.short else 10_000,
                          keep_checkpoints=2)
            rows.append({"hyperparameters": combination, "run": str(run), "mean_return": score(run, seeds)})
    except KeyboardInterrupt:
        print("interrupted: re-run the same command to continue", file=sys.stderr)
        return 130
    best = max(rows, key=lambda r: r["mean_return"] if np.isfinite(r["mean_return"]) else -np.inf)
    hyper = {**HYPERPARAMETERS, **best["hyperparameters"]}
    flags = " ".join(f"--{k.replace('_', '-')} {v:g}" if isinstance(v, float) else f"--{k.replace('_', '-')} {v}"
                     for k, v in best["hyperparameters"].items())
    settings = f" --set {' '.join(args.overrides)}" if args.overrides else ""
    command = (f"lylatherm train --task {args.task} --algo {args.algo} {flags}{settings} --seeds 0 1 2 3 4 "
               f"--timesteps N --out {args.out.parent}")
    report = {"task": args.task, "algo": args.algo, "overrides": args.overrides, "timesteps": args.timesteps,
              "train_seed": args.train_seed,
              "tuning_seeds": seeds, "grid": grid, "rows": rows, "best": best, "hyperparameters": hyper,
              "train_flags": flags, "train_command": command}
    lines = [f"# Hyperparameter search: {args.algo.upper()} on {args.task}{settings}", "",
             f"{args.timesteps} env steps per combination, training seed {args.train_seed}, scored by the mean "
             f"return on tuning seeds {seeds[0]}..{seeds[-1]}.", "", "| hyperparameters | mean return |", "|---|---|"]
    lines += [f"| {slug(r['hyperparameters'])} | {r['mean_return']:.5g} |" for r in rows]
    lines += ["", f"Best: {slug(best['hyperparameters'])}. Train the verdict's runs with:", "", f"    {command}"]
    with atomic_directory(args.out) as work:
        write_json(work / "search.json", report)
        (work / "search.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
