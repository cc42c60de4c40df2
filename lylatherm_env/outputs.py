"""Output that survives failure: a report directory is written in a temporary directory beside
its destination and renamed into place at the end, so a failed or interrupted run leaves the
previous report intact; the destination is checked before any work starts; JSON is strict.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from lylatherm_env._core import LyLAThermError


class OutputError(LyLAThermError):
    """A destination that cannot hold the output: an existing file, or a place not writable."""


def check_destination(out: Path) -> None:
    """Refuses, with one line, a destination that cannot become an output directory: an existing
    file, a path through a file, or a place where nothing can be created (tried, not guessed
    from permission bits, which say nothing for root or a read-only file system).
    """
    if out.exists() and not out.is_dir():
        raise OutputError(f"output {out} is an existing file: give a directory")
    existing = out.absolute().parent
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"output {out}: {existing} is a file, not a directory")
    for place in (existing, out) if out.exists() else (existing,):
        try:
            tempfile.TemporaryDirectory(dir=place, prefix=".lylatherm-probe.").cleanup()
        except OSError as error:
            raise OutputError(f"output {out}: cannot write in {place} ({error.strerror})") from None


@contextlib.contextmanager
def atomic_directory(out: Path) -> Iterator[Path]:
    """A temporary directory beside ``out`` to write into; on success it replaces ``out``
    (whose old contents are removed only then), on failure it is removed and ``out`` stays.
    """
    check_destination(out)
    out.absolute().parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.absolute().parent))
    try:
        yield work
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    previous = None
    if out.exists():
        previous = out.absolute().parent / f".{out.name}.{os.getpid()}.previous"
        shutil.rmtree(previous, ignore_errors=True)
        out.rename(previous)
    work.rename(out)
    if previous is not None:
        shutil.rmtree(previous, ignore_errors=True)


def strict(value: Any) -> Any:
    """``value`` with every NaN or infinity replaced by None (strict JSON)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    return value


def write_json(path: Path, value: Any) -> None:
    """Writes ``value`` as strict JSON (NaN and infinities as null)."""
    path.write_text(json.dumps(strict(value), indent=1, default=_plain, allow_nan=False))


def _plain(value: Any) -> Any:
    """NumPy scalars and arrays as plain Python."""
    if hasattr(value, "tolist"):
        return strict(value.tolist())
    return float(value)
