"""A trained policy against tuned baselines, on held-out seeds.

Controllers: the policy (deterministic), and the baselines of
:mod:`lylatherm_env.learning.baseline_table`, tuned on separate tuning seeds in the policy's own
task (same scenario, reward and shield): the best constant ``kT`` (a sweep with both ends of the
range), the best hand-designed schedule, the best constant with a robust modification, the
gain-matched deterministic controller, S1, the paper's laws at ``kT = 0.03``, and the open-loop
schedules of :mod:`lylatherm_env.learning.strongest` (the two-level step, the CMA-ES
piecewise-constant schedule, the refined decay). Every controller runs the same held-out seeds, so
differences are paired by seed; the verdict is stated per metric, against the best constant, the
best schedule, the robust baseline, each open-loop schedule and the strongest baseline (the
highest mean return on the tuning seeds).

Beside them, two replays of the policy on the same seeds: **does feedback matter?** (the policy
minus its own mean ``kT(t)`` played back open-loop, :mod:`lylatherm_env.learning.feedback`), and
**temperature against gain** (the policy minus its own actions replayed with the weight noise off:
the same ``kT``, so the same Ito compensation gain, without the noise).

With ``instances`` (``lylatherm evaluate --instances train|test|FILE``), every controller runs
each held-out seed on every one of those instances, the baselines are tuned on the task's
registered train instances (:mod:`lylatherm_env.learning.instance_scoring`), and the report adds
a table per instance beside the aggregate.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env._validation import as_count
from lylatherm_env.learning.baseline_table import baseline_table
from lylatherm_env.learning.baselines import steps_of
from lylatherm_env.learning.controllers import ConstantKT, Policy, Recorded, Replay
from lylatherm_env.learning.episodes import METRICS, SETTLING_TIME, Episodes, run_episodes
from lylatherm_env.learning.evaluation_report import (
    draw_figure,
    figure,
    learning_curve,
    markdown,
    running_quartiles,
    write,
)
from lylatherm_env.learning.feedback import mean_schedule, paired_difference, replay_open_loop, says
from lylatherm_env.learning.instance_scoring import per_instance, plan_of
from lylatherm_env.learning.run_folder import load
from lylatherm_env.learning.strongest import score_scale
from lylatherm_env.learning.verdict_runs import NOISE_METRICS, mean_trace
from lylatherm_env.outputs import atomic_directory, check_destination
from lylatherm_env.settings import (
    DEFAULT_TASK,
    FIRST_HELD_OUT_SEED,
    FIRST_TUNING_SEED,
    HELD_OUT_SEEDS,
    SWEEP_POINTS,
    TUNING_SEEDS,
)
from lylatherm_env.statistics import summarize
from lylatherm_env.tasks import Task
from lylatherm_env.threads import apply_threads, plan_threads

#: For each metric, whether larger is better.
LARGER_IS_BETTER = {"rms_e": False, "steady_rms_e": False, "rms_f": False, "off_rms": False, "return": True,
                    "mean_k_t": None, "max_theta_norm": None, "approximation_blown_up": False,
                    "cost": False, "violations": False}


def verdict(difference: dict[str, Any], metric: str, other: str) -> str:
    """What a paired policy-minus-``other`` interval of ``metric`` says."""
    better = LARGER_IS_BETTER[metric]
    if better is None or difference["n"] < 2:
        return "-"
    if difference["low"] > 0:
        return f"policy {'better' if better else 'worse'} than {other}"
    if difference["high"] < 0:
        return f"policy {'worse' if better else 'better'} than {other}"
    return "no significant difference"


def paired(policy: Episodes, other: Episodes) -> dict[str, Any]:
    """Policy minus ``other``, paired by seed, per metric."""
    return {m: summarize(np.asarray(policy.metrics[m]) - np.asarray(other.metrics[m])).as_dict() for m in METRICS}


def evaluate(run_dir: Path | str, out: Path | str | None = None, seeds: int = HELD_OUT_SEEDS,
             first_seed: int = FIRST_HELD_OUT_SEED, tuning_seeds: int = TUNING_SEEDS,
             tuning_first_seed: int = FIRST_TUNING_SEED, sweep_points: int = SWEEP_POINTS, progress: bool = True,
             open_loop: bool = True, open_loop_cache: Path | str | None = None, instances: Any = None,
             **deprecated: int) -> dict[str, Any]:
    """Evaluates the policy of ``run_dir`` (see the module documentation) and writes the report.

    Args:
        run_dir: A run folder written by ``lylatherm train`` (an unfinished one: its latest checkpoint).
        out: The report folder (None: ``run_dir/evaluation``).
        seeds: The held-out seeds, from ``first_seed`` on.
        first_seed: The first held-out seed.
        tuning_seeds: The seeds the baselines are tuned on, from ``tuning_first_seed`` on.
        tuning_first_seed: The first tuning seed.
        sweep_points: The constant ``kT`` values of the sweep, both ends of the range included.
        progress: Whether to show a progress bar.
        open_loop: Whether the open-loop baselines join the table.
        open_loop_cache: The cache folder of open-loop tunings run here (None: the default).
        instances: None (the task's own instance), ``"train"``, ``"test"`` or a CSV file: each
            held-out seed on every one of those instances, the baselines tuned on the task's
            registered train instances (:mod:`lylatherm_env.learning.instance_scoring`), and a
            table per instance beside the aggregate.
        **deprecated: ``sweep_seeds`` and ``sweep_first_seed``, the earlier names of
            ``tuning_seeds`` and ``tuning_first_seed`` (with a ``DeprecationWarning``).

    Returns:
        The report, as written to ``evaluation.json``.

    Raises:
        OutOfRangeError: A count out of its range (named, with the range).
        FileNotFoundError: ``run_dir`` holds no run.
    """
    renamed = {"sweep_seeds": "tuning_seeds", "sweep_first_seed": "tuning_first_seed"}
    for old in deprecated:
        if old not in renamed:
            raise TypeError(f"evaluate() got an unexpected keyword argument {old!r}")
        warnings.warn(f"evaluate({old}=...) is deprecated: use {renamed[old]}", DeprecationWarning, stacklevel=2)
    tuning_seeds = deprecated.get("sweep_seeds", tuning_seeds)
    tuning_first_seed = deprecated.get("sweep_first_seed", tuning_first_seed)
    for name, value, low in (("seeds", seeds, 2), ("tuning_seeds", tuning_seeds, 1),
                             ("sweep_points", sweep_points, 2), ("first_seed", first_seed, 0),
                             ("tuning_first_seed", tuning_first_seed, 0)):
        as_count(name, value, low=low)
    run_dir = Path(run_dir)
    out = Path(out) if out is not None else run_dir / "evaluation"
    check_destination(out)
    apply_threads(plan_threads())
    model, normalize, meta = load(run_dir)
    env_kwargs = dict(meta["env_kwargs"])
    held_out = list(range(first_seed, first_seed + seeds))
    tuning = list(range(tuning_first_seed, tuning_first_seed + tuning_seeds))
    task_id = meta.get("task", DEFAULT_TASK)
    plan = plan_of(task_id, instances)
    env, episodes = (env_kwargs, held_out) if plan is None else (plan.env(env_kwargs), plan.seeds(held_out))
    with tqdm(desc="evaluate", unit="step", disable=not progress) as bar:
        table = baseline_table(env_kwargs, tuning, held_out, sweep_points, task_id, open_loop, open_loop_cache,
                               bar=bar, instances=plan)
        recorded = Recorded(Policy(f"policy ({meta['algo']})", model, normalize))
        policy_episodes = run_episodes(recorded, env, episodes, bar=bar)
        replay = replay_open_loop(mean_trace(policy_episodes.trace_k_t), env, episodes, bar)
        noise_off = (None if env_kwargs.get("weight_noise") is False else
                     run_episodes(Replay("noise off", recorded, {"weight_noise": False}), env, episodes, bar))
    results = [policy_episodes, *table.episodes.values()]
    names = {"constant": "best constant kT", "schedule": "best schedule",
             "robust": "best constant + robust modification", "two_level": "two-level step",
             "cma": "CMA-ES schedule", "decay": "refined decay"}
    against = {label: paired(policy_episodes, table.episodes[key]) for key, label in names.items()
               if key in table.episodes}
    against["strongest baseline"] = paired(policy_episodes, table.episodes[table.strongest])
    feedback = paired_difference(policy_episodes.metrics["return"], replay.metrics["return"]).as_dict()
    baselines = table.classic
    report: dict[str, Any] = {
        "run": str(run_dir), "algo": meta["algo"], "timesteps": meta["total_timesteps"],
        "task": task_id, "env_kwargs": env_kwargs,
        "held_out_seeds": held_out, "tuning_seeds": tuning,
        "episode_steps": steps_of(env_kwargs),
        "sweep": [{"k_t": c.k_t, "mean_return": r} for c, r in baselines.sweep.scores if isinstance(c, ConstantKT)],
        "schedules": [{"name": c.name, "mean_return": r} for c, r in baselines.schedules.scores],
        "robust_modifications": [{"name": c.name, "mean_return": r} for c, r in baselines.robust.scores],
        "baselines": table.as_dict(), "strongest_baseline": table.row(table.strongest).name,
        "controllers": {r.name: {**{m: summarize(r.metrics[m]).as_dict() for m in METRICS},
                                 "diverged": int(sum(r.diverged))} for r in results},
        "policy_minus": against,
        "verdicts": {other: {m: verdict(d[m], m, other) for m in METRICS} for other, d in against.items()},
        "feedback": {"policy": summarize(policy_episodes.metrics["return"]).as_dict(),
                     "open_loop": summarize(replay.metrics["return"]).as_dict(),
                     "policy_minus_open_loop": feedback, "says": says(feedback),
                     "open_loop_returns": [float(v) for v in replay.metrics["return"]],
                     "mean_k_t": list(mean_schedule(mean_trace(policy_episodes.trace_k_t)))},
        "noise_minus_no_noise": None if noise_off is None else {
            m: summarize(np.asarray(policy_episodes.metrics[m]) - np.asarray(noise_off.metrics[m])).as_dict()
            for m in NOISE_METRICS},
    }
    if plan is not None:
        _, scale, _ = score_scale(table.episodes["constant"].metrics["return"],
                                  table.episodes[table.strongest].metrics["return"])
        report["instances"] = {**plan.as_dict(open_loop), "says": plan.says(open_loop)}
        report["per_instance"] = per_instance(plan, [policy_episodes.metrics["return"]],
                                              {r.key: table.episodes[r.key].metrics["return"] for r in table.rows},
                                              "constant", scale)
    report["verdict"] = report["verdicts"]["best constant kT"]["return"]
    report["reward"] = Task(**env_kwargs).reward.describe()
    report["settling_time"] = SETTLING_TIME
    with atomic_directory(out) as work:
        write(report, results, work)
    return report


#: The report writers live in :mod:`lylatherm_env.learning.evaluation_report`; their names here
#: are kept for the code that imports them from this module.
__all__ = ["LARGER_IS_BETTER", "draw_figure", "evaluate", "figure", "learning_curve", "markdown", "paired",
           "running_quartiles", "verdict", "write"]
