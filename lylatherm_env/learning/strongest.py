"""The open-loop baselines in ``evaluate``, ``tasks`` and ``verdict``, and the strongest baseline (issue 50).

The open-loop baselines of :mod:`lylatherm_env.learning.open_loop` (the two-level step, the
CMA-ES piecewise-constant schedule, the refined decay) with the search budgets of
:data:`~lylatherm_env.settings.OPEN_LOOP_PLAN`, tuned on the tuning seeds only. Tuning them costs
minutes to a quarter of an hour a task (the CMA-ES schedule most), so they come, in this order:

1. **committed**: the tunings of ``docs/data/open_loop_baselines/open_loop_baselines.json``
   (written by ``scripts/studies/open_loop_baselines.py``), shipped in the package as
   ``lylatherm_env/learning/reference_baselines.json``
   (``scripts/tools/generate_reference_baselines.py``), when its entry for the task
   has the same environment, the same tuning seeds and the same search settings, its chosen
   schedules are rebuilt under the same names, and each scores on the tuning seeds exactly the
   tuning mean recorded (a changed simulator, reward or scenario gives another number, and the
   entry is refused, saying why on stderr);
2. **cached**: a tuning this package ran before, in the cache folder (``--open-loop-cache``;
   default ``$XDG_CACHE_HOME/lylatherm_env/open_loop``), checked the same way;
3. **tuned** here, with a progress bar, and then cached (written atomically: an interrupted
   tuning (Ctrl-C) leaves no file, and the next run tunes again).

**On instances** (``--instances``, issue 48; ``tuned_open_loop(..., instances=...)``): the same
three schedules tuned on every tuning seed on every instance of a set (the task's registered train
instances: each seed once per instance, as :class:`~lylatherm_env.learning.instance_scoring.InstancePlan`
expands them), a candidate's score its mean return over those episodes. Committed tunings of
that kind ship in ``lylatherm_env/learning/reference_train_instances.json``
(:data:`COMMITTED_TRAIN`, written by ``scripts/studies/train_instance_baselines.py``); an entry is
used only where its instances are the same set, field for field.

**The strongest non-learned baseline** (:func:`strongest`, the one definition: ``lylatherm
evaluate``, ``tasks``, ``verdict`` and ``score`` all use it, on the same candidates) is the one
whose tuning mean (its mean return on the tuning seeds) is the highest among every row of the
baseline table (:data:`CANDIDATES`): the eight classic ones of
:mod:`lylatherm_env.learning.baselines` (the best constant, the best hand schedule, the best
constant with a robust modification, tuned there; the gain-matched S1, S1 and the paper's three
laws, only run there) and the three open-loop schedules; the first of equal ones in that order.
It is chosen on the tuning seeds only, never on the held-out seeds it is then compared on.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env import _core
from lylatherm_env.envs.instance_sets import InstanceSet
from lylatherm_env.learning.controllers import Controller
from lylatherm_env.learning.open_loop import open_loop_baselines, task_of
from lylatherm_env.learning.open_loop_records import KEYS, NAMES, checked, rebuild
from lylatherm_env.learning.open_loop_schedules import episode_steps
from lylatherm_env.outputs import write_json_atomically
from lylatherm_env.settings import ENV_OPTION_DEFAULTS, LONG_EPISODE, OPEN_LOOP_PLAN
from lylatherm_env.statistics import summarize

#: The committed tunings, shipped with the package (generated from the study's output).
COMMITTED = Path(__file__).resolve().with_name("reference_baselines.json")

#: The study that wrote :data:`COMMITTED`.
STUDY = "python scripts/studies/open_loop_baselines.py"

#: The committed tunings on the registered train instances (issue 48), shipped with the package.
COMMITTED_TRAIN = Path(__file__).resolve().with_name("reference_train_instances.json")

#: The study that wrote :data:`COMMITTED_TRAIN`.
STUDY_TRAIN = "python scripts/studies/train_instance_baselines.py"

#: The classic baselines' keys, in the order of :func:`~lylatherm_env.learning.baselines.tuned_baselines`.
CLASSIC = ("constant", "schedule", "robust", "gain_matched", "s1", "mu2", "mu3", "mu4")

#: The candidates of :func:`strongest`, in the order that breaks ties: every row of the baseline table.
CANDIDATES = (*CLASSIC, *KEYS)

#: The settings of a plan that change a tuning (the held-out seeds do not).
TUNING_SETTINGS = ("points", "knots", "cma_budget", "popsize", "cma_sigma0", "two_level", "decay")


def default_cache() -> Path:
    """The cache folder of tunings run here: ``$XDG_CACHE_HOME/lylatherm_env/open_loop``."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "lylatherm_env" / "open_loop"


