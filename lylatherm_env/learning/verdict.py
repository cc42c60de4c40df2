"""``lylatherm verdict``: trained runs aggregated across training seeds, the way the field asks
(Agarwal et al., "Deep RL at the edge of the statistical precipice", NeurIPS 2021; ``rliable``).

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
import textwrap
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env._validation import as_count
from lylatherm_env.learning.baselines import tuned_baselines
from lylatherm_env.learning.controllers import Policy, Recorded, Replay
from lylatherm_env.learning.curves import BINS, learning_curves
from lylatherm_env.learning.curves import draw as draw_curve
from lylatherm_env.learning.episodes import run_episodes
from lylatherm_env.learning.threads import apply_threads, plan_threads
from lylatherm_env.learning.training import RunFolderError, budget_of, load, read_meta
from lylatherm_env.outputs import atomic_directory, check_destination, write_json, write_json_atomically
from lylatherm_env.reproduce.statistics import format_summary, summarize

#: The thresholds of the performance profile, in normalised score (steps of 0.01).
PROFILE_TAUS = np.linspace(-1.0, 2.0, 301)

#: The cache of a run's held-out episodes.
CACHE = "verdict_episodes.json"


class MissingRliableError(ImportError):
    """``lylatherm verdict`` needs rliable (``pip install 'lylatherm_env[rl]'``)."""


def _rliable() -> tuple[Any, Any]:
    try:
        from rliable import library, metrics
    except ImportError as error:
        raise MissingRliableError(f"lylatherm verdict needs rliable ({error}): pip install 'lylatherm_env[rl]' "
                                  "(rliable, and pandas < 3, which its arch dependency needs)") from None
    return library, metrics


def _interval_estimates(library: Any, *args: Any, random_state: np.random.RandomState, **kwargs: Any) -> Any:
    """The bootstrap estimates of rliable's ``get_interval_estimates``, drawn from
    ``random_state``. rliable (1.2) draws its bootstrap indices from NumPy's global generator
    (``np.random.choice`` in its bootstraps' ``update_indices``), whatever ``random_state`` it is
    handed, so the global generator is seeded from ``random_state`` for the call and put back
    after it: the same verdict gives the same intervals, and the caller's global stream is left
    as it was. Without the FutureWarning that arch (under rliable) raises about the seeded
    ``RandomState``.
    """
    saved = np.random.get_state()
    np.random.seed(int(random_state.randint(2**31)))
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
            return library.get_interval_estimates(*args, random_state=random_state, **kwargs)
    finally:
        np.random.set_state(saved)


#: The metrics cached per run and compared with the weight noise off.
NOISE_METRICS = ("return", "rms_e", "steady_rms_e", "off_rms")


def trained_on_the_gain(meta: dict[str, Any]) -> bool:
    """Whether a run trained on the deterministic loop (``weight_noise=False``): ``kT`` as the Ito
    compensation gain alone.
    """
    return meta["env_kwargs"].get("weight_noise") is False


def label_of(meta: dict[str, Any]) -> str:
    """A run's row in the verdict: its algorithm, ``-gain`` when :func:`trained_on_the_gain`."""
    return meta["algo"] + ("-gain" if trained_on_the_gain(meta) else "")


def task_env_kwargs(meta: dict[str, Any]) -> dict[str, Any]:
    """The environment arguments of a run's task, with the weight noise as the task has it: the
    environment its baselines are tuned in, whichever way the run trained.
    """
    return {k: v for k, v in meta["env_kwargs"].items() if k != "weight_noise"}


def policy_episodes(run: Path, held_out: list[int], bar: tqdm | None = None) -> dict[str, dict[str, list[float]]]:
    """A run's deterministic policy on the held-out seeds, and the replay of its actions with the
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
    """A run's trace on the task's intervals: NaN after its last interval (its every episode
    ended early), cut at ``length``.
    """
    return (list(trace) + [math.nan] * length)[:length]


def mean_trace(traces: list[list[float]]) -> list[float]:
    """The mean over seeds of per-interval traces (one row per seed; an episode that diverged
    holds NaN after its end, which the mean leaves out).
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Mean of empty slice", category=RuntimeWarning)
        return [float(v) for v in np.nanmean(np.asarray(traces, float), axis=0)]


def group_runs(runs: list[Path]) -> dict[str, dict[str, list[Path]]]:
    """The runs by task and row (:func:`label_of`: the algorithm, and whether it trained on the
    gain); every run must have finished, and runs of one task must share their environment
    arguments but for the weight noise.
    """
    groups: dict[str, dict[str, list[Path]]] = defaultdict(lambda: defaultdict(list))
    env_of: dict[str, tuple[dict[str, Any], Path]] = {}
    for run in runs:
        meta = read_meta(run)
        task = meta.get("task", "LyLATherm-v0")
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


def row_commands(runs: list[Path]) -> list[str]:
    """The ``lylatherm train --seeds`` commands that train a row's runs (one per set of settings;
    one for a row of ``lylatherm train --seeds`` folders), with their budget
    (:func:`lylatherm_env.learning.command.train_command`).
    """
    from lylatherm_env.learning.command import train_command, train_options

    alike: dict[tuple[tuple[str, ...], int], list[tuple[Path, int]]] = defaultdict(list)
    for run in runs:
        meta = read_meta(run)
        alike[(tuple(train_options(meta)), budget_of(meta))].append((run, int(meta["seed"])))
    commands = []
    for (options, budget), group in alike.items():
        folders = {run.parent for run, _ in group}
        seeded = len(folders) == 1 and all(run.name == f"seed-{seed}" for run, seed in group)
        commands.append(train_command(list(options), sorted(seed for _, seed in group), budget,
                                      folders.pop() if seeded else None))
    return commands


def _row_order(label: str) -> tuple[str, bool]:
    """Each algorithm's temperature row, then its gain row."""
    return label.removesuffix("-gain"), label.endswith("-gain")


def verdict(runs: list[Path | str], seeds: int = 16, first_seed: int = 10_000, tuning_seeds: int = 4,
            tuning_first_seed: int = 20_000, sweep_points: int = 9, reps: int = 2000,
            progress: bool = True) -> dict[str, Any]:
    """The verdict over ``runs`` (see the module) as a JSON-ready dict."""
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
            for algo, algo_runs in algos.items():
                episodes = [policy_episodes(run, held_out, bar) for run in algo_runs]
                per_run = [np.asarray(e["policy"]["return"]) for e in episodes]
                scores = np.array([[(float(np.mean(r)) - r_constant) / scale] for r in per_run])  # (runs, 1)
                point, interval = _interval_estimates(
                    library, {"s": scores}, lambda s: np.array([metrics.aggregate_iqm(s), metrics.aggregate_mean(s)]),
                    reps=reps, random_state=rng)
                # Probability of improvement over a baseline: each run's mean held-out return
                # against the baseline's (one deterministic controller: one "run").
                means = np.array([[float(np.mean(r))] for r in per_run])
                improvement = {}
                for label, baseline in (("best constant", constant), ("best baseline", best)):
                    other = np.full_like(means, float(np.mean(baseline.metrics["return"])))
                    p, p_interval = _interval_estimates(
                        library, {"p": [means, other]}, metrics.probability_of_improvement, reps=reps,
                        random_state=rng)
                    low, high = np.ravel(p_interval["p"])[:2]
                    improvement[label] = {"mean": float(np.ravel(p["p"])[0]), "low": float(low), "high": float(high)}
                # The performance profile (the score distribution, rliable's
                # `score_distributions`: the fraction of runs whose score exceeds tau) with its
                # stratified bootstrap band.
                fraction, band = _interval_estimates(
                    library, {"s": scores}, lambda s: library.score_distributions(s, PROFILE_TAUS), reps=reps,
                    random_state=rng)
                paired = {label: summarize(np.mean([r - np.asarray(b.metrics["return"]) for r in per_run], axis=0)
                                           ).as_dict() for label, b in (("best constant", constant),
                                                                        ("best baseline", best))}
                # The weight noise's effect: the policy minus its own kT trajectory replayed with
                # the noise off, paired by held-out seed, averaged over runs.
                # (None for a run trained on the gain: it has no noise to turn off.)
                noise = None if "noise off" not in episodes[0] else {
                    m: summarize(np.mean([np.asarray(e["policy"][m]) - np.asarray(e["noise off"][m])
                                          for e in episodes], axis=0)).as_dict() for m in NOISE_METRICS}
                metas = [read_meta(run) for run in algo_runs]
                budget = min(int(m["total_timesteps"]) for m in metas)
                entry["algorithms"][algo] = {
                    "runs": [str(r) for r in algo_runs], "training_seeds": [m.get("seed") for m in metas],
                    "commands": row_commands(algo_runs),
                    "timesteps": sorted({int(m["total_timesteps"]) for m in metas}),
                    "run_scores": scores[:, 0].tolist(), "run_returns": means[:, 0].tolist(),
                    "run_returns_noise_off": None if noise is None else
                    [float(np.mean(e["noise off"]["return"])) for e in episodes],
                    "iqm": {"mean": float(point["s"][0]), "low": float(interval["s"][0, 0]),
                            "high": float(interval["s"][1, 0])},
                    "mean": {"mean": float(point["s"][1]), "low": float(interval["s"][0, 1]),
                             "high": float(interval["s"][1, 1])},
                    "probability_of_improvement": improvement, "paired_difference": paired,
                    "noise_minus_no_noise": noise,
                    "k_t": [_padded(e["k_t"]["mean"], len(entry["k_t_time"])) for e in episodes],
                    "run_mean_k_t": [float(np.nanmean(e["k_t"]["mean"])) for e in episodes],
                    "learning_curve": learning_curves(algo_runs, budget, scale if normalised else None),
                    "profile": {"tau": PROFILE_TAUS.tolist(), "fraction": fraction["s"].tolist(),
                                "low": band["s"][0].tolist(), "high": band["s"][1].tolist()}}
            entry["temperature_against_gain"] = {
                algo: temperature_against_gain(library, metrics, entry["algorithms"][algo],
                                               entry["algorithms"][f"{algo}-gain"], scale, reps, rng, schedule_rng)
                for algo in algos if f"{algo}-gain" in algos}
            report["tasks"][task] = entry
    return report


def temperature_against_gain(library: Any, metrics: Any, temperature: dict[str, Any], gain: dict[str, Any],
                             scale: float, reps: int, rng: np.random.RandomState,
                             schedule_rng: np.random.RandomState | None = None) -> dict[str, Any]:
    """The runs trained on the temperature against those trained on the gain (one algorithm):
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
    """The difference of two sets of runs' means (one value a run, shape ``(runs, 1)``) with a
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


def _interval(entry: dict[str, float], number: str = ".3g") -> str:
    return f"{entry['mean']:{number}} [{entry['low']:{number}}, {entry['high']:{number}}]"


def _row(algo: str) -> str:
    """A row's name: ``PPO``, or ``PPO (gain)`` for the runs trained on the gain."""
    return algo.removesuffix("-gain").upper() + (" (gain)" if algo.endswith("-gain") else "")


def markdown(report: dict[str, Any]) -> str:
    """The verdict as Markdown."""
    lines = ["# RL verdict", "",
             f"{len(report['held_out_seeds'])} held-out seeds, baselines tuned on {len(report['tuning_seeds'])} "
             "tuning seeds. Score: 0 = the best constant kT, 1 = the best non-learned baseline (raw return "
             "difference where no baseline beats the constant). IQM and mean over training runs with "
             f"stratified bootstrap 95% intervals ({report['reps']} resamples, rliable); P(improvement) of "
             "each run's mean return over the baseline's. (gain): trained with the weight noise off, kT as "
             "the Ito compensation gain alone. Flattened: the training return of the budget's last fifth "
             "minus the fifth before, in score units, over runs.", "",
             "| task | algorithm | runs | env steps | IQM score | mean score | P(> best constant) | "
             "P(> best baseline) | policy - best constant | policy - best baseline | flattened? |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for task, entry in report["tasks"].items():
        for algo, a in entry["algorithms"].items():
            unit = "" if entry["normalised"] else " (raw)"
            curve = a["learning_curve"]
            change = curve.get("last_fifth_minus_previous_score", curve["last_fifth_minus_previous"])
            lines.append(
                f"| {task} | {_row(algo)} | {len(a['runs'])} | {'/'.join(map(str, a['timesteps']))} | "
                f"{_interval(a['iqm'])}{unit} | {_interval(a['mean'])}{unit} | "
                f"{_interval(a['probability_of_improvement']['best constant'], '.2f')} | "
                f"{_interval(a['probability_of_improvement']['best baseline'], '.2f')} | "
                f"{format_summary(a['paired_difference']['best constant'], '.3g')} | "
                f"{format_summary(a['paired_difference']['best baseline'], '.3g')} | "
                f"{curve['says']}: {format_summary(change, '.2g')}{unit} |")
    lines += ["", "Temperature against gain, replayed: the policy minus its own kT trajectory replayed with the "
              "weight noise off, paired by held-out seed, averaged over runs (mean [95% interval]):", "",
              "| task | algorithm | return | rms_e | steady rms_e | off_rms | the weight noise |",
              "|---|---|---|---|---|---|---|"]
    for task, entry in report["tasks"].items():
        for algo, a in entry["algorithms"].items():
            noise = a["noise_minus_no_noise"]
            if noise is None:
                continue
            cells = " | ".join(format_summary(noise[m], ".3g") for m in NOISE_METRICS)
            lines.append(f"| {task} | {_row(algo)} | {cells} | {noise_says(noise)} |")
    trained = [(task, algo, c) for task, entry in report["tasks"].items()
               for algo, c in entry.get("temperature_against_gain", {}).items()]
    if trained:
        lines += ["", "Temperature against gain, trained: the runs trained on the temperature against those trained "
                  "on the gain (weight noise off), held-out mean return, stratified bootstrap 95% intervals over "
                  "both sets of runs (rliable):", "",
                  "| task | algorithm | runs (temperature / gain) | return difference | score difference | "
                  "P(temperature run > gain run) | verdict | the schedules alone (noise off) | verdict |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for task, algo, c in trained:
            unit = "" if report["tasks"][task]["normalised"] else " (raw)"
            schedules = (f"{_interval(c['schedule_difference'])} | {c['schedule_says']}" if "schedule_difference" in c
                         else "- | -")
            lines.append(f"| {task} | {_row(algo)} | {c['runs'][0]} / {c['runs'][1]} | "
                         f"{_interval(c['return_difference'])} | {_interval(c['score_difference'])}{unit} | "
                         f"{_interval(c['probability_of_improvement'], '.2f')} | {c['says']} | {schedules} |")
        lines += ["", "The schedules alone: the temperature's runs with their own kT trajectories replayed without "
                  "the weight noise, against the gain's runs (both on the deterministic loop; return difference, "
                  "bootstrap over both sets of runs). The return difference is the schedules' plus the noise's "
                  "cost at evaluation (the replayed table)."]
    lines += ["", "The kT each row applies (each run's mean over the episode and the held-out seeds; mean over "
              "runs [lowest run, highest run]; each baseline's in parentheses; `k_t.png` has the trajectories):", ""]
    for task, entry in report["tasks"].items():
        applied = [f"{_row(algo)} {np.mean(a['run_mean_k_t']):.3g} [{min(a['run_mean_k_t']):.3g}, "
                   f"{max(a['run_mean_k_t']):.3g}]" for algo, a in entry["algorithms"].items() if "run_mean_k_t" in a]
        baselines = [f"{name} ({np.nanmean(trace):.3g})" for name, trace in entry.get("baseline_k_t", {}).items()]
        lines.append(f"- {task}: " + "; ".join(applied + baselines))
    lines += ["", "Each row's runs were trained with:", ""]
    for task, entry in report["tasks"].items():
        for algo, a in entry["algorithms"].items():
            lines.append(f"- {task} {_row(algo)}: " + "; ".join(f"`{c}`" for c in a.get("commands", [])))
    lines += ["", "Baselines per task (held-out mean return):", ""]
    for task, entry in report["tasks"].items():
        returns = ", ".join(f"{name}: {format_summary(r, '.4g')}" for name, r in entry["baseline_returns"].items())
        lines.append(f"- {task}: {returns}; the best baseline is {entry['best_baseline']}.")
    return "\n".join(lines) + "\n"


def noise_says(noise: dict[str, dict[str, float]]) -> str:
    """Whether the weight noise helps, hurts or does nothing, from the paired return interval."""
    r = noise["return"]
    if not (r.get("n", 0) >= 2 and np.isfinite(r["low"])):
        return "-"
    return "helps" if r["low"] > 0 else "hurts" if r["high"] < 0 else "no significant effect"


def figure(report: dict[str, Any], path: Path) -> Path:
    """IQM scores with intervals, probabilities of improvement, and the performance profiles."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    rows = [(task, algo, a) for task, entry in report["tasks"].items() for algo, a in entry["algorithms"].items()]
    fig = Figure(figsize=(14, 0.45 * len(rows) + 2.4), dpi=110)
    axes = fig.subplots(1, 3)
    tasks = list(report["tasks"])
    styles = {task: dict(zip(entry["algorithms"], ("-", "--", "-.", ":") * 4))
              for task, entry in report["tasks"].items()}
    labels = [f"{task.removeprefix('LyLATherm-')} {_row(algo)}"
              + ("" if report["tasks"][task]["normalised"] else " (raw)") for task, algo, _ in rows]
    for i, (_, _, a) in enumerate(rows):
        iqm = a["iqm"]
        axes[0].errorbar(iqm["mean"], i, xerr=[[iqm["mean"] - iqm["low"]], [iqm["high"] - iqm["mean"]]],
                         fmt="o", color="C0", capsize=3)
        axes[0].plot(a["run_scores"], [i] * len(a["run_scores"]), ".", color="C0", alpha=0.4)
        for j, label in enumerate(("best constant", "best baseline")):
            p = a["probability_of_improvement"][label]
            axes[1].errorbar(p["mean"], i + 0.15 * (2 * j - 1), fmt="o", color=f"C{j + 1}", capsize=3,
                             xerr=[[p["mean"] - p["low"]], [p["high"] - p["mean"]]], label=label if i == 0 else None)
        # The profiles: one colour per task and one line style per row of a task (its first
        # algorithm solid, that algorithm on the gain dashed, the next dash-dot and dotted), so
        # that a dozen rows stay apart.
        profile, colour, style = a["profile"], f"C{tasks.index(rows[i][0]) % 10}", styles[rows[i][0]][rows[i][1]]
        axes[2].step(profile["tau"], profile["fraction"], where="post", color=colour, ls=style, label=labels[i])
        if "low" in profile:
            axes[2].fill_between(profile["tau"], profile["low"], profile["high"], step="post", color=colour,
                                 alpha=0.12, lw=0)
    for ax, x, title in ((axes[0], 0.0, "IQM normalised score (dots: runs; 0 best constant, 1 best baseline)"),
                         (axes[1], 0.5, "P(run's return > baseline's)")):
        ax.axvline(x, color="k", lw=0.8)
        if ax is axes[0]:
            ax.axvline(1.0, color="k", lw=0.8, ls=":")
        ax.set_yticks(range(len(rows)), labels, fontsize=8)
        ax.invert_yaxis()
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    axes[1].set_xlim(-0.05, 1.05)
    axes[1].legend(fontsize=7)
    axes[2].set_title("performance profile: runs with score > tau (95% band)", fontsize=8)
    axes[2].set_xlabel("tau (normalised score)")
    axes[2].grid(alpha=0.3)
    axes[2].legend(fontsize=6, loc="lower left")  # below the profiles, which are 1 left of the lowest score
    fig.tight_layout()
    fig.savefig(path)
    return path


def curves_figure(report: dict[str, Any], path: Path) -> Path:
    """The learning curves across runs, one panel per task, with the held-out returns of the best
    constant kT and the best baseline as lines (the training returns are the exploring policy's).
    """
    tasks = list(report["tasks"].items())
    fig, axes = _task_panels(len(tasks), 3.6)
    for ax, (task, entry) in zip(axes, tasks):
        shown = []  # what the y axis holds: the curves after the budget's first tenth, and the lines
        for i, (algo, a) in enumerate(entry["algorithms"].items()):
            draw_curve(ax, a["learning_curve"], f"{_row(algo)}, {len(a['runs'])} runs", f"C{i}")
            shown += [np.asarray(a["learning_curve"][k], float)[BINS // 10:] for k in ("low", "mean", "high")]
        for name, style in ((entry["best_constant"], "--"), (entry["best_baseline"], ":")):
            ax.axhline(entry["baseline_returns"][name]["mean"], color="k", lw=0.9, ls=style,
                       label=f"{name} (held-out)")
            shown.append(np.array([entry["baseline_returns"][name]["mean"]]))
        values = np.concatenate(shown)
        low, high = np.nanmin(values), np.nanmax(values)
        ax.set_ylim(low - 0.15 * (high - low + 1e-12), high + 0.15 * (high - low + 1e-12))
        _label_panel(ax, task, "env steps")
    title = ("training return: the mean over runs with its 95% band, thin lines the runs (the y axis from the "
             "budget's first tenth on); black lines: the baselines' held-out returns")
    return _save_panels(fig, axes, len(tasks), title, path)


def _task_panels(count: int, height: float) -> tuple[Any, np.ndarray]:
    """A figure of one panel per task, two a row, and its axes (flat)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    columns, rows = min(count, 2), (count + 1) // 2
    fig = Figure(figsize=(6.5 * columns, height * rows), dpi=110)
    return fig, np.atleast_1d(fig.subplots(rows, columns, squeeze=False)).ravel()


def _label_panel(ax: Any, task: str, xlabel: str) -> None:
    """A task's panel: its title, x label, grid and legend."""
    ax.set_title(task, fontsize=9)
    ax.set_xlabel(xlabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6)


def _save_panels(fig: Any, axes: np.ndarray, count: int, title: str, path: Path) -> Path:
    """:func:`_task_panels`' figure with its unused panels hidden and ``title`` wrapped to its
    width, saved to ``path``.
    """
    for ax in axes[count:]:
        ax.set_visible(False)
    fig.suptitle(textwrap.fill(title, 100 * min(count, 2)), fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    return path


def k_t_figure(report: dict[str, Any], path: Path) -> Path:
    """What the runs learned to do: per task, the kT each run applies interval by interval (its
    mean over the held-out seeds; thin lines the runs, one colour per row, thick their mean), with
    the best constant kT and the best baseline's kT (its mean over the same seeds) in black.
    """
    tasks = list(report["tasks"].items())
    fig, axes = _task_panels(len(tasks), 3.4)
    for ax, (task, entry) in zip(axes, tasks):
        t = np.asarray(entry["k_t_time"], float)
        for i, (algo, a) in enumerate(entry["algorithms"].items()):
            traces = np.asarray(a["k_t"], float)
            for trace in traces:
                ax.plot(t, trace, color=f"C{i}", lw=0.6, alpha=0.45)
            ax.plot(t, mean_trace(traces.tolist()), color=f"C{i}", lw=1.8, label=f"{_row(algo)}, {len(traces)} runs")
        for (name, trace), style in zip(entry["baseline_k_t"].items(), ("--", ":")):
            ax.plot(t, trace, color="k", lw=1.0, ls=style, label=name)
        _label_panel(ax, task, "time in the episode (s)")
        ax.set_ylabel("applied kT")
    title = ("the kT each run applies, interval by interval, as its mean over the held-out seeds (thin lines: the "
             "runs; thick: their mean); black: the best constant kT (dashed) and the best baseline (dotted)")
    return _save_panels(fig, axes, len(tasks), title, path)


def write(report: dict[str, Any], out: Path) -> None:
    """``verdict.md``, ``verdict.json``, ``verdict.png``, ``learning_curves.png`` and ``k_t.png``
    in ``out``, renamed into place.
    """
    check_destination(out)
    with atomic_directory(out) as work:
        (work / "verdict.md").write_text(markdown(report))
        write_json(work / "verdict.json", report)
        figure(report, work / "verdict.png")
        curves_figure(report, work / "learning_curves.png")
        k_t_figure(report, work / "k_t.png")


__all__ = ["MissingRliableError", "curves_figure", "figure", "group_runs", "k_t_figure", "label_of", "markdown",
           "mean_trace", "policy_episodes", "row_commands", "task_env_kwargs", "temperature_against_gain",
           "trained_on_the_gain", "verdict", "write"]
