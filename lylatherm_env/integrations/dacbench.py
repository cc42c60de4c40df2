"""A DACBench benchmark of a LyLA-Therm task: choosing kT online as dynamic algorithm configuration.

DACBench (Eimer et al., IJCAI 2021) states a benchmark as an ``AbstractBenchmark`` whose config
(an ``objdict``) carries the instance sets, and whose ``get_environment()`` returns an
``AbstractEnv``: its runners (``dacbench.runner.run_benchmark``, the baselines of
``dacbench.run_baselines``), agents (``StaticAgent``, ``RandomAgent``, ``DynamicRandomAgent``,
``GenericAgent``), wrappers and logger then work on it unchanged::

    from dacbench.agents import StaticAgent
    from dacbench.runner import run_benchmark
    from lylatherm_env.integrations.dacbench import LyLAThermBenchmark

    bench = LyLAThermBenchmark("LyLATherm-Changing-v0", t_f=2.0)   # a task's own arguments on top
    env = bench.get_environment()          # train instances, round robin (DACBench's default)
    run_benchmark(env, StaticAgent(env, 0.5), num_episodes=5)
    env.use_test_set()                     # the task's registered test instances

The config's ``instance_set`` and ``test_set`` are the task's registered train and test sets
(:mod:`lylatherm_env.tasks.instance_splits`), DACBench's form: ``{id: instance}``, the id being
the instance's index in the set and each instance a :class:`LyLAThermInstance` (its field dict).
DACBench picks each episode's instance (``instance_update_func``: ``"round_robin"``, the default,
or ``"random"``; ``reset(options={"instance_id": j})``); the env runs it through the project's
own instance machinery: one LyLA-Therm env over the train and the test instances together
(``instances=``, :mod:`lylatherm_env.envs.instance_sets`), each episode on its chosen instance
(``options={"instance": k}``), so an episode has the bits of ``gym.make(task_id,
instances="train")`` reset on that instance. ``info["instance"]`` is the instance's id in the
set in use and ``info["instance_set"]`` that set (``"train"`` or ``"test"``).

:func:`register_with_dacbench` puts a benchmark class per task in ``dacbench.benchmarks``, where
DACBench's baselines (``dacbench.run_baselines``, its command line included) look them up by name.

Seeding follows DACBench: the config's ``seed`` (or ``reset(seed=s)``, or ``env.seed(s)``) seeds
the next reset; later resets continue the env's streams, as a Gymnasium env's do.

Needs the ``dacbench`` extra: ``pip install "lylatherm_env[dacbench]"``.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import matplotlib
import numpy as np

from lylatherm_env import _core
from lylatherm_env.envs.instance_sets import InstanceSet, registered
from lylatherm_env.tasks.instance_splits import SPLITS
from lylatherm_env.tasks.registry import TASKS

# DACBench announces its optional benchmarks with warnings and restyles matplotlib (seaborn's
# darkgrid) on import; neither should leak into the caller's process.
with warnings.catch_warnings(), matplotlib.rc_context():
    warnings.simplefilter("ignore")
    from dacbench.abstract_benchmark import AbstractBenchmark, objdict
    from dacbench.abstract_env import AbstractEnv

#: The default task: the family's task whose instances change the plant's rate of change.
DEFAULT_TASK = "LyLATherm-Changing-v0"

#: The keys of ``reset``'s options that DACBench reads (the rest go to the LyLA-Therm env).
DACBENCH_OPTIONS = ("instance", "instance_id", "scheme")


@dataclass
class LyLAThermInstance:
    """One instance: the fields laid over the task's arguments (``{"change_rate": 0.25}``).

    A dataclass, as DACBench's instances are (its ``PerformanceTrackingWrapper`` keys each
    instance's performance by the instance's attributes).
    """

    fields: dict[str, Any] = field(default_factory=dict)


def instance_dict(instances: InstanceSet) -> dict[int, LyLAThermInstance]:
    """A listed :class:`~lylatherm_env.envs.instance_sets.InstanceSet` as DACBench's ``{id: instance}``.

    Raises:
        OutOfRangeError: a sampler (DACBench's sets are finite).
    """
    if not instances.finite:
        raise _core.OutOfRangeError(f"{instances.name}: a sampler has no DACBench instance set: allowed a listed set")
    return {j: LyLAThermInstance(instances[j]) for j in range(len(instances))}


def _as_instances(value: Any, key: str) -> dict[Any, LyLAThermInstance]:
    """``config[key]`` as ``{id: LyLAThermInstance}`` (from JSON: ids as strings, instances as dicts)."""
    if isinstance(value, InstanceSet):
        return instance_dict(value)
    if not isinstance(value, Mapping) or not value:
        raise _core.WrongTypeError(f"config.{key} must be a non-empty dict of instance id -> instance, got {value!r}")
    out: dict[Any, LyLAThermInstance] = {}
    for name, instance in value.items():
        ident = int(name) if isinstance(name, str) and name.lstrip("-").isdigit() else name
        if isinstance(instance, Mapping):
            instance = LyLAThermInstance(dict(instance.get("fields", instance)))
        if not isinstance(instance, LyLAThermInstance):
            raise _core.WrongTypeError(f"config.{key}[{name!r}] must be a LyLAThermInstance or a field dict, "
                                       f"got {instance!r}")
        out[ident] = instance
    return out


class LyLAThermDACEnv(AbstractEnv):
    """A LyLA-Therm task as a DACBench ``AbstractEnv``; built by :meth:`LyLAThermBenchmark.get_environment`.

    Args:
        config: The benchmark's config: ``task_id``, ``task_kwargs`` (the task's arguments on
            top of its own), ``instance_set`` and ``test_set`` and DACBench's keys (``seed``,
            ``cutoff``, ``instance_update_func``, ...). Keys it lacks (the spaces, the cutoff,
            ``reward_range``, ``benchmark_info``) are filled in from the LyLA-Therm env.
    """

    config: Any
    inst_id: Any
    instance: Any

    def __init__(self, config: objdict) -> None:
        task_id = config.get("task_id", DEFAULT_TASK)
        if task_id not in TASKS:
            raise _core.UnknownNameError(f"config.task_id: unknown task {task_id!r}: allowed {', '.join(TASKS)}")
        config["instance_set"] = _as_instances(config["instance_set"], "instance_set")
        config["test_set"] = _as_instances(config["test_set"], "test_set")
        train_ids, test_ids = sorted(config["instance_set"]), sorted(config["test_set"])
        every = [config["instance_set"][j].fields for j in train_ids] + [config["test_set"][j].fields for j in test_ids]
        ranges = SPLITS[task_id].ranges if task_id in SPLITS else None
        self._sets = {"train": dict(config["instance_set"]), "test": dict(config["test_set"])}
        #: Each (split, id) at its index in the LyLA-Therm env's instance set (train, then test).
        self.index_of = {**{("train", j): k for k, j in enumerate(train_ids)},
                         **{("test", j): len(train_ids) + k for k, j in enumerate(test_ids)}}
        #: The LyLA-Therm env behind DACBench's interface.
        self.lylatherm = gym.make(task_id, instances=InstanceSet.of(every, ranges, name=f"{task_id} train+test"),
                                  instance_selector="fixed", **dict(config.get("task_kwargs") or {}))
        inner: Any = self.lylatherm.unwrapped
        config.setdefault("observation_space", self.lylatherm.observation_space)
        config.setdefault("action_space", self.lylatherm.action_space)
        config.setdefault("cutoff", int(inner.task.horizon))
        config.setdefault("reward_range", (-np.inf, np.inf))
        spec = TASKS[task_id]
        config.setdefault("benchmark_info", {"identifier": "LyLATherm", "name": f"{task_id}: {spec.summary}",
                                             "reward": spec.reward, "state_description": "see docs/tasks/"})
        self._next_seed: int | None = None
        super().__init__(config)

    @property
    def split(self) -> str:
        """The instance set in use: ``"train"`` or ``"test"``."""
        return "test" if self.test else "train"

    def seed(self, seed: int | None = None, seed_action_space: bool = False) -> list[int]:
        """DACBench's seeding; the LyLA-Therm env is reset with the seed at the next reset."""
        seeds = super().seed(seed, seed_action_space)
        self._next_seed = int(self.initial_seed)
        return seeds

    def reset(self, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Moves to DACBench's next instance and resets the LyLA-Therm env on it.

        ``options``: DACBench's ``instance_id``, ``instance`` (one of the set's) and ``scheme``;
        the rest are the LyLA-Therm env's reset options (``law``, ``x0``, ...).
        """
        options = dict(options or {})
        chosen = self._sets[self.split]
        if options.get("instance_id") is not None and options["instance_id"] not in chosen:
            raise _core.OutOfRangeError(f"options['instance_id'] = {options['instance_id']!r} is not in the "
                                        f"{self.split} set: allowed {', '.join(map(repr, sorted(chosen)))}")
        if options.get("instance") is not None and options["instance"] not in chosen.values():
            raise self._foreign(options["instance"])
        super().reset_(seed, options)
        inner_options = {k: v for k, v in options.items() if k not in DACBENCH_OPTIONS}
        inner_options["instance"] = self._current_index()
        seed, self._next_seed = self._next_seed, None
        observation, info = self.lylatherm.reset(seed=seed, options=inner_options)
        return observation, self._with_instance(info)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One control interval; ``action`` may be a scalar for a one-dimensional action space."""
        shape = self.lylatherm.action_space.shape
        action = np.asarray(action, dtype=np.float32).reshape(shape)
        observation, reward, terminated, truncated, info = self.lylatherm.step(action)
        truncated = bool(self.step_() or truncated)
        return observation, float(reward), bool(terminated), truncated, self._with_instance(info)

    def close(self) -> None:
        """Closes the LyLA-Therm env."""
        self.lylatherm.close()

    def render(self) -> Any:
        """The LyLA-Therm env's frame (its ``render_mode``, given in ``task_kwargs``)."""
        return self.lylatherm.render()

    def _current_index(self) -> int:
        """The index in the LyLA-Therm env's set of DACBench's current instance (one of the config's sets)."""
        chosen = self._sets[self.split]
        if chosen.get(self.inst_id) != self.instance:  # an instance given by value (options["instance"])
            same = [ident for ident, instance in chosen.items() if instance == self.instance]
            if not same:
                raise self._foreign(self.instance)
            self.inst_id = same[0]
        return self.index_of[(self.split, self.inst_id)]

    def _foreign(self, instance: Any) -> Exception:
        return _core.OutOfRangeError(
            f"instance {instance!r} is not in the {self.split} set: allowed the instances of config.instance_set "
            "and config.test_set (put another instance in the benchmark's config before get_environment())")

    def _with_instance(self, info: dict[str, Any]) -> dict[str, Any]:
        info = dict(info)
        info["instance"] = self.inst_id
        info["instance_set"] = self.split
        return info