def plan_for(steps: int) -> dict[str, Any]:
    """The search settings of a task of ``steps`` intervals (``long`` on top past :data:`LONG_EPISODE`)."""
    settings = {k: v for k, v in OPEN_LOOP_PLAN.items() if k != "long"}
    if steps > LONG_EPISODE:
        settings.update(OPEN_LOOP_PLAN["long"])
    return json.loads(json.dumps(settings))


#: Environment arguments that do not change a tuning's task: the rendering, and the instances
#: (a tuning on instances records its set on its own, :func:`tuned_open_loop`).
NOT_THE_TASK = ("render_mode", "instances", "instance_selector", "obs_context")


def normalised_env(env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """Environment arguments with ``lylatherm train``'s environment defaults filled, as JSON reads them.

    So that a registered task's arguments and those a run recorded (which hold the defaults) compare
    equal. The rendering and the instances (:data:`NOT_THE_TASK`) are left out.
    """
    filled = {k: v for k, v in ENV_OPTION_DEFAULTS.items() if v is not None}
    return json.loads(json.dumps({**filled, **{k: v for k, v in env_kwargs.items() if k not in NOT_THE_TASK}}))


def on_instances(env_kwargs: dict[str, Any], seeds: Sequence[int],
                 instances: InstanceSet | None) -> tuple[dict[str, Any], list[int]]:
    """The tuning episodes on ``instances``: the set held in turn from slot 0, each seed once per instance.

    Episode ``s * K + j`` is seed ``s`` on instance ``j`` (the round robin of a batch whose
    candidates each take a multiple of ``K`` slots). ``None``: the task's own instance, unchanged.
    """
    if instances is None:
        return env_kwargs, list(seeds)
    if instances.instances is None:
        raise _core.OutOfRangeError(f"instances: {instances.name} is a sampler, whose episodes differ at every reset; "
                             "allowed: a listed instance set (a list of field dicts or a CSV file)")
    env = {k: v for k, v in env_kwargs.items() if k not in NOT_THE_TASK}
    return ({**env, "instances": instances, "instance_selector": "round_robin"},
            [int(s) for s in seeds for _ in range(len(instances))])


@dataclass
class OpenLoopBaseline:
    """One tuned open-loop baseline: its controller, its tuning's record, where it came from, its command."""

    key: str
    controller: Controller
    tuning: dict[str, Any]
    source: str
    command: str

    @property
    def name(self) -> str:
        """The controller's name."""
        return self.controller.name

    @property
    def tuning_mean(self) -> float:
        """Its mean return on the tuning seeds."""
        return float(self.tuning["best_score"])

    def budget(self) -> str:
        """The search budget, in words: schedules evaluated, each on every tuning seed."""
        b = self.tuning["budget"]
        grid = b.get("grid") or (f"CMA-ES, {b['knots']} pieces, popsize {b['popsize']}, {b['generations']} "
                                 "generations + the warm start (the best two-level step)")
        seeds = self.tuning["tuning_seeds"]
        distinct = len(set(seeds))  # on instances each seed comes once per instance (on_instances)
        episodes = (f"{distinct} tuning seeds" if distinct == len(seeds)
                    else f"{distinct} tuning seeds x {len(seeds) // distinct} instances")
        return f"{self.tuning['evaluations']} schedules x {episodes}: {grid}"

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready fields (the tuning without its candidates)."""
        return {**row_fields(self.key, NAMES[self.key], self.name, self.tuning_mean, self.budget(), self.source,
                             self.command),
                "evaluations": self.tuning["evaluations"], "episodes": self.tuning["episodes"],
                "tuning": {k: v for k, v in self.tuning.items() if k != "candidates"}}


def row_fields(key: str, family: str, name: str, tuning_mean: float, budget: str, source: str,
               command: str) -> dict[str, Any]:
    """A baseline's row as the reports write it (the one home of its fields: the table's and the open-loop's)."""
    return {"key": key, "family": family, "name": name, "tuning_mean": float(tuning_mean), "search_budget": budget,
            "source": source, "command": command}


def _committed_entry(path: Path, task_id: str | None, env: dict[str, Any], seeds: list[int],
                     settings: dict[str, Any], instances: dict[str, Any] | None = None
                     ) -> tuple[dict[str, Any] | None, str]:
    """The committed entry of the task, if its environment, tuning seeds, settings and instances match."""
    if not path.exists():
        return None, f"{path} does not exist"
    try:
        tasks = json.loads(path.read_text())["tasks"]
    except (ValueError, KeyError) as error:
        return None, f"{path} is unreadable ({error})"
    matching = [e for t, e in tasks.items() if (task_id is None or t == task_id) and "tunings" in e]
    if not matching:
        return None, f"{path} holds no tuning of {task_id or 'this environment'}"
    entry = matching[0]
    if normalised_env(entry["env_kwargs"]) != env:
        return None, "its environment arguments differ"
    if list(entry["tuning_seeds"]) != seeds:
        return None, f"it was tuned on the seeds {entry['tuning_seeds']}, not {seeds}"
    recorded = {k: entry["settings"].get(k) for k in TUNING_SETTINGS}
    wanted = {k: settings.get(k) for k in TUNING_SETTINGS}
    if recorded != wanted:
        return None, f"its search settings {recorded} differ from {wanted}"
    if entry.get("instances") != instances:
        held = (entry.get("instances") or {}).get("instances")
        return None, f"it was tuned on the instances {held}, not {(instances or {}).get('instances')}"
    return entry, ""


def _cache_file(cache: Path, task_id: str | None, key: dict[str, Any]) -> Path:
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]
    return cache / f"{task_id or 'task'}-{digest}.json"


