"""Any policy scored against the tuned baselines: ``score(policy, task, instances="test")`` (issue 48).

    from lylatherm_env.learning.score import score
    report = score(lambda obs: np.zeros((len(obs), 1), np.float32), "LyLATherm-Noisy-v0")

``policy`` is a batched callable from observations ``(N, d)`` to actions ``(N, m)`` in
``[-1, 1]`` (a CleanRL or RLlib network, a hand-written schedule: nothing of ``lylatherm
train``). It runs one episode per seed (default: the study's held-out seeds 10000-10015) on each
instance, in the task's environment (the arguments the shipped baselines ran in), all of them
sub-environments of one native batch (sub-environment ``i`` on instance ``j`` is a single env on
``j``, bit for bit).

Against it, the best constant ``kT`` and the strongest non-learned baseline (the verdict's, one
definition: :func:`lylatherm_env.learning.strongest.strongest` over every baseline of the
verdict's table), each tuned on the task's tuning seeds:

- on the task's own instance (``instances=None``), the shipped baselines
  (:mod:`lylatherm_env.learning.reference_scores`): on the held-out seeds their shipped returns
  are used as they are, on other seeds they are replayed there (the same controllers);
- on instances, of a task with registered train instances (:mod:`lylatherm_env.tasks.instance_splits`),
  the baselines are **tuned on the train instances** and scored on the chosen ones, as ``lylatherm
  verdict --instances`` does (:func:`~lylatherm_env.learning.baseline_table.baseline_table`: the
  classic ones tuned here, minutes; the open-loop schedules the committed train tunings);
  ``tuning_seeds``, ``sweep_points`` and ``open_loop`` set that tuning;
- on instances of another task, the shipped baselines replayed there (the report says so).

Every difference is paired by seed and instance (tunings and replays are kept for the next policy
scored in the same process).

The report: the package, task and schema versions, the seeds and instances, the **normalised
score** (``(R_policy - R_constant) / (R_strongest - R_constant)`` over every seed and instance: 0
the best constant, 1 the strongest baseline; raw return differences where the strongest does not
beat the constant significantly, as ``lylatherm verdict`` does), its IQM and mean over the
episodes with rliable's stratified bootstrap 95% intervals (episodes of one instance resampled
together), and the paired differences policy minus the constant and minus the strongest with 95%
t-intervals, per instance and over all.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env import _core
from lylatherm_env._validation import as_count, as_seed
from lylatherm_env.envs.instance_sets import InstanceSet, resolve
from lylatherm_env.learning.baseline_table import BaselineTable, baseline_table
from lylatherm_env.learning.bootstrap import interval_estimates, rliable
from lylatherm_env.learning.controllers import Controller
from lylatherm_env.learning.episodes import run_episodes
from lylatherm_env.learning.instance_scoring import InstancePlan, plan_of
from lylatherm_env.learning.reference_scores import (
    baseline_name,
    controller_of,
    every_baseline,
    held_out_returns,
    paired_score,
    reference,
    scale_of,
    strongest_key,
)
from lylatherm_env.settings import SWEEP_POINTS
from lylatherm_env.statistics import summarize
from lylatherm_env.tasks import Task
from lylatherm_env.tasks.instance_splits import SPLITS
from lylatherm_env.tasks.registry import TASKS

#: The version of the report's layout.
SCHEMA_VERSION = 1

#: Bootstrap resamples of the IQM's and the mean's intervals, and their generator's seed.
REPS, BOOTSTRAP_SEED = 2000, 0


class PolicyController(Controller):
    """A batched callable from observations to actions, as a controller of the evaluation."""

    acts_in_k_t = False  # a policy's actions lie in each slot's own normalised range

    def __init__(self, name: str, policy: Callable[[np.ndarray], Any],
                 reset_options: dict[str, Any] | None = None) -> None:
        super().__init__(name, reset_options=dict(reset_options or {}))
        self.policy = policy

    def act(self, observations: np.ndarray, task: Task) -> np.ndarray:
        """The policy's actions, as float32 ``(N, m)``."""
        actions = np.asarray(self.policy(observations), dtype=np.float32)
        return actions.reshape(len(observations), -1)


def load_policy(spec: str) -> Callable[[np.ndarray], Any]:
    """The callable ``module:function`` names (``module`` a module name or a ``.py`` file's path).

    Raises:
        UnknownNameError: no ``:``, or no such attribute, or one that is not callable.
    """
    module_name, _, attribute = spec.rpartition(":")
    if not module_name or not attribute:
        raise _core.UnknownNameError(f"--policy {spec!r}: allowed module:function (or path/to/file.py:function)")
    if module_name.endswith(".py"):
        path = Path(module_name)
        if not path.exists():
            raise FileNotFoundError(f"--policy {spec!r}: no file {path}")
        loader = importlib.util.spec_from_file_location(path.stem, path)
        assert loader is not None and loader.loader is not None
        module = importlib.util.module_from_spec(loader)
        sys.modules[path.stem] = module
        loader.loader.exec_module(module)
    else:
        module = importlib.import_module(module_name)
    policy = getattr(module, attribute, None)
    if not callable(policy):
        raise _core.UnknownNameError(f"--policy {spec!r}: {module_name} has no callable {attribute!r}")
    return policy  # type: ignore[no-any-return]


