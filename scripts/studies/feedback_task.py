"""A task where feedback must matter: LyLATherm-NoiseLevel-v0's per-level oracle against one schedule (issue 50).

    python scripts/studies/feedback_task.py                       # the baselines, in full
    python scripts/studies/feedback_task.py --runs runs/feedback  # and the trained runs' verdict
    python scripts/studies/feedback_task.py --short               # the whole pipeline, tiny (a test runs it)

``LyLATherm-NoiseLevel-v0`` draws each episode's ``sensor_noise_std`` from seven log-spaced levels
(0.001 to 0.03). Is there anything for feedback to gain? The study scores one grid of open-loop
schedules (the two-level step of :func:`lylatherm_env.learning.open_loop_schedules.two_level_step`:
``k_t_max`` for ``k`` intervals, then a constant; ``k = 0`` is the constant) on every level, each on
the same tuning seeds (an env with the level fixed, which is the task's episode bit for bit: the
draw has its own stream). Then:

- **the per-level oracle**: for each level the grid's best schedule on that level (the upper bound
  an agent that knew the level could reach with a schedule of this family; a cheaper oracle than
  CMA-ES per level, said in the report);
- **the single schedule**: the grid's best on the mean over the levels (the uniform draw's
  expected return); and CMA-ES's piecewise-constant schedule
  (:func:`lylatherm_env.learning.open_loop.cma_schedule`) on the task itself, warm-started at it;
- both scored on the held-out seeds, the oracle at each seed's drawn level, paired by seed: the
  oracle minus the best single schedule with a 95% t-interval (the margin feedback could gain).

How much the observation tells of the level: per held-out episode of the single schedule, the
median jump of the observed error between intervals after 1 s, and one observation's ``|e|``
at 5 s; the R^2 of ``log s`` on their logs.

With ``--runs``: every run (``ppo-*/seed-*``, ``sac-*/seed-*``) on the same held-out seeds, its
paired difference against the best single schedule and against the oracle, and the feedback test
of :mod:`lylatherm_env.learning.feedback` (the policy minus its own mean ``kT(t)`` open-loop).

Writes ``feedback_task.json`` and ``feedback_task.md`` into ``--out``; the baselines are cached in
``--cache`` (keyed by their settings), so a second call with ``--runs`` reuses them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env.envs.vector import LyLAThermVectorEnv
from lylatherm_env.learning.episodes import run_episodes
from lylatherm_env.learning.feedback import feedback_test, paired_difference
from lylatherm_env.learning.open_loop import cma_schedule
from lylatherm_env.learning.open_loop_schedules import (
    OpenLoop,
    episode_steps,
    knot_starts,
    returns_of,
    step_as_knots,
    task_of,
    two_level_step,
)
from lylatherm_env.learning.training import read_meta
from lylatherm_env.outputs import atomic_write, write_json_atomically
from lylatherm_env.statistics import format_summary, summarize
from lylatherm_env.tasks.noise_levels import FIELD
from lylatherm_env.tasks.registry import TASKS, task_kwargs

ROOT = Path(__file__).resolve().parents[2]
TASK = "LyLATherm-NoiseLevel-v0"

PLANS: dict[str, dict[str, Any]] = {
    "full": {"ks": [0, 1, 3], "points": 8, "low": 0.02, "tuning_seeds": 4, "tuning_first_seed": 20_000,
             "seeds": 28, "first_seed": 10_000, "knots": 10, "cma_budget": 25, "popsize": 8,
             "cma_tuning_seeds": 14, "cma_sigma0": 0.05, "env": {}},
    "short": {"ks": [0, 1], "points": 2, "low": 0.1, "tuning_seeds": 1, "tuning_first_seed": 20_000,
              "seeds": 3, "first_seed": 10_000, "knots": 3, "cma_budget": 5, "popsize": 4,
              "cma_tuning_seeds": 2, "cma_sigma0": 0.05, "env": {"t_f": 0.5, "control_interval": 0.05}},
}


def level_kwargs(env: dict[str, Any], level: float) -> dict[str, Any]:
    """The task's arguments with ``sensor_noise_std`` fixed at ``level`` and no draw."""
    out = {k: v for k, v in env.items() if k != "noise_levels"}
    out[FIELD] = level
    return out


def drawn_levels(env: dict[str, Any], seeds: list[int]) -> list[float]:
    """The level the task draws at each seed (the reset info's instance)."""
    envs = LyLAThermVectorEnv(len(seeds), **env)
    _, info = envs.reset(seed=seeds)
    return [float(v) for v in info["instance"][FIELD]]


