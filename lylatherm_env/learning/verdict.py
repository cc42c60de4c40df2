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
averaged over runs. Writes ``verdict.md``, ``verdict.json`` and ``verdict.png``.

**Temperature against gain.** Every run's policy is also replayed on the same seeds with its own
actions and the weight noise off (``weight_noise=False``): the same ``kT`` trajectory, so the
same Ito compensation gain, without the noise. The paired difference (noise on minus off) of the
return and of the tracking and off-trajectory errors says per task and algorithm whether the
weight noise helps, hurts or does nothing.

Each run's held-out episodes are cached in the run folder (``verdict_episodes.json``, keyed by
its step count and the seeds), so a verdict over more runs re-evaluates only the new ones.
"""

from __future__ import annotations

import json
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env._validation import as_count
from lylatherm_env.learning.baselines import tuned_baselines
from lylatherm_env.learning.controllers import Policy, Recorded, Replay
from lylatherm_env.learning.episodes import run_episodes
from lylatherm_env.learning.threads import apply_threads, plan_threads
from lylatherm_env.learning.training import load, read_meta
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


def _interval_estimates(library: Any, *args: Any, **kwargs: Any) -> Any:
    """The bootstrap estimates of rliable's ``get_interval_estimates``, without the FutureWarning
    that arch (under rliable) raises about the seeded ``RandomState`` it is handed: arch still
    takes it, and the draws are the same.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
        return library.get_interval_estimates(*args, **kwargs)


#: The metrics cached per run and compared with the weight noise off.
NOISE_METRICS = ("return", "rms_e", "steady_rms_e", "off_rms")


def policy_episodes(run: Path, held_out: list[int], bar: tqdm | None = None) -> dict[str, dict[str, list[float]]]:
    """A run's deterministic policy on the held-out seeds, and the replay of its actions with the
    weight noise off (``weight_noise=False``: the same ``kT`` trajectory, so the same Ito
    compensation gain, and no noise): ``{"policy": {metric: values}, "noise off": {...}}`` for
    :data:`NOISE_METRICS`. Read from the run's cache when it holds these seeds at this step
    count, else run and cached (written atomically).
    """
    key = {"timesteps": int(read_meta(run)["total_timesteps"]), "seeds": held_out, "metrics": list(NOISE_METRICS)}
    cache = run / CACHE
    if cache.exists():
        try:
            saved = json.loads(cache.read_text())
            if saved.get("key") == key:
                return {k: {m: [float(v) for v in saved[k][m]] for m in NOISE_METRICS} for k in ("policy", "noise off")}
        except (ValueError, KeyError, TypeError):
            pass  # a damaged cache is recomputed
    model, normalize, meta = load(run)
    recorded = Recorded(Policy(f"policy ({meta['algo']})", model, normalize))
    policy = run_episodes(recorded, meta["env_kwargs"], held_out, bar)
    replay = run_episodes(Replay("noise off", recorded, {"weight_noise": False}), meta["env_kwargs"], held_out, bar)
    result = {k: {m: [float(v) for v in e.metrics[m]] for m in NOISE_METRICS}
              for k, e in (("policy", policy), ("noise off", replay))}
    write_json_atomically(cache, {"key": key, **result})
    return result


def group_runs(runs: list[Path]) -> dict[str, dict[str, list[Path]]]:
    """The runs by task and algorithm; runs of one task must share their environment arguments."""
    groups: dict[str, dict[str, list[Path]]] = defaultdict(lambda: defaultdict(list))
    env_of: dict[str, tuple[dict[str, Any], Path]] = {}
    for run in runs:
        meta = read_meta(run)
        task = meta.get("task", "LyLATherm-v0")
        if task in env_of and env_of[task][0] != meta["env_kwargs"]:
            from lylatherm_env.learning.training import RunFolderError

            raise RunFolderError(f"{run} and {env_of[task][1]} train {task} with different environment arguments: "
                                 "a verdict compares runs of the same task only")
        env_of.setdefault(task, (meta["env_kwargs"], run))
        groups[task][meta["algo"]].append(run)
    return {t: dict(a) for t, a in groups.items()}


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
    with tqdm(desc="verdict", unit="step", disable=not progress) as bar:
        for task, algos in groups.items():
            env_kwargs = read_meta(next(iter(algos.values()))[0])["env_kwargs"]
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
                "best_minus_constant": gap.as_dict(), "normalised": normalised, "scale": scale, "algorithms": {}}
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
                noise = {m: summarize(np.mean([np.asarray(e["policy"][m]) - np.asarray(e["noise off"][m])
                                               for e in episodes], axis=0)).as_dict() for m in NOISE_METRICS}
                metas = [read_meta(run) for run in algo_runs]
                entry["algorithms"][algo] = {
                    "runs": [str(r) for r in algo_runs], "training_seeds": [m.get("seed") for m in metas],
                    "timesteps": sorted({int(m["total_timesteps"]) for m in metas}),
                    "run_scores": scores[:, 0].tolist(), "run_returns": means[:, 0].tolist(),
                    "iqm": {"mean": float(point["s"][0]), "low": float(interval["s"][0, 0]),
                            "high": float(interval["s"][1, 0])},
                    "mean": {"mean": float(point["s"][1]), "low": float(interval["s"][0, 1]),
                             "high": float(interval["s"][1, 1])},
                    "probability_of_improvement": improvement, "paired_difference": paired,
                    "noise_minus_no_noise": noise,
                    "profile": {"tau": PROFILE_TAUS.tolist(), "fraction": fraction["s"].tolist(),
                                "low": band["s"][0].tolist(), "high": band["s"][1].tolist()}}
            report["tasks"][task] = entry
    return report