def _instances(task: str, instances: Any) -> tuple[InstanceSet | None, list[dict[str, Any] | None]]:
    if instances is None:
        return None, [None]
    chosen = resolve(instances, task)
    if not chosen.finite:
        raise _core.OutOfRangeError(f"{chosen.name}: score needs a finite instance set (a list or a CSV file), "
                                    "not a sampler")
    return chosen, [chosen[j] for j in range(len(chosen))]


#: The baselines' replays on other seeds or instances, kept for the next policy scored there.
_REPLAYS: dict[str, list[float]] = {}


def _replayed(task: str, key: str, env_kwargs: dict[str, Any], seeds: list[int], bar: tqdm | None) -> list[float]:
    """Baseline ``key``'s returns on ``seeds`` in ``env_kwargs``, replayed once per process."""
    baseline = every_baseline(task)[key]
    label = json.dumps([task, key, baseline.get("controller", baseline["name"]), env_kwargs, seeds], sort_keys=True,
                       default=repr)
    if label not in _REPLAYS:
        controller = controller_of(baseline)
        _REPLAYS[label] = list(run_episodes(controller, env_kwargs, seeds, bar=bar).metrics["return"])
    return list(_REPLAYS[label])


def _seeds(name: str, given: Sequence[int] | None, shipped: Sequence[int]) -> list[int]:
    """``given`` checked (each a seed, at least one), or the ``shipped`` seeds when None."""
    if given is None:
        return list(shipped)
    seeds = [as_seed(f"{name}[{i}]", s) for i, s in enumerate(given)]
    if not seeds:
        raise _core.OutOfRangeError(f"{name} is empty: allowed at least one seed")
    return seeds


#: The baselines tuned on a task's train instances, kept for the next policy scored on the same episodes.
_TABLES: dict[str, BaselineTable] = {}


def tuned_on_train(task: str, instances: Any, seeds: Sequence[int] | None = None,
                   tuning_seeds: Sequence[int] | None = None, sweep_points: int = SWEEP_POINTS,
                   open_loop: bool = True, bar: tqdm | None = None) -> tuple[InstancePlan, BaselineTable]:
    """The baselines :func:`score` compares with on ``instances`` of a task with train instances.

    The verdict's baseline table (:func:`~lylatherm_env.learning.baseline_table.baseline_table`):
    every baseline tuned on ``tuning_seeds`` on the task's registered train instances, and run on
    ``seeds`` on each chosen instance (episode ``s * K + j``: seed ``s`` on instance ``j``). Kept for
    the process, so the next policy scored on the same episodes costs no tuning. Defaults: the
    shipped held-out and tuning seeds.

    Raises:
        UnknownNameError: a task without shipped baselines or registered train instances.
        OutOfRangeError: a sampler, or a bad seed or sweep.
    """
    entry = reference(task)
    env_kwargs = dict(entry["env_kwargs"])
    plan = plan_of(task, instances)
    if plan is None:
        raise _core.OutOfRangeError("instances is None: the baselines of the task's own instance are the shipped ones")
    held_out = _seeds("seeds", seeds, entry["held_out_seeds"])
    tuning = _seeds("tuning_seeds", tuning_seeds, entry["tuning_seeds"])
    points = as_count("sweep_points", sweep_points, low=2)
    label = json.dumps([task, plan.chosen.as_dict(), env_kwargs, tuning, held_out, points, bool(open_loop)],
                       sort_keys=True, default=repr)
    if label not in _TABLES:
        _TABLES[label] = baseline_table(env_kwargs, tuning, held_out, points, task, bool(open_loop), bar=bar,
                                        instances=plan)
    return plan, _TABLES[label]


