"""Scoring across instances: ``lylatherm tasks``, ``evaluate`` and ``verdict`` with ``--instances`` (issue 48).

An :class:`InstancePlan` says which instances the held-out episodes run on (``train``, ``test``
or a CSV file's) and which the baselines are tuned on: always the task's registered **train**
instances (:mod:`lylatherm_env.tasks.instance_splits`). Every controller runs one episode per
seed and instance: the seeds are expanded (:meth:`InstancePlan.seeds`: each seed once per
instance) and the environment holds the instance set (:meth:`InstancePlan.env`), whose round
robin puts slot ``i`` on instance ``i mod K``; a slot on instance ``j`` is a single env on ``j``,
bit for bit. So episode ``s * K + j`` is seed ``s`` on instance ``j`` for every controller, and
the paired differences pair by seed and instance.

The open-loop schedules of :mod:`lylatherm_env.learning.strongest` are tuned on the train
instances too (every tuning seed on every train instance): the committed tunings of
``scripts/studies/train_instance_baselines.py`` where they match, else cached or tuned here (a
quarter of an hour a task). So every baseline, and the choice of the strongest, sees the train
instances only.

:func:`per_instance` splits a row of returns by instance and reports each instance's score
(IQM and mean over the training runs, with rliable) and the paired differences policy minus each
baseline (95% t-intervals over the seeds).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import PurePath
from typing import Any

import numpy as np

from lylatherm_env import _core
from lylatherm_env.envs.instance_sets import InstanceSet, registered, resolve
from lylatherm_env.learning.bootstrap import interval_estimates
from lylatherm_env.statistics import summarize

#: The environment's arguments that are not the task's (a ``Task`` takes none of them).
ENV_ONLY = ("render_mode", "instances", "instance_selector", "obs_context")


def task_arguments(env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """``env_kwargs`` without the environment's own arguments (:data:`ENV_ONLY`): a ``Task``'s."""
    return {k: v for k, v in env_kwargs.items() if k not in ENV_ONLY}


@dataclass(frozen=True)
class InstancePlan:
    """The held-out episodes' instances (``chosen``) and the baselines' tuning instances (``tuning``)."""

    task_id: str
    spec: str
    chosen: InstanceSet
    tuning: InstanceSet

    def instance_set(self, tuning: bool = False) -> InstanceSet:
        """The tuning set, or the chosen one."""
        return self.tuning if tuning else self.chosen

    def env(self, env_kwargs: Mapping[str, Any], tuning: bool = False) -> dict[str, Any]:
        """``env_kwargs`` holding the (tuning or chosen) instances, in turn from slot 0."""
        return {**env_kwargs, "instances": self.instance_set(tuning), "instance_selector": "round_robin"}

    def seeds(self, seeds: Sequence[int], tuning: bool = False) -> list[int]:
        """Each seed once per instance: episode ``s * K + j`` is seed ``s`` on instance ``j``."""
        k = len(self.instance_set(tuning))
        return [int(s) for s in seeds for _ in range(k)]

    def split(self, values: Sequence[float]) -> np.ndarray:
        """Episodes of the chosen instances as ``(instances, seeds)``."""
        return np.asarray(values, float).reshape(-1, len(self.chosen)).T

    def as_dict(self, open_loop: bool = True) -> dict[str, Any]:
        """JSON-ready: the option, the chosen set and the tuning set (``open_loop``: the table has the schedules)."""
        return {"spec": self.spec, "chosen": self.chosen.as_dict(), "tuning": self.tuning.as_dict(),
                "tuned_on": f"{self.task_id} train (the registered train instances)",
                "open_loop": "tuned on the train instances (committed, cached or tuned here)" if open_loop else
                "none (left out)"}

    def says(self, open_loop: bool = True) -> str:
        """The report's sentence: what the baselines were tuned on and scored on."""
        schedules = "the open-loop schedules too" if open_loop else "without the open-loop schedules"
        return (f"baselines tuned on {self.task_id}'s registered train instances ({_fields(self.tuning)}; "
                f"{schedules}) and scored on {self.spec} ({_fields(self.chosen)})")


