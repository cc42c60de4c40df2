"""Several training seeds of one setting, one run folder each, here or side by side on Ray.

:func:`train_seeds` trains, resumes or skips ``out/seed-<s>`` for every seed: the same call again
continues where it stopped, and a larger budget extends every run from its latest checkpoint.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from lylatherm_env import _core
from lylatherm_env._validation import as_count
from lylatherm_env.learning.run_folder import RunFolderError, as_recorded, read_meta, steps_done
from lylatherm_env.learning.training import MissingDependencyError, train
from lylatherm_env.outputs import check_destination
from lylatherm_env.settings import BACKENDS, DEFAULT_TASK, HYPERPARAMETERS, TrainSettings
from lylatherm_env.tasks import Task


def seed_step(run: Path, settings: TrainSettings, force: bool) -> str:
    """What the run of one seed needs: start, skip or resume.

    What the run of one seed needs (see :func:`train_seeds`): ``"start"`` (no run there, or
    ``force``), ``"skip"`` (finished at the requested budget) or ``"resume"``.
    """
    if not (run / "training.json").exists() or force:
        return "start"
    meta = read_meta(run)
    finished = meta["status"] == "finished" and meta["total_timesteps"] >= settings.total_timesteps
    return "skip" if finished else "resume"


def _train_seed(run: Path, seed: int, settings: TrainSettings, force: bool) -> str:
    """Trains, resumes or skips the run of one seed (:func:`seed_step`); what it did."""
    step = seed_step(run, settings, force)
    if step == "skip":
        return "finished, skipped"
    if step == "resume":
        train(run, total_timesteps=settings.total_timesteps, resume=True, progress=settings.progress,
              threads=settings.threads, learner_threads=settings.learner_threads)
        return "resumed"
    train(run, settings.replace(seed=seed), force=force)
    return "trained"


def differing_settings(meta: dict[str, Any], settings: TrainSettings | Mapping[str, Any]) -> list[str]:
    """What a run folder and some settings set apart.

    What a run folder's ``training.json`` and :func:`train_seeds`' ``settings`` set apart (the
    algorithm, task, batch size, environment arguments and hyperparameters), as ``name: folder's
    value, settings' value`` lines; empty when the run is the one these settings train.
    """
    ours_settings = TrainSettings.of(settings)
    ours = {"algo": ours_settings.algo, "task": ours_settings.task, "num_envs": ours_settings.num_envs,
            **{f"env_kwargs.{k}": v for k, v in ours_settings.env_kwargs.items()},
            **{f"hyperparameters.{k}": v for k, v in ours_settings.hyperparameters.items()},
            "instances": None if ours_settings.instances is None else str(ours_settings.instances)}
    theirs = {"algo": meta["algo"], "task": meta.get("task", DEFAULT_TASK), "num_envs": meta["num_envs"],
              **{f"env_kwargs.{k}": v for k, v in meta["env_kwargs"].items()},
              **{f"hyperparameters.{k}": v for k, v in
                 {**HYPERPARAMETERS, **meta.get("hyperparameters", {})}.items()},
              "instances": (meta.get("instances") or {}).get("spec")}
    return [f"{name}: {as_recorded(theirs.get(name))!r} in the folder, {as_recorded(ours.get(name))!r} here"
            for name in sorted(set(ours) | set(theirs)) if as_recorded(ours.get(name)) != as_recorded(theirs.get(name))]


def measured_speed(runs: list[Path]) -> float | None:
    """The median training speed of the finished runs.

    The median training speed (env steps/s, from ``training.json``) of the finished runs among
    ``runs``, or None when none has finished: what a dry run's time estimate goes by (the speed
    of a machine as loaded as when they trained). Folders without a run are left out.
    """
    speeds = []
    for run in runs:
        if (run / "training.json").exists():
            meta = read_meta(run)
            if meta["status"] == "finished" and meta.get("env_steps_per_s"):
                speeds.append(float(meta["env_steps_per_s"]))
    return float(np.median(speeds)) if speeds else None


def planned_step(run: Path, settings: TrainSettings, force: bool) -> tuple[str, int]:
    """What the run of one seed would do, without doing it.

    What :func:`_train_seed` would do with ``run`` (:func:`seed_step`), without doing it: a
    line saying so, and the env steps it would train (from the latest checkpoint of an unfinished
    run).
    """
    budget = int(settings.total_timesteps)
    step = seed_step(run, settings, force)
    if step == "start":
        return f"would start: {budget:,} steps", budget
    if step == "skip":
        return f"finished at {read_meta(run)['total_timesteps']:,} steps, would skip", 0
    done = steps_done(run)
    return f"would resume at {done:,} of {budget:,} steps ({done / budget:.0%})", max(budget - done, 0)


def train_seeds(out: Path | str, seeds: list[int], settings: TrainSettings | Mapping[str, Any] | None = None,
                force: bool = False, backend: str | None = None, address: str | None = None,
                dry_run: bool = False) -> list[Path]:
    """One run folder per training seed, ``out/seed-<s>``, each trained, resumed or skipped.

    A run finished at the requested budget is skipped, and an unfinished one, or one finished at
    a smaller budget, is resumed up to it: the same call again continues where it stopped, and a
    larger ``total_timesteps`` extends every run from its latest checkpoint. Every seed and
    setting is checked before any run starts.

    Args:
        out: The folder of the run folders.
        seeds: The training seeds, none repeated.
        settings: :func:`~lylatherm_env.learning.training.train`'s settings (its ``seed`` is
            replaced by each of ``seeds``; a mapping of some of them, or None for the defaults).
        force: Start every run over; without it, a folder holding a run with other settings
            (:func:`differing_settings`) is refused.
        backend: ``"local"`` trains the runs one after another; ``"ray"`` as Ray tasks side by
            side (each asks for the batch's threads as its CPUs). None: the settings' backend.
        address: With ``"ray"``, the cluster to join (None: start a local Ray).
        dry_run: Train nothing: say what each run would do (:func:`planned_step`) and how many env
            steps are left.

    Returns:
        The run folders, in the order of ``seeds``.

    Raises:
        OutOfRangeError: No seed, or a repeated one.
        UnknownNameError: An unknown backend.
        RunFolderError: A folder holding a run with other settings, without ``force``.
        MissingDependencyError: ``backend="ray"`` without Ray.
    """
    settings = TrainSettings.of(settings)
    backend = settings.backend if backend is None else backend
    out = Path(out)
    checked = [as_count(f"seeds[{i}]", s) for i, s in enumerate(seeds)]
    if not checked:
        raise _core.OutOfRangeError("seeds is empty: give at least one training seed")
    if len(set(checked)) != len(checked):
        raise _core.OutOfRangeError(f"seeds {' '.join(map(str, checked))} repeats a seed")
    if backend not in BACKENDS:
        raise _core.UnknownNameError(f"unknown backend {backend!r}: allowed {', '.join(BACKENDS)}")
    Task(**dict(settings.env_kwargs))
    check_destination(out)
    runs = [out / f"seed-{seed}" for seed in checked]
    refused = {}
    for run in runs:  # a folder trained otherwise is not resumed or skipped as if it were this run
        if (run / "training.json").exists() and not force:
            differ = differing_settings(read_meta(run), settings)
            if differ:
                refused[run] = (f"holds a run with other settings ({'; '.join(differ)}): give the folder's "
                                "settings to resume it, or --force to start it over")
    if refused and not dry_run:
        run, why = next(iter(refused.items()))
        raise RunFolderError(f"{run} {why}")
    if dry_run:
        left = 0
        for run in runs:
            if run in refused:
                print(f"{run}: would refuse: it {refused[run]}", file=sys.stderr, flush=True)
                continue
            line, steps = planned_step(run, settings, force)
            left += steps
            print(f"{run}: {line}", file=sys.stderr, flush=True)
        # The folder's finished runs measure the speed, the seeds asked for or not (they share
        # their settings), so a dry run of one seed has an estimate too.
        speed = measured_speed(sorted(out.glob("seed-*")))
        estimate = (f", about {left / speed / 3600:.1f} h at the {speed:,.0f} env steps/s its finished runs "
                    "measured" if left and speed else "")
        print(f"{out}: {left:,} of {len(runs) * settings.total_timesteps:,} env steps left{estimate}",
              file=sys.stderr, flush=True)
        return runs
    if backend == "local":
        for run, seed in zip(runs, checked):
            print(f"{run}: {_train_seed(run, seed, settings, force)}", file=sys.stderr, flush=True)
        return runs
    try:
        import ray
    except ImportError as error:
        raise MissingDependencyError("--backend ray needs Ray: pip install 'lylatherm_env[ray]'") from error
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False, configure_logging=False)
    cpus = settings.threads or 1
    task = ray.remote(num_cpus=cpus)(_train_seed)
    quiet = settings.replace(progress=False)
    pending = {task.remote(run, seed, quiet, force): run for run, seed in zip(runs, checked)}
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            print(f"{pending.pop(ref)}: {ray.get(ref)}", file=sys.stderr, flush=True)
    return runs