def score(policy: Callable[[np.ndarray], Any], task: str = "LyLATherm-Changing-v0", instances: Any = None,
          seeds: Sequence[int] | None = None, obs_context: Sequence[str] | None = None, name: str = "policy",
          reps: int = REPS, progress: bool = False, env_overrides: dict[str, Any] | None = None,
          tuning_seeds: Sequence[int] | None = None, sweep_points: int = SWEEP_POINTS,
          open_loop: bool = True) -> dict[str, Any]:
    """The policy's scores against the tuned baselines (see the module's docstring).

    Args:
        policy: A batched callable from observations to actions.
        task: A task with shipped baselines.
        instances: None (the task's own instance), ``"train"``, ``"test"``, a CSV file, a list
            of field dicts or an :class:`~lylatherm_env.envs.instance_sets.InstanceSet`.
        seeds: One episode per seed and instance (default: the shipped held-out seeds).
        obs_context: Instance fields the policy observes (``LyLAThermEnv``'s ``obs_context``).
        name: The policy's name in the report.
        reps: Bootstrap resamples of the IQM's and the mean's intervals.
        progress: Show a progress bar.
        env_overrides: Arguments of the policy's environment over the task's (a policy trained on
            another loop, e.g. ``{"weight_noise": False}``); the baselines keep the task's.
        tuning_seeds: The seeds the baselines are tuned on, on the train instances (default the
            shipped tuning seeds, 20000-20003; with ``instances`` of a task with train instances).
        sweep_points: The constants of that tuning's sweep.
        open_loop: Whether that tuning includes the open-loop schedules (committed for the
            shipped tuning seeds; else tuned here, a quarter of an hour a task).

    Returns:
        The report (JSON-ready).

    Raises:
        UnknownNameError: a task without shipped baselines.
        OutOfRangeError: a sampler, ``obs_context`` without instances, a bad seed, or a tuning
            setting where no baseline is tuned here.
    """
    entry = reference(task)
    env_kwargs = dict(entry["env_kwargs"])
    shipped_seeds = list(entry["held_out_seeds"])
    seeds = _seeds("seeds", seeds, shipped_seeds)
    reps = as_count("reps", reps, low=1)
    chosen, fields = _instances(task, instances)
    if obs_context and chosen is None:
        raise _core.OutOfRangeError("obs_context needs instances: give instances=")
    # On instances of a task with train instances: the baselines tuned there (the verdict's plan).
    on_train = chosen is not None and task in SPLITS
    if not on_train and (tuning_seeds is not None or sweep_points != SWEEP_POINTS or not open_loop):
        raise _core.OutOfRangeError("tuning_seeds, sweep_points and open_loop set the baselines' tuning on the train "
                                    "instances: give instances= of a task with train instances "
                                    f"({', '.join(SPLITS)}); else the shipped baselines are scored")
    if on_train:  # checked before the policy runs: a bad tuning argument wastes no episodes
        _seeds("tuning_seeds", tuning_seeds, entry["tuning_seeds"])
        as_count("sweep_points", sweep_points, low=2)
    strongest = strongest_key(task)
    returns: dict[str, list[list[float]]] = {"constant": [], "strongest": []}
    replayed = chosen is not None or seeds != shipped_seeds
    with tqdm(desc=f"score {task}", unit="step", disable=not progress) as bar:
        # The policy: every instance's episodes in one batch (slot j * S + s: instance j, seed s).
        own = {**env_kwargs, **(env_overrides or {})}
        if chosen is None:
            controller, kwargs, slot_seeds = PolicyController(name, policy), own, seeds
        else:
            controller = PolicyController(name, policy, {"instance": [j for j in range(len(fields)) for _ in seeds]})
            kwargs = {**own, "instances": chosen, "obs_context": obs_context}
            slot_seeds = seeds * len(fields)
        flat = run_episodes(controller, kwargs, slot_seeds, bar=bar).metrics["return"]
        returns["policy"] = [list(flat[j * len(seeds):(j + 1) * len(seeds)]) for j in range(len(fields))]
        plan, table = None, None
        if on_train:  # tuned on train; episode s * K + j is on instance j: split into (instances, seeds)
            plan, table = tuned_on_train(task, instances, seeds, tuning_seeds, sweep_points, open_loop, bar)
            strongest = table.strongest
            returns["constant"] = plan.split(table.episodes["constant"].metrics["return"]).tolist()
            returns["strongest"] = plan.split(table.episodes[strongest].metrics["return"]).tolist()
        else:
            for instance in fields:
                for key, side in (("constant", "constant"), (strongest, "strongest")):
                    if not replayed:
                        returns[side].append(held_out_returns(task, key))
                        continue
                    plain = env_kwargs if instance is None else {**env_kwargs, **instance}
                    returns[side].append(_replayed(task, key, plain, seeds, bar))
    report = _report(returns, reps)
    spec = TASKS.get(task)
    from lylatherm_env import __version__

    return {
        "schema_version": SCHEMA_VERSION, "package": {"name": "lylatherm_env", "version": __version__},
        "task": {"id": task, "version": None if spec is None else spec.version, "env_kwargs": env_kwargs},
        "policy": name, "seeds": seeds, "env_overrides": dict(env_overrides or {}),
        "instances": None if chosen is None else {**chosen.as_dict(), "obs_context": list(obs_context or [])},
        "baselines": _baselines(task, entry, strongest, replayed, chosen is not None, plan, table, open_loop),
        **report, "returns": returns}


