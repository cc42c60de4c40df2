"""Per-slot configurations of the native batch (issue 48, item 1) against single envs."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence

import lylatherm_env as L
from lylatherm_env import _core
from lylatherm_env.envs.infos import info_of
from lylatherm_env.envs.vector import LyLAThermVectorEnv

FAST = dict(t_f=0.3, control_interval=0.05)

# Three instances of the paper's plant: its own, another adaptation gain (twice the admissible
# kT), and other plant parameters with another gain and law (a thousandth of it).
CONFIGS = [{}, {"gamma": 0.5}, {"paper_a1": 1.5, "k_e": 20.0, "case": "S3"}]


def single_rows(fields, seed, actions, mode="next"):
    """What a single env on configuration ``fields`` seeded ``seed`` gives for ``actions``."""
    env = L.LyLAThermEnv(**{**FAST, **fields})
    obs, info = env.reset(seed=seed)
    rows, pending = [(obs, 0.0, False, False, info)], False
    for a in actions:
        if pending:
            obs, info = env.reset()
            rows.append((obs, 0.0, False, False, info))
            pending = False
            continue
        obs, r, te, tr, info = env.step(a)
        rows.append((obs, r, te, tr, info))
        pending = te or tr
    return rows


def vector_rows(env, seed, actions, options=None):
    obs, info = env.reset(seed=seed, options=options)
    rows = [(obs, None, None, None, info)]
    for a in actions:
        rows.append(env.step(a))
    return rows


def assert_slot_equals_single(vrows, i, srows, where):
    for k, (v, s) in enumerate(zip(vrows, srows)):
        assert data_equivalence(v[0][i], s[0], exact=True), (where, k)
        if v[1] is not None:
            assert data_equivalence((float(v[1][i]), bool(v[2][i]), bool(v[3][i])), s[1:4], exact=True), (where, k)
            single_info = {key: value for key, value in s[4].items() if key != "divergence"}
            slot_info = {key: value for key, value in info_of(v[4], i).items() if key != "divergence"}
            assert data_equivalence(slot_info, single_info, exact=True), (where, k)


@pytest.mark.parametrize("threads", [1, 2])
def test_slot_i_on_configuration_j_is_a_single_env_on_j_bit_for_bit(threads):
    n = 6
    actions = np.random.default_rng(0).uniform(-1, 1, size=(14, n, 1)).astype(np.float32)
    env = LyLAThermVectorEnv(n, threads=threads, slot_configs=[CONFIGS[i % 3] for i in range(n)], **FAST)
    vrows = vector_rows(env, 10, actions)
    for i in range(n):
        assert_slot_equals_single(vrows, i, single_rows(CONFIGS[i % 3], 10 + i, actions[:, i]), (threads, i))
    # A reset moves slots to other configurations: a list (None keeps a slot's) or one dict.
    moved = [CONFIGS[(i + 1) % 3] if i % 2 else None for i in range(n)]
    vrows = vector_rows(env, 30, actions, options={"config": moved})
    for i in range(n):
        fields = CONFIGS[(i + 1) % 3] if i % 2 else CONFIGS[i % 3]
        assert_slot_equals_single(vrows, i, single_rows(fields, 30 + i, actions[:, i]), ("moved", threads, i))
    vrows = vector_rows(env, 50, actions, options={"config": {}})
    for i in range(n):
        assert env.task_of(i) is env.task
        assert_slot_equals_single(vrows, i, single_rows({}, 50 + i, actions[:, i]), ("back", threads, i))


# Two kinds of step formulas: the disturbance adds an info entry (disturbance_norm), so those
# slots cannot stack with the others; within each kind the tops of the kT range differ (S3).
KINDS = [{}, {"disturbance_noise_std": 0.1}, {"gamma": 0.5, "case": "S3"},
         {"disturbance_noise_std": 0.2, "case": "S3"}]


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("mode", ["k_t", "schedule"])
def test_a_batch_steps_each_kind_of_formulas_stacked_and_every_slot_keeps_a_single_env_s_bits(threads, mode):
    n = len(KINDS)
    env = LyLAThermVectorEnv(n, threads=threads, slot_configs=KINDS, action_mode=mode, **FAST)
    kinds = env._slots.stacked()
    assert [slots.tolist() for _, slots in kinds] == [[0, 2], [1, 3]]
    assert all(np.unique(task.k_t_max).size == 2 for task, _ in kinds)  # each kind's tops, as arrays
    shape = (14, n, env.single_action_space.shape[0])
    actions = np.random.default_rng(1).uniform(-1, 1, size=shape).astype(np.float32)
    vrows = vector_rows(env, 70, actions)
    for i in range(n):
        single = single_rows({**KINDS[i], "action_mode": mode}, 70 + i, actions[:, i])
        assert_slot_equals_single(vrows, i, single, (threads, mode, i))
    one = LyLAThermVectorEnv(n, threads=threads, action_mode=mode, **FAST)  # one configuration: the env's own task
    assert [(task, slots.tolist()) for task, slots in one._slots.stacked()] == [(one.task, list(range(n)))]


def test_every_slot_s_applied_k_t_stays_within_its_own_admissible_maximum():
    n = 3
    configs = [{}, {"gamma": 0.5}, {"paper_a1": 1.2, "case": "S3"}]  # none diverges at its top
    env = LyLAThermVectorEnv(n, threads=2, k_t_max=10.0, slot_configs=configs, **FAST)
    # The oracle: the certificate's admissible kT of each configuration, computed on its own.
    limits = [L.admissible_k_t("paper", **{"case": "S2", **c}) for c in configs]
    assert len(set(limits)) == 3 and max(limits) < 10.0
    env.reset(seed=0)
    for _ in range(5):
        _, _, _, _, info = env.step(np.ones((n, 1), np.float32))  # kT = 10 asked everywhere
        assert (info["k_t"] <= np.array(limits)).all(), (info["k_t"], limits)
        assert (info["k_t"] > 0.99 * np.array(limits)).all()
    # Without k_t_max, each slot's action range tops out at its own admissible kT.
    env = LyLAThermVectorEnv(n, slot_configs=configs, **FAST)
    assert [env.task_of(i).k_t_max for i in range(n)] == limits


def run_bits(env):
    return [None if env.run_of(i) is None else env.run_of(i).weights.tobytes() + env.run_of(i).state.tobytes()
            for i in range(env.num_envs)]


@pytest.mark.parametrize(("fields", "words"), [
    ({"no_such_field": 1.0}, ["slot 2", "no_such_field"]),
    ({"k_e": -1.0}, ["slot 2", "k_e", "allowed"]),
    ({"lorenz_rho": 28.0}, ["slot 2", "lorenz_rho", "lorenz"]),
    ({"plant": "lorenz"}, ["slot 2", "dimension"]),
    ({"law": {"c0": 1.0}, "case": "S1"}, ["slot 2", "law", "case"]),
    ("gamma=0.5", ["slot 2", "dict"]),
])
def test_a_bad_slot_configuration_names_the_slot_and_the_field_before_anything_moves(fields, words):
    configs = [{}, {"gamma": 0.5}, fields]
    with pytest.raises(ValueError) as caught:
        LyLAThermVectorEnv(3, slot_configs=configs, **FAST)
    assert all(w in str(caught.value) for w in words), caught.value
    env = LyLAThermVectorEnv(3, slot_configs=configs[:2] + [None], **FAST)
    env.reset(seed=1)
    env.step(np.zeros((3, 1), np.float32))
    before, observations = run_bits(env), env.get_state()["observations"]
    with pytest.raises(ValueError) as caught:
        env.reset(seed=2, options={"config": configs})
    assert all(w in str(caught.value) for w in words), caught.value
    assert run_bits(env) == before and env.task_of(1).config.gamma == 0.5 and env.task_of(2) is env.task
    assert np.array_equal(env.get_state()["observations"], observations)


def test_options_checked_against_each_slot_s_configuration_and_config_shape():
    env = LyLAThermVectorEnv(2, **FAST)
    with pytest.raises(_core.ShapeError, match="length 1, expected num_envs = 2"):
        env.reset(options={"config": [{}]})
    with pytest.raises(_core.OutOfRangeError, match="slot 1.*reset_mask"):
        env.reset(options={"config": [None, {"gamma": 0.5}], "reset_mask": np.array([True, False])})
    lorenz = LyLAThermVectorEnv(2, plant="lorenz", slot_configs=[None, {"lorenz_rho": 35.0}], **FAST)
    with pytest.raises(ValueError, match="slot 1: .*paper_a1.*plant"):
        lorenz.reset(options={"config": [None, {"paper_a1": 2.0}]})
    assert lorenz.task_of(1).config.lorenz_rho == 35.0


def test_snapshots_carry_each_slot_s_configuration():
    n = 3
    actions = np.random.default_rng(1).uniform(-1, 1, size=(4, n, 1)).astype(np.float32)
    env = LyLAThermVectorEnv(n, slot_configs=CONFIGS, **FAST)
    env.reset(seed=3)
    env.step(actions[0])
    state = env.get_state()
    assert state["configs"] == CONFIGS
    after = [env.step(a)[0] for a in actions[1:]]
    other = LyLAThermVectorEnv(n, **FAST)
    other.set_state(state)
    assert [other.task_of(i).config == env.task_of(i).config for i in range(n)] == [True] * n
    assert all(np.array_equal(other.step(a)[0], o) for a, o in zip(actions[1:], after))
    # A state of one configuration has no "configs", and restoring it moves every slot back.
    uniform = LyLAThermVectorEnv(n, **FAST)
    uniform.reset(seed=3)
    plain = uniform.get_state()
    assert "configs" not in plain
    other.set_state(plain)
    assert all(other.task_of(i) is other.task for i in range(n))


def test_the_single_env_s_config_reset_option_equals_an_env_built_on_that_configuration():
    fields = {"paper_a1": 1.2, "case": "S3"}  # does not diverge in these 5 steps (of an episode's 6)
    actions = np.random.default_rng(2).uniform(-1, 1, size=(5, 1)).astype(np.float32)
    env = L.LyLAThermEnv(**FAST)
    obs, _ = env.reset(seed=4, options={"config": fields})
    rows = [obs] + [env.step(a)[:4] for a in actions[:3]]
    assert env.k_t_max == L.LyLAThermEnv(**{**FAST, **fields}).k_t_max != L.LyLAThermEnv(**FAST).k_t_max
    state = env.get_state()
    assert state["config"] == fields
    rows += [env.step(a)[:4] for a in actions[3:]]
    expected = single_rows(fields, 4, actions)
    for k, (row, single) in enumerate(zip(rows, expected)):
        assert data_equivalence(row if k else (row,), tuple(single[:4]) if k else (single[0],), exact=True), k
    # Its snapshot carries the instance: an env on its own configuration continues it bit for bit.
    other = L.LyLAThermEnv(**FAST)
    other.set_state(state)
    assert all(data_equivalence(other.step(a)[:4], r, exact=True) for a, r in zip(actions[3:], rows[4:]))
    # Later resets keep the instance; {} goes back to the env's own; errors name the option and field.
    env.reset(seed=4)
    assert env.task.config.paper_a1 == 1.2
    env.reset(seed=4, options={"config": {}})
    assert env.task is env._instances.base and "config" not in env.get_state()
    with pytest.raises(_core.UnknownNameError, match=r"options\['config'\]: unknown field 'nope'"):
        env.reset(options={"config": {"nope": 1}})


def test_a_pickled_vector_env_keeps_each_slot_s_configuration():
    import pickle

    n = 3
    actions = np.random.default_rng(5).uniform(-1, 1, size=(5, n, 1)).astype(np.float32)
    env = LyLAThermVectorEnv(n, threads=2, slot_configs=CONFIGS, **FAST)
    env.reset(seed=8)
    env.step(actions[0])
    copy = pickle.loads(pickle.dumps(env))
    assert [copy._batch.config_of(i) == env.task_of(i).config for i in range(n)] == [True] * n
    for a in actions[1:]:
        assert data_equivalence(copy.step(a)[:4], env.step(a)[:4], exact=True)


def test_the_sb3_adapter_takes_slot_configurations():
    pytest.importorskip("stable_baselines3")
    from lylatherm_env.integrations.sb3 import LyLAThermVecEnv

    venv = LyLAThermVecEnv(num_envs=2, slot_configs=[{}, {"gamma": 0.5}], **FAST)
    venv.reset()
    _, _, _, infos = venv.step(np.ones((2, 1), np.float32))
    limits = [L.admissible_k_t("paper", case="S2"), L.admissible_k_t("paper", case="S2", gamma=0.5)]
    assert [0.99 * k < info["k_t"] <= k for info, k in zip(infos, limits)] == [True, True]
