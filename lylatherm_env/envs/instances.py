"""Per-slot configurations of the batched environment: a different instance in every slot.

A slot's configuration is a dict of fields laid over the vector env's own task arguments:
engine configuration fields (``lylatherm_env.CONFIG_FIELDS``: plant parameters, scenario
settings, gains), and ``law``, ``case`` or ``k_t_max``. ``{}`` is the env's own configuration.
Each slot then has its own :class:`~lylatherm_env.tasks.Task`: its own certifier (the engine's,
one per configuration), its own top of the ``kT`` range (the admissible ``kT`` of its plant and
law, unless ``k_t_max`` is given) and its own observation scaling. Slots of one configuration
share one task. A step evaluates the task formulas once over every slot: tasks with the same
formulas are stacked into one (``Task.stacked``: each task's numbers as per-slot arrays), and
the rare batch whose tasks have different formulas (other ``info`` entries, say) steps each
such kind on its rows. The formulas are elementwise, so slot ``i`` on configuration ``j`` has
the bits of a single env on ``j``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from lylatherm_env import _core
from lylatherm_env.envs.infos import vector_info
from lylatherm_env.tasks import Task

#: The keys of a slot's configuration besides the engine's configuration fields.
SLOT_KEYS = ("law", "case", "k_t_max")

#: The Task arguments a slot's configuration leaves as the env has them.
_TASK_ARGUMENTS = ("preset", "control_interval", "action_mode", "k_t_max", "law", "case",
                   "reward_weights", "divergence_penalty", "cost_weights", "shield", "clip_actions")


def _plant_prefixes() -> frozenset[str]:
    """The prefixes of the plants' own fields (``paper_``, ``lorenz_``, ``vdp_``).

    The plants' parameter rows follow ``x0`` in the configuration table, each named
    ``<plant>_<parameter>``; the run's own rows start at the first name with no plant prefix.
    """
    fields = list(_core.CONFIG_FIELDS)
    prefixes: set[str] = set()
    for name in fields[fields.index("x0") + 1:]:
        if "_" not in name:
            break
        prefixes.add(name.split("_", 1)[0])
    return frozenset(prefixes)


PLANT_PREFIXES = _plant_prefixes()


def where(index: int | str) -> str:
    """``slot <index>``, or a label given as a string (the single env's ``options['config']``)."""
    return index if isinstance(index, str) else f"slot {index}"


def slot_error(index: int | str, error: Exception) -> Exception:
    """``error`` of the same class, its message prefixed with the slot's index."""
    return type(error)(f"{where(index)}: {error}")


def check_fields(index: int | str, fields: Any, declared: Sequence[str] = ()) -> dict[str, Any]:
    """A slot's configuration as a new dict, its keys checked (error naming slot and field).

    ``declared``: the parameters of the env's declared plant (``lylatherm_env.Plant``), fields
    too; a slot's own ``plant`` adds its parameters.
    """
    if not isinstance(fields, Mapping):
        raise _core.WrongTypeError(
            f"{where(index)}: a configuration must be a dict of fields, got {fields!r}")
    own = fields.get("plant")
    known = set(_core.CONFIG_FIELDS) | set(SLOT_KEYS) | set(declared) | set(
        own.fields if isinstance(own, _core.Plant) else ())
    for key in fields:
        if key not in known:
            raise _core.UnknownNameError(
                f"{where(index)}: unknown field {key!r}: allowed the configuration fields "
                f"(lylatherm_env.CONFIG_FIELDS) and {', '.join(repr(k) for k in SLOT_KEYS)}")
    if "law" in fields and "case" in fields:
        raise _core.OutOfRangeError(f"{where(index)}: give either 'law' or 'case', not both")
    return dict(fields)


class SlotTasks:
    """The task of each slot of a vector env: its own, or one built from a slot's fields.

    Args:
        task: The vector env's own task.
        task_kwargs: The arguments it was built from.
        n: The number of slots.
    """

    def __init__(self, task: Task, task_kwargs: dict[str, Any], n: int) -> None:
        self.base = task
        self._arguments = {k: v for k, v in task_kwargs.items() if k in _TASK_ARGUMENTS}
        self.tasks: list[Task] = [task] * n
        self.fields: list[dict[str, Any]] = [{} for _ in range(n)]
        self._cache: dict[str, Task] = {"{}": task}
        self._groups: list[tuple[Task, np.ndarray]] | None = None
        self._stacked: list[tuple[Task, np.ndarray]] | None = None
        #: What builds a slot's task from its arguments (an instance set's, with its context).
        self.factory: Any = Task

    def set_factory(self, factory: Any) -> None:
        """Builds the tasks of later configurations with ``factory`` (the tasks built so far kept)."""
        if factory is not self.factory:
            self.factory = factory
            self._cache = {"{}": self.base} if factory is Task else {}

    @property
    def uniform(self) -> bool:
        """Whether every slot runs the env's own task (the path of one configuration)."""
        return all(t is self.base for t in self.tasks)

    def task_for(self, index: int | str, fields: Any) -> tuple[Task, dict[str, Any]]:
        """The task of ``fields`` for slot ``index``, checked; errors name the slot and the field."""
        declared = self.base.config.declared_plant
        fields = check_fields(index, fields, declared.fields if declared is not None else ())
        key = repr(sorted((k, repr(v)) for k, v in fields.items()))
        if not fields and self.factory is Task:
            key = "{}"
        if key in self._cache:
            return self._cache[key], fields
        arguments = dict(self._arguments)
        if "law" in fields or "case" in fields:
            arguments.pop("law", None)
            arguments.pop("case", None)
        arguments.update({k: fields[k] for k in SLOT_KEYS if k in fields})
        overrides = {**self.base.overrides, **{k: v for k, v in fields.items() if k not in SLOT_KEYS}}
        try:
            task = self.factory(**arguments, overrides=overrides)
        except ValueError as error:  # the engine's and the task's errors name the field
            raise slot_error(index, error) from None
        plant = str(task.config.plant).split("-", 1)[0]
        for name in fields:
            head = name.split("_", 1)[0]
            if head in PLANT_PREFIXES and head != plant:
                raise _core.UnknownNameError(
                    f"{where(index)}: field {name!r} belongs to the {head!r} plant, not to this slot's "
                    f"plant {str(task.config.plant)!r}: allowed its own fields ({plant}_...)")
        if task.config.dimension != self.base.config.dimension:
            raise _core.OutOfRangeError(
                f"{where(index)}: plant {str(task.config.plant)!r} has dimension {task.config.dimension}, "
                f"the env's {self.base.config.dimension}: allowed plants of dimension "
                f"{self.base.config.dimension} (every slot has the env's observation space)")
        if task.action_space.shape != self.base.action_space.shape:
            raise _core.OutOfRangeError(f"{where(index)}: another action space than the env's")
        self._cache[key] = task
        return task, fields

    def requested(self, value: Any, indices: Sequence[int], n: int) -> dict[int, tuple[Task, dict[str, Any]]]:
        """The tasks ``reset(options={"config": value})`` asks for, by slot (checked, not applied).

        ``value``: one dict for every slot reset, or a list of ``n`` entries (a dict, or None to
        keep the slot's configuration).
        """
        if isinstance(value, Mapping):
            entries: list[Any] = [value if i in set(indices) else None for i in range(n)]
        elif isinstance(value, (list, tuple)):
            if len(value) != n:
                raise _core.ShapeError(f"options['config'] has length {len(value)}, expected num_envs = {n}")
            entries = list(value)
        else:
            raise _core.WrongTypeError(
                f"options['config'] must be a dict or a list of num_envs dicts (or None), got {value!r}")
        reset = set(indices)
        out: dict[int, tuple[Task, dict[str, Any]]] = {}
        for i, entry in enumerate(entries):
            if entry is None:
                continue
            if i not in reset:
                raise _core.OutOfRangeError(
                    f"slot {i}: options['config'][{i}] is given, but reset_mask leaves slot {i} alone")
            out[i] = self.task_for(i, entry)
        return out

    def assign(self, index: int, task: Task, fields: dict[str, Any]) -> None:
        """Slot ``index`` runs ``task`` from now on."""
        if self.tasks[index] is not task:  # the same task again (a fixed selector) keeps the groups
            self._groups = self._stacked = None
        self.tasks[index] = task
        self.fields[index] = fields

    def stacked(self) -> list[tuple[Task, np.ndarray]]:
        """``(task, slots)`` per kind of step formulas, ``task`` stepping all of ``slots`` at once.

        Slots whose tasks have equal ``Task.formulas`` form one kind, stepped in one pass by
        ``Task.stacked``: one entry, over every slot, in all but rare batches.
        """
        if self._stacked is None:
            by_formulas: dict[tuple[Any, ...], list[int]] = {}
            for i, task in enumerate(self.tasks):
                by_formulas.setdefault(task.formulas, []).append(i)
            self._stacked = [(self.tasks[slots[0]].stacked([self.tasks[i] for i in slots]), np.array(slots, np.intp))
                             for slots in by_formulas.values()]
        return self._stacked

    def groups(self, indices: np.ndarray | None = None) -> list[tuple[Task, np.ndarray]]:
        """``(task, slots)`` for each task in use (restricted to ``indices`` when given)."""
        if self._groups is None:
            by_task: dict[int, tuple[Task, list[int]]] = {}
            for i, task in enumerate(self.tasks):
                by_task.setdefault(id(task), (task, []))[1].append(i)
            self._groups = [(task, np.array(slots, dtype=np.intp)) for task, slots in by_task.values()]
        if indices is None:
            return self._groups
        out = []
        for task, slots in self._groups:
            chosen = slots[np.isin(slots, indices)]
            if len(chosen):
                out.append((task, chosen))
        return out


class Rows:
    """The rows ``slots`` of a batch report (each per-slot column indexed; for the task methods)."""

    def __init__(self, report: Any, slots: np.ndarray, n: int) -> None:
        self._report, self._slots, self._n = report, slots, n

    def __getattr__(self, name: str) -> Any:
        value = getattr(self._report, name)
        if isinstance(value, np.ndarray) and value.ndim and value.shape[0] == self._n:
            return value[self._slots]
        if isinstance(value, (list, tuple)) and len(value) == self._n:
            return type(value)(value[i] for i in self._slots.tolist())
        return value


def decode(groups: list[tuple[Task, np.ndarray]], columns: list[Any], held: tuple[np.ndarray, ...],
           times: np.ndarray, schedules: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(kT, laws (n, 4), schedules)`` requested, each group of slots decoded by its task (a stacked one)."""
    n = len(times)
    k_t, laws, new_schedules = np.zeros(n), np.zeros((n, 4)), schedules.copy()
    for task, slots in groups:
        k, law, schedule = task.decode([c[slots] for c in columns], tuple(h[slots] for h in held),
                                       times[slots], schedules[slots])
        k_t[slots] = k
        laws[slots] = np.column_stack(law)
        new_schedules[slots] = schedule
    return k_t, laws, new_schedules


def outcome(groups: list[tuple[Task, np.ndarray]], report: Any,
            n: int) -> tuple[np.ndarray, np.ndarray, list[tuple[np.ndarray, dict[str, Any]]]]:
    """Rewards, observations and each group's step info, each group by its task (a stacked one)."""
    rewards = np.zeros(n)
    observations: np.ndarray | None = None
    infos = []
    for task, slots in groups:
        rows = Rows(report, slots, n)
        reward, info = task.outcome(rows)
        rewards[slots] = reward
        observed = task.observe_report(rows)
        if observations is None:
            observations = np.zeros((n, *observed.shape[1:]), observed.dtype)
        observations[slots] = observed
        infos.append((slots, info))
    assert observations is not None
    return rewards, observations, infos


def _keys(info: dict[str, Any]) -> tuple[Any, ...]:
    """The nested keys of an info dict (its layout, without the values)."""
    return tuple((k, _keys(v) if isinstance(v, dict) else None) for k, v in info.items())


def _fill(out: dict[str, Any], part: dict[str, Any], slots: np.ndarray, n: int) -> None:
    """Writes a group's info columns (raw or in vector form) into the batch's (allocated on first use)."""
    for key, value in part.items():
        if isinstance(value, dict):
            _fill(out.setdefault(key, {}), value, slots, n)
            continue
        value = np.asarray(value)
        if key not in out:
            out[key] = np.full(n, None, object) if value.dtype == object else np.zeros(n, value.dtype)
        elif out[key].dtype != value.dtype:
            out[key] = out[key].astype(np.result_type(out[key].dtype, value.dtype))
        out[key][slots] = value


def vector_infos(infos: list[tuple[np.ndarray, dict[str, Any]]], shown: np.ndarray,
                 diverged: np.ndarray) -> dict[str, Any]:
    """The groups' step infos in one vector form (masks False where a group has no such key).

    Groups whose infos have one layout (the same ingredients, no divergence in some group only)
    are merged into the batch's raw columns first and put in vector form once.
    """
    out: dict[str, Any] = {}
    n = len(shown)
    if len({_keys(info) for _, info in infos}) == 1:
        for slots, info in infos:
            _fill(out, info, slots, n)
        return vector_info(out, shown, diverged)
    for slots, info in infos:
        _fill(out, vector_info(info, shown[slots], diverged[slots]), slots, n)
    return out
