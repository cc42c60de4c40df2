"""Instance sets (issue 48, item 2): lists, CSV files and samplers, the selectors, the visible
context, the registered train and test sets, and bad instances refused before anything moves."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence

import lylatherm_env as L
from lylatherm_env import _core
from lylatherm_env.envs.infos import info_of
from lylatherm_env.envs.instance_sets import InstanceSet, registered
from lylatherm_env.envs.vector import LyLAThermVectorEnv
from lylatherm_env.tasks.instance_splits import SPLITS
from lylatherm_env.tasks.registry import TASKS

FAST = dict(t_f=0.3, control_interval=0.05)

# Three instances of the paper's plant: other coefficients, another gain and law.
INSTANCES = [{"paper_a1": 3.0}, {"paper_a1": 7.0, "k_e": 20.0}, {"paper_a1": 5.0, "case": "S3"}]
RANGES = {"paper_a1": (2.0, 8.0)}


def episodes_of_slot(vrows, i):
    """The instance of each of slot ``i``'s episodes, read off the reset infos."""
    seen = [int(vrows[0][1]["instance"][i])]
    for *_, info in vrows[1:]:
        if "instance" in info and info["_instance"][i]:
            seen.append(int(info["instance"][i]))
    return seen


@pytest.mark.parametrize("threads", [1, 2])
def test_slot_i_on_instance_j_is_a_single_env_on_instance_j_bit_for_bit(threads):
    n = 4
    actions = np.random.default_rng(1).uniform(-1, 1, size=(16, n, 1)).astype(np.float32)
    instances = InstanceSet.of(INSTANCES, RANGES)
    env = LyLAThermVectorEnv(n, threads=threads, instances=instances, obs_context=["paper_a1"], **FAST)
    assert env.single_observation_space.shape == (20,)
    obs, info = env.reset(seed=40)
    vrows = [(obs, info)]
    for a in actions:
        vrows.append(env.step(a))
    for i in range(n):
        used = episodes_of_slot([(vrows[0][0], vrows[0][1], None, None, None)] + vrows[1:], i)
        assert used[:3] == [(i + k) % 3 for k in range(3)]  # round robin from slot i's offset
        single = L.LyLAThermEnv(instances=instances, obs_context=["paper_a1"], **FAST)
        obs, info = single.reset(seed=40 + i, options={"instance": used[0]})
        assert info["instance"] == used[0] and data_equivalence(obs, vrows[0][0][i], exact=True)
        episode, pending = 1, False
        for k, a in enumerate(actions[:, i]):
            if pending:
                obs, info = single.reset(options={"instance": used[episode]})
                episode, pending = episode + 1, False
                assert data_equivalence(obs, vrows[k + 1][0][i], exact=True), (threads, i, k)
                continue
            obs, r, te, tr, info = single.step(a)
            v = vrows[k + 1]
            assert data_equivalence(obs, v[0][i], exact=True), (threads, i, k)
            assert (r, te, tr) == (float(v[1][i]), bool(v[2][i]), bool(v[3][i])), (threads, i, k)
            slot_info = {key: value for key, value in info_of(v[4], i).items() if key != "divergence"}
            assert data_equivalence(slot_info, {key: value for key, value in info.items() if key != "divergence"},
                                    exact=True)
            pending = te or tr
        assert episode >= 2  # the slot moved on to another instance at least once


def test_the_context_is_each_field_normalised_by_its_range_and_hidden_by_default():
    instances = InstanceSet.of(INSTANCES, RANGES)
    hidden = L.LyLAThermEnv(instances=instances, **FAST)
    plain = L.LyLAThermEnv(paper_a1=7.0, k_e=20.0, **FAST)
    shown = L.LyLAThermEnv(instances=instances, obs_context=["paper_a1"], **FAST)
    assert hidden.observation_space == plain.observation_space and shown.observation_space.shape == (20,)
    assert shown.observation_space.low[-1] == 0.0 and shown.observation_space.high[-1] == 1.0
    for env in (hidden, plain, shown):
        env.reset(seed=3, options={"instance": 1} if env is not plain else None)
    a = np.array([0.3], np.float32)
    o_hidden, o_plain, o_shown = (env.step(a)[0] for env in (hidden, plain, shown))
    assert data_equivalence(o_hidden, o_plain, exact=True) and data_equivalence(o_shown[:-1], o_plain, exact=True)
    assert o_shown[-1] == np.float32((7.0 - 2.0) / (8.0 - 2.0))
    assert shown.observation_space.contains(o_shown)


