"""``lylatherm verdict``: trained runs aggregated across training seeds.

The way the field asks (Agarwal et al., "Deep RL at the edge of the statistical precipice",
NeurIPS 2021; ``rliable``).

    lylatherm verdict RUN [RUN ...] [--seeds 16] [--tuning-seeds 4] [--out verdict]

The runs are ``lylatherm train`` folders (``lylatherm train --seeds 0 1 2 3 4`` writes one per
seed), grouped by task and algorithm. Per task, the baselines of
``lylatherm_env.learning.baselines`` are tuned once on the tuning seeds, and every run's policy
and every baseline run the same held-out seeds. Each run gets a **normalised score** per task:

    score = (R_policy - R_constant) / (R_best - R_constant)

with ``R`` the mean held-out return, ``R_constant`` the best constant ``kT`` and ``R_best`` the
best non-learned baseline (the better of the best hand schedule and the best constant with a
robust modification): 0 is the best constant, 1 the best baseline. Where the best baseline does
not beat the constant significantly (its paired held-out 95% interval includes 0, as in the
paper's task), the scale is noise; the score is then the raw return difference
``R_policy - R_constant`` and says so ("raw").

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

Each run's held-out episodes are cached in the run folder (``verdict_episodes.json``, keyed by
its step count and the seeds), so a verdict over more runs re-evaluates only the new ones.
"""

from __future__ import annotations

