"""The DACBench benchmark (issue 48): DACBench's own runner, agents, wrapper and logger on a task.

The oracle of every episode is the plain env: ``gym.make(task)`` on the same instance (once with
the instance set, once with the instance's field as a plain argument, no instance machinery),
reset with the same seed and stepped with the same actions, must give the same rewards, bit for bit.
"""

from __future__ import annotations

import json
import warnings

import gymnasium as gym
import matplotlib
import numpy as np
import pytest

import lylatherm_env  # noqa: F401  (registers the tasks)
from lylatherm_env import _core
from lylatherm_env.envs.instance_sets import registered
from lylatherm_env.integrations import dacbench as dacbench_module  # the test extra installs DACBench
from lylatherm_env.integrations.dacbench import LyLAThermBenchmark

with warnings.catch_warnings(), matplotlib.rc_context():  # dacbench.runner restyles matplotlib on import
    warnings.simplefilter("ignore")
    from dacbench import benchmarks, run_baselines
    from dacbench.agents import RandomAgent, StaticAgent
    from dacbench.logger import Logger, load_logs
    from dacbench.runner import run_benchmark
    from dacbench.wrappers import PerformanceTrackingWrapper

TASK = "LyLATherm-Changing-v0"
SHORT = {"t_f": 1.0}  # 10 control intervals an episode


class Recorder(gym.Wrapper):
    """Records every episode's instance, actions and rewards as the runner drives the env."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.episodes: list[dict] = []

    def __getattr__(self, name):  # DACBench's logger asks the env it is given (get_inst_id, ...)
        if name.startswith("_") or name == "env":
            raise AttributeError(name)
        return getattr(self.env, name)

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        self.episodes.append({"instance": info["instance"], "set": info["instance_set"], "actions": [],
                              "rewards": [], "step_instances": set()})
        return observation, info

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        episode = self.episodes[-1]
        episode["actions"].append(np.asarray(action, dtype=np.float32).reshape(1))
        episode["rewards"].append(reward)
        episode["step_instances"].add((info["instance"], info["instance_set"]))
        return observation, reward, terminated, truncated, info


def replay(env: gym.Env, actions: list[np.ndarray], **reset) -> list[float]:
    """The plain env's rewards for ``actions`` after ``reset(**reset)``."""
    env.reset(**reset)
    rewards = []
    for action in actions:
        _, reward, terminated, truncated, _ = env.step(action)
        rewards.append(float(reward))
        if terminated or truncated:
            break
    return rewards


def test_dacbench_runner_with_static_agent_runs_the_train_instances_in_turn(tmp_path):
    train = registered(TASK, "train")
    bench = LyLAThermBenchmark(TASK, **SHORT)
    assert sorted(bench.config.instance_set) == list(range(len(train)))
    assert [i.fields for i in bench.config.test_set.values()] == registered(TASK, "test").instances
    # What dacbench.run_baselines.run_static does: the logger, the performance wrapper, a StaticAgent.
    logger = Logger(experiment_name="static_0.5_0", output_path=tmp_path)
    env = bench.get_benchmark(seed=0)
    env = PerformanceTrackingWrapper(env, logger=logger.add_module(PerformanceTrackingWrapper))
    agent = StaticAgent(env, 0.5)
    logger.add_agent(agent)
    logger.add_benchmark(bench)
    logger.set_env(env)
    recorder = Recorder(env)
    run_benchmark(recorder, agent, len(train), logger)
    logger.close()

    episodes = recorder.episodes
    assert len(episodes) == len(train)
    # DACBench's round robin moves on before each episode: ids 1, 2, ..., then 0; each once.
    assert [e["instance"] for e in episodes] == [1, 2, 3, 4, 0]
    assert all(e["step_instances"] == {(e["instance"], "train")} for e in episodes)
    assert all(len(e["rewards"]) == 10 for e in episodes)
    performance, per_instance = env.get_performance()
    assert len(performance) == len(train) and len(per_instance) == len(train)

    # Oracle 1: the plain env over the same instance set, the same seed and instance sequence.
    plain = gym.make(TASK, instances="train", instance_selector="fixed", **SHORT)
    for k, episode in enumerate(episodes):
        seed = 0 if k == 0 else None
        expected = replay(plain, episode["actions"], seed=seed, options={"instance": episode["instance"]})
        assert episode["rewards"] == expected
        assert performance[k] == pytest.approx(sum(expected), rel=1e-12)
    # Oracle 2: the first episode's instance as a plain argument, no instance set at all.
    fields = train[episodes[0]["instance"]]
    assert episodes[0]["rewards"] == replay(gym.make(TASK, **fields, **SHORT), episodes[0]["actions"], seed=0)
    # DACBench's logger saw the same instances.
    rows = load_logs(logger.log_dir / "PerformanceTrackingWrapper.jsonl")
    assert [row["instance"] for row in rows] == [e["instance"] for e in episodes]
    saved = json.loads((logger.log_dir / "benchmark.json").read_text())
    assert saved["task_id"] == TASK and saved["test_set"]["0"] == registered(TASK, "test")[0]