class LyLAThermBenchmark(AbstractBenchmark):
    """A registered LyLA-Therm task as a DACBench benchmark.

    Args:
        task_id: A task with registered train and test instances (``LyLATherm-Noisy-v0``,
            ``-Changing-v0``, ``-Lorenz-v0``, ``-Ring-v0``), or any registered task when the
            config gives both sets.
        config_path: A JSON config (DACBench's ``save_config``), or None.
        config: A config (``objdict``), or None for the defaults.
        **task_kwargs: The task's arguments on top of its own (``t_f=2.0``, ``obs_context=[...]``).
    """

    config: Any

    def __init__(self, task_id: str = DEFAULT_TASK, config_path: str | None = None, config: objdict | None = None,
                 **task_kwargs: Any) -> None:
        super().__init__(config_path, config)
        if self.config is None:
            self.config = objdict()
        self.config.setdefault("task_id", task_id)
        if self.config["task_id"] not in TASKS:
            raise _core.UnknownNameError(f"task_id: unknown task {self.config['task_id']!r}: "
                                         f"allowed {', '.join(TASKS)}")
        self.config["task_kwargs"] = {**dict(self.config.get("task_kwargs") or {}), **task_kwargs}
        for key in ("instances", "instance_selector"):
            if key in self.config["task_kwargs"]:
                raise _core.OutOfRangeError(f"task_kwargs: {key!r} is the benchmark's: give config.instance_set "
                                            "and config.test_set instead")
        self.config.setdefault("seed", 0)
        self.config.setdefault("instance_update_func", "round_robin")
        if "instance_set" not in self.config:
            self.read_instance_set()
        if "test_set" not in self.config:
            self.read_instance_set(test=True)

    def read_instance_set(self, test: bool = False) -> None:
        """Puts the task's registered train (or ``test``) instances in the config."""
        split = "test" if test else "train"
        self.config["test_set" if test else "instance_set"] = instance_dict(registered(self.config["task_id"], split))

    def get_environment(self) -> AbstractEnv:
        """The benchmark's env with its config, wrapped by the registered wrappers."""
        env = LyLAThermDACEnv(self.config)
        for wrap in self.wrap_funcs:
            env = wrap(env)
        return env

    def get_benchmark(self, seed: int = 0) -> AbstractEnv:
        """The benchmark's env with the default config and ``seed`` (as DACBench's benchmarks give it)."""
        self.config = objdict({"task_id": self.config["task_id"], "task_kwargs": dict(self.config["task_kwargs"]),
                               "seed": seed, "instance_update_func": "round_robin"})
        self.read_instance_set()
        self.read_instance_set(test=True)
        return self.get_environment()

    def serialize_config(self) -> dict[str, Any]:
        """DACBench's JSON-ready config, with both instance sets as field dicts (so ``from_json`` rebuilds them)."""
        instance_set, test_set = self.config.get("instance_set"), self.config.get("test_set")
        conf = super().serialize_config()
        for key, value in (("instance_set", instance_set), ("test_set", test_set)):
            if value is not None:
                conf[key] = {str(j): dict(i.fields) for j, i in _as_instances(value, key).items()}
        return conf


