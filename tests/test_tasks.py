"""The task both environments share: the reward as named terms, the action modes, the error
classes, and the one implementation behind the single env, the batch and the SB3 adapter."""

import inspect
import math
import pickle

import gymnasium as gym
import numpy as np
import pytest

import lylatherm_env as L
from lylatherm_env import sb3
from lylatherm_env.envs.vector import LyLAThermVectorEnv
from lylatherm_env.tasks import TERMS, Task, no_schedule
from lylatherm_env.tasks.registry import TASKS

FAST = dict(t_f=0.3, control_interval=0.05)


def test_the_default_reward_is_the_paper_task_formula():
    env = L.LyLAThermEnv(**FAST)
    env.reset(seed=3)
    for v in (-0.5, 0.3, 1.0):
        _, reward, _, _, info = env.step(np.array([v], np.float32))
        assert reward == -(1.0 * info["rms_e"] + 0.01 * info["rms_f"])
        assert info["reward_terms"]["tracking_rms"] == info["rms_e"]
    assert set(info["reward_terms"]) == {t.name for t in TERMS}


def test_reward_terms_against_a_recorded_run():
    """Effort, chatter, tracking and approximation over one interval, from a run recorded at
    every step with the same seed and action (kT = 0: the chatter of u alone)."""
    env = L.LyLAThermEnv(t_f=0.02, control_interval=0.01, case="S1",
                         reward_weights={"effort": 1e-6, "chatter": 1e-12, "tracking": 1.0})
    _, reset_info = env.reset(seed=5)
    _, reward, _, _, info = env.step(np.array([-1.0], np.float32))
    r = L.simulate("paper", "S1", seed=reset_info["run_seed"], t_f=0.02, record_stride=1)
    tr = r.trajectories
    first = slice(0, 100)
    u, e = tr.u[first], tr.e[first]
    terms = info["reward_terms"]
    assert terms["effort"] == pytest.approx(np.mean(np.sum(u**2, axis=1)), rel=1e-12)
    du = np.diff(u, axis=0)
    assert terms["chatter"] == pytest.approx(np.sum(du**2) / 100 / 1e-8, rel=1e-9)
    assert terms["tracking"] == pytest.approx(np.mean(np.sum(e**2, axis=1)), rel=1e-12)
    assert terms["approximation"] == pytest.approx(np.mean(tr.f_error[first] ** 2), rel=1e-12)
    expected = -(1.0 * terms["tracking"] + 1e-6 * terms["effort"] + 1e-12 * terms["chatter"])
    assert reward == pytest.approx(expected, rel=1e-15)
    # The second interval's chatter includes the jump at the interval boundary.
    _, _, _, _, info2 = env.step(np.array([-1.0], np.float32))
    du2 = np.diff(tr.u[99:200], axis=0)
    assert info2["reward_terms"]["chatter"] == pytest.approx(np.sum(du2**2) / 100 / 1e-8, rel=1e-9)


def test_reward_weights_are_checked_by_name():
    with pytest.raises(L.UnknownNameError, match="unknown reward term 'speed'"):
        Task(reward_weights={"speed": 1.0})
    with pytest.raises(L.OutOfRangeError, match="reward_weights\\['effort'\\]"):
        Task(reward_weights={"effort": -1.0})
    with pytest.raises(L.ShapeError, match="reward_weights has length 3"):
        Task(reward_weights=(1.0, 2.0, 3.0))
    with pytest.raises(L.UnknownNameError, match="not both"):
        Task(reward_weights={"divergence": 5.0}, divergence_penalty=5.0)
    task = Task(reward_weights=(0.5, 0.2), divergence_penalty=7.0)
    assert task.reward.weights == {"tracking_rms": 0.5, "approximation_rms": 0.2, "divergence": 7.0}
    assert task.reward.describe() == "-(0.5 tracking_rms + 0.2 approximation_rms + 7 divergence)"


def test_one_reward_observation_and_info_for_the_single_and_the_batched_env():
    kwargs = dict(reward_weights={"tracking": 1.0, "effort": 1e-7, "chatter": 1e-12}, action_mode="k_t+law",
                  **FAST)
    envs = LyLAThermVectorEnv(2, **kwargs)
    obs, _ = envs.reset(seed=10)
    singles = [L.LyLAThermEnv(**kwargs) for _ in range(2)]
    for i, env in enumerate(singles):
        assert np.array_equal(env.reset(seed=10 + i)[0], obs[i])
    rng = np.random.default_rng(2)
    for _ in range(5):
        a = rng.uniform(-1, 1, (2, 5)).astype(np.float32)
        obs, rewards, _, _, info = envs.step(a)
        for i, env in enumerate(singles):
            o, r, _, _, single_info = env.step(a[i])
            assert np.array_equal(o, obs[i]) and r == rewards[i]
            for name, value in single_info["reward_terms"].items():
                assert info["reward_terms"][name][i] == value
            assert info["law"]["c0"][i] == single_info["law"]["c0"]