def observed_information(env: dict[str, Any], schedule: OpenLoop, seeds: list[int]) -> dict[str, Any]:
    """How well one episode's observations tell its level: R^2 of ``log s`` on two features."""
    envs = LyLAThermVectorEnv(len(seeds), **{**env, "action_mode": "k_t"})
    obs, info = envs.reset(seed=seeds)
    levels = np.log(np.asarray(info["instance"][FIELD], float))
    task = envs.task
    e = task.observation.slices["e"]
    trace = []
    done = np.zeros(len(seeds), bool)
    while not done.all():
        trace.append(obs[:, e].astype(float).copy())
        obs, _, terminated, truncated, _ = envs.step(schedule(obs, task))
        done |= terminated | truncated
    steps = np.asarray(trace)  # (intervals, n, dimension)
    after = int(round(1.0 / task.control_interval))
    jumps = np.median(np.linalg.norm(np.diff(steps[after:], axis=0), axis=2), axis=0)
    snapshot = np.linalg.norm(steps[min(int(round(5.0 / task.control_interval)), len(steps) - 1)], axis=1)

    def r2(feature: np.ndarray) -> float:
        x = np.log(np.maximum(feature, 1e-300))
        if np.std(x) == 0 or np.std(levels) == 0:
            return float("nan")
        return float(np.corrcoef(x, levels)[0, 1] ** 2)

    return {"median_jump_r2": r2(jumps), "snapshot_abs_e_r2": r2(snapshot), "episodes": len(seeds)}