def benchmark_name(task_id: str) -> str:
    """The name :func:`register_with_dacbench` gives a task's benchmark (``LyLAThermChangingBenchmark``)."""
    if task_id not in TASKS:
        raise _core.UnknownNameError(f"unknown task {task_id!r}: allowed {', '.join(TASKS)}")
    return TASKS[task_id].class_name.removesuffix("Env") + "Benchmark"


def register_with_dacbench(task_ids: Sequence[str] = tuple(SPLITS), **task_kwargs: Any) -> list[str]:
    """Puts a benchmark class per task in ``dacbench.benchmarks``, where DACBench's baselines look.

    ``dacbench.run_baselines`` (its command line and ``run_static``, ``run_random``,
    ``run_policy``) and ``dacbench.runner.run_dacbench`` find a benchmark by its name in
    ``dacbench.benchmarks`` and make it with no arguments; each class registered here is
    :class:`LyLAThermBenchmark` for its task with ``task_kwargs`` (``t_f=2.0``, ...). Registering
    again replaces the classes.

    Returns:
        The benchmarks' names (:func:`benchmark_name`), in the order of ``task_ids``.
    """
    from dacbench import benchmarks

    names = []
    for task_id in task_ids:
        name = benchmark_name(task_id)
        registered(task_id, "train")  # a task without registered instances is refused here, by name
        kwargs = dict(task_kwargs)

        def init(self: LyLAThermBenchmark, config_path: str | None = None, config: objdict | None = None,
                 _task: str = task_id, _kwargs: dict[str, Any] = kwargs) -> None:
            LyLAThermBenchmark.__init__(self, _task, config_path, config, **_kwargs)

        doc = f"{task_id} as a DACBench benchmark (:func:`register_with_dacbench`)."
        setattr(benchmarks, name, type(name, (LyLAThermBenchmark,), {"__init__": init, "__doc__": doc}))
        if name not in benchmarks.__all__:
            benchmarks.__all__.append(name)
        names.append(name)
    return names


__all__ = ["DEFAULT_TASK", "LyLAThermBenchmark", "LyLAThermDACEnv", "LyLAThermInstance", "benchmark_name",
           "instance_dict", "register_with_dacbench"]
