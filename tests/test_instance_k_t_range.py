"""Instances that move the top of the ``kT`` range (issue 48): a baseline's ``kT`` means the same
``kT`` on every slot (its actions re-encoded for the slot's range, ``ActionMode.rescaled``), a
policy's normalised actions keep their meaning in each slot's own range, and scoring across such
instances is no longer refused. The oracles: single envs made on each instance's fields."""

import numpy as np
import pytest

from lylatherm_env.learning.controllers import ConstantKT, DecaySchedule
from lylatherm_env.learning.episodes import run_episodes
from lylatherm_env.learning.instance_scoring import plan_of
from lylatherm_env.learning.open_loop_schedules import OpenLoop, Stacked, task_of
from lylatherm_env.learning.score import PolicyController
from lylatherm_env.tasks.actions import ACTION_MODES

TINY = {"t_f": 0.5, "control_interval": 0.05}
TOP = task_of(TINY).k_t_max
#: Two instances: the task's own top of the range, and half of it.
TOPS = [{"k_t_max": TOP}, {"k_t_max": TOP / 2}]
SEEDS = [3, 4]


@pytest.mark.parametrize("mode", sorted(ACTION_MODES))
def test_rescaled_keeps_each_k_t_and_clips_it_into_the_slots_range(mode):
    action = ACTION_MODES[mode](k_t_max=2.0)
    encoded = np.tile(action.encode(1.5, {"c0": 4.0, "cx": 0.05, "ctheta": 0.002, "ce": 0.5}), (3, 1))
    if mode == "schedule":
        encoded[:, 1] = 0.25  # the decay time is no kT: it stays
    tops = np.array([2.0, 4.0, 1.0])
    out = action.rescaled(encoded, tops)
    assert out.dtype == np.float32 and out.shape == encoded.shape
    for i, top in enumerate(tops):
        here = ACTION_MODES[mode](k_t_max=float(top))
        for j in range(encoded.shape[1]):
            if j in action.k_t_components:  # the same kT, at most the slot's top
                assert here.k_t(float(out[i, j])) == pytest.approx(min(1.5, top), rel=1e-6)
            else:
                assert out[i, j] == encoded[i, j]
    assert np.array_equal(action.rescaled(encoded, np.full(3, 2.0)), encoded)


def _single(controller, fields, seeds):
    return run_episodes(controller, {**TINY, **fields}, seeds)


def test_a_constant_k_t_means_the_same_k_t_on_every_slot_clipped_to_its_top():
    controller = ConstantKT("kT", k_t=0.75 * TOP)
    batch = run_episodes(controller, {**TINY, "instances": TOPS, "instance_selector": "round_robin"},
                         [s for s in SEEDS for _ in TOPS])
    for s, seed in enumerate(SEEDS):
        for j, fields in enumerate(TOPS):
            single = _single(controller, fields, [seed])
            i = s * len(TOPS) + j
            for metric in ("mean_k_t", "return", "rms_e"):
                assert batch.metrics[metric][i] == pytest.approx(single.metrics[metric][0], rel=1e-5), (metric, i)
    # The half-range slot holds its top: 0.75 TOP lies above it.
    assert batch.metrics["mean_k_t"][1] == pytest.approx(TOP / 2, rel=1e-6)
    assert batch.metrics["mean_k_t"][0] == pytest.approx(0.75 * TOP, rel=1e-6)


def test_schedules_and_stacks_keep_their_k_t_too():
    decay = DecaySchedule("decay", k_t0=0.9 * TOP, tau=0.2, floor=0.2 * TOP)
    stack = Stacked([OpenLoop("a", k_t=(0.6 * TOP, 0.1 * TOP)), OpenLoop("b", k_t=(0.3 * TOP,))], 2)
    for controller, seeds in ((decay, [5, 5]), (stack, [5, 5, 5, 5])):
        batch = run_episodes(controller, {**TINY, "instances": TOPS, "instance_selector": "round_robin"}, seeds)
        for i in range(len(seeds)):
            inner = controller if controller is decay else stack.controllers[i // 2]
            single = _single(inner, TOPS[i % 2], [5])
            assert batch.metrics["return"][i] == pytest.approx(single.metrics["return"][0], rel=1e-5), i
            assert batch.metrics["mean_k_t"][i] == pytest.approx(single.metrics["mean_k_t"][0], rel=1e-5), i


def test_a_policys_actions_keep_their_meaning_in_each_slots_range_bit_for_bit():
    policy = PolicyController("zero", lambda obs: np.zeros((len(obs), 1), np.float32))
    batch = run_episodes(policy, {**TINY, "instances": TOPS, "instance_selector": "round_robin"}, [7, 7])
    for j, fields in enumerate(TOPS):
        single = _single(policy, fields, [7])
        assert batch.metrics["return"][j] == single.metrics["return"][0]
        assert batch.metrics["mean_k_t"][j] == pytest.approx(fields["k_t_max"] / 2, rel=1e-12)


def test_a_stack_of_k_t_baselines_and_policies_is_refused():
    policy = PolicyController("zero", lambda obs: np.zeros((len(obs), 1), np.float32))
    policy.env_overrides = {"action_mode": "k_t"}
    with pytest.raises(ValueError, match="acting in kT"):
        Stacked([OpenLoop("a", k_t=(TOP,)), policy], 1)


def test_scoring_on_instances_that_move_the_k_t_range_is_planned():
    from lylatherm_env.tasks.instance_splits import SPLITS
    from lylatherm_env.tasks.registry import TASKS, task_kwargs

    task = "LyLATherm-Noisy-v0"
    env = task_kwargs(TASKS[task], {})
    top = task_of(env).k_t_max
    plan = plan_of(task, [{"k_t_max": top / 2}, {"k_t_max": top}])
    assert plan is not None and len(plan.chosen) == 2 and plan.tuning.name == f"{task} train"
    assert SPLITS[task].field == "sensor_noise_std"
