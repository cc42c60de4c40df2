"""Every registered task's baseline table has the two-level step and the CMA-ES schedule (issue 50).

``lylatherm tasks``, ``evaluate`` and ``verdict`` build a task's table with
:func:`lylatherm_env.learning.baseline_table.baseline_table`, which reads the shipped tunings
(``reference_baselines.json``) when they match the task. The oracles: the shipped entry of every
registered task matches the task's own arguments, tuning seeds and search settings and rebuilds
to the schedules it names (what ``tasks`` then replays on the tuning seeds, and
``scripts/tools/generate_reference_baselines.py --verify`` replays on the held-out seeds); and a
table built on a new task in a short episode holds both schedules with their budgets and
commands, the strongest its highest tuning mean.
"""

from __future__ import annotations

import json

import pytest

pytest.importorskip("cma")

from lylatherm_env.learning import strongest as S  # noqa: E402
from lylatherm_env.learning.baseline_table import baseline_table  # noqa: E402
from lylatherm_env.learning.open_loop_schedules import episode_steps, task_of  # noqa: E402
from lylatherm_env.settings import FIRST_TUNING_SEED, TUNING_SEEDS  # noqa: E402
from lylatherm_env.tasks.registry import TASKS, task_kwargs  # noqa: E402

SHIPPED = json.loads(S.COMMITTED.read_text())["tasks"]

#: Registered tasks whose open-loop study has not run yet (``lylatherm tasks`` tunes them live).
NOT_YET = ("LyLATherm-NoiseLevel-v1",)


@pytest.mark.parametrize("task_id", [t for t in TASKS if t not in NOT_YET])
def test_every_registered_task_ships_its_open_loop_baselines(task_id):
    env = task_kwargs(TASKS[task_id], {})
    seeds = list(range(FIRST_TUNING_SEED, FIRST_TUNING_SEED + TUNING_SEEDS))
    settings = S.plan_for(episode_steps(task_of(env)))
    entry, why = S._committed_entry(S.COMMITTED, task_id, S.normalised_env(env), seeds, settings)
    assert entry is not None, why
    names = {key: S.rebuild(env, key, entry["tunings"][key], settings).name for key in S.KEYS}
    assert names == {key: entry["tunings"][key]["best"] for key in S.KEYS}
    assert names["two_level"].startswith("best two-level step") and names["cma"].startswith("best CMA-ES schedule")
    # The strongest is the highest tuning mean of the four (the first of equal ones).
    means = {key: entry["baselines"][key]["tuning_mean"] for key in ("constant", *S.KEYS)}
    assert entry["strongest"] == S.strongest(means)


def test_the_shipped_tasks_are_the_registered_ones():
    assert set(SHIPPED) | set(NOT_YET) == set(TASKS)


def test_a_new_tasks_table_in_a_short_episode_has_both_schedules(tmp_path):
    task_id = "LyLATherm-Lorenz-v0"
    env = task_kwargs(TASKS[task_id], {"t_f": 0.2, "control_interval": 0.05})
    said: list[str] = []
    table = baseline_table(env, [20_000], [10_000], 3, task_id, cache=tmp_path, say=said.append)
    rows = {r.key: r for r in table.rows}
    assert {"constant", "two_level", "cma", "decay"} <= set(rows)
    assert "the committed open-loop baselines are not used" in said[0]  # a short episode is not the task's
    assert rows["two_level"].source == rows["cma"].source == "tuned"
    assert rows["two_level"].name.startswith("best two-level step")
    assert "CMA-ES, 10 pieces" in rows["cma"].search_budget and "x 1 tuning seeds" in rows["cma"].search_budget
    assert str(tmp_path) in rows["cma"].command
    # The CMA-ES schedule starts at the best two-level step, which its family holds.
    assert rows["cma"].tuning_mean >= rows["two_level"].tuning_mean
    assert table.strongest == S.strongest({r.key: r.tuning_mean for r in table.rows})
    assert set(table.episodes) == set(rows) and all(len(e.metrics["return"]) == 1 for e in table.episodes.values())
