"""Does feedback matter? A learned policy against its own mean ``kT(t)`` played back open-loop (issue 50).

The policy runs the held-out seeds; its applied ``kT``, interval by interval, averaged over those
seeds, is a schedule that ignores the observation
(:class:`~lylatherm_env.learning.open_loop_schedules.OpenLoop`), which then runs the same seeds in
the policy's own environment. The difference policy minus replay, paired by seed, with its 95%
t-interval, is what the policy's use of the observation is worth: about 0 for a policy that is
open-loop in effect (exactly 0 for one that is open-loop: :func:`replay_open_loop` of an
open-loop controller's own episodes gives back its returns bit for bit).

The policy's held-out episodes are those of ``lylatherm verdict`` (its cache in the run folder,
``verdict_episodes.json``, read when it holds these seeds at the run's step count; otherwise the
policy runs here, and nothing is written into the run folder).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env.learning.controllers import Policy, Recorded
from lylatherm_env.learning.episodes import Episodes, run_episodes
from lylatherm_env.learning.open_loop_schedules import OpenLoop, returns_of
from lylatherm_env.learning.training import budget_of, load, read_meta
from lylatherm_env.learning.verdict_runs import CACHE, NOISE_METRICS, label_of, mean_trace
from lylatherm_env.statistics import Summary, summarize


@dataclass
class PolicyEpisodes:
    """A policy's held-out returns and its applied ``kT`` per interval, averaged over the seeds.

    A return is NaN for a diverged episode; the mean ``kT`` is NaN past the end of every episode.
    ``cached``: whether the episodes came from the verdict's cache.
    """

    seeds: list[int]
    returns: list[float]
    mean_k_t: list[float]
    cached: bool


def _floats(values: Sequence[float | None]) -> list[float]:
    return [math.nan if v is None else float(v) for v in values]


def policy_episodes(run: Path | str, seeds: Sequence[int], bar: tqdm | None = None) -> PolicyEpisodes:
    """The deterministic policy of ``run`` on ``seeds``, from the verdict's cache or run here.

    The cache is read when it holds these seeds at the run's step count; otherwise the policy runs
    here, and nothing is cached.

    Args:
        run: A run folder written by ``lylatherm train``.
        seeds: The held-out seeds.
        bar: A progress bar to advance by env steps.

    Returns:
        The policy's returns and mean ``kT`` trace.
    """
    run = Path(run)
    meta = read_meta(run)
    seeds = list(seeds)
    key = {"timesteps": int(meta["total_timesteps"]), "seeds": seeds, "metrics": list(NOISE_METRICS)}
    cache = run / CACHE
    if cache.exists():
        try:
            saved = json.loads(cache.read_text())
            if saved.get("key") == key:
                return PolicyEpisodes(seeds, _floats(saved["policy"]["return"]), _floats(saved["k_t"]["mean"]), True)
        except (ValueError, KeyError, TypeError):
            pass  # a damaged cache: run the policy
    model, normalize, meta = load(run)
    episodes = run_episodes(Recorded(Policy(f"policy ({meta['algo']})", model, normalize)), meta["env_kwargs"],
                            seeds, bar)
    return PolicyEpisodes(seeds, [float(v) for v in episodes.metrics["return"]], mean_trace(episodes.trace_k_t),
                          False)


def mean_schedule(mean_k_t: Sequence[float]) -> tuple[float, ...]:
    """A mean ``kT`` trace as a schedule, its NaN entries filled.

    An interval past the end of every episode (NaN) holds the last finite value, so a replayed
    episode that lives longer runs on.

    Args:
        mean_k_t: The mean ``kT`` per interval (NaN: past the end of every episode).

    Returns:
        The schedule, one ``kT`` per interval.

    Raises:
        ValueError: a trace with no finite value.
    """
    values = np.asarray(mean_k_t, float)
    finite = np.flatnonzero(np.isfinite(values))
    if finite.size == 0:
        raise ValueError("the kT trace has no finite value: every episode ended before its first interval")
    filled = values.copy()
    for i in range(len(filled)):
        if not np.isfinite(filled[i]):
            filled[i] = filled[i - 1] if i > 0 else values[finite[0]]
    return tuple(float(v) for v in filled)


def replay_open_loop(mean_k_t: Sequence[float], env_kwargs: dict[str, Any], seeds: Sequence[int],
                     bar: tqdm | None = None, name: str = "its mean kT(t), open-loop") -> Episodes:
    """The schedule :func:`mean_schedule` of ``mean_k_t``, open-loop, on ``seeds``.

    Args:
        mean_k_t: The mean ``kT`` per interval.
        env_kwargs: The environment's arguments (the policy's own).
        seeds: One episode per seed.
        bar: A progress bar to advance by env steps.
        name: The replay's name.

    Returns:
        The replay's episodes.
    """
    return run_episodes(OpenLoop(name, k_t=mean_schedule(mean_k_t)), env_kwargs, list(seeds), bar=bar)


def paired_difference(first: Sequence[float], second: Sequence[float]) -> Summary:
    """``first - second`` per seed, summarised.

    Args:
        first: One value per seed.
        second: One value per seed, the same seeds in the same order.

    Returns:
        The mean and 95% t-interval over the seeds where both are finite.

    Raises:
        ValueError: sequences of different lengths (they must pair seed by seed).
    """
    if len(first) != len(second):
        raise ValueError(f"paired values need one per seed on both sides: {len(first)} against {len(second)}")
    return summarize(np.asarray(first, float) - np.asarray(second, float))


def says(difference: dict[str, Any]) -> str:
    """What a policy-minus-replay interval says."""
    if difference["n"] < 2 or not math.isfinite(difference["low"]):
        return "-"
    if difference["low"] > 0:
        return "feedback helps"
    if difference["high"] < 0:
        return "the open-loop replay is better"
    return "no significant difference"


def feedback_test(run: Path | str, seeds: Sequence[int], bar: tqdm | None = None) -> dict[str, Any]:
    """The feedback test of one run on ``seeds`` (see the module), JSON-ready.

    Args:
        run: A run folder written by ``lylatherm train``.
        seeds: The held-out seeds.
        bar: A progress bar to advance by env steps.

    Returns:
        The policy's and the replay's returns per seed and summarised, their paired difference and
        what it says, the replayed schedule.
    """
    run = Path(run)
    meta = read_meta(run)
    policy = policy_episodes(run, seeds, bar)
    replay = replay_open_loop(policy.mean_k_t, meta["env_kwargs"], seeds, bar)
    difference = paired_difference(policy.returns, replay.metrics["return"]).as_dict()
    return {"run": str(run), "task": meta.get("task", "LyLATherm-v0"), "row": label_of(meta),
            "algo": meta["algo"], "training_seed": meta.get("seed"), "timesteps": budget_of(meta),
            "seeds": list(seeds), "policy_from_cache": policy.cached,
            "policy": summarize(policy.returns).as_dict(), "open_loop": summarize(replay.metrics["return"]).as_dict(),
            "policy_minus_open_loop": difference, "says": says(difference),
            "policy_returns": policy.returns, "open_loop_returns": [float(v) for v in replay.metrics["return"]],
            "mean_k_t": list(mean_schedule(policy.mean_k_t)),
            "k_t_spread": float(np.nanmax(policy.mean_k_t) - np.nanmin(policy.mean_k_t))}


def row_feedback(runs: Sequence[Path | str], returns: Sequence[Sequence[float]], mean_k_t: Sequence[Sequence[float]],
                 env_kwargs: Sequence[dict[str, Any]], seeds: Sequence[int],
                 bar: tqdm | None = None, instances: Any = None) -> dict[str, Any]:
    """The feedback test of a verdict row: each run's policy against its own mean ``kT(t)``, open-loop.

    Each run's replay runs in its own environment (``env_kwargs``); the replays of runs that share
    one run in one batch (:func:`~lylatherm_env.learning.open_loop_schedules.returns_of`: the same
    returns as one :func:`replay_open_loop` each). The row's difference is the per-seed difference
    averaged over its runs first (as the verdict's other paired differences), then summarised.

    Args:
        runs: The row's run folders.
        returns: Each run's held-out returns, one per seed.
        mean_k_t: Each run's applied ``kT`` per interval, its mean over the seeds.
        env_kwargs: Each run's environment arguments.
        seeds: The held-out seeds.
        bar: A progress bar to advance by env steps.
        instances: An :class:`~lylatherm_env.learning.instance_scoring.InstancePlan`: the
            replays run each seed on every chosen instance (``returns`` are of those episodes).

    Returns:
        The row's ``policy_minus_open_loop`` and what it says, the replays' mean returns, how many
        runs beat their replay, lost to it or tied (their own 95% intervals), and each run's test.
    """
    seeds = list(seeds) if instances is None else instances.seeds(seeds)
    replays = np.full((len(runs), len(seeds)), np.nan)
    for env in {json.dumps(e, sort_keys=True) for e in env_kwargs}:
        index = [i for i, e in enumerate(env_kwargs) if json.dumps(e, sort_keys=True) == env]
        schedules = [OpenLoop("its mean kT(t), open-loop", k_t=mean_schedule(mean_k_t[i])) for i in index]
        kwargs = json.loads(env) if instances is None else instances.env(json.loads(env))
        replays[index] = returns_of(schedules, kwargs, seeds, bar)
    differences = [np.asarray(r, float) - replay for r, replay in zip(returns, replays)]
    per_run = []
    for run, difference, replay in zip(runs, differences, replays):
        summary = summarize(difference).as_dict()
        per_run.append({"run": str(run), "open_loop_return": float(np.mean(replay)),
                        "policy_minus_open_loop": summary, "says": says(summary)})
    row = summarize(np.mean(differences, axis=0)).as_dict()
    verdicts = [r["says"] for r in per_run]
    return {"policy_minus_open_loop": row, "says": says(row),
            "open_loop_returns": [float(np.mean(r)) for r in replays],
            "runs_better": verdicts.count("feedback helps"),
            "runs_worse": verdicts.count("the open-loop replay is better"),
            "runs_tied": len(verdicts) - verdicts.count("feedback helps")
            - verdicts.count("the open-loop replay is better"),
            "per_run": per_run}


__all__ = ["PolicyEpisodes", "feedback_test", "mean_schedule", "paired_difference", "policy_episodes",
           "replay_open_loop", "row_feedback", "says"]