def test_use_test_set_runs_the_test_instances_with_a_random_agent():
    test = registered(TASK, "test")
    bench = LyLAThermBenchmark(TASK, config=None, **SHORT)
    bench.config.seed = 7
    env = bench.get_environment()
    env.use_test_set()
    env.action_space.seed(3)
    recorder = Recorder(env)
    run_benchmark(recorder, RandomAgent(env), 2)
    episodes = recorder.episodes
    assert [e["set"] for e in episodes] == ["test", "test"]
    assert all(e["step_instances"] == {(e["instance"], "test")} for e in episodes)
    assert {e["instance"] for e in episodes} <= set(range(len(test)))
    assert len({tuple(np.concatenate(e["actions"])) for e in episodes}) == 2  # random actions, not one constant
    plain = gym.make(TASK, instances="test", instance_selector="fixed", **SHORT)
    for k, episode in enumerate(episodes):
        assert env.instance_set[episode["instance"]].fields == test[episode["instance"]]
        expected = replay(plain, episode["actions"], seed=7 if k == 0 else None,
                          options={"instance": episode["instance"]})
        assert episode["rewards"] == expected
    back = bench.get_environment()  # the runner closed env
    back.use_test_set()
    back.use_training_set()
    assert back.reset()[1]["instance_set"] == "train"


@pytest.mark.filterwarnings("ignore:.*precision lowered by casting to float32")  # DACBench's JSON spaces
def test_instance_id_option_and_json_round_trip():
    bench = LyLAThermBenchmark("LyLATherm-Lorenz-v0", **SHORT)
    env = bench.get_environment()
    _, info = env.reset(seed=5, options={"instance_id": 3})
    assert (info["instance"], info["instance_set"]) == (3, "train")
    assert env.get_instance().fields == {"lorenz_rho": 31.0}
    rewards = [env.step(0.2)[1] for _ in range(3)]
    again = LyLAThermBenchmark.from_json(bench.to_json()).get_environment()
    again.reset(seed=5, options={"instance_id": 3})
    assert [again.step(0.2)[1] for _ in range(3)] == rewards
    plain = gym.make("LyLATherm-Lorenz-v0", lorenz_rho=31.0, **SHORT)
    assert replay(plain, [np.array([0.2], np.float32)] * 3, seed=5) == rewards


def test_dacbench_run_baselines_command_line_runs_a_registered_benchmark(tmp_path, monkeypatch):
    # The registration is undone afterwards: the name is deleted again, __all__ restored.
    monkeypatch.setattr(benchmarks, "__all__", list(benchmarks.__all__))
    monkeypatch.setattr(benchmarks, "LyLAThermChangingBenchmark", None, raising=False)
    names = dacbench_module.register_with_dacbench((TASK,), **SHORT)
    assert names == ["LyLAThermChangingBenchmark"] and names[0] in benchmarks.__all__
    common = ["--benchmarks", names[0], "--num_episodes", "2", "--seeds", "0", "--outdir", str(tmp_path)]
    run_baselines.main([*common, "--static", "--actions", "0.5"])
    run_baselines.main([*common, "--random"])
    static = load_logs(tmp_path / names[0] / "static_0.5_0" / "PerformanceTrackingWrapper.jsonl")
    random = load_logs(tmp_path / names[0] / "random_0" / "PerformanceTrackingWrapper.jsonl")
    assert [row["instance"] for row in static] == [1, 2] == [row["instance"] for row in random]
    plain = gym.make(TASK, instances="train", instance_selector="fixed", **SHORT)
    half = [np.array([0.5], np.float32)] * 10
    for k, row in enumerate(static):
        rewards = replay(plain, half, seed=0 if k == 0 else None, options={"instance": row["instance"]})
        assert row["overall_performance"] == sum(rewards)
    assert all(np.isfinite(row["overall_performance"]) for row in random)
    saved = json.loads((tmp_path / names[0] / "static_0.5_0" / "benchmark.json").read_text())
    assert saved["instance_set"] == {str(j): f for j, f in enumerate(registered(TASK, "train").instances)}


def test_bad_benchmarks_and_instances_are_refused_by_name():
    with pytest.raises(_core.UnknownNameError, match="LyLATherm-v0 has no registered instances"):
        LyLAThermBenchmark("LyLATherm-v0")
    with pytest.raises(_core.UnknownNameError, match="unknown task 'Nope-v0'"):
        LyLAThermBenchmark("Nope-v0")
    with pytest.raises(_core.UnknownNameError, match="LyLATherm-v0 has no registered instances"):
        dacbench_module.register_with_dacbench(("LyLATherm-v0",))
    with pytest.raises(_core.OutOfRangeError, match="'instances' is the benchmark's"):
        LyLAThermBenchmark(TASK, instances="test")
    env = LyLAThermBenchmark(TASK, **SHORT).get_environment()
    foreign = dacbench_module.LyLAThermInstance({"change_rate": 0.9})
    env.reset(seed=0)
    before = (env.inst_id, env.instance_index, env.c_step)
    with pytest.raises(_core.OutOfRangeError, match="is not in the train set"):
        env.reset(options={"instance": foreign})
    with pytest.raises(_core.OutOfRangeError, match=r"options\['instance_id'\] = 7 is not in the train set"):
        env.reset(options={"instance_id": 7})
    assert (env.inst_id, env.instance_index, env.c_step) == before  # refused before anything moved
    bench = LyLAThermBenchmark(TASK, **SHORT)
    bench.config.instance_set = {0: dacbench_module.LyLAThermInstance({"change_rate": 5.0})}
    with pytest.raises(_core.OutOfRangeError, match="instance 0: field 'change_rate' = 5.0 is out of range"):
        bench.get_environment()