import json
import math
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env._validation import as_count
from lylatherm_env.learning.baselines import tuned_baselines
from lylatherm_env.learning.bootstrap import MissingRliableError
from lylatherm_env.learning.bootstrap import interval_estimates as _interval_estimates
from lylatherm_env.learning.bootstrap import rliable as _rliable
from lylatherm_env.learning.controllers import Policy, Recorded, Replay
from lylatherm_env.learning.curves import learning_curves
from lylatherm_env.learning.episodes import Episodes, run_episodes
from lylatherm_env.learning.options import row_commands
from lylatherm_env.learning.run_folder import RunFolderError, load, read_meta
from lylatherm_env.outputs import write_json_atomically
from lylatherm_env.settings import (
    BOOTSTRAP_REPS,
    DEFAULT_TASK,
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

#: The cache of a run's held-out episodes.
CACHE = "verdict_episodes.json"


#: The metrics cached per run and compared with the weight noise off.
NOISE_METRICS = ("return", "rms_e", "steady_rms_e", "off_rms")


def trained_on_the_gain(meta: dict[str, Any]) -> bool:
    """Whether a run trained on the deterministic loop.

    Whether a run trained on the deterministic loop (``weight_noise=False``): ``kT`` as the Ito
    compensation gain alone.
    """
    return meta["env_kwargs"].get("weight_noise") is False


def label_of(meta: dict[str, Any]) -> str:
    """A run's row in the verdict: its algorithm, ``-gain`` when :func:`trained_on_the_gain`."""
    return meta["algo"] + ("-gain" if trained_on_the_gain(meta) else "")


def task_env_kwargs(meta: dict[str, Any]) -> dict[str, Any]:
    """The environment arguments of a run's task.

    The environment arguments of a run's task, with the weight noise as the task has it: the
    environment its baselines are tuned in, whichever way the run trained.
    """
    return {k: v for k, v in meta["env_kwargs"].items() if k != "weight_noise"}


def policy_episodes(run: Path, held_out: list[int], bar: tqdm | None = None) -> dict[str, dict[str, list[float]]]:
    """A run's policy on the held-out seeds, and its replay with the weight noise off.

    A run's deterministic policy on the held-out seeds, and the replay of its actions with the
    weight noise off (``weight_noise=False``: the same ``kT`` trajectory, so the same Ito
    compensation gain, and no noise): ``{"policy": {metric: values}, "noise off": {...}}`` for
    :data:`NOISE_METRICS`. A run trained on the gain has no noise to turn off: only ``"policy"``.
    Beside them ``"k_t"``: ``{"t": interval end times, "mean": the applied kT per interval, its
    mean over the seeds}`` (the replay applies the same). Read from the run's cache when it holds
    these seeds at this step count, else run and cached (written atomically).
    """
    meta = read_meta(run)
    kinds = ("policy",) if trained_on_the_gain(meta) else ("policy", "noise off")
    key = {"timesteps": int(meta["total_timesteps"]), "seeds": held_out, "metrics": list(NOISE_METRICS)}
    cache = run / CACHE
    if cache.exists():
        try:
            saved = json.loads(cache.read_text())
            if saved.get("key") == key:
                k_t = {"t": _floats(saved["k_t"]["t"]), "mean": _floats(saved["k_t"]["mean"])}
                return {**{k: {m: _floats(saved[k][m]) for m in NOISE_METRICS} for k in kinds}, "k_t": k_t}
        except (ValueError, KeyError, TypeError):
            pass  # a damaged cache, or one from before the kT trajectories, is recomputed
    model, normalize, meta = load(run)
    recorded = Recorded(Policy(f"policy ({meta['algo']})", model, normalize))
    runs = {"policy": run_episodes(recorded, meta["env_kwargs"], held_out, bar)}
    if "noise off" in kinds:
        runs["noise off"] = run_episodes(Replay("noise off", recorded, {"weight_noise": False}), meta["env_kwargs"],
                                         held_out, bar)
    result = {k: {m: [float(v) for v in e.metrics[m]] for m in NOISE_METRICS} for k, e in runs.items()}
    result["k_t"] = {"t": list(runs["policy"].trace_t), "mean": mean_trace(runs["policy"].trace_k_t)}
    write_json_atomically(cache, {"key": key, **result})
    return result


def _floats(values: list[float | None]) -> list[float]:
    """Numbers read back from JSON, which keeps NaN (a metric of a diverged episode) as null."""
    return [math.nan if v is None else float(v) for v in values]


def _padded(trace: list[float], length: int) -> list[float]:
    """A run's trace on the task's intervals.

    A run's trace on the task's intervals: NaN after its last interval (its every episode
    ended early), cut at ``length``.
    """
    return (list(trace) + [math.nan] * length)[:length]


def mean_trace(traces: list[list[float]]) -> list[float]:
    """The mean over seeds of per-interval traces.

    The mean over seeds of per-interval traces (one row per seed; an episode that diverged
    holds NaN after its end, which the mean leaves out).
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Mean of empty slice", category=RuntimeWarning)
        return [float(v) for v in np.nanmean(np.asarray(traces, float), axis=0)]


def group_runs(runs: list[Path]) -> dict[str, dict[str, list[Path]]]:
    """The runs by task and row.

    The runs by task and row (:func:`label_of`: the algorithm, and whether it trained on the
    gain); every run must have finished, and runs of one task must share their environment
    arguments but for the weight noise.
    """
    groups: dict[str, dict[str, list[Path]]] = defaultdict(lambda: defaultdict(list))
    env_of: dict[str, tuple[dict[str, Any], Path]] = {}
    for run in runs:
        meta = read_meta(run)
        task = meta.get("task", DEFAULT_TASK)
        if meta.get("status") != "finished":
            raise RunFolderError(f"{run} has not finished (status {meta.get('status')!r}, a budget of "
                                 f"{meta['total_timesteps']:,} steps): a verdict compares finished runs; the same "
                                 "lylatherm train command resumes it")
        if task in env_of and env_of[task][0] != task_env_kwargs(meta):
            raise RunFolderError(f"{run} and {env_of[task][1]} train {task} with different environment arguments: "
                                 "a verdict compares runs of the same task only (the weight noise may differ)")
        env_of.setdefault(task, (task_env_kwargs(meta), run))
        if run in groups[task][label_of(meta)]:
            continue  # a run given twice counts once
        groups[task][label_of(meta)].append(run)
    return {t: {label: groups[t][label] for label in sorted(groups[t], key=_row_order)} for t in groups}


def _row_order(label: str) -> tuple[str, bool]:
    """Each algorithm's temperature row, then its gain row."""
    return label.removesuffix("-gain"), label.endswith("-gain")


def verdict(runs: list[Path | str], seeds: int = HELD_OUT_SEEDS, first_seed: int = FIRST_HELD_OUT_SEED,
            tuning_seeds: int = TUNING_SEEDS, tuning_first_seed: int = FIRST_TUNING_SEED,
            sweep_points: int = SWEEP_POINTS, reps: int = BOOTSTRAP_REPS, progress: bool = True) -> dict[str, Any]:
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

    Returns:
        The verdict as a JSON-ready dict.

    Raises:
        MissingRliableError: rliable is not installed.
        RunFolderError: A run that has not finished, or runs of one task with different arguments.
    """
    library, metrics = _rliable()
    for name, value, low in (("seeds", seeds, 2), ("tuning_seeds", tuning_seeds, 1), ("reps", reps, 10),
                             ("sweep_points", sweep_points, 2), ("first_seed", first_seed, 0)):
        as_count(name, value, low=low)
    paths = [Path(r) for r in runs]
    groups = group_runs(paths)
    apply_threads(plan_threads())
    held_out = list(range(first_seed, first_seed + seeds))
    tuning = list(range(tuning_first_seed, tuning_first_seed + tuning_seeds))
    report: dict[str, Any] = {"held_out_seeds": held_out, "tuning_seeds": tuning, "reps": reps, "tasks": {}}
    rng = np.random.RandomState(0)
    schedule_rng = np.random.RandomState(1)  # the schedules' difference (temperature_against_gain)
    with tqdm(desc="verdict", unit="step", disable=not progress) as bar:
        for task, algos in groups.items():
            env_kwargs = task_env_kwargs(read_meta(next(iter(algos.values()))[0]))
            baselines = tuned_baselines(env_kwargs, tuning, sweep_points, bar)
            constant, schedule, robust = (run_episodes(c, env_kwargs, held_out, bar=bar)
                                          for c in baselines.controllers[:3])
            r_constant = float(np.mean(constant.metrics["return"]))
            best = max((schedule, robust), key=lambda e: float(np.mean(e.metrics["return"])))
            r_best = float(np.mean(best.metrics["return"]))
            gap = summarize(np.asarray(best.metrics["return"]) - np.asarray(constant.metrics["return"]))
            normalised = bool(gap.low > 0)
            scale = (r_best - r_constant) if normalised else 1.0
            entry: dict[str, Any] = {
                "env_kwargs": env_kwargs, "best_constant": constant.name, "best_baseline": best.name,
                "baseline_returns": {e.name: summarize(e.metrics["return"]).as_dict()
                                     for e in (constant, schedule, robust)},
                "best_minus_constant": gap.as_dict(), "normalised": normalised, "scale": scale,
                "k_t_time": list(constant.trace_t),
                "baseline_k_t": {e.name: mean_trace(e.trace_k_t) for e in (constant, best)}, "algorithms": {}}
            baseline_runs = {"best constant": constant, "best baseline": best}
            for algo, algo_runs in algos.items():
                entry["algorithms"][algo] = _row_entry(library, metrics, algo_runs, held_out, entry, baseline_runs,
                                                       reps, rng, bar)
            entry["temperature_against_gain"] = {
                algo: temperature_against_gain(library, metrics, entry["algorithms"][algo],
                                               entry["algorithms"][f"{algo}-gain"], scale, reps, rng, schedule_rng)
                for algo in algos if f"{algo}-gain" in algos}
            report["tasks"][task] = entry
    return report


def _row_entry(library: Any, metrics: Any, runs: list[Path], held_out: list[int], task: dict[str, Any],
               baselines: dict[str, Episodes], reps: int, rng: np.random.RandomState,
               bar: tqdm | None) -> dict[str, Any]:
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
    episodes = [policy_episodes(run, held_out, bar) for run in runs]
    per_run = [np.asarray(e["policy"]["return"]) for e in episodes]
    scores = np.array([[(float(np.mean(r)) - r_constant) / scale] for r in per_run])  # (runs, 1)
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
        "run_returns_noise_off": None if noise is None else
        [float(np.mean(e["noise off"]["return"])) for e in episodes],
        "iqm": {"mean": float(point["s"][0]), "low": float(interval["s"][0, 0]), "high": float(interval["s"][1, 0])},
        "mean": {"mean": float(point["s"][1]), "low": float(interval["s"][0, 1]), "high": float(interval["s"][1, 1])},
        "probability_of_improvement": improvement, "paired_difference": paired, "noise_minus_no_noise": noise,
        "k_t": [_padded(e["k_t"]["mean"], len(task["k_t_time"])) for e in episodes],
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


__all__ = ["MissingRliableError", "group_runs", "label_of", "mean_trace", "policy_episodes", "row_commands",
           "task_env_kwargs", "temperature_against_gain", "trained_on_the_gain", "verdict"]
