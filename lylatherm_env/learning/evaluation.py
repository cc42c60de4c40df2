"""A trained policy against fixed baselines, on held-out seeds.

Controllers: the policy (deterministic); the paper's S1 and mu2/mu3/mu4 at ``kT = 0.03``
(unshielded: they are the paper's runs, whether or not the certificate covers them); and the
best constant ``kT`` under the policy's own environment (same law, same shield), chosen by mean
return on separate tuning seeds so that the held-out seeds judge it and the policy alike.
Every controller runs the same held-out seeds, so differences are paired by seed.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env import _core
from lylatherm_env.envs.vector import LyLAThermVectorEnv
from lylatherm_env.learning.controllers import ConstantKT, Controller, Policy
from lylatherm_env.learning.training import load
from lylatherm_env.presets import LAW_FIELDS, PAPER_K_T
from lylatherm_env.reproduce.statistics import format_summary, summarize
from lylatherm_env.tasks import Task

#: Per-episode metrics of the evaluation.
METRICS = ("rms_e", "rms_f", "off_rms", "return")


@dataclass
class Episodes:
    """Per-seed metrics of one controller, and the time series of its first seed."""

    name: str
    seeds: list[int]
    metrics: dict[str, list[float]] = field(default_factory=dict)
    diverged: list[bool] = field(default_factory=list)
    trace_t: list[float] = field(default_factory=list)
    trace_e: list[float] = field(default_factory=list)
    trace_k_t: list[float] = field(default_factory=list)


def run_episodes(controller: Controller, env_kwargs: dict[str, Any], seeds: list[int],
                 reset_options: dict[str, Any] | None = None, bar: tqdm | None = None) -> Episodes:
    """One episode per seed, all stepped together in the native batch."""
    envs = LyLAThermVectorEnv(len(seeds), **env_kwargs)
    points = _core.off_trajectory_points(envs.task.config)
    obs, _ = envs.reset(seed=list(seeds), options=reset_options)
    n = len(seeds)
    done = np.zeros(n, dtype=bool)
    returns = np.zeros(n)
    result = Episodes(controller.name, list(seeds), {m: [math.nan] * n for m in METRICS}, [False] * n)
    while not done.all():
        obs, rewards, terminated, truncated, info = envs.step(controller(obs))
        returns += np.where(done, 0.0, rewards)
        if not done[0]:
            result.trace_t.append(float(info["time"][0]))
            result.trace_e.append(float(info["rms_e"][0]))
            result.trace_k_t.append(float(info["k_t"][0]))
        for i in np.flatnonzero((terminated | truncated) & ~done).tolist():
            run = envs.sub_envs[i].run
            assert run is not None
            totals = run.totals()
            steps = max(totals["steps"], 1)
            result.metrics["rms_e"][i] = math.sqrt(totals["sum_e_sq"] / steps)
            result.metrics["rms_f"][i] = math.sqrt(totals["sum_f_sq"] / steps)
            result.metrics["off_rms"][i] = run.off_trajectory_rms(points) if not terminated[i] else math.nan
            result.metrics["return"][i] = float(returns[i])
            result.diverged[i] = bool(terminated[i])
        done |= terminated | truncated
        if bar is not None:
            bar.update(1)
    return result


def evaluate(run_dir: Path | str, out: Path | str | None = None, seeds: int = 16,
             first_seed: int = 10_000, sweep_seeds: int = 4, sweep_first_seed: int = 20_000,
             sweep_points: int = 8, progress: bool = True) -> dict[str, Any]:
    """Evaluates the policy of ``run_dir`` (see the module documentation); writes the report."""
    for name, value, low in (("seeds", seeds, 1), ("sweep_seeds", sweep_seeds, 1),
                             ("sweep_points", sweep_points, 2), ("first_seed", first_seed, 0),
                             ("sweep_first_seed", sweep_first_seed, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise _core.OutOfRangeError(f"{name} = {value!r} is out of range: allowed [{low}, inf)")
    run_dir = Path(run_dir)
    out = Path(out) if out is not None else run_dir / "evaluation"
    out.mkdir(parents=True, exist_ok=True)
    model, normalize, meta = load(run_dir)
    env_kwargs = dict(meta["env_kwargs"])
    task = Task(**env_kwargs)
    k_t_max = task.k_t_max
    law = dict(zip(LAW_FIELDS, task.default_law))
    steps_per_episode = math.ceil(task.config.steps / task.inner_steps)
    held_out = list(range(first_seed, first_seed + seeds))
    tuning = list(range(sweep_first_seed, sweep_first_seed + sweep_seeds))
    grid = [0.0] + list(np.geomspace(1e-3, k_t_max, sweep_points - 1))

    total = steps_per_episode * (len(grid) + 6)
    with tqdm(total=total, desc="evaluate", unit="step", disable=not progress) as bar:
        sweep = []
        for k in grid:
            c = ConstantKT(f"kT = {k:.4g}", float(k), task.action, law)
            sweep.append((float(np.mean(run_episodes(c, env_kwargs, tuning, bar=bar).metrics["return"])), c))
        best_return, best = max(sweep, key=lambda item: (np.nan_to_num(item[0], nan=-np.inf)))
        best.name = f"best constant kT = {best.k_t:.4g}"
        results = [run_episodes(Policy(f"policy ({meta['algo']})", model, normalize), env_kwargs,
                                held_out, bar=bar),
                   run_episodes(best, env_kwargs, held_out, bar=bar)]
        paper_kwargs = {**env_kwargs, "action_mode": "k_t", "shield": "off", "k_t_max": 2 * PAPER_K_T}
        for case, label in (("S1", "S1 (kT = 0)"), ("S2", "mu2, kT = 0.03"),
                            ("S3", "mu3, kT = 0.03"), ("S4", "mu4, kT = 0.03")):
            k_t = 0.0 if case == "S1" else PAPER_K_T
            c = ConstantKT(label, k_t, Task(**paper_kwargs).action)
            results.append(run_episodes(c, paper_kwargs, held_out, {"case": case}, bar=bar))

    policy, constant = results[0], results[1]
    report: dict[str, Any] = {
        "run": str(run_dir), "algo": meta["algo"], "timesteps": meta["total_timesteps"],
        "env_kwargs": env_kwargs, "held_out_seeds": held_out, "tuning_seeds": tuning,
        "sweep": [{"k_t": c.k_t, "mean_return": r} for r, c in sweep],
        "controllers": {r.name: {**{m: summarize(r.metrics[m]).as_dict() for m in METRICS},
                                 "diverged": int(sum(r.diverged))} for r in results},
        "policy_minus_best_constant": {
            m: summarize(np.asarray(policy.metrics[m]) - np.asarray(constant.metrics[m])).as_dict()
            for m in METRICS},
    }
    diff = report["policy_minus_best_constant"]["return"]
    report["verdict"] = (
        "the policy beats the best constant kT (return interval above 0)" if diff["low"] > 0 else
        "the best constant kT beats the policy (return interval below 0)" if diff["high"] < 0 else
        "no significant difference between the policy and the best constant kT")
    write(report, results, out)
    return report


def _fmt(s: dict[str, Any]) -> str:
    return format_summary(s, ".4g")


def markdown(report: dict[str, Any]) -> str:
    """The evaluation as Markdown tables."""
    lines = [f"# Evaluation of {report['run']} ({report['algo']}, {report['timesteps']} steps)", "",
             f"{len(report['held_out_seeds'])} held-out seeds; mean [95% interval].", "",
             "| controller | rms_e | rms_f | off_rms | return | diverged |", "|---|---|---|---|---|---|"]
    for name, entry in report["controllers"].items():
        lines.append(f"| {name} | " + " | ".join(_fmt(entry[m]) for m in METRICS)
                     + f" | {entry['diverged']} |")
    lines += ["", "Policy minus best constant kT, paired by seed:", "",
              "| rms_e | rms_f | off_rms | return |", "|---|---|---|---|",
              "| " + " | ".join(_fmt(report["policy_minus_best_constant"][m]) for m in METRICS) + " |",
              "", f"Verdict: {report['verdict']}.", "",
              "Constant-kT sweep on the tuning seeds (mean return): " + ", ".join(
                  f"{s['k_t']:.4g}: {s['mean_return']:.4g}" for s in report["sweep"]) + "."]
    return "\n".join(lines) + "\n"


def write(report: dict[str, Any], results: list[Episodes], out: Path) -> None:
    """``evaluation.md``, ``evaluation.json``, ``episodes.csv`` and ``evaluation.png``."""
    (out / "evaluation.md").write_text(markdown(report))
    (out / "evaluation.json").write_text(json.dumps(report, indent=1, default=float))
    with (out / "episodes.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["controller", "seed", *METRICS, "diverged"])
        for r in results:
            for i, seed in enumerate(r.seeds):
                writer.writerow([r.name, seed, *(repr(r.metrics[m][i]) for m in METRICS),
                                 int(r.diverged[i])])
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    figure = Figure(figsize=(9, 6), dpi=110)
    axes = figure.subplots(2, 1, sharex=True)
    for r in results:
        axes[0].plot(r.trace_t, r.trace_e, lw=1.0, label=r.name)
        axes[1].plot(r.trace_t, r.trace_k_t, lw=1.0, label=r.name)
    axes[0].set_yscale("log")
    axes[0].set_ylabel("rms |e| per interval")
    axes[1].set_ylabel("kT")
    axes[1].set_yscale("symlog", linthresh=1e-3)
    axes[1].set_xlabel("t (s)")
    axes[0].legend(fontsize=7)
    for ax in axes:
        ax.grid(alpha=0.3)
    figure.suptitle(f"held-out seed {report['held_out_seeds'][0]}")
    figure.tight_layout()
    figure.savefig(out / "evaluation.png")