def _fields(instances: InstanceSet) -> str:
    rows = instances.instances or []
    return "; ".join(", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in f.items())
                     for f in rows)


def plan_of(task_id: str, value: Any) -> InstancePlan | None:
    """The plan of ``--instances VALUE`` on ``task_id`` (None: the task's own instance).

    Raises:
        UnknownNameError: a task without registered train instances (the baselines' tuning set).
        OutOfRangeError: a sampler (scoring pairs fixed episodes).

    Instances may move the top of the ``kT`` range (a plant's parameters, the law, ``k_t_max``):
    the baselines' actions are re-encoded for each slot's range, so a constant ``kT`` means the
    same ``kT`` on every instance (clipped to the slot's top), and a policy's actions keep their
    meaning in each slot's own range (:attr:`~lylatherm_env.learning.controllers.Controller.acts_in_k_t`).
    """
    if value is None:
        return None
    chosen = resolve(value, task_id)
    if not chosen.finite:
        raise _core.OutOfRangeError(f"{chosen.name}: scoring needs a finite instance set, not a sampler")
    tuning = registered(task_id, "train")
    return InstancePlan(task_id, str(value) if isinstance(value, (str, PurePath)) else chosen.name, chosen, tuning)


def per_instance(plan: InstancePlan, run_returns: Sequence[Sequence[float]], baselines: Mapping[str, Sequence[float]],
                 constant: str, scale: float, library: Any = None, metrics: Any = None, reps: int = 2000,
                 rng: np.random.RandomState | None = None) -> list[dict[str, Any]]:
    """Each chosen instance's row: its fields, the runs' score and the paired differences.

    Args:
        plan: The instances.
        run_returns: Each training run's returns on the expanded held-out episodes.
        baselines: Each baseline's returns on the same episodes, by name.
        constant: The name of the best constant (the score's 0).
        scale: The score's unit (the aggregate's: strongest minus constant, or 1 when raw).
        library: rliable's ``library`` (None: no IQM and mean intervals).
        metrics: rliable's ``metrics``.
        reps: Bootstrap resamples.
        rng: The bootstrap's stream.

    Returns:
        One dict per instance: ``index``, ``fields``, ``return``, ``score`` (the runs' mean),
        ``iqm`` and ``mean`` (with intervals, over runs), ``paired_difference`` policy minus each
        baseline (the runs' mean per seed, summarised over the seeds).
    """
    rng = np.random.RandomState(0) if rng is None else rng
    runs = np.stack([plan.split(r) for r in run_returns])  # (runs, instances, seeds)
    others = {name: plan.split(values) for name, values in baselines.items()}
    rows = []
    for j in range(len(plan.chosen)):
        r_constant = float(np.mean(others[constant][j]))
        scores = np.array([[(float(np.mean(r[j])) - r_constant) / scale] for r in runs])
        row: dict[str, Any] = {"index": j, "fields": plan.chosen[j], "return": summarize(runs[:, j].mean(axis=0))
                               .as_dict(), "score": float(np.mean(scores)),
                               "baseline_returns": {n: float(np.mean(v[j])) for n, v in others.items()}}
        if library is not None:
            point, interval = interval_estimates(
                library, {"s": scores}, lambda s: np.array([metrics.aggregate_iqm(s), metrics.aggregate_mean(s)]),
                reps=reps, random_state=rng)
            row["iqm"], row["mean"] = ({"mean": float(point["s"][k]), "low": float(interval["s"][0, k]),
                                        "high": float(interval["s"][1, k])} for k in (0, 1))
        row["paired_difference"] = {n: summarize(runs[:, j].mean(axis=0) - v[j]).as_dict() for n, v in others.items()}
        rows.append(row)
    return rows


