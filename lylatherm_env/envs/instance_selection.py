"""Which instance each episode runs, and the visible context (mixed into both environments).

``LyLAThermEnv(instances=..., instance_selector="round_robin", obs_context=None)`` and the same
arguments of ``LyLAThermVectorEnv``: ``instances`` is an instance set
(:mod:`lylatherm_env.envs.instance_sets`: a list of field dicts, a CSV file, a sampler,
``"train"`` or ``"test"``). Every reset picks the episode's instance, as DACBench and CARL do:

- ``"round_robin"`` (default): the instances in turn; sub-environment ``i`` of a vector env starts
  at instance ``i`` (modulo the set's size), the single env at 0;
- ``"random"``: uniform over the set, from the env's instance stream;
- ``"fixed"`` or ``("fixed", j)``: always instance ``j`` (default 0);
- a sampler draws every episode's fields from the instance stream (``info["instance"]`` is then
  the draw's number).

The instance stream is a generator of its own, seeded from the env's seed (``reset(seed=s)``
seeds it from ``SeedSequence(s, spawn_key=(INSTANCE_STREAM,))``, and restarts the round robin),
so the run's seeds, drawn from ``np_random``, are those of an env without instances.
``reset(options={"instance": j})`` (a vector env: one index, or one per sub-environment, None to
let the selector pick) runs instance ``j`` for that episode. ``info["instance"]`` in the reset's
``info`` names the instance's index in the set.

``obs_context=[fields]`` appends those fields of the episode's instance to the observation,
each normalised by its allowed range to ``[0, 1]`` (CARL's visible context); hidden by default.
``use_test_set()`` and ``use_training_set()`` move the env to the task's registered test or
train instances (DACBench's convention), from the next reset on.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

import numpy as np
from gymnasium import spaces

from lylatherm_env import _core
from lylatherm_env.envs.instance_sets import InstanceSet, registered, resolve
from lylatherm_env.envs.instances import SlotTasks
from lylatherm_env.tasks import Task

#: The spawn key that sets the instance stream apart from every other stream of the env.
INSTANCE_STREAM = 0x1A57

#: The selectors.
SELECTORS = ("round_robin", "random", "fixed")


class ContextTask(Task):
    """A :class:`~lylatherm_env.tasks.Task` whose observation ends with its instance's context.

    Args:
        context_set: The instance set whose ranges normalise the context.
        context_names: The context's fields, in order.
        *args, **kwargs: Those of :class:`~lylatherm_env.tasks.Task`.
    """

    def __init__(self, *args: Any, context_set: InstanceSet, context_names: tuple[str, ...],
                 **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        values = {name: self.config[name] for name in context_names}
        #: The context: the fields' values, each normalised by its range to [0, 1].
        self.context = context_set.normalised(values, context_names)
        base = self.observation_space
        k = len(self.context)
        self.observation_space = spaces.Box(np.concatenate([base.low, np.zeros(k, np.float32)]),
                                            np.concatenate([base.high, np.ones(k, np.float32)]), dtype=np.float32)
        self._one_run_step = None  # the general path (the same bits), which observe_report extends

    def stacked(self, tasks: Sequence[Task]) -> Task:
        """``Task.stacked``, with row ``i``'s context that of ``tasks[i]``."""
        out = super().stacked(tasks)
        if out is not self:
            out.context = np.stack([task.context for task in tasks])  # type: ignore[attr-defined]
        return out

    def _with_context(self, observation: np.ndarray) -> np.ndarray:
        if observation.ndim == 1:
            return np.concatenate([observation, self.context])
        # (k,) for every row alike, or (N, k) rows of a stacked task
        context = np.broadcast_to(self.context, (len(observation), self.context.shape[-1]))
        return np.concatenate([observation, context], axis=1)

    def observe(self, *args: Any) -> np.ndarray:
        """The observation, then the context."""
        return self._with_context(super().observe(*args))

    def observe_report(self, report: Any) -> np.ndarray:
        """The observation after an interval, then the context."""
        return self._with_context(super().observe_report(report))


def selector_of(value: Any, size: int | None) -> tuple[str, int]:
    """``(kind, fixed index)`` of an ``instance_selector`` argument, checked against the set's size."""
    index = 0
    if isinstance(value, (tuple, list)) and len(value) == 2 and value[0] == "fixed":
        value, index = "fixed", value[1]
    if value not in SELECTORS:
        raise _core.UnknownNameError(f"unknown instance_selector {value!r}: allowed "
                                     f"{', '.join(repr(s) for s in SELECTORS)} or ('fixed', index)")
    if value == "fixed" and size is not None:
        check_index(index, size, "instance_selector")
    return str(value), int(index)


def check_index(index: Any, size: int, name: str) -> int:
    """An instance index in ``[0, size)``."""
    if not isinstance(index, (int, np.integer)) or isinstance(index, bool) or not 0 <= index < size:
        raise _core.OutOfRangeError(f"{name}: instance {index!r} is out of range: allowed 0 .. {size - 1}")
    return int(index)


