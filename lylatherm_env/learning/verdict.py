"""``lylatherm verdict``: trained runs aggregated across training seeds.

The way the field asks (Agarwal et al., "Deep RL at the edge of the statistical precipice",
NeurIPS 2021; ``rliable``).

    lylatherm verdict RUN [RUN ...] [--seeds 16] [--tuning-seeds 4] [--out verdict]

The runs are ``lylatherm train`` folders (``lylatherm train --seeds 0 1 2 3 4`` writes one per
seed), grouped by task and algorithm. Per task, every non-learned baseline of
``lylatherm_env.learning.baseline_table`` is tuned once on the tuning seeds (the best constant
``kT``, the best hand schedule, the best constant with a robust modification, the gain-matched
S1, S1, the paper's laws, and the open-loop schedules of issue 50: the two-level step, the
CMA-ES piecewise-constant schedule and the refined decay, read from their committed tunings where
those match, else tuned here; see ``lylatherm_env.learning.strongest``), and every run's policy
and every baseline run the same held-out seeds. Each run gets a **normalised score** per task:

    score = (R_policy - R_constant) / (R_strongest - R_constant)

with ``R`` the mean held-out return, ``R_constant`` the best constant ``kT`` and
``R_strongest`` the **strongest non-learned baseline**: the baseline of the highest mean return
on the tuning seeds (chosen there, never on the held-out seeds). 0 is the best constant, 1 the
strongest baseline; a score above 1 beats every baseline. Where the strongest baseline does not
beat the constant significantly on the held-out seeds (its paired 95% interval includes 0, as in
the paper's task), the scale is noise; the score is then the raw return difference
``R_policy - R_constant`` and says so ("raw").

**Does feedback matter?** Every run's policy is also compared with its own mean ``kT(t)`` (its
applied ``kT``, interval by interval, averaged over the held-out seeds) played back open-loop on
the same seeds in the run's own environment (``lylatherm_env.learning.feedback``): the paired
difference policy minus replay, per run and per row (averaged over the row's runs), is what the
policy's use of the observation is worth.

Reported per task and algorithm, from ``rliable``: the IQM and the mean of the scores with
stratified bootstrap 95% intervals over training runs, the probability of improvement over the
best constant and over the best baseline (each run's mean return against the baseline's, with
its bootstrap interval), and the performance profile (the fraction of runs whose score exceeds
``tau``). Beside them, per task, the paired held-out difference policy minus each baseline,
averaged over runs. Beside them, the runs' learning curves and whether they have flattened by
the end of the budget (:mod:`lylatherm_env.learning.curves`), and the ``lylatherm train``
command that trained each row's runs, with their budget (read back from their
``training.json``). Writes ``verdict.md``, ``verdict.json``, ``verdict.png``,
``learning_curves.png`` and ``k_t.png``, the ``kT`` trajectory each run applies (its mean over the
held-out seeds, interval by interval) beside the baselines': what the runs learned to do.

**Temperature against gain.** Every run's policy is also replayed on the same seeds with its own
actions and the weight noise off (``weight_noise=False``): the same ``kT`` trajectory, so the
same Ito compensation gain, without the noise. The paired difference (noise on minus off) of the
return and of the tracking and off-trajectory errors says per task and algorithm whether the
weight noise helps, hurts or does nothing. And runs trained on the gain directly (``lylatherm train
--set weight_noise=false``: the deterministic loop, in which ``kT`` sets the Ito compensation
gain and nothing else, the variant "``<algo>-gain``") join their task's verdict on the same
baselines and scale; each algorithm trained both ways gets the difference of the run-mean
held-out returns (temperature minus gain) with a stratified bootstrap interval over both sets of
runs, and the probability that a temperature run beats a gain run, from ``rliable``.

The bootstrap intervals of each task are drawn from streams of its own (seeded 0 and 1), so a
verdict gives the same bits every time, and a task's the same alone or beside other tasks.

``--instances train|test|FILE``: every run and baseline runs each held-out seed on every one of
those instances, the baselines tuned on the task's registered train instances
(``lylatherm_env.learning.instance_scoring``); each row gets a table per instance (the score's IQM
over runs, the paired differences against every baseline) beside the aggregate.

Each run's held-out episodes are cached in the run folder (``verdict_episodes.json``, keyed by
its step count and the seeds), so a verdict over more runs re-evaluates only the new ones.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env._validation import as_count
from lylatherm_env.learning.baseline_table import baseline_table
from lylatherm_env.learning.bootstrap import MissingRliableError
from lylatherm_env.learning.bootstrap import interval_estimates as _interval_estimates
from lylatherm_env.learning.bootstrap import rliable as _rliable
from lylatherm_env.learning.curves import learning_curves
from lylatherm_env.learning.episodes import Episodes
from lylatherm_env.learning.feedback import row_feedback
from lylatherm_env.learning.instance_scoring import InstancePlan, per_instance, plan_of
from lylatherm_env.learning.options import row_commands
from lylatherm_env.learning.run_folder import read_meta
from lylatherm_env.learning.strongest import normalised_score, score_scale
from lylatherm_env.learning.verdict_runs import (
    CACHE,
    NOISE_METRICS,
    group_runs,
    label_of,
    mean_trace,
    padded,
    policy_episodes,
    task_env_kwargs,
    trained_on_the_gain,
)
from lylatherm_env.settings import (
    BOOTSTRAP_REPS,
    FIRST_HELD_OUT_SEED,
    FIRST_TUNING_SEED,
    HELD_OUT_SEEDS,
    SWEEP_POINTS,
    TUNING_SEEDS,
)
from lylatherm_env.statistics import summarize
from lylatherm_env.threads import apply_threads, plan_threads

#: The thresholds of the performance profile, in normalised score (steps of 0.01).
PROFILE_TAUS = np.linspace(-1.0, 2.0, 301)

def verdict(runs: list[Path | str], seeds: int = HELD_OUT_SEEDS, first_seed: int = FIRST_HELD_OUT_SEED,
            tuning_seeds: int = TUNING_SEEDS, tuning_first_seed: int = FIRST_TUNING_SEED,
            sweep_points: int = SWEEP_POINTS, reps: int = BOOTSTRAP_REPS, progress: bool = True,
            open_loop: bool = True, open_loop_cache: Path | str | None = None, instances: Any = None) -> dict[str, Any]:
    """The verdict over ``runs`` (see the module).

    Args:
        runs: Run folders written by ``lylatherm train``, finished.
        seeds: The held-out seeds, from ``first_seed`` on.
        first_seed: The first held-out seed.
        tuning_seeds: The seeds the baselines are tuned on, from ``tuning_first_seed`` on.
        tuning_first_seed: The first tuning seed.
        sweep_points: The constant ``kT`` values of the sweep, both ends of the range included.
        reps: The bootstrap resamples.
        progress: Whether to show a progress bar.
        open_loop: Whether the open-loop baselines join the table (and may be the strongest).
        open_loop_cache: The cache folder of open-loop tunings run here (None: the default).
        instances: None (the task's own instance), ``"train"``, ``"test"`` or a CSV file: the
            held-out episodes run each seed on every one of those instances, the baselines tuned
            on the task's registered train instances (:mod:`lylatherm_env.learning.instance_scoring`),
            and each row is also reported per instance.

    Returns:
        The verdict as a JSON-ready dict.

    Raises:
        MissingRliableError: rliable is not installed.
        RunFolderError: A run that has not finished, or runs of one task with different arguments.
    """
    library, metrics = _rliable()
    for name, value, low in (("seeds", seeds, 2), ("tuning_seeds", tuning_seeds, 1), ("reps", reps, 10),
                             ("sweep_points", sweep_points, 2), ("first_seed", first_seed, 0),
                             ("tuning_first_seed", tuning_first_seed, 0)):
        as_count(name, value, low=low)
    paths = [Path(r) for r in runs]
    groups = group_runs(paths)
    apply_threads(plan_threads())
    held_out = list(range(first_seed, first_seed + seeds))
    tuning = list(range(tuning_first_seed, tuning_first_seed + tuning_seeds))
    report: dict[str, Any] = {"held_out_seeds": held_out, "tuning_seeds": tuning, "reps": reps, "tasks": {}}
    with tqdm(desc="verdict", unit="step", disable=not progress) as bar:
        for task, algos in groups.items():
            # Each task's intervals from streams of their own, so that a task's verdict is the same
            # bits alone or beside other tasks (one verdict per task merges into the verdict of all).
            rng = np.random.RandomState(0)
            schedule_rng = np.random.RandomState(1)  # the schedules' difference (temperature_against_gain)
            env_kwargs = task_env_kwargs(read_meta(next(iter(algos.values()))[0]))
            plan = plan_of(task, instances)
            table = baseline_table(env_kwargs, tuning, held_out, sweep_points, task, open_loop, open_loop_cache,
                                   bar=bar, instances=plan)
            constant, best = table.episodes["constant"], table.episodes[table.strongest]
            normalised, scale, gap = score_scale(constant.metrics["return"], best.metrics["return"])
            entry: dict[str, Any] = {
                "env_kwargs": env_kwargs, "best_constant": constant.name, "best_baseline": best.name,
                "baselines": table.as_dict(),
                "baseline_returns": {e.name: summarize(e.metrics["return"]).as_dict()
                                     for e in table.episodes.values()},
                "best_minus_constant": gap, "normalised": normalised, "scale": scale,
                "k_t_time": list(constant.trace_t),
                "baseline_k_t": {e.name: mean_trace(e.trace_k_t) for e in (constant, best)}, "algorithms": {},
                "instances": None if plan is None else {**plan.as_dict(open_loop), "says": plan.says(open_loop)}}
            baseline_runs = {"best constant": constant, "best baseline": best}
            others = {r.name: table.episodes[r.key] for r in table.rows if r.key not in ("constant", table.strongest)}
            for algo, algo_runs in algos.items():
                entry["algorithms"][algo] = _row_entry(library, metrics, algo_runs, held_out, entry, baseline_runs,
                                                       reps, rng, bar, others, plan)
                if plan is not None:
                    every = {r.key: table.episodes[r.key].metrics["return"] for r in table.rows}
                    entry["algorithms"][algo]["per_instance"] = per_instance(
                        plan, entry["algorithms"][algo]["episode_returns"], every, "constant", scale, library,
                        metrics, reps, rng)
            entry["temperature_against_gain"] = {
                algo: temperature_against_gain(library, metrics, entry["algorithms"][algo],
                                               entry["algorithms"][f"{algo}-gain"], scale, reps, rng, schedule_rng)
                for algo in algos if f"{algo}-gain" in algos}
            report["tasks"][task] = entry
    return report


def _row_entry(library: Any, metrics: Any, runs: list[Path], held_out: list[int], task: dict[str, Any],
               baselines: dict[str, Episodes], reps: int, rng: np.random.RandomState,
               bar: tqdm | None, others: dict[str, Episodes] | None = None,
               plan: InstancePlan | None = None) -> dict[str, Any]:
    """One row of a task's verdict.

    One row of a task's verdict (one algorithm, trained one way): its runs' scores on the
    task's scale (``task``'s ``scale`` and ``normalised``), their IQM and mean, the probability of
    improvement over each of ``baselines`` (the best constant and the best baseline, run on the
    held-out seeds), the performance profile, the paired differences, the weight noise's effect
    (replayed), the ``kT`` each run applies, the learning curves and the commands. The intervals
    are drawn from ``rng`` in this order, so a verdict gives the same bits every time.
    """
    r_constant = float(np.mean(baselines["best constant"].metrics["return"]))
    scale, normalised = task["scale"], task["normalised"]
    episodes = [policy_episodes(run, held_out, bar, plan) for run in runs]
    per_run = [np.asarray(e["policy"]["return"]) for e in episodes]
    scores = np.array([[normalised_score(float(np.mean(r)), r_constant, scale)] for r in per_run])  # (runs, 1)
    point, interval = _interval_estimates(
        library, {"s": scores}, lambda s: np.array([metrics.aggregate_iqm(s), metrics.aggregate_mean(s)]),
        reps=reps, random_state=rng)
    # Probability of improvement over a baseline: each run's mean held-out return against the
    # baseline's (one deterministic controller: one "run").
    means = np.array([[float(np.mean(r))] for r in per_run])
    improvement = {}
    for label, baseline in baselines.items():
        other = np.full_like(means, float(np.mean(baseline.metrics["return"])))
        p, p_interval = _interval_estimates(library, {"p": [means, other]}, metrics.probability_of_improvement,
                                            reps=reps, random_state=rng)
        low, high = np.ravel(p_interval["p"])[:2]
        improvement[label] = {"mean": float(np.ravel(p["p"])[0]), "low": float(low), "high": float(high)}
    # The performance profile (the score distribution, rliable's `score_distributions`: the
    # fraction of runs whose score exceeds tau) with its stratified bootstrap band.
    fraction, band = _interval_estimates(library, {"s": scores}, lambda s: library.score_distributions(s, PROFILE_TAUS),
                                         reps=reps, random_state=rng)
    paired = {label: summarize(np.mean([r - np.asarray(b.metrics["return"]) for r in per_run], axis=0)).as_dict()
              for label, b in baselines.items()}
    against = {name: summarize(np.mean([r - np.asarray(b.metrics["return"]) for r in per_run], axis=0)).as_dict()
               for name, b in (others or {}).items()}
    # The weight noise's effect: the policy minus its own kT trajectory replayed with the noise
    # off, paired by held-out seed, averaged over runs (None for a run trained on the gain: it
    # has no noise to turn off).
    noise = None if "noise off" not in episodes[0] else {
        m: summarize(np.mean([np.asarray(e["policy"][m]) - np.asarray(e["noise off"][m]) for e in episodes],
                             axis=0)).as_dict() for m in NOISE_METRICS}
    metas = [read_meta(run) for run in runs]
    budget = min(int(m["total_timesteps"]) for m in metas)
    return {
        "runs": [str(r) for r in runs], "training_seeds": [m.get("seed") for m in metas],
        "commands": row_commands(runs),
        "timesteps": sorted({int(m["total_timesteps"]) for m in metas}),
        "run_scores": scores[:, 0].tolist(), "run_returns": means[:, 0].tolist(),
        **({} if plan is None else {"episode_returns": [r.tolist() for r in per_run]}),
        "run_returns_noise_off": None if noise is None else
        [float(np.mean(e["noise off"]["return"])) for e in episodes],
        "iqm": {"mean": float(point["s"][0]), "low": float(interval["s"][0, 0]), "high": float(interval["s"][1, 0])},
        "mean": {"mean": float(point["s"][1]), "low": float(interval["s"][0, 1]), "high": float(interval["s"][1, 1])},
        "probability_of_improvement": improvement, "paired_difference": paired, "paired_against": against,
        "noise_minus_no_noise": noise,
        "feedback": row_feedback(runs, [e["policy"]["return"] for e in episodes], [e["k_t"]["mean"] for e in episodes],
                                 [m["env_kwargs"] for m in metas], held_out, bar, plan),
        "k_t": [padded(e["k_t"]["mean"], len(task["k_t_time"])) for e in episodes],
        "run_mean_k_t": [float(np.nanmean(e["k_t"]["mean"])) for e in episodes],
        "learning_curve": learning_curves(runs, budget, scale if normalised else None),
        "profile": {"tau": PROFILE_TAUS.tolist(), "fraction": fraction["s"].tolist(),
                    "low": band["s"][0].tolist(), "high": band["s"][1].tolist()}}


def temperature_against_gain(library: Any, metrics: Any, temperature: dict[str, Any], gain: dict[str, Any],
                             scale: float, reps: int, rng: np.random.RandomState,
                             schedule_rng: np.random.RandomState | None = None) -> dict[str, Any]:
    """The runs trained on the temperature against those trained on the gain.

    The runs trained on the temperature against those trained on the gain (one algorithm):
    the difference of their run-mean held-out returns (and in score units) with a stratified
    bootstrap interval over both sets of runs, resampled independently, and the probability that
    a temperature run beats a gain run (rliable). With ``schedule_rng`` (its own stream, so the
    other intervals keep their draws), also the schedules' difference: the temperature's runs
    replayed without the noise against the gain's.
    """
    t = np.asarray(temperature["run_returns"], float)[:, None]
    g = np.asarray(gain["run_returns"], float)[:, None]
    difference = _difference_of_means(library, t, g, reps, rng)
    p, p_interval = _interval_estimates(library, {"p": [t, g]}, metrics.probability_of_improvement, reps=reps,
                                        random_state=rng)
    probability = {"mean": float(np.ravel(p["p"])[0]), "low": float(np.ravel(p_interval["p"])[0]),
                   "high": float(np.ravel(p_interval["p"])[1])}
    result = {"runs": [len(t), len(g)], "return_difference": difference,
              "score_difference": {k: v / scale for k, v in difference.items()},
              "probability_of_improvement": probability, "says": _says(difference)}
    if schedule_rng is not None and temperature.get("run_returns_noise_off") is not None:
        # The schedules alone: the temperature's runs with their kT replayed without the noise
        # against the gain's runs, both on the deterministic loop; what is left of the return
        # difference is the noise's cost at evaluation (the replayed row).
        t_off = np.asarray(temperature["run_returns_noise_off"], float)[:, None]
        schedules = _difference_of_means(library, t_off, g, reps, schedule_rng)
        result["schedule_difference"], result["schedule_says"] = schedules, _says(schedules)
    return result


def _difference_of_means(library: Any, x: np.ndarray, y: np.ndarray, reps: int,
                         rng: np.random.RandomState) -> dict[str, float]:
    """The difference of two sets of runs' means, with a bootstrap interval.

    The difference of two sets of runs' means (one value a run, shape ``(runs, 1)``) with a
    stratified bootstrap 95% interval, each set resampled independently (rliable).
    """
    point, interval = _interval_estimates(library, {"d": [x, y]}, lambda a, b: np.array([a.mean() - b.mean()]),
                                          reps=reps, random_state=rng)
    return {"mean": float(np.ravel(point["d"])[0]), "low": float(np.ravel(interval["d"])[0]),
            "high": float(np.ravel(interval["d"])[1])}


def _says(difference: dict[str, float]) -> str:
    """The temperature against the gain, from a difference's 95% interval."""
    return ("the temperature helps" if difference["low"] > 0 else
            "the temperature hurts" if difference["high"] < 0 else "no significant difference")


__all__ = ["CACHE", "NOISE_METRICS", "PROFILE_TAUS", "MissingRliableError", "group_runs", "label_of", "mean_trace",
           "padded", "policy_episodes", "row_commands", "task_env_kwargs", "temperature_against_gain",
           "trained_on_the_gain", "verdict"]
