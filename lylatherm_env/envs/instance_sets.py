"""Instance sets: the plants, scenarios and laws a task's episodes run on (issue 48).

An instance is a dict of fields over the env's own arguments, as a slot's configuration is
(:mod:`lylatherm_env.envs.instances`: configuration fields, ``law``, ``case``, ``k_t_max``). An
:class:`InstanceSet` is one of:

- a list of field dicts (:meth:`InstanceSet.of`);
- a CSV file, one instance a row, one field a column (:meth:`InstanceSet.from_csv`);
- a sampler over field ranges, each field uniform in its range, drawn at every reset from the
  env's own instance stream (:meth:`InstanceSet.sampler`).

Each varied numeric field has an allowed range (``ranges``: given, or the smallest and largest
value of a listed set); a value outside it is refused, and ``obs_context`` normalises the field
by it to ``[0, 1]``. The registered train and test sets of the family
(:mod:`lylatherm_env.tasks.instance_splits`) are ``instances="train"`` and ``"test"``.

A bad instance raises, when the env is made, an error that names the instance's index and the
field: an unknown field, a value out of range, a field another plant owns, a CSV row with a
missing column.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lylatherm_env import _core
from lylatherm_env.tasks.instance_splits import SPLITS


class InstanceSet:
    """A finite list of instances, or a sampler over field ranges.

    Args:
        instances: The field dicts (None: a sampler over ``ranges``).
        ranges: ``{field: (low, high)}``, each varied numeric field's allowed range (a listed
            set's default: its smallest and largest value of each numeric field).
        name: What the set is called in messages and reports.
    """

    def __init__(self, instances: Sequence[Mapping[str, Any]] | None, ranges: Mapping[str, Any] | None = None,
                 name: str = "instances") -> None:
        self.name = name
        if instances is not None:
            if isinstance(instances, (str, bytes, Mapping)) or not isinstance(instances, Sequence):
                raise _core.WrongTypeError(f"{name}: instances must be a list of field dicts, got {instances!r}")
            if not instances:
                raise _core.OutOfRangeError(f"{name}: the instance set is empty: allowed at least one instance")
            for j, fields in enumerate(instances):
                if not isinstance(fields, Mapping):
                    raise _core.WrongTypeError(f"instance {j}: an instance must be a dict of fields, got {fields!r}")
        #: The instances (None for a sampler).
        self.instances: list[dict[str, Any]] | None = None if instances is None else [dict(f) for f in instances]
        #: Each varied numeric field's allowed range.
        self.ranges: dict[str, tuple[float, float]] = self._ranges(ranges)
        if self.instances is None and not self.ranges:
            raise _core.OutOfRangeError(f"{name}: a sampler needs at least one field range")
        self._check_values()

    @classmethod
    def of(cls, instances: Sequence[Mapping[str, Any]], ranges: Mapping[str, Any] | None = None,
           name: str = "instances") -> InstanceSet:
        """A listed set of field dicts."""
        return cls(instances, ranges, name)

    @classmethod
    def sampler(cls, ranges: Mapping[str, Any], name: str = "sampler") -> InstanceSet:
        """A sampler: each field of ``ranges`` uniform in ``[low, high]`` at every reset."""
        return cls(None, ranges, name)

    @classmethod
    def from_csv(cls, path: str | Path, ranges: Mapping[str, Any] | None = None) -> InstanceSet:
        """The instances of a CSV file: a header of field names, one instance a row.

        A cell is read as an integer, a real number, ``true``/``false`` or else a string. A row
        with fewer cells than the header (a missing column) or an empty cell raises, naming the
        instance (its row's index, from 0) and the field; a field of ``ranges`` that is no column
        raises too.
        """
        path = Path(path)
        with path.open(newline="") as handle:
            reader = csv.reader(handle)
            header = [h.strip() for h in next(reader, [])]
            rows = [row for row in reader if any(cell.strip() for cell in row)]
        if not header or not any(header):
            raise _core.OutOfRangeError(f"{path}: no header row of field names")
        for name in ranges or {}:
            if name not in header:
                raise _core.OutOfRangeError(f"instance 0: {path} has no column {name!r} (a field of ranges): "
                                            f"its columns are {', '.join(header)}")
        instances = []
        for j, row in enumerate(rows):
            if len(row) > len(header):
                raise _core.ShapeError(f"instance {j}: {path} row {j + 2} has {len(row)} cells, the header "
                                       f"{len(header)}")
            fields = {}
            for k, name in enumerate(header):
                if k >= len(row) or not row[k].strip():
                    raise _core.OutOfRangeError(f"instance {j}: {path} row {j + 2} has no value in column {name!r}: "
                                                f"every instance needs every column ({', '.join(header)})")
                fields[name] = _cell(row[k].strip())
            instances.append(fields)
        return cls(instances, ranges, name=str(path))

    @property
    def finite(self) -> bool:
        """Whether the set is a list (a sampler is not)."""
        return self.instances is not None

    def __len__(self) -> int:
        if self.instances is None:
            raise TypeError(f"{self.name}: a sampler has no length")
        return len(self.instances)

    def __getitem__(self, index: int) -> dict[str, Any]:
        if self.instances is None:
            raise TypeError(f"{self.name}: a sampler has no instance by index: draw one")
        return dict(self.instances[index])

    def draw(self, rng: np.random.Generator) -> dict[str, Any]:
        """A sampled instance: each field uniform in its range, in the order of ``ranges``."""
        return {name: float(rng.uniform(low, high)) for name, (low, high) in self.ranges.items()}

    def corners(self) -> list[dict[str, Any]]:
        """What a sampler can draw at its ends: every field at its low end, then at its high end."""
        return [{name: r[0] for name, r in self.ranges.items()}, {name: r[1] for name, r in self.ranges.items()}]

    def checked_instances(self) -> list[dict[str, Any]]:
        """The instances to build and check when the env is made (a sampler's: its corners)."""
        return self.corners() if self.instances is None else [dict(f) for f in self.instances]

    def normalised(self, fields: Mapping[str, Any], names: Sequence[str]) -> np.ndarray:
        """``names``' values in ``fields`` mapped from their ranges onto ``[0, 1]`` (0 for a range of one point)."""
        out = []
        for name in names:
            low, high = self.ranges[name]
            out.append(0.0 if high == low else (float(fields[name]) - low) / (high - low))
        return np.array(out, dtype=np.float32)

    def as_dict(self) -> dict[str, Any]:
        """The set as JSON-ready data (its name, instances or sampler ranges)."""
        return {"name": self.name, "instances": self.instances,
                "ranges": {k: list(v) for k, v in self.ranges.items()}}

    # -- checks ----------------------------------------------------------------------------

    def _ranges(self, ranges: Mapping[str, Any] | None) -> dict[str, tuple[float, float]]:
        out: dict[str, tuple[float, float]] = {}
        for name, value in (ranges or {}).items():
            try:
                low, high = (float(v) for v in value)
            except (TypeError, ValueError):
                raise _core.WrongTypeError(f"{self.name}: the range of field {name!r} must be (low, high), "
                                           f"got {value!r}") from None
            if not (math.isfinite(low) and math.isfinite(high) and low <= high):
                raise _core.OutOfRangeError(f"{self.name}: the range of field {name!r} is ({low:g}, {high:g}): "
                                            "allowed finite ends with low <= high")
            out[name] = (low, high)
        if self.instances is not None and ranges is None:
            numeric = [k for k in dict.fromkeys(k for f in self.instances for k in f)
                       if all(_is_number(f.get(k)) for f in self.instances)]
            for name in numeric:
                values = [float(f[name]) for f in self.instances]
                out[name] = (min(values), max(values))
        return out

    def _check_values(self) -> None:
        for j, fields in enumerate(self.instances or []):
            for name, (low, high) in self.ranges.items():
                if name not in fields:
                    raise _core.OutOfRangeError(f"instance {j}: no value of field {name!r}, which the set's "
                                                f"ranges name: allowed [{low:g}, {high:g}]")
                value = fields[name]
                if not _is_number(value):
                    raise _core.WrongTypeError(f"instance {j}: field {name!r} = {value!r} is not a number: "
                                               f"allowed [{low:g}, {high:g}]")
                if not low <= float(value) <= high:
                    raise _core.OutOfRangeError(f"instance {j}: field {name!r} = {value!r} is out of range: "
                                                f"allowed [{low:g}, {high:g}] ({self.name})")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def _cell(text: str) -> Any:
    """A CSV cell as an integer, a real number, a bool or the string itself."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def registered(task_id: str, split: str) -> InstanceSet:
    """The registered ``"train"`` or ``"test"`` instances of a task.

    Raises:
        UnknownNameError: a task without registered instances, or another split's name.
    """
    if split not in ("train", "test"):
        raise _core.UnknownNameError(f"unknown instance split {split!r}: allowed 'train', 'test'")
    if task_id not in SPLITS:
        raise _core.UnknownNameError(f"{task_id} has no registered instances: allowed instances='train' or "
                                     f"'test' for {', '.join(SPLITS)}, or give a list, a CSV file or a sampler")
    spec = SPLITS[task_id]
    return InstanceSet(spec.instances(split), spec.ranges, name=f"{task_id} {split}")


def resolve(value: Any, task_id: str) -> InstanceSet:
    """An ``instances=`` argument as an :class:`InstanceSet`.

    ``value``: an :class:`InstanceSet`; ``"train"`` or ``"test"`` (the task's registered set);
    a path of a CSV file (a string ending in ``.csv``, or a ``Path``); or a list of field dicts.
    """
    if isinstance(value, InstanceSet):
        return value
    if isinstance(value, Path) or (isinstance(value, str) and value.lower().endswith(".csv")):
        return InstanceSet.from_csv(value)
    if isinstance(value, str):
        return registered(task_id, value)
    return InstanceSet.of(value)
