"""Every non-learned baseline of a task, tuned, scored on the tuning and the held-out seeds (issue 50).

The table ``lylatherm evaluate``, ``lylatherm tasks`` and ``lylatherm verdict`` share: the baselines
of :mod:`lylatherm_env.learning.baselines` (the best constant ``kT``, the best hand schedule, the
best constant with a robust modification, the gain-matched S1, S1, the paper's laws) and the
open-loop ones of :mod:`lylatherm_env.learning.strongest` (the two-level step, the CMA-ES
schedule, the refined decay), each with its tuning mean (its mean return on the tuning seeds;
the untuned ones are run there too), its search budget and the command that reproduces it, and
its held-out episodes. The strongest baseline is the one of the highest tuning mean
(:func:`~lylatherm_env.learning.strongest.strongest`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from lylatherm_env.learning.baselines import Baselines, tuned_baselines
from lylatherm_env.learning.controllers import Controller
from lylatherm_env.learning.episodes import Episodes, run_episodes
from lylatherm_env.learning.instance_scoring import InstancePlan
from lylatherm_env.learning.open_loop_schedules import mean_scores, returns_of
from lylatherm_env.learning.strongest import (
    CLASSIC,
    COMMITTED,
    NAMES,
    OpenLoopBaseline,
    row_fields,
    strongest,
    tuned_open_loop,
)
from lylatherm_env.statistics import summarize

#: The family of each classic baseline.
FAMILIES = {"constant": "constant kT", "schedule": "hand schedule", "robust": "constant + robust modification",
            "gain_matched": "gain-matched S1", "s1": "S1", "mu2": "paper's law", "mu3": "paper's law",
            "mu4": "paper's law", **NAMES}


@dataclass
class BaselineRow:
    """One baseline: its controller, tuning mean, search budget, where it came from and its command."""

    key: str
    controller: Controller
    tuning_mean: float
    search_budget: str
    source: str
    command: str

    @property
    def name(self) -> str:
        """The controller's name."""
        return self.controller.name