def _interval(entry: dict[str, float], number: str = ".3g") -> str:
    return f"{entry['mean']:{number}} [{entry['low']:{number}}, {entry['high']:{number}}]"


def markdown(report: dict[str, Any]) -> str:
    """The verdict as Markdown."""
    lines = ["# RL verdict", "",
             f"{len(report['held_out_seeds'])} held-out seeds, baselines tuned on {len(report['tuning_seeds'])} "
             "tuning seeds. Score: 0 = the best constant kT, 1 = the best non-learned baseline (raw return "
             "difference where no baseline beats the constant). IQM and mean over training runs with "
             f"stratified bootstrap 95% intervals ({report['reps']} resamples, rliable); P(improvement) of "
             "each run's mean return over the baseline's.", "",
             "| task | algorithm | runs | env steps | IQM score | mean score | P(> best constant) | "
             "P(> best baseline) | policy - best constant | policy - best baseline |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for task, entry in report["tasks"].items():
        for algo, a in entry["algorithms"].items():
            unit = "" if entry["normalised"] else " (raw)"
            lines.append(
                f"| {task} | {algo.upper()} | {len(a['runs'])} | {'/'.join(map(str, a['timesteps']))} | "
                f"{_interval(a['iqm'])}{unit} | {_interval(a['mean'])}{unit} | "
                f"{_interval(a['probability_of_improvement']['best constant'], '.2f')} | "
                f"{_interval(a['probability_of_improvement']['best baseline'], '.2f')} | "
                f"{format_summary(a['paired_difference']['best constant'], '.3g')} | "
                f"{format_summary(a['paired_difference']['best baseline'], '.3g')} |")
    lines += ["", "Temperature against gain: the policy minus its own kT trajectory replayed with the weight noise "
              "off, paired by held-out seed, averaged over runs (mean [95% interval]):", "",
              "| task | algorithm | return | rms_e | steady rms_e | off_rms | the weight noise |",
              "|---|---|---|---|---|---|---|"]
    for task, entry in report["tasks"].items():
        for algo, a in entry["algorithms"].items():
            noise = a["noise_minus_no_noise"]
            lines.append(f"| {task} | {algo.upper()} | " + " | ".join(format_summary(noise[m], ".3g") for m in
                                                                 ("return", "rms_e", "steady_rms_e", "off_rms"))
                         + f" | {noise_says(noise)} |")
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
    labels = [f"{task.removeprefix('LyLATherm-')} {algo.upper()}"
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
        profile = a["profile"]
        axes[2].step(profile["tau"], profile["fraction"], where="post", color=f"C{i}", label=labels[i])
        if "low" in profile:
            axes[2].fill_between(profile["tau"], profile["low"], profile["high"], step="post", color=f"C{i}",
                                 alpha=0.2, lw=0)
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
    axes[2].set_title("performance profile: runs with score > tau (band: 95%)", fontsize=9)
    axes[2].set_xlabel("tau (normalised score)")
    axes[2].grid(alpha=0.3)
    axes[2].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    return path


def write(report: dict[str, Any], out: Path) -> None:
    """``verdict.md``, ``verdict.json`` and ``verdict.png`` in ``out``, renamed into place."""
    check_destination(out)
    with atomic_directory(out) as work:
        (work / "verdict.md").write_text(markdown(report))
        write_json(work / "verdict.json", report)
        figure(report, work / "verdict.png")


__all__ = ["MissingRliableError", "figure", "group_runs", "markdown", "policy_episodes", "verdict", "write"]