def test_the_selectors_and_the_instance_stream_leave_the_run_seeds_alone():
    instances = InstanceSet.of(INSTANCES, RANGES)
    plain = L.LyLAThermEnv(**FAST)
    run_seeds = [plain.reset(seed=9)[1]["run_seed"]] + [plain.reset()[1]["run_seed"] for _ in range(5)]

    def sequence(selector, seed=9):
        env = L.LyLAThermEnv(instances=instances, instance_selector=selector, **FAST)
        infos = [env.reset(seed=seed)[1]] + [env.reset()[1] for _ in range(5)]
        return [i["instance"] for i in infos], [i["run_seed"] for i in infos]

    assert sequence("round_robin") == ([0, 1, 2, 0, 1, 2], run_seeds)
    assert sequence(("fixed", 2)) == ([2] * 6, run_seeds)
    random, seeds = sequence("random")
    assert seeds == run_seeds and random == sequence("random")[0] and len(set(random)) > 1
    # The oracle: the instance stream is its own SeedSequence child of the env's seed.
    rng = np.random.default_rng(np.random.SeedSequence(9, spawn_key=(0x1A57,)))
    assert random == [int(rng.integers(3)) for _ in range(6)]
    assert sequence("random", seed=10)[0] != random


def test_a_sampler_draws_each_field_uniformly_in_its_range_from_the_instance_stream():
    sampler = InstanceSet.sampler({"paper_a1": (3.0, 7.0), "k_e": (15.0, 25.0)})
    env = L.LyLAThermEnv(instances=sampler, obs_context=["k_e"], **FAST)
    obs, info = env.reset(seed=5)
    rng = np.random.default_rng(np.random.SeedSequence(5, spawn_key=(0x1A57,)))
    a1, k_e = rng.uniform(3.0, 7.0), rng.uniform(15.0, 25.0)
    assert info["instance"] == 0 and env.task.config.paper_a1 == a1 and env.task.config.k_e == k_e
    assert obs[-1] == np.float32((k_e - 15.0) / 10.0)
    assert info["run_seed"] == L.LyLAThermEnv(**FAST).reset(seed=5)[1]["run_seed"]
    draws = []
    for _ in range(20):
        info = env.reset()[1]
        draws.append((env.task.config.paper_a1, env.task.config.k_e))
    assert info["instance"] == 20 and len(set(draws)) == 20
    assert all(3.0 <= a <= 7.0 and 15.0 <= k <= 25.0 for a, k in draws)
    with pytest.raises(L.LyLAThermError, match="is a sampler"):
        env.reset(options={"instance": 0})


def test_a_csv_file_is_its_list_of_instances(tmp_path):
    path = tmp_path / "plants.csv"
    path.write_text("paper_a1,k_e,case\n3.0,10,S2\n7.5,20,S3\n")
    instances = InstanceSet.from_csv(path)
    assert instances.instances == [{"paper_a1": 3.0, "k_e": 10, "case": "S2"},
                                   {"paper_a1": 7.5, "k_e": 20, "case": "S3"}]
    assert instances.ranges == {"paper_a1": (3.0, 7.5), "k_e": (10.0, 20.0)}
    from_file = L.LyLAThermEnv(instances=str(path), **FAST)
    listed = L.LyLAThermEnv(instances=instances.instances, **FAST)
    for env in (from_file, listed):
        env.reset(seed=1, options={"instance": 1})
    assert data_equivalence(from_file.step(np.zeros(1, np.float32)), listed.step(np.zeros(1, np.float32)), exact=True)


