"""The ``--instances train|test|FILE`` option, shared by the commands that score across instances.

``lylatherm score`` takes it; ``lylatherm tasks``, ``evaluate`` and ``verdict`` can take it the same
way (:func:`add_instances_option` on their parser, :func:`instances_of` on the parsed value).
"""

from __future__ import annotations

import argparse
from pathlib import Path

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