@dataclass
class BaselineTable:
    """A task's baselines (:func:`baseline_table`), their held-out episodes and the strongest one."""

    rows: list[BaselineRow]
    episodes: dict[str, Episodes]
    classic: Baselines
    strongest: str
    tuning_seeds: list[int] = field(default_factory=list)

    def row(self, key: str) -> BaselineRow:
        """The row of ``key``."""
        return next(r for r in self.rows if r.key == key)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: every row with its held-out return, and the strongest."""
        return {"strongest": self.row(self.strongest).name, "strongest_key": self.strongest,
                "tuning_seeds": self.tuning_seeds,
                "rows": [{**row_fields(r.key, FAMILIES[r.key], r.name, r.tuning_mean, r.search_budget, r.source,
                                       r.command),
                          "held_out_return": summarize(self.episodes[r.key].metrics["return"]).as_dict()}
                         for r in self.rows]}


def tasks_command(task_id: str | None, tuning: list[int], points: int) -> str:
    """The ``lylatherm tasks`` command that tunes the classic baselines of a registered task again."""
    if task_id is None:
        return "-"
    return (f"lylatherm tasks --task {task_id} --tuning-seeds {len(tuning)} --tuning-first-seed {tuning[0]} "
            f"--points {points}")


def baseline_table(env_kwargs: dict[str, Any], tuning: list[int], held_out: list[int], points: int,
                   task_id: str | None = None, open_loop: bool = True, cache: Path | str | None = None,
                   committed: Path | str | None = COMMITTED, bar: tqdm | None = None,
                   say: Callable[[str], None] | None = None, instances: InstancePlan | None = None) -> BaselineTable:
    """A task's baselines tuned on ``tuning``, scored there and on ``held_out``.

    Args:
        env_kwargs: The task's environment arguments.
        tuning: The tuning seeds.
        held_out: The held-out seeds.
        points: The constants of the sweep.
        task_id: The registered task (its committed open-loop tunings, its commands).
        open_loop: Whether to include the open-loop baselines.
        cache: The cache folder of the open-loop tunings (None: the default).
        committed: The committed open-loop tunings (None: none).
        bar: A progress bar to advance by env steps.
        say: Where the open-loop lines go (None: stderr).
        instances: Tune every baseline on the task's train instances (the open-loop ones too:
            committed, cached or tuned there) and score on the plan's chosen ones
            (:mod:`lylatherm_env.learning.instance_scoring`; None: the task's own instance).

    Returns:
        The table.
    """
    base, base_tuning = env_kwargs, tuning
    held_env = env_kwargs
    if instances is not None:  # every episode list: each seed once per instance
        env_kwargs, tuning = instances.env(base, tuning=True), instances.seeds(base_tuning, tuning=True)
        held_env, held_out = instances.env(base), instances.seeds(held_out)
    n = f"{len(base_tuning)} tuning seeds"
    n += "" if instances is None else f" x {len(instances.tuning)} train instances"
    classic, rows = classic_rows(env_kwargs, tuning, points, tasks_command(task_id, base_tuning, points), n, bar)
    if open_loop:
        kwargs = {} if say is None else {"say": say}
        scheduled: list[OpenLoopBaseline] = tuned_open_loop(
            base, base_tuning, task_id, cache, committed, bar,
            instances=None if instances is None else instances.tuning, **kwargs)
        rows += [BaselineRow(b.key, b.controller, b.tuning_mean, b.budget(), b.source, b.command) for b in scheduled]
    episodes = {r.key: run_episodes(r.controller, held_env, held_out, bar=bar) for r in rows}
    best = strongest({r.key: r.tuning_mean for r in rows})
    return BaselineTable(rows, episodes, classic, best, list(base_tuning))


def classic_rows(env_kwargs: dict[str, Any], tuning: list[int], points: int, command: str = "-",
                 seeds_label: str | None = None, bar: tqdm | None = None) -> tuple[Baselines, list[BaselineRow]]:
    """The classic baselines (:data:`~lylatherm_env.learning.strongest.CLASSIC`) tuned or run on ``tuning``.

    Args:
        env_kwargs: The environment's arguments.
        tuning: The tuning seeds (the episodes the tuning means are taken on).
        points: The constants of the sweep.
        command: The command that tunes them again.
        seeds_label: The tuning episodes in words (default: "N tuning seeds").
        bar: A progress bar to advance by env steps.

    Returns:
        The tunings and one row per baseline, in the order of ``CLASSIC``.
    """
    classic = tuned_baselines(env_kwargs, tuning, points, bar)
    n = seeds_label or f"{len(tuning)} tuning seeds"
    sweep = max(r for _, r in classic.sweep.scores)
    budgets = {"constant": (sweep, f"{len(classic.sweep.scores)} constants x {n}"),
               "schedule": (max(r for _, r in classic.schedules.scores),
                            f"{len(classic.schedules.scores)} hand schedules x {n}"),
               "robust": (max(r for _, r in classic.robust.scores),
                          f"{len(classic.robust.scores)} modifications of the best constant x {n}")}
    untuned = [c for key, c in zip(CLASSIC, classic.controllers) if key not in budgets]
    untuned_means = [float(v) for v in mean_scores(returns_of(untuned, env_kwargs, tuning, bar))] if untuned else []
    rows = []
    for key, controller in zip(CLASSIC, classic.controllers):
        if key in budgets:
            (mean, budget), source = budgets[key], "tuned here"
        else:
            mean, budget, source = untuned_means.pop(0), "none (not tuned)", "run here"
        rows.append(BaselineRow(key, controller, float(mean), budget, source, command))
    return classic, rows


__all__ = ["CLASSIC", "FAMILIES", "BaselineRow", "BaselineTable", "baseline_table", "classic_rows", "tasks_command"]
