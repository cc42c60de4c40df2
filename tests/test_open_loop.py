"""The open-loop baselines and the feedback test (issue 50): lylatherm_env.learning.open_loop,
lylatherm_env.learning.feedback and scripts/studies/open_loop_baselines.py."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from lylatherm_env._core import OutOfRangeError, ShapeError, WrongTypeError
from lylatherm_env.learning import open_loop
from lylatherm_env.learning.baselines import constant_grid
from lylatherm_env.learning.controllers import ConstantKT
from lylatherm_env.learning.episodes import METRICS, run_episodes
from lylatherm_env.learning.feedback import mean_schedule, paired_difference, replay_open_loop
from lylatherm_env.learning.open_loop import (
    OpenLoop,
    Stacked,
    cma_schedule,
    episode_steps,
    knot_starts,
    mean_scores,
    piecewise_constant,
    returns_of,
    task_of,
    tune_two_level,
    two_level_step,
)
from lylatherm_env.learning.verdict import mean_trace
from lylatherm_env.tasks.registry import TASKS, task_kwargs

ROOT = Path(__file__).resolve().parents[1]

#: Changing-v0 cut to 10 intervals of 0.05 s: every test episode runs in a few milliseconds.
SHORT = {**task_kwargs(TASKS["LyLATherm-Changing-v0"], {}), "t_f": 0.5, "control_interval": 0.05}
SEEDS = [20_000, 20_001, 20_002]


@pytest.fixture(scope="module")
def task():
    return task_of(SHORT)


def test_an_episode_of_the_short_task_has_ten_intervals(task):
    assert episode_steps(task) == 10


def test_the_two_level_step_with_k_0_is_the_constant_bit_for_bit(task):
    step = run_episodes(two_level_step(task, 0, 0.37), SHORT, SEEDS)
    constant = run_episodes(ConstantKT("c", k_t=0.37), SHORT, SEEDS)
    for m in METRICS:
        assert step.metrics[m] == constant.metrics[m] or (
            np.isnan(step.metrics[m]).all() and np.isnan(constant.metrics[m]).all()), m
    assert step.trace_k_t == constant.trace_k_t


def test_an_open_loop_schedule_applies_its_kt_interval_by_interval(task):
    values = [task.k_t_max * f for f in (1.0, 0.9, 0.1, 0.2, 0.3, 0.4, 0.05, 0.6, 0.7, 0.8)]
    episodes = run_episodes(OpenLoop("s", k_t=tuple(values)), SHORT, SEEDS)
    for trace in episodes.trace_k_t:  # decoded from the float32 action: within its rounding
        np.testing.assert_allclose(trace, values, rtol=1e-6)
    step = run_episodes(two_level_step(task, 3, 0.5), SHORT, SEEDS[:1])
    np.testing.assert_allclose(step.trace_k_t[0], [task.k_t_max] * 3 + [0.5] * 7, rtol=1e-6)


def test_a_stacked_batch_gives_each_candidate_its_own_episodes_bit_for_bit(task):
    candidates = [ConstantKT("a", k_t=0.2), two_level_step(task, 2, 0.6), ConstantKT("b", k_t=1.5)]
    stacked = returns_of(candidates, SHORT, SEEDS)
    for row, c in zip(stacked, candidates):
        assert list(row) == run_episodes(c, SHORT, SEEDS).metrics["return"]


def test_a_stack_refuses_controllers_of_different_environments(task):
    with pytest.raises(ValueError, match="different environments"):
        Stacked([ConstantKT("a", k_t=0.2), ConstantKT("b", k_t=0.2, env_overrides={"shield": "off"})], 2)


def test_a_diverged_episode_scores_minus_infinity():
    assert mean_scores(np.array([[-1.0, np.nan], [-2.0, -3.0]])).tolist() == [-np.inf, -2.5]


def test_knot_starts_of_the_verdict_tasks_and_of_every_small_case():
    assert knot_starts(100, 10) == [0, 1, 2, 3, 5, 9, 14, 24, 38, 62]
    assert knot_starts(300, 10) == [0, 1, 2, 4, 8, 16, 29, 53, 94, 168]
    for steps in range(1, 120):
        for knots in range(1, min(steps, 12) + 1):
            starts = knot_starts(steps, knots)
            assert len(starts) == knots and starts[0] == 0 and starts[-1] < steps
            assert all(b > a for a, b in zip(starts, starts[1:]))


def test_the_replay_of_an_open_loop_policy_differs_by_exactly_zero(task):
    """An open-loop controller's own mean kT(t) is its schedule: played back, the same episodes."""
    policy = run_episodes(two_level_step(task, 2, 0.45), SHORT, SEEDS)
    replay = replay_open_loop(mean_trace(policy.trace_k_t), SHORT, SEEDS)
    assert replay.metrics["return"] == policy.metrics["return"]
    difference = paired_difference(policy.metrics["return"], replay.metrics["return"])
    assert (difference.mean, difference.low, difference.high) == (0.0, 0.0, 0.0)