def _say(message: str) -> None:
    print(message, file=sys.stderr)


def tuned_open_loop(env_kwargs: dict[str, Any], seeds: Sequence[int], task_id: str | None = None,
                    cache: Path | str | None = None, committed: Path | str | None = COMMITTED,
                    bar: tqdm | None = None, say: Callable[[str], None] = _say,
                    instances: InstanceSet | None = None) -> list[OpenLoopBaseline]:
    """The task's three open-loop baselines: committed, cached or tuned here (see the module).

    Args:
        env_kwargs: The task's environment arguments.
        seeds: The tuning seeds.
        task_id: The registered task (picks the committed entry; None: the first that matches).
        cache: The cache folder (None: :func:`default_cache`).
        committed: The committed tunings (None: none). With ``instances``, a file of tunings on
            instances (:data:`COMMITTED_TRAIN`); the default :data:`COMMITTED` then means that one.
        bar: A progress bar to advance by env steps.
        say: Where the lines about stale records and tunings go (default: stderr).
        instances: Tune on every tuning seed on each of these instances (None: on the task's own
            instance).

    Returns:
        The baselines, in the order of :data:`KEYS`.
    """
    seeds = list(seeds)
    steps = episode_steps(task_of(env_kwargs))
    settings = plan_for(steps)
    env = normalised_env(env_kwargs)
    held = None if instances is None else json.loads(json.dumps(instances.as_dict()))
    tuning_env, episodes = on_instances(env_kwargs, seeds, instances)
    if instances is not None and committed is not None and Path(committed) == COMMITTED:
        committed = COMMITTED_TRAIN
    label = task_id or "the task"
    where = "" if instances is None else f" on {len(instances)} instances ({instances.name})"
    if committed is not None:
        entry, why = _committed_entry(Path(committed), task_id, env, seeds, settings, held)
        if entry is not None:
            controllers, why = checked(tuning_env, episodes, entry["tunings"], settings, bar)
            if controllers is not None:
                study = STUDY if instances is None else STUDY_TRAIN
                command = f"{study} --task {task_id}" if task_id else study
                return [OpenLoopBaseline(k, controllers[k], entry["tunings"][k], "committed", command) for k in KEYS]
        say(f"{label}: the committed open-loop baselines{where} are not used: {why}")
    key = {"env_kwargs": env, "tuning_seeds": seeds, "settings": settings}
    if held is not None:
        key["instances"] = held
    path = _cache_file(Path(cache) if cache is not None else default_cache(), task_id, key)
    command = ("open_loop_baselines(env_kwargs, tuning_seeds, **plan_for(steps)) of lylatherm_env.learning."
               f"{{open_loop, strongest}}{where}, tuned by this command and cached in {path}")
    if path.exists():
        try:
            saved = json.loads(path.read_text())
            if saved.get("key") == key:
                controllers, why = checked(tuning_env, episodes, saved["tunings"], settings, bar)
                if controllers is not None:
                    return [OpenLoopBaseline(k, controllers[k], saved["tunings"][k], "cached", command) for k in KEYS]
                say(f"{label}: the cached open-loop baselines in {path} are stale: {why}; tuning again")
        except (ValueError, KeyError, TypeError):
            pass  # a damaged cache: tune again
    evaluations = (settings["points"] + settings["cma_budget"] + 18 + len(settings["decay"]["taus"])
                   * len(settings["decay"]["floors"]) + 6 * settings["two_level"]["points"])
    say(f"{label}: tuning the open-loop baselines{where} on {len(seeds)} tuning seeds (about {evaluations} "
        f"schedules x {len(episodes)} episodes of {steps} intervals; cached in {path})")
    tuned = open_loop_baselines(tuning_env, episodes, points=settings["points"], knots=settings["knots"],
                                cma_budget=settings["cma_budget"], cma_seed=0, cma_sigma0=settings["cma_sigma0"],
                                two_level=settings["two_level"], decay=settings["decay"],
                                popsize=settings["popsize"], bar=bar)
    tunings = {k: t.as_dict() for k, t in zip(("constant", *KEYS), tuned.tunings)}
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomically(path, {"key": key, "tunings": tunings})
    chosen = dict(zip(("constant", *KEYS), tuned.controllers))
    return [OpenLoopBaseline(k, chosen[k], json.loads(json.dumps(tunings[k])), "tuned", command) for k in KEYS]