def test_action_modes_decode_columns_the_same_way_for_one_run_and_a_batch():
    task = Task(action_mode="k_t+law")
    one = np.array([0.25, -1.0, 0.0, 1.0, 0.5], np.float32)
    k_t, law, _ = task.decode(task.action.columns(one), task.default_law, 0.0, no_schedule())
    batch_k_t, batch_law, _ = task.decode(task.action.columns(np.stack([one, one]), batch=2), task.default_law,
                                          np.zeros(2), no_schedule(2))
    assert k_t == batch_k_t[1] and law == tuple(c[0] for c in batch_law)
    assert k_t == (0.25 + 1.0) * 0.5 * task.k_t_max and law[0] == 0.0 and law[2] == 0.01
    assert np.array_equal(task.action.encode(k_t, dict(zip(("c0", "cx", "ctheta", "ce"), law))), one)
    assert "admissible" in task.action.admissible_set


def test_errors_name_their_kind_and_pickle():
    with pytest.raises(L.WrongTypeError, match="dt has the wrong type: expected float, got str") as info:
        L.simulate("paper", "S1", dt="fast")
    assert isinstance(info.value, TypeError) and isinstance(info.value, ValueError)
    with pytest.raises(L.WrongTypeError, match="ito_compensation"):
        L.resolve_config("paper", ito_compensation=1)
    with pytest.raises(L.WrongTypeError, match="hidden_layers"):
        L.resolve_config("paper", hidden_layers=2.5)
    with pytest.raises(L.SnapshotError):
        L._core.simulation_from_snapshot(b"not a snapshot")
    for error in (L.OutOfRangeError("x"), L.WrongTypeError("y"), L.SnapshotError("z")):
        again = pickle.loads(pickle.dumps(error))
        assert type(again) is type(error) and str(again) == str(error)


def test_the_sb3_adapter_uses_only_the_vector_envs_public_api():
    source = inspect.getsource(sb3)
    assert "vector_env._" not in source and "._batch" not in source


def test_interval_reports_of_one_run_and_a_batch_have_the_same_fields():
    single = [name for name, _ in L._core.RECORD_SCHEMAS["IntervalReport"]]
    batch = [name for name, _ in L._core.RECORD_SCHEMAS["BatchReport"]]
    assert single == batch and "sum_u_sq" in single and "sum_du_sq" in single
    run = L._core.Simulation(L.resolve_config("paper", t_f=0.01), 1)
    report = run.advance(10, 0.05, (9.0, 0.0, 0.0, 0.0))
    assert report["rms_e"] == report.rms_e == math.sqrt(report.sum_e_sq / report.steps)
    assert report.k_t == report.k_t_requested == 0.05 and not report.shielded
    clipped = run.advance(10, 100.0, (9.0, 0.0, 0.0, 0.0), "clip")
    assert clipped.shielded and clipped.k_t < 100.0 and clipped.admissible
    unclipped = run.advance(10, 100.0, (9.0, 0.0, 0.0, 0.0), "report")
    assert not unclipped.shielded and unclipped.k_t == 100.0 and not unclipped.admissible


# -- the observation and info, declared entry by entry --------------------------------------------

@pytest.mark.parametrize("plant", ["paper", "lorenz"])
def test_the_observation_layout_is_built_from_its_entries(plant):
    from lylatherm_env.tasks.observations import ENTRIES

    task = Task(plant=plant, t_f=0.3)
    layout, n = task.observation, task.config.dimension
    sizes = [n if e.per_dimension else 1 for e in ENTRIES]
    assert layout.size == sum(sizes) == 3 * n + 4 and list(layout.slices) == [e.name for e in ENTRIES]
    env = L.LyLAThermEnv(plant=plant, t_f=0.3)
    obs, _ = env.reset(seed=1)
    obs, *_ , info = env.step(np.array([0.2], np.float32))
    run = env.unwrapped._simulation
    for e in ENTRIES:
        part = obs[layout.slices[e.name]]
        high = layout.space.high[layout.slices[e.name]]
        assert np.all(np.abs(part) <= high) and np.all(high == np.float32(e.high(layout)))
        assert np.all(layout.space.low[layout.slices[e.name]] == (-high if e.signed else 0.0))
    assert obs[layout.slices["k_t"]][0] == np.float32(info["k_t"] / task.k_t_max)
    assert obs[layout.slices["theta_norm"]][0] == np.float32(run.weight_norm / task.config.theta_bar)