@pytest.mark.parametrize("instances, words", [
    ([{"paper_a1": 3.0}, {"paper_a2": 1.0, "no_such_field": 1.0}], ["instance 1", "no_such_field"]),
    ([{"paper_a1": 3.0}, {"lorenz_rho": 30.0}], ["instance 1", "lorenz_rho", "lorenz"]),
    ([{"sensor_noise_std": 0.0}, {"sensor_noise_std": 0.01}, {"sensor_noise_std": -1.0}],
     ["instance 2", "sensor_noise_std", "allowed"]),
    (InstanceSet.sampler({"sensor_noise_std": (0.0, 2e6)}), ["instance 1", "sensor_noise_std", "allowed"]),
])
def test_a_bad_instance_names_its_index_and_the_field_before_anything_is_made(instances, words):
    with pytest.raises(L.LyLAThermError) as error:
        LyLAThermVectorEnv(2, instances=instances, **FAST)
    for word in words:
        assert word in str(error.value), (word, str(error.value))


def test_a_value_outside_the_set_s_range_and_a_csv_missing_a_column_are_refused(tmp_path):
    message = r"instance 1: field 'paper_a1' = 9.0 is out of range: allowed \[2, 8\]"
    with pytest.raises(_core.OutOfRangeError, match=message):
        InstanceSet.of([{"paper_a1": 3.0}, {"paper_a1": 9.0}], RANGES)
    path = tmp_path / "short.csv"
    path.write_text("paper_a1,k_e\n3.0,10\n4.0\n")
    with pytest.raises(_core.OutOfRangeError, match=r"instance 1: .* no value in column 'k_e'"):
        L.LyLAThermEnv(instances=str(path), **FAST)
    path.write_text("paper_a1\n3.0\n")
    with pytest.raises(_core.OutOfRangeError, match=r"instance 0: .* has no column 'k_e'"):
        InstanceSet.from_csv(path, ranges={"paper_a1": (2, 8), "k_e": (5, 30)})


def test_a_bad_instance_option_leaves_the_env_as_it_was():
    env = L.LyLAThermEnv(instances=INSTANCES, **FAST)
    env.reset(seed=2)
    env.step(np.zeros(1, np.float32))
    state = env.get_state()
    for options in ({"instance": 3}, {"instance": -1}, {"config": {"paper_a1": 4.0}}):
        with pytest.raises(L.LyLAThermError):
            env.reset(options=options)
    assert data_equivalence(env.get_state(), state, exact=True) and env.instance_of(0) == 0
    with pytest.raises(L.LyLAThermError, match="obs_context: field 'k_e' has no range"):
        L.LyLAThermEnv(instances=INSTANCES, obs_context=["k_e"], **FAST)  # k_e is in one instance only
    with pytest.raises(L.LyLAThermError, match="unknown instance_selector"):
        L.LyLAThermEnv(instances=INSTANCES, instance_selector="sequential", **FAST)
    with pytest.raises(L.LyLAThermError, match="instance_selector: instance 3 is out of range"):
        L.LyLAThermEnv(instances=INSTANCES, instance_selector=("fixed", 3), **FAST)


@pytest.mark.parametrize("task_id", sorted(SPLITS))
def test_the_registered_sets_are_disjoint_and_leave_the_task_as_it_was(task_id):
    split = SPLITS[task_id]
    train, test = registered(task_id, "train"), registered(task_id, "test")
    assert max(split.train) < min(split.test) and split.low == min(split.train) and split.high == max(split.test)
    own = TASKS[task_id].kwargs.get("instances")  # NoiseLevel-v1 is an instance set itself: train and test together
    assert task_id in TASKS and (own is None or [f[split.field] for f in own] == [*split.train, *split.test])
    env = gym.make(task_id, t_f=0.3)
    default = env.unwrapped.task.config[split.field]
    assert split.low <= default <= max(split.train)  # the task's own value is a train instance's range
    assert (env.unwrapped.instance_set is None) == (own is None)
    assert env.observation_space == gym.make(task_id).observation_space
    vector = gym.make_vec(task_id, num_envs=len(split.test), instances="test", instance_selector="round_robin",
                          obs_context=[split.field], t_f=0.3)
    obs, info = vector.reset(seed=0)
    assert info["instance"].tolist() == list(range(len(split.test)))
    values = [vector.unwrapped.task_of(i).config[split.field] for i in range(len(split.test))]
    assert values == [f[split.field] for f in test.instances]
    assert np.allclose(obs[:, -1], [(v - split.low) / (split.high - split.low) for v in values])
    vector.unwrapped.use_training_set()
    vector.reset(seed=0)
    assert [vector.unwrapped.task_of(i).config[split.field] for i in range(len(split.test))] == [
        f[split.field] for f in train.instances[:len(split.test)]]


