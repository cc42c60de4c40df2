"""The runs of ``lylatherm verdict``: grouped by task and row, and their held-out episodes cached.

The half of :mod:`lylatherm_env.learning.verdict` that reads run folders: which row a run is
(:func:`label_of`), its task's environment (:func:`task_env_kwargs`), the runs grouped
(:func:`group_runs`), and each run's held-out episodes, cached in its folder
(:func:`policy_episodes`). Re-exported by :mod:`lylatherm_env.learning.verdict`.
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

from lylatherm_env.learning.controllers import Policy, Recorded, Replay
from lylatherm_env.learning.episodes import run_episodes
from lylatherm_env.learning.instance_scoring import InstancePlan
from lylatherm_env.learning.run_folder import RunFolderError, load, read_meta
from lylatherm_env.outputs import write_json_atomically
from lylatherm_env.settings import DEFAULT_TASK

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


def policy_episodes(run: Path, held_out: list[int], bar: tqdm | None = None,
                    instances: InstancePlan | None = None) -> dict[str, dict[str, list[float]]]:
    """A run's policy on the held-out seeds, and its replay with the weight noise off.

    A run's deterministic policy on the held-out seeds, and the replay of its actions with the
    weight noise off (``weight_noise=False``: the same ``kT`` trajectory, so the same Ito
    compensation gain, and no noise): ``{"policy": {metric: values}, "noise off": {...}}`` for
    :data:`NOISE_METRICS`. A run trained on the gain has no noise to turn off: only ``"policy"``.
    Beside them ``"k_t"``: ``{"t": interval end times, "mean": the applied kT per interval, its
    mean over the seeds}`` (the replay applies the same). Read from the run's cache when it holds
    these seeds at this step count, else run and cached (written atomically). With ``instances``
    (:class:`~lylatherm_env.learning.instance_scoring.InstancePlan`), each seed on every chosen
    instance (``held_out`` is then the plain seeds; the episodes are ``plan.seeds(held_out)``).
    """
    meta = read_meta(run)
    kinds = ("policy",) if trained_on_the_gain(meta) else ("policy", "noise off")
    key = {"timesteps": int(meta["total_timesteps"]), "seeds": held_out, "metrics": list(NOISE_METRICS)}
    env_kwargs, seeds = meta["env_kwargs"], held_out
    if instances is not None:
        key["instances"] = instances.chosen.as_dict()
        env_kwargs, seeds = instances.env(env_kwargs), instances.seeds(held_out)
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
    runs = {"policy": run_episodes(recorded, env_kwargs, seeds, bar)}
    if "noise off" in kinds:
        runs["noise off"] = run_episodes(Replay("noise off", recorded, {"weight_noise": False}), env_kwargs, seeds, bar)
    result = {k: {m: [float(v) for v in e.metrics[m]] for m in NOISE_METRICS} for k, e in runs.items()}
    result["k_t"] = {"t": list(runs["policy"].trace_t), "mean": mean_trace(runs["policy"].trace_k_t)}
    write_json_atomically(cache, {"key": key, **result})
    return result


def _floats(values: list[float | None]) -> list[float]:
    """Numbers read back from JSON, which keeps NaN (a metric of a diverged episode) as null."""
    return [math.nan if v is None else float(v) for v in values]


def padded(trace: list[float], length: int) -> list[float]:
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


__all__ = ["CACHE", "NOISE_METRICS", "group_runs", "label_of", "mean_trace", "padded", "policy_episodes",
           "task_env_kwargs", "trained_on_the_gain"]