def test_the_replay_of_a_feedback_rule_differs(task):
    """The test can fail: a rule on the measured error is not its own mean schedule."""
    from lylatherm_env.learning.controllers import ErrorThreshold

    # The threshold sits inside the steady |e| of these seeds: kT switches, seed by seed.
    rule = run_episodes(ErrorThreshold("t", threshold=0.0105, low=0.1, high=2.0), SHORT, SEEDS)
    assert len({tuple(trace) for trace in rule.trace_k_t}) == len(SEEDS)
    replay = replay_open_loop(mean_trace(rule.trace_k_t), SHORT, SEEDS)
    difference = paired_difference(rule.metrics["return"], replay.metrics["return"])
    assert abs(difference.mean) > 1e-3


def test_a_mean_schedule_holds_its_last_value_past_the_end():
    assert mean_schedule([0.5, 0.4, math.nan, math.nan]) == (0.5, 0.4, 0.4, 0.4)
    with pytest.raises(ValueError, match="no finite value"):
        mean_schedule([math.nan])
    with pytest.raises(ValueError, match="one per seed"):
        paired_difference([1.0, 2.0], [1.0])


def _synthetic(target, calls):
    """returns_of replaced by a known objective: minus the squared distance of each candidate's
    knot values (interval 0, 1, 3 of the 3-knot schedule) to ``target``.
    """
    def fake(candidates, env_kwargs, seeds, bar=None):
        calls.append(len(candidates))
        rows = []
        for c in candidates:
            values = np.asarray([c.k_t[s] for s in (0, 1, 3)])
            rows.append([-float(np.sum((values - target) ** 2))] * len(seeds))
        return np.asarray(rows)
    return fake


def test_cma_es_recovers_a_known_optimum_within_its_budget_and_stays_in_it(task, monkeypatch):
    target = np.array([0.3, 1.7, 0.9])
    calls: list[int] = []
    monkeypatch.setattr(open_loop, "returns_of", _synthetic(target, calls))
    result = cma_schedule(SHORT, SEEDS, knots=3, budget=181, popsize=6, seed=3)
    assert sum(calls) == result.evaluations <= 181 and result.evaluations == 1 + 30 * 6
    np.testing.assert_allclose(result.budget["best_k_t"], target, atol=0.02)
    assert result.best_score == max(result.scores) > -1e-3


def test_cma_es_is_deterministic_for_its_seed_and_leaves_the_global_stream_alone(monkeypatch):
    monkeypatch.setattr(open_loop, "returns_of", _synthetic(np.array([0.3, 1.7, 0.9]), []))
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    first = cma_schedule(SHORT, SEEDS, knots=3, budget=25, popsize=6, seed=5)
    assert (np.random.get_state()[1] == before).all()
    again = cma_schedule(SHORT, SEEDS, knots=3, budget=25, popsize=6, seed=5)
    other = cma_schedule(SHORT, SEEDS, knots=3, budget=25, popsize=6, seed=6)
    assert first.scores == again.scores and first.budget["best_k_t"] == again.budget["best_k_t"]
    assert other.scores != first.scores


def test_cma_es_on_the_task_beats_every_constant_of_a_fine_sweep(task):
    """The family holds every constant: CMA-ES from a poor start (kT_max / 10 on every piece)
    must reach the best constant of a 17-point sweep on the same seeds, up to a small tolerance.
    """
    constants = [ConstantKT(f"{k:.3g}", k_t=k) for k in constant_grid(task.k_t_max, 17)]
    best_constant = float(np.max(mean_scores(returns_of(constants, SHORT, SEEDS))))
    result = cma_schedule(SHORT, SEEDS, knots=3, budget=61, popsize=6, seed=0, x0=[0.1 * task.k_t_max] * 3)
    start = result.scores[0]
    assert start < best_constant - 0.01  # the start is far from it
    assert result.best_score >= best_constant - 0.002