class Chooser:
    """One (sub-)environment's selector: its round-robin position and its instance stream."""

    def __init__(self, kind: str, fixed: int, offset: int) -> None:
        self.kind, self.fixed, self.offset = kind, fixed, offset
        self.count = 0
        self.rng: np.random.Generator | None = None

    def seed(self, seed: int | None) -> None:
        """Seeds the instance stream from the env's seed (None: keep it; made unseeded on first use)."""
        if seed is not None:
            self.rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(INSTANCE_STREAM,)))
            self.count = 0
        elif self.rng is None:
            self.rng = np.random.default_rng()

    def choose(self, instances: InstanceSet, forced: int | None) -> tuple[int, dict[str, Any]]:
        """The next episode's ``(index, fields)``."""
        assert self.rng is not None
        if not instances.finite:
            index, fields = self.count, instances.draw(self.rng)
        else:
            size = len(instances)
            if forced is not None:
                index = forced
            elif self.kind == "round_robin":
                index = (self.offset + self.count) % size
            elif self.kind == "random":
                index = int(self.rng.integers(size))
            else:
                index = self.fixed
            fields = instances[index]
        self.count += 1
        return index, fields


class InstanceSelection:
    """The instance sets of an environment (mixed into ``LyLAThermEnv`` and ``LyLAThermVectorEnv``)."""

    task: Task
    _instance_set: InstanceSet | None = None
    _choosers: list[Chooser]
    _instance_index: list[int | None]
    _slot_tasks: SlotTasks

    def _setup_instances(self, slots: SlotTasks, n: int, instances: Any, selector: Any,
                         obs_context: Sequence[str] | None) -> spaces.Box | None:
        """Resolves and checks the instance set (every instance built once, errors naming it).

        Returns:
            The observation space with the context (None without ``obs_context``).
        """
        self._instance_set = None
        self._obs_context: tuple[str, ...] = ()
        self._slot_tasks = slots
        if instances is None:
            if obs_context:
                raise _core.OutOfRangeError("obs_context needs an instance set: give instances=")
            return None
        chosen = resolve(instances, self.task_id)
        kind, fixed = selector_of(selector, len(chosen) if chosen.finite else None)
        context = tuple(obs_context or ())
        for name in context:
            if name not in chosen.ranges:
                raise _core.UnknownNameError(f"obs_context: field {name!r} has no range in {chosen.name}: allowed "
                                             f"{', '.join(repr(k) for k in chosen.ranges) or 'none'}")
            if name not in _core.CONFIG_FIELDS:
                raise _core.UnknownNameError(f"obs_context: {name!r} is no configuration field "
                                             "(lylatherm_env.CONFIG_FIELDS)")
        self._obs_context = context
        self._install(slots, chosen)
        self._choosers = [Chooser(kind, fixed, i) for i in range(n)]
        self._instance_index = [None] * n
        if not context:
            return None
        return slots.task_for("instance 0", chosen.checked_instances()[0])[0].observation_space

    def _install(self, slots: SlotTasks, chosen: InstanceSet) -> None:
        """Checks every instance of ``chosen`` (a sampler: its corners) and makes it the env's set."""
        factory = Task if not self._obs_context else partial(
            ContextTask, context_set=chosen, context_names=self._obs_context)
        previous = slots.factory
        slots.set_factory(factory)
        try:
            for j, fields in enumerate(chosen.checked_instances()):
                task, _ = slots.task_for(f"instance {j}", fields)
                if task.inner_steps != slots.base.inner_steps:
                    raise _core.OutOfRangeError(
                        f"instance {j}: its control interval has {task.inner_steps} steps of dt, the env's "
                        f"{slots.base.inner_steps}: allowed instances that keep the env's dt and control_interval")
        except BaseException:
            slots.set_factory(previous)
            raise
        self._instance_set = chosen

    #: The registered task an adapter made this env for (None: the class's own).
    registered_task_id: str | None = None

    @property
    def task_id(self) -> str:
        """The registered task this env runs (``LyLATherm-v0`` for the plain env)."""
        spec = getattr(type(self), "task_spec", None)
        return self.registered_task_id or ("LyLATherm-v0" if spec is None else str(spec.id))

    @property
    def instance_set(self) -> InstanceSet | None:
        """The env's instance set (None: its own configuration only)."""
        return self._instance_set

    def use_test_set(self) -> None:
        """Runs the task's registered test instances from the next reset on (DACBench's convention)."""
        self._use_split("test")

    def use_training_set(self) -> None:
        """Runs the task's registered train instances from the next reset on."""
        self._use_split("train")

    def _use_split(self, split: str) -> None:
        if self._instance_set is None:
            raise _core.OutOfRangeError(f"use_{split}_set: the env was made without instances (give instances=)")
        chosen = registered(self.task_id, split)
        for chooser in self._choosers:
            if chooser.kind == "fixed":
                check_index(chooser.fixed, len(chosen), "instance_selector")
        self._install(self._slot_tasks, chosen)
        for chooser in self._choosers:
            chooser.count = 0

    def _pick(self, i: int, seed: int | None, forced: Any) -> dict[str, Any]:
        """Sub-environment ``i``'s next instance's fields; committed by :meth:`_commit`."""
        assert self._instance_set is not None
        if forced is not None and not self._instance_set.finite:
            raise _core.OutOfRangeError(f"options['instance'] = {forced!r}: {self._instance_set.name} is a sampler, "
                                        "which draws every episode's fields: allowed a listed set")
        if forced is not None:
            forced = check_index(forced, len(self._instance_set), "options['instance']")
        chooser = copy.deepcopy(self._choosers[i])
        chooser.seed(seed)
        index, fields = chooser.choose(self._instance_set, forced)
        self._pending[i] = (chooser, index)
        return fields

    def _commit(self, i: int) -> None:
        """Sub-environment ``i`` now runs its picked instance (its selector moved on)."""
        if i in self._pending:
            self._choosers[i], self._instance_index[i] = self._pending.pop(i)

    def _instance_options(self, options: dict[str, Any], indices: Sequence[int],
                          seeds: Sequence[int | None]) -> dict[str, Any]:
        """``reset``'s options with each reset sub-environment's instance as its ``"config"``.

        ``options["instance"]``: one index for every reset sub-environment, or one per
        sub-environment (None: the selector's pick). Nothing is committed yet.
        """
        forced = options.pop("instance", None)
        self._pending: dict[int, tuple[Chooser, int]] = {}
        if self._instance_set is None:
            if forced is not None:
                raise _core.OutOfRangeError("options['instance'] needs an instance set: give instances=")
            return options
        if "config" in options:
            raise _core.OutOfRangeError("options['config'] and an instance set: pick an instance with "
                                        "options['instance'] instead")
        n = len(self._choosers)
        if isinstance(forced, (list, tuple, np.ndarray)):
            if len(forced) != n:
                raise _core.ShapeError(f"options['instance'] has length {len(forced)}, expected num_envs = {n}")
            each = list(forced)
        else:
            each = [forced] * n
        configs: list[dict[str, Any] | None] = [None] * n
        for i in indices:
            configs[i] = self._pick(i, seeds[i], each[i])
        options["config"] = configs if n > 1 or len(indices) != 1 else configs[0]
        return options

    def _next_instance(self, i: int) -> None:
        """Moves sub-environment ``i`` to its selector's next instance (an autoreset)."""
        if self._instance_set is None:
            return
        self._pending = {}
        task, fields = self._slot_tasks.task_for(f"slot {i}", self._pick(i, None, None))
        self._slot_tasks.assign(i, task, fields)
        self._commit(i)

    def instance_info(self, i: int, info: dict[str, Any] | None = None) -> dict[str, Any]:
        """``info`` (a reset's) with ``"instance"``: sub-environment ``i``'s index (without a set: as it is)."""
        info = dict(info or {})
        if self._instance_set is not None:
            info["instance"] = self._instance_index[i]
        return info

    def _instance_state(self) -> dict[str, Any]:
        """The selectors' state for ``get_state`` (``{}`` without an instance set)."""
        if self._instance_set is None:
            return {}
        return {"instances": [{"index": self._instance_index[i], "count": c.count,
                               "rng": None if c.rng is None else copy.deepcopy(c.rng.bit_generator.state)}
                              for i, c in enumerate(self._choosers)]}

    def _instance_snapshot(self, state: Any) -> Callable[[], None]:
        """Pops ``state["instances"]``, checks it, and returns what restores it (after the rest is checked)."""
        entries = state.pop("instances", None) if isinstance(state, dict) else None
        if entries is None:
            return lambda: None
        if self._instance_set is None or not isinstance(entries, list) or len(entries) != len(self._choosers):
            raise _core.SnapshotError("state['instances'] is not the selectors' state of this env's instance set")
        restored = []
        for i, entry in enumerate(entries):
            chooser = copy.deepcopy(self._choosers[i])
            try:
                chooser.count = int(entry["count"])
                if entry["rng"] is not None:
                    chooser.rng = np.random.default_rng()
                    chooser.rng.bit_generator.state = entry["rng"]
                index = None if entry["index"] is None else int(entry["index"])
            except (KeyError, TypeError, ValueError) as error:
                raise _core.SnapshotError(f"state['instances'][{i}]: {error}") from None
            restored.append((chooser, index))

        def restore() -> None:
            for i, (chooser, index) in enumerate(restored):
                self._choosers[i], self._instance_index[i] = chooser, index

        return restore

    def instance_of(self, i: int = 0) -> int | None:
        """The index of the instance sub-environment ``i`` (the single env: 0) runs."""
        return None if self._instance_set is None else self._instance_index[i]