def _baselines(task: str, entry: dict[str, Any], strongest: str, replayed: bool, on_instances: bool,
               plan: InstancePlan | None, table: BaselineTable | None, open_loop: bool) -> dict[str, Any]:
    """The report's ``baselines``: which, tuned where, and where their returns come from."""
    if plan is not None and table is not None:
        return {"constant": table.row("constant").name, "strongest_key": strongest,
                "strongest": f"{baseline_name(strongest)}: {table.row(strongest).name}",
                "returns": "tuned on the train instances, run on these seeds and instances",
                "tuned_on": plan.says(open_loop), "tuning": plan.as_dict(open_loop), "table": table.as_dict()}
    own = "the task's own instance" + (" (the task has no registered train instances)" if on_instances else "")
    return {"constant": entry["baselines"]["constant"]["name"], "strongest_key": strongest,
            "strongest": f"{baseline_name(strongest)}: {every_baseline(task)[strongest]['name']}",
            "returns": "replayed on these seeds and instances" if replayed else "shipped",
            "tuned_on": own,
            "source": "docs/data/open_loop_baselines (tuned on the tuning seeds "
                      f"{entry['tuning_seeds'][0]}-{entry['tuning_seeds'][-1]}, the task's own instance)"}


def _report(returns: dict[str, list[list[float]]], reps: int) -> dict[str, Any]:
    """The scores and paired differences of ``returns`` (instances x seeds per side)."""
    policy, constant, strongest = (np.asarray(returns[k], float) for k in ("policy", "constant", "strongest"))
    scale, normalised, gap = scale_of(constant.ravel(), strongest.ravel())
    scores = (policy - constant) / scale  # (instances, seeds), paired by seed
    library, metrics = rliable()
    point, interval = interval_estimates(
        library, {"s": scores.T}, lambda s: np.array([metrics.aggregate_iqm(s), metrics.aggregate_mean(s)]),
        reps=reps, random_state=np.random.RandomState(BOOTSTRAP_SEED))

    def estimate(k: int) -> dict[str, float]:
        return {"mean": float(point["s"][k]), "low": float(interval["s"][0, k]), "high": float(interval["s"][1, k])}

    per_instance = []
    for j in range(len(policy)):
        per_instance.append({
            "index": j, "score": paired_score(policy[j], constant[j], scale), "return": summarize(policy[j]).as_dict(),
            "constant_return": summarize(constant[j]).as_dict(), "strongest_return": summarize(strongest[j]).as_dict(),
            "minus_constant": summarize(policy[j] - constant[j]).as_dict(),
            "minus_strongest": summarize(policy[j] - strongest[j]).as_dict(),
            "strongest_minus_constant": summarize(strongest[j] - constant[j]).as_dict()})
    return {
        "normalised": normalised, "scale": scale, "strongest_minus_constant": gap,
        "score": paired_score(policy.ravel(), constant.ravel(), scale), "iqm": estimate(0), "mean": estimate(1),
        "bootstrap": {"reps": reps},
        "minus_constant": summarize((policy - constant).ravel()).as_dict(),
        "minus_strongest": summarize((policy - strongest).ravel()).as_dict(),
        "per_instance": per_instance}


def markdown(report: dict[str, Any]) -> str:
    """The report's headline and its table per instance."""
    unit = "" if report["normalised"] else " (raw return differences: the strongest baseline does not beat " \
                                           "the constant significantly)"
    iqm, mean = report["iqm"], report["mean"]
    fields = (report["instances"] or {}).get("instances") or [None]
    lines = [f"{report['policy']} on {report['task']['id']}, {len(report['seeds'])} seeds x {len(fields)} "
             f"instance(s): normalised score {report['score']:.3f}{unit}; IQM {iqm['mean']:.3f} "
             f"[{iqm['low']:.3f}, {iqm['high']:.3f}], mean {mean['mean']:.3f} [{mean['low']:.3f}, {mean['high']:.3f}] "
             f"(0: {report['baselines']['constant']}; 1: {report['baselines']['strongest']})", "",
             "| instance | fields | score | return | minus best constant | minus strongest |",
             "|---|---|---|---|---|---|"]

    def paired(s: dict[str, Any]) -> str:
        return f"{s['mean']:+.4f} [{s['low']:+.4f}, {s['high']:+.4f}]"

    for row, instance in zip(report["per_instance"], fields):
        r = row["return"]
        lines.append(f"| {row['index']} | {instance or 'the task own'} | {row['score']:.3f} | {r['mean']:.4f} | "
                     f"{paired(row['minus_constant'])} | {paired(row['minus_strongest'])} |")
    lines.append(f"| all | | {report['score']:.3f} | | {paired(report['minus_constant'])} | "
                 f"{paired(report['minus_strongest'])} |")
    return "\n".join(lines)