def baseline_rows(plan: InstancePlan, baselines: Mapping[str, Sequence[float]],
                  constant: str = "constant") -> list[dict[str, Any]]:
    """Each chosen instance's baselines (``lylatherm tasks``): mean returns and minus the best constant.

    Returns:
        One dict per instance: ``index``, ``fields``, ``returns`` (each baseline's
        :func:`~lylatherm_env.statistics.summarize`) and ``minus_constant`` (paired by seed).
    """
    split = {name: plan.split(values) for name, values in baselines.items()}
    return [{"index": j, "fields": plan.chosen[j],
             "returns": {n: summarize(v[j]).as_dict() for n, v in split.items()},
             "minus_constant": {n: summarize(v[j] - split[constant][j]).as_dict() for n, v in split.items()
                                if n != constant}} for j in range(len(plan.chosen))]


def markdown(rows: Sequence[dict[str, Any]], names: Sequence[str], says: str) -> list[str]:
    """The per-instance table: score (IQM) and policy minus each baseline, one line an instance.

    ``says`` is :meth:`InstancePlan.says` (what the baselines were tuned and scored on).
    """
    def paired(s: dict[str, Any]) -> str:
        return f"{s['mean']:+.3f} [{s['low']:+.3f}, {s['high']:+.3f}]"

    lines = [f"Per instance ({says}):", "",
             "| instance | fields | score IQM | " + " | ".join(f"minus {n}" for n in names) + " |",
             "|---|---|---|" + "---|" * len(names)]
    for row in rows:
        fields = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in row["fields"].items())
        iqm = row.get("iqm")
        score = f"{row['score']:.3f}" if iqm is None else f"{iqm['mean']:.3f} [{iqm['low']:.3f}, {iqm['high']:.3f}]"
        lines.append(f"| {row['index']} | {fields} | {score} | "
                     + " | ".join(paired(row["paired_difference"][n]) for n in names) + " |")
    return lines


def figure(report: dict[str, Any], path: Any) -> Any:
    """A verdict across instances (``instances.png``): the policy minus the baselines per instance.

    Per task, the policy minus the best constant and minus the strongest baseline against the
    varied field, per instance, with 95% intervals. One colour per row (algorithm); the x axis is
    the first varied field's value (its index where the field is not a number). Returns ``path``.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    tasks = [(t, e) for t, e in report["tasks"].items() if e.get("instances")]
    fig = Figure(figsize=(6.2 * len(tasks), 3.8), dpi=110)
    axes = np.atleast_1d(fig.subplots(1, len(tasks), squeeze=False)).ravel()
    for ax, (task, entry) in zip(axes, tasks):
        strongest = entry["baselines"]["strongest_key"]
        for i, (algo, row) in enumerate(entry["algorithms"].items()):
            rows = row.get("per_instance") or []
            field = next(iter(rows[0]["fields"])) if rows else "instance"
            x = np.array([r["fields"][field] if _is_real(r["fields"].get(field)) else r["index"] for r in rows])
            width = 0.012 * (np.ptp(x) or 1.0)
            for k, (key, label) in enumerate((("constant", "best constant"), (strongest, f"strongest ({strongest})"))):
                d = [r["paired_difference"][key] for r in rows]
                mean = np.array([v["mean"] for v in d])
                err = np.array([[v["mean"] - v["low"] for v in d], [v["high"] - v["mean"] for v in d]])
                ax.errorbar(x + (2 * k - 1 + 4 * i) * width, mean, yerr=err, fmt="os"[k], color=f"C{k + 2 * i}",
                            capsize=3, label=f"{algo.upper()} minus {label}")
            ax.set_xlabel(field)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_ylabel("return difference")
        ax.set_title(f"{task} on {entry['instances']['spec']} instances", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    import textwrap

    fig.suptitle(textwrap.fill("policy minus baselines per instance (held-out return, paired by seed, runs averaged); "
                               "baselines tuned on the train instances; 95% t-intervals over the seeds",
                               70 * len(tasks)), fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    return path


def _is_real(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


__all__ = ["ENV_ONLY", "InstancePlan", "baseline_rows", "figure", "markdown", "per_instance", "plan_of",
           "task_arguments"]