def baselines(plan: dict[str, Any], progress: bool) -> dict[str, Any]:
    """The grid on every level, the oracle and the single schedules, on the held-out seeds."""
    env = {**task_kwargs(TASKS[TASK], {}), **plan["env"]}
    levels = list(env["noise_levels"])
    task = task_of(level_kwargs(env, levels[0]))
    steps = episode_steps(task)
    grid = [float(v) for v in task.k_t_max * np.geomspace(plan["low"], 1.0, plan["points"])]
    candidates = [two_level_step(task, k, v) for k in plan["ks"] for v in grid]
    tuning = list(range(plan["tuning_first_seed"], plan["tuning_first_seed"] + plan["tuning_seeds"]))
    held_out = list(range(plan["first_seed"], plan["first_seed"] + plan["seeds"]))
    started = time.perf_counter()
    total = (len(candidates) * len(levels) * len(tuning) + plan["cma_budget"] * plan["cma_tuning_seeds"]
             + 4 * len(held_out)) * steps
    bar = tqdm(total=total, unit="step", desc="feedback task baselines", disable=not progress, file=sys.stderr)
    scores = np.stack([returns_of(candidates, level_kwargs(env, s), tuning, bar) for s in levels], axis=1)
    means = np.nan_to_num(scores, nan=-np.inf).mean(axis=2)  # (candidates, levels)
    per_level = [int(np.argmax(means[:, j])) for j in range(len(levels))]
    single = int(np.argmax(means.mean(axis=1)))
    cma_seeds = list(range(plan["tuning_first_seed"] + 1000, plan["tuning_first_seed"] + 1000
                           + plan["cma_tuning_seeds"]))
    starts = knot_starts(steps, plan["knots"])
    warm = candidates[single]
    assert isinstance(warm, OpenLoop)
    x0 = step_as_knots(warm, starts) if plan["ks"] and all(k in starts for k in plan["ks"]) else None
    cma = cma_schedule(env, cma_seeds, knots=plan["knots"], budget=plan["cma_budget"], x0=x0,
                       sigma0=plan["cma_sigma0"], popsize=plan["popsize"], bar=bar)
    drawn = drawn_levels(env, held_out)
    single_ep = run_episodes(candidates[single], env, held_out, bar=bar)
    cma_ep = run_episodes(cma.best, env, held_out, bar=bar)
    oracle = np.full(len(held_out), np.nan)
    for j, s in enumerate(levels):
        at = [i for i, d in enumerate(drawn) if d == s]
        if at:
            got = run_episodes(candidates[per_level[j]], level_kwargs(env, s), [held_out[i] for i in at], bar=bar)
            oracle[at] = got.metrics["return"]
    bar.close()
    single_returns = np.asarray(single_ep.metrics["return"], float)
    cma_returns = np.asarray(cma_ep.metrics["return"], float)
    # CMA-ES starts at the grid's single best and keeps the best it evaluated on its tuning seeds,
    # the warm start included: it is the single schedule the runs are judged against.
    best_single = "cma" if x0 is not None else "two_level"
    chosen = cma_returns if best_single == "cma" else single_returns
    info = observed_information(env, candidates[single], held_out)  # type: ignore[arg-type]
    return {
        "task": TASK, "levels": levels, "plan": plan, "tuning_seeds": tuning, "held_out_seeds": held_out,
        "grid": {"k": plan["ks"], "k_t": grid, "candidates": len(candidates),
                 "episodes": int(scores.size), "oracle": "the best two-level step (constant included) of the grid "
                 "per level, on the tuning seeds: a cheaper oracle than CMA-ES per level"},
        "tuning": [{"level": s, "best": candidates[per_level[j]].name, "best_score": float(means[per_level[j], j]),
                    "single_score": float(means[single, j])} for j, s in enumerate(levels)],
        "single": {"name": candidates[single].name, "tuning_score": float(means[single].mean()),
                   "returns": single_returns.tolist(), "return": summarize(single_returns).as_dict()},
        "cma": {**{k: v for k, v in cma.as_dict().items() if k != "candidates"}, "returns": cma_returns.tolist(),
                "return": summarize(cma_returns).as_dict()},
        "best_single": best_single, "drawn_levels": drawn,
        "oracle": {"returns": oracle.tolist(), "return": summarize(oracle).as_dict(),
                   "schedules": {str(s): candidates[per_level[j]].name for j, s in enumerate(levels)},
                   "k_and_k_t": {str(s): [plan["ks"][per_level[j] // len(grid)], grid[per_level[j] % len(grid)]]
                                 for j, s in enumerate(levels)}},
        "oracle_minus_single": paired_difference(oracle, chosen).as_dict(),
        "oracle_minus_two_level": paired_difference(oracle, single_returns).as_dict(),
        "per_level_gain": {str(s): float(means[per_level[j], j] - means[single, j]) for j, s in enumerate(levels)},
        "observation": info, "seconds": time.perf_counter() - started,
    }


def cached_feedback_test(run: Path, seeds: list[int], folder: Path, progress: bool) -> dict[str, Any]:
    """:func:`feedback_test` of ``run``, cached in ``folder`` (keyed by the run, its steps and the seeds)."""
    key = {"run": str(run.resolve()), "timesteps": read_meta(run).get("total_timesteps"), "seeds": list(seeds)}
    path = folder / f"{run.parent.name}-{run.name}.json"
    if path.exists():
        saved = json.loads(path.read_text())
        if saved.get("key") == key:
            return saved["value"]
    bar = tqdm(desc=f"{run.parent.name}/{run.name}", unit="step", disable=not progress, file=sys.stderr)
    test = feedback_test(run, seeds, bar)
    bar.close()
    folder.mkdir(parents=True, exist_ok=True)
    write_json_atomically(path, {"key": key, "value": test})
    return test


def run_rows(runs: list[Path], base: dict[str, Any], folder: Path, progress: bool) -> list[dict[str, Any]]:
    """Every run on the held-out seeds: against the best single schedule, the oracle, its replay."""
    seeds = base["held_out_seeds"]
    single = np.asarray(base["cma" if base["best_single"] == "cma" else "single"]["returns"], float)
    oracle = np.asarray(base["oracle"]["returns"], float)
    rows = []
    for run in runs:
        test = cached_feedback_test(run, seeds, folder, progress)
        policy = np.asarray(test["policy_returns"], float)
        rows.append({"run": str(run), "algo": test["algo"], "training_seed": test["training_seed"],
                     "timesteps": test["timesteps"], "policy": test["policy"],
                     "minus_single": paired_difference(policy, single).as_dict(),
                     "minus_oracle": paired_difference(policy, oracle).as_dict(),
                     "minus_open_loop": test["policy_minus_open_loop"], "says": test["says"],
                     "k_t_spread": test["k_t_spread"], "policy_returns": policy.tolist()})
    return rows


def algo_rows(rows: list[dict[str, Any]], base: dict[str, Any]) -> list[dict[str, Any]]:
    """Per algorithm: the mean over its runs, paired by seed, against the single schedule and the oracle."""
    single = np.asarray(base["cma" if base["best_single"] == "cma" else "single"]["returns"], float)
    oracle = np.asarray(base["oracle"]["returns"], float)
    out = []
    for algo in sorted({r["algo"] for r in rows}):
        mine = np.mean([r["policy_returns"] for r in rows if r["algo"] == algo], axis=0)
        out.append({"algo": algo, "runs": sum(r["algo"] == algo for r in rows), "policy": summarize(mine).as_dict(),
                    "minus_single": paired_difference(mine, single).as_dict(),
                    "minus_oracle": paired_difference(mine, oracle).as_dict()})
    return out


def markdown(result: dict[str, Any]) -> str:
    """The report."""
    base = result["baselines"]
    f = format_summary
    lines = [f"# {TASK}: does feedback have anything to gain?", "",
             f"Levels of sensor_noise_std: {', '.join(f'{s:.3g}' for s in base['levels'])} (uniform draw).",
             f"Grid: k in {base['grid']['k']} x {len(base['grid']['k_t'])} kT (geometric), "
             f"{base['grid']['candidates']} schedules, each on every level x {len(base['tuning_seeds'])} tuning seeds "
             f"({base['grid']['episodes']} episodes). Oracle: {base['grid']['oracle']}.",
             f"CMA-ES: {base['cma']['evaluations']} schedules x {len(base['cma']['tuning_seeds'])} tuning seeds "
             f"of the task, warm-started at the grid's single best.",
             f"Held-out seeds {base['held_out_seeds'][0]}-{base['held_out_seeds'][-1]} "
             f"({len(base['held_out_seeds'])}); mean and 95% t-interval.", "",
             "| level | oracle schedule (tuning) | its tuning score | the single's | gain |", "|---|---|---|---|---|"]
    for row in base["tuning"]:
        lines.append(f"| {row['level']:.3g} | {row['best']} | {row['best_score']:.4f} | {row['single_score']:.4f} | "
                     f"{row['best_score'] - row['single_score']:+.4f} |")
    lines += ["", "| held out | return |", "|---|---|",
              f"| per-level oracle | {f(base['oracle']['return'])} |",
              f"| single two-level step ({base['single']['name']}) | {f(base['single']['return'])} |",
              f"| single CMA-ES schedule | {f(base['cma']['return'])} |", "",
              f"Oracle minus the best single schedule ({base['best_single']}, chosen on tuning): "
              f"{f(base['oracle_minus_single'])}; minus the single two-level step: "
              f"{f(base['oracle_minus_two_level'])}.", "",
              f"What one episode's observations say of the level (R^2 of log s, {base['observation']['episodes']} "
              f"episodes): the median jump of the observed e after 1 s {base['observation']['median_jump_r2']:.3f}; "
              f"one observation's |e| at 5 s {base['observation']['snapshot_abs_e_r2']:.3f}.", ""]
    if result.get("runs"):
        lines += ["## The trained runs", "",
                  "| run | steps | return | minus single | minus oracle | minus its own mean kT(t) open-loop |",
                  "|---|---|---|---|---|---|"]
        for r in result["runs"]:
            lines.append(f"| {r['algo']} seed {r['training_seed']} | {r['timesteps']} | {f(r['policy'])} | "
                         f"{f(r['minus_single'])} | {f(r['minus_oracle'])} | {f(r['minus_open_loop'])} "
                         f"({r['says']}) |")
        lines += ["", "| algorithm (mean over runs, paired by seed) | return | minus single | minus oracle |",
                  "|---|---|---|---|"]
        for a in result["algos"]:
            lines.append(f"| {a['algo']} ({a['runs']} runs) | {f(a['policy'])} | {f(a['minus_single'])} | "
                         f"{f(a['minus_oracle'])} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="the whole pipeline, tiny")
    parser.add_argument("--runs", type=Path, default=None, help="a folder of ppo-*/seed-* and sac-*/seed-* runs")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "data" / "feedback_task")
    parser.add_argument("--cache", type=Path, default=ROOT / "results" / "feedback_task_cache.json")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--runs-only", action="store_true",
                        help="only the runs' feedback tests, into the cache (the baselines may still be running)")
    args = parser.parse_args(argv)
    plan = PLANS["short" if args.short else "full"]
    folder = args.cache.parent / (args.cache.stem + "_runs")
    if args.runs_only:
        seeds = list(range(plan["first_seed"], plan["first_seed"] + plan["seeds"]))
        for run in sorted([*args.runs.glob("ppo-*/seed-*"), *args.runs.glob("sac-*/seed-*")]):
            if read_meta(run).get("status") == "finished":
                cached_feedback_test(run, seeds, folder, not args.no_progress)
        return 0
    key = json.loads(json.dumps(plan))
    base = None
    if args.cache.exists():
        saved = json.loads(args.cache.read_text())
        base = saved["value"] if saved.get("key") == key else None
    if base is None:
        base = baselines(plan, not args.no_progress)
        args.cache.parent.mkdir(parents=True, exist_ok=True)
        write_json_atomically(args.cache, {"key": key, "value": base})
    result: dict[str, Any] = {"baselines": base}
    if args.runs is not None:
        runs = sorted([*args.runs.glob("ppo-*/seed-*"), *args.runs.glob("sac-*/seed-*")])
        result["runs"] = run_rows(runs, base, folder, not args.no_progress)
        result["algos"] = algo_rows(result["runs"], base)
    args.out.mkdir(parents=True, exist_ok=True)
    write_json_atomically(args.out / "feedback_task.json", result)
    text = markdown(result)
    atomic_write(args.out / "feedback_task.md", lambda path: Path(path).write_text(text))
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