def test_use_test_set_moves_a_single_env_to_the_test_instances_from_the_next_reset():
    env = gym.make("LyLATherm-Noisy-v0", instances="train", t_f=0.3).unwrapped
    env.reset(seed=0)
    assert env.task.config.sensor_noise_std == SPLITS["LyLATherm-Noisy-v0"].train[0]
    env.use_test_set()
    assert [env.reset()[1]["instance"] for _ in range(4)] == [0, 1, 2, 0]
    assert env.task.config.sensor_noise_std == SPLITS["LyLATherm-Noisy-v0"].test[0]
    with pytest.raises(L.LyLAThermError, match="made without instances"):
        L.LyLAThermEnv(**FAST).use_test_set()
    with pytest.raises(L.LyLAThermError, match="LyLATherm-v0 has no registered instances"):
        L.LyLAThermEnv(instances="train", **FAST)


def test_a_pickled_vector_env_with_instances_goes_on_as_the_original():
    env = LyLAThermVectorEnv(3, threads=2, instances=INSTANCES, instance_selector="random",
                             obs_context=["paper_a1"], **FAST)
    env.reset(seed=8)
    actions = np.random.default_rng(2).uniform(-1, 1, size=(12, 3, 1)).astype(np.float32)
    env.step(actions[0])
    copy = pickle.loads(pickle.dumps(env))
    for a in actions[1:]:  # through autoresets, which pick the next instances from the stream
        assert data_equivalence(copy.step(a), env.step(a), exact=True)


def test_the_sb3_adapter_takes_the_registered_sets_of_its_task():
    pytest.importorskip("stable_baselines3")
    from lylatherm_env.integrations.sb3 import LyLAThermVecEnv

    venv = LyLAThermVecEnv(num_envs=3, env_id="LyLATherm-Changing-v0", instances="test", obs_context=["change_rate"],
                           t_f=0.3)
    assert venv.observation_space.shape == (20,)
    obs = venv.reset()
    assert np.allclose(obs[:, -1], [(v - 0.1) / 0.9 for v in SPLITS["LyLATherm-Changing-v0"].test])
    venv.vector_env.use_training_set()
    obs = venv.reset()
    assert np.allclose(obs[:, -1], [(v - 0.1) / 0.9 for v in SPLITS["LyLATherm-Changing-v0"].train[:3]])


def test_a_snapshot_carries_the_selectors_so_the_next_instances_are_the_same():
    actions = np.random.default_rng(3).uniform(-1, 1, size=(14, 3, 1)).astype(np.float32)
    env = LyLAThermVectorEnv(3, threads=2, instances=INSTANCES, instance_selector="random",
                             obs_context=["paper_a1"], **FAST)
    env.reset(seed=4)
    env.step(actions[0])
    state = env.get_state()
    first = [env.step(a) for a in actions[1:]]  # through autoresets, each picking from the stream
    env.set_state(state)
    assert data_equivalence([env.step(a) for a in actions[1:]], first, exact=True)
    single = L.LyLAThermEnv(instances=INSTANCES, instance_selector="random", **FAST)
    single.reset(seed=6)
    state = single.get_state()
    picks = [single.reset()[1]["instance"] for _ in range(6)]
    single.set_state(state)
    assert [single.reset()[1]["instance"] for _ in range(6)] == picks
    with pytest.raises(L.LyLAThermError, match="state\\['instances'\\]"):
        L.LyLAThermEnv(**FAST).set_state(state)


def test_rllib_s_env_maker_passes_the_instances_through():
    from lylatherm_env.integrations.rllib import make_rllib_env

    single = make_rllib_env("LyLATherm-Noisy-v0", {"instances": "test", "t_f": 0.3})
    vector = make_rllib_env("LyLATherm-Noisy-v0", {"num_envs": 2, "instances": "test", "t_f": 0.3,
                                                   "obs_context": ["sensor_noise_std"]})
    assert single.reset(seed=0)[1]["instance"] == 0 and single.unwrapped.task.config.sensor_noise_std == 0.0175
    obs, info = vector.reset(seed=0)
    assert info["instance"].tolist() == [0, 1] and obs.shape == (2, 20)