def test_the_two_level_tuning_finds_the_best_of_its_grid_and_states_its_budget(task):
    tuning = tune_two_level(SHORT, SEEDS[:2], ks=[0, 1, 3], points=4, refine=2)
    assert tuning.evaluations == 3 * 4 + 2
    assert tuning.best_score == max(tuning.scores)
    assert tuning.as_dict()["episodes"] == 2 * 14
    assert run_episodes(tuning.best, SHORT, SEEDS[:2]).mean("return") == tuning.best_score


@pytest.mark.parametrize("call, message", [
    (lambda t: cma_schedule(SHORT, SEEDS, knots=0), r"knots = 0 is out of range: allowed \[1, 10\]"),
    (lambda t: cma_schedule(SHORT, SEEDS, knots=11), r"knots = 11 is out of range: allowed \[1, 10\]"),
    (lambda t: cma_schedule(SHORT, SEEDS, budget=-1), r"budget = -1 is out of range: allowed \[1, inf\)"),
    (lambda t: cma_schedule(SHORT, SEEDS, knots=2, x0=[0.1, 9.0]), r"x0\[1\] = 9 is out of range: allowed \[0, 2\.2"),
    (lambda t: two_level_step(t, 11, 0.5), r"k = 11 is out of range: allowed \[0, 10\]"),
    (lambda t: two_level_step(t, -1, 0.5), r"k = -1 is out of range: allowed \[0, 10\]"),
    (lambda t: two_level_step(t, 1, 3.0), r"k_t = 3 is out of range: allowed \[0, 2\.2"),
    (lambda t: knot_starts(10, 0), r"knots = 0 is out of range: allowed \[1, 10\]"),
    (lambda t: piecewise_constant(t, [0.5, -0.1], [0, 4]), r"values\[1\] = -0\.1 is out of range"),
    (lambda t: piecewise_constant(t, [0.5, 0.1], [0, 12]), r"starts = \[0, 12\]: allowed increasing"),
    (lambda t: OpenLoop("empty"), r"k_t is empty"),
])
def test_bad_arguments_name_the_argument_and_its_range(task, call, message):
    with pytest.raises(OutOfRangeError, match=message):
        call(task)


def test_a_warm_start_of_the_wrong_length_is_refused():
    with pytest.raises(ShapeError, match=r"x0 has shape \(2,\)"):
        cma_schedule(SHORT, SEEDS, knots=3, x0=[0.1, 0.2])


def test_a_float_step_length_is_refused(task):
    with pytest.raises(WrongTypeError, match="k must be an integer"):
        two_level_step(task, 1.5, 0.5)


def test_the_study_runs_short_and_writes_its_report(tmp_path):
    spec = importlib.util.spec_from_file_location("open_loop_study", ROOT / "scripts/studies/open_loop_baselines.py")
    assert spec is not None and spec.loader is not None
    study = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(study)
    out, cache = tmp_path / "out", tmp_path / "cache"
    assert study.main(["--short", "--no-progress", "--out", str(out), "--cache", str(cache)]) == 0
    report = json.loads((out / "open_loop_baselines.json").read_text())
    (task_id, entry), = report["tasks"].items()
    assert task_id == "LyLATherm-Changing-v0"
    tunings = entry["tunings"]
    # The CMA-ES schedule starts at the best two-level step, which its family holds.
    assert tunings["cma"]["best_score"] >= tunings["two_level"]["best_score"]
    assert tunings["cma"]["evaluations"] <= report["settings"]["cma_budget"]
    (feedback,) = entry["feedback"]
    assert feedback["policy_minus_open_loop"]["n"] == 2
    assert "## LyLATherm-Changing-v0" in (out / "open_loop_baselines.md").read_text()
    assert (out / "open_loop_baselines.png").stat().st_size > 0
    # A second run reads every task from the cache.
    assert study.main(["--short", "--no-progress", "--out", str(out), "--cache", str(cache)]) == 0