def strongest(tuning_means: dict[str, float]) -> str:
    """The strongest non-learned baseline: the highest tuning mean (the first of equal ones).

    The one definition (see the module): ``tuning_means`` holds every candidate of
    :data:`CANDIDATES` the table has, by key (any other names are compared in their order).

    Args:
        tuning_means: Each baseline's mean return on the tuning seeds, by key.

    Returns:
        The strongest baseline's key.
    """
    order = [k for k in CANDIDATES if k in tuning_means] + [k for k in tuning_means if k not in CANDIDATES]
    return max(order, key=lambda name: (tuning_means[name], -order.index(name)))


def score_scale(constant: Sequence[float] | np.ndarray, best: Sequence[float] | np.ndarray,
                ) -> tuple[bool, float, dict[str, Any]]:
    """The verdict's scale: whether it is normalised, its unit, and the baseline's gap over the constant.

    Normalised when the strongest baseline beats the best constant on the held-out seeds
    (``best - constant`` paired by seed, its 95% interval above 0); the unit is then the gap of
    their mean returns, so that a score is 0 at the best constant and 1 at the strongest baseline.
    Otherwise the unit is 1: a score is the raw return difference over the best constant.

    Args:
        constant: The best constant's held-out returns, one per seed.
        best: The strongest baseline's, on the same seeds.

    Returns:
        ``(normalised, scale, gap)``.
    """
    gap = summarize(np.asarray(best, float) - np.asarray(constant, float))
    normalised = bool(gap.low > 0)
    scale = float(np.mean(best) - np.mean(constant)) if normalised else 1.0
    return normalised, scale, gap.as_dict()


def normalised_score(mean_return: float, r_constant: float, scale: float) -> float:
    """``(mean_return - r_constant) / scale``: 0 at the best constant, 1 at the strongest baseline."""
    return (float(mean_return) - float(r_constant)) / float(scale)


__all__ = ["CANDIDATES", "CLASSIC", "COMMITTED", "COMMITTED_TRAIN", "KEYS", "NAMES", "NOT_THE_TASK", "STUDY",
           "STUDY_TRAIN", "OpenLoopBaseline", "checked", "default_cache", "normalised_env", "normalised_score",
           "on_instances", "plan_for", "rebuild", "row_fields", "score_scale", "strongest", "tuned_open_loop"]
