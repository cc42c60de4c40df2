"""The ``--instances train|test|FILE`` option, shared by the commands that score across instances.

``lylatherm score``, ``train``, ``tasks``, ``evaluate`` and ``verdict`` take it the same way
(:func:`add_instances_option` on their parser, :func:`instances_of` on the parsed value); a
training run records its set in ``training.json`` (:func:`record_of`, :func:`recorded_set`).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

#: The option's help text.
HELP = ("the instances to run: train or test (the task's registered sets, lylatherm_env.tasks.instance_splits) "
        "or a CSV file (a header of field names, one instance a row); default: the task's own instance")


def add_instances_option(parser: argparse.ArgumentParser) -> None:
    """Adds ``--instances train|test|FILE`` to ``parser`` (default None: the task's own instance)."""
    parser.add_argument("--instances", default=None, metavar="train|test|FILE", help=HELP)


def instances_of(value: str | None) -> str | Path | None:
    """The parsed ``--instances`` as an ``instances=`` argument: None, ``"train"``, ``"test"`` or a path.

    Raises:
        FileNotFoundError: a value that is neither ``train`` nor ``test`` nor an existing file.
    """
    if value is None or value in ("train", "test"):
        return value
    path = Path(value)
    if not path.is_file():
        raise FileNotFoundError(f"--instances {value!r}: allowed train, test or a CSV file, and there is no file "
                                f"{path}")
    return path


def record_of(value: Any, task: str) -> dict[str, Any] | None:
    """A training run's ``instances`` setting as ``training.json`` records it (None: the task's own).

    The record holds the option as given (``spec``: ``train``, ``test`` or the file's path) and
    the set itself (its name, instances and ranges), so a resumed run rebuilds the same env
    even when the file has moved or the registered sets have changed since.

    Raises:
        UnknownNameError: a task without registered sets; FileNotFoundError: no such file.
    """
    from lylatherm_env.envs.instance_sets import resolve

    if value is None:
        return None
    if isinstance(value, dict) and "instances" in value:  # already a record (a resumed run's)
        return dict(value)
    chosen = resolve(instances_of(str(value)), task)
    return {"spec": str(value), **chosen.as_dict()}


def recorded_set(record: dict[str, Any] | None) -> Any:
    """The :class:`~lylatherm_env.envs.instance_sets.InstanceSet` of a :func:`record_of` record (or None)."""
    from lylatherm_env.envs.instance_sets import InstanceSet

    if record is None:
        return None
    ranges = record.get("ranges") or None
    if record.get("instances") is None:
        return InstanceSet.sampler(ranges or {}, name=record.get("name", "sampler"))
    return InstanceSet.of(record["instances"], ranges, name=record.get("name", "instances"))
