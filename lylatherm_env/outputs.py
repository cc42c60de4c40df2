"""Output that survives failure.

A report is written in a temporary directory and its files are renamed into the destination at
the end, so a failed or interrupted run leaves the previous report intact and a user's own files
in the folder are never removed; the destination is checked before any work starts; JSON is
strict.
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
    """Refuses a destination that cannot become an output directory.

    Refuses, with one line, a destination that cannot become an output directory: an existing
    file, a path through a file, or a place where nothing can be created (tried, not guessed
    from permission bits, which say nothing for root or a read-only file system).

    Args:
        out: The destination.

    Raises:
        OutputError: A destination that cannot be written, with why.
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


#: The list of files an output wrote, kept in its folder: the next output into the same folder
#: removes those of them it does not write again, and nothing else.
MANIFEST = ".lylatherm-output.json"


def _written_before(out: Path) -> set[str]:
    """The files the previous output into ``out`` wrote (none when there is no readable list)."""
    try:
        listed = json.loads((out / MANIFEST).read_text())
    except (OSError, ValueError):
        return set()
    if not isinstance(listed, list):
        return set()
    return {name for name in listed if isinstance(name, str) and ".." not in Path(name).parts}


@contextlib.contextmanager
def atomic_directory(out: Path) -> Iterator[Path]:
    """A temporary directory renamed into place on success.

    A temporary directory to write an output into; on success each of its files is renamed
    into ``out`` (each replace atomic), and the files an earlier output wrote there and this one
    did not are removed. Nothing else in ``out`` is touched: a user's own files stay. On failure
    the temporary directory is removed and ``out`` keeps what it held. ``out`` and its
    subfolders are created with the user's umask.

    Args:
        out: The output directory.

    Yields:
        The temporary directory to write into.
    """
    check_destination(out)
    out.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out))
    try:
        yield work
        written = sorted(str(p.relative_to(work)) for p in work.rglob("*") if p.is_file() or p.is_symlink())
        for name in written:
            (out / name).parent.mkdir(parents=True, exist_ok=True)
            os.replace(work / name, out / name)
        for name in sorted(_written_before(out) - set(written)):
            stale = out / name
            if stale.is_file() and not stale.is_symlink():
                stale.unlink()
        manifest = work / MANIFEST
        manifest.write_text(json.dumps(written, indent=0))
        os.replace(manifest, out / MANIFEST)
    finally:
        shutil.rmtree(work, ignore_errors=True)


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


def atomic_write(path: Path, write: Any) -> None:
    """Writes a file under a temporary name and renames it into place.

    Calls ``write(temporary_path)`` and renames the result onto ``path``: a kill, a full disk or
    Ctrl-C leaves ``path`` as it was and no litter (the temporary name ends in ``.partial``, a
    suffix SB3's ``save`` keeps).
    """
    temporary = path.with_name(f".{path.name}.partial")
    try:
        write(temporary)
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def write_json_atomically(path: Path, value: Any) -> None:
    """:func:`write_json`, renamed into place (:func:`atomic_write`)."""
    atomic_write(path, lambda temporary: write_json(temporary, value))


def _plain(value: Any) -> Any:
    """NumPy scalars and arrays as plain Python."""
    if hasattr(value, "tolist"):
        return strict(value.tolist())
    return float(value)