def test_info_entries_follow_the_ingredients_the_engine_reports():
    from lylatherm_env.tasks.info_entries import ENTRIES, present

    cases = [({}, ()), ({"u_max": 50.0}, ("saturated_fraction",)),
             ({"change_field": "paper_a1", "change_rate": 0.5, "change_range": (0.0, 10.0)}, ("plant_parameter",)),
             # A changing field that never changes (rate and drift 0) is no ingredient: no entry.
             ({"change_field": "paper_a1"}, ()),
             ({"reference_switch_rate": 0.5}, ("reference_amplitude", "reference_frequency")),
             ({"certificate_scope": "extended"}, ("covered", "ultimate_error_bound"))]
    always = [e.name for e in ENTRIES if e.when == "always"]
    for overrides, extra in cases:
        env = L.LyLAThermEnv(t_f=0.2, **overrides)
        env.reset(seed=0)
        *_, info = env.step(np.array([0.0], np.float32))
        assert list(info) == [e.name for e in present(env.unwrapped.task.ingredients,
                                                      env.unwrapped.task.extended_certificate)]
        assert sorted(set(info) - set(always)) == sorted(extra), overrides


# -- the one-run fast path against the general path -----------------------------------------------

def _general_step(task, report):
    """A step of one run the general way: the reward, the cost and info through ``Task.outcome``,
    the observation written into place by ``ObservationLayout.__call__`` (the batch's way)."""
    from lylatherm_env.tasks.observations import REPORT_FIELDS

    reward, info = task.outcome(report)
    observation = task.observation(*(getattr(report, f) for f in REPORT_FIELDS.values()))
    diverged = report.diverged
    return observation, float(reward), diverged, report.finished and not diverged, info


@pytest.mark.parametrize("task_id", [*sorted(TASKS), "k_t+law", "schedule", "extended"])
def test_the_one_run_fast_path_gives_the_general_paths_bits(task_id):
    kwargs = {"k_t+law": dict(action_mode="k_t+law", u_max=5.0), "schedule": dict(action_mode="schedule"),
              "extended": dict(certificate_scope="extended", sensor_noise_std=0.01, reference_switch_rate=2.0)}
    env = (gym.make(task_id, t_f=1.0) if task_id in TASKS else L.LyLAThermEnv(t_f=1.0, **kwargs[task_id])).unwrapped
    env.reset(seed=3)
    env.action_space.seed(3)
    task, run = env.task, env._simulation
    compared = 0
    while not run.finished:
        k_t, law, schedule = task.decode(task.action.columns(env.action_space.sample()), env._law, run.time,
                                         env._schedule)
        env._law, env._schedule = law, schedule
        report = run.advance(task.inner_steps, k_t, law, task.shield)
        general = _general_step(task, report)
        if report.diverged:
            break
        if task.approximation_blown_up(report):  # the general path's case (the reward's cap)
            continue
        fast = task._one_run_step.function(report, task.cost.law_limit)
        assert fast[0].dtype == np.float32 and fast[0].tobytes() == general[0].tobytes()
        assert float(fast[1]).hex() == general[1].hex() and fast[2:4] == general[2:4]
        assert list(fast[4]) == list(general[4]) and repr(fast[4]) == repr(general[4])  # repr: every float's bits
        compared += 1
    assert compared >= 5, compared


def test_the_compiled_parts_read_what_their_entries_declare_and_pickle():
    from lylatherm_env.tasks import compiled

    task = Task(t_f=0.3, u_max=10.0)
    step = task._one_run_step
    for entry in task.info_entries:
        assert f"{entry.name!r}: " in step.source
    # Each report field is read once, at the top.
    reads = [line for line in step.source.splitlines() if " = report." in line]
    assert len(reads) == len(set(reads)) and "report_saturated_fraction = report.saturated_fraction" in step.source
    clone = pickle.loads(pickle.dumps(step))
    assert clone.source == step.source and clone.function is not step.function
    with pytest.raises(ValueError, match="'dt'"):
        compiled.merged({"dt": 1.0}, {"dt": 2.0})
