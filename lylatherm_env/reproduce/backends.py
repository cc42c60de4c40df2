"""Where the runs of a reproduction execute.

Both backends take the same list of :func:`~lylatherm_env.simulate` keyword dicts and return
the results in the same order; each run is fixed by its own seed, so the backends give identical
numbers. ``local`` uses this machine's threads (``simulate_many``, GIL released); ``ray`` sends
chunks of runs as Ray tasks (``ray.init()`` starts a local instance, ``address=...`` joins a
cluster).
"""

from __future__ import annotations

import os
from typing import Any

from tqdm import tqdm

from lylatherm_env import _core
from lylatherm_env.rollout import SimulationResult, simulate_many
from lylatherm_env.settings import BACKENDS, DEFAULT_BACKEND


def run_local(runs: list[dict[str, Any]], threads: int | None = None, desc: str = "runs",
              progress: bool = True) -> list[SimulationResult]:
    """Runs ``runs`` on this machine (``simulate_many``, with its progress bar)."""
    return simulate_many(runs, threads=threads or os.cpu_count() or 1,
                         progress=desc if progress else False)


def _simulate_chunk(runs: list[dict[str, Any]]) -> list[SimulationResult]:
    return simulate_many(runs, threads=1)


def run_ray(runs: list[dict[str, Any]], address: str | None = None, desc: str = "runs",
            progress: bool = True, chunk: int = 1) -> list[SimulationResult]:
    """Runs ``runs`` as Ray tasks of ``chunk`` runs each; results in the order of ``runs``."""
    try:
        import ray
    except ImportError as error:
        raise ImportError(
            "the ray backend needs Ray: pip install 'lylatherm_env[ray]'"
        ) from error
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False,
                 configure_logging=False)
    task = ray.remote(_simulate_chunk)
    pending = {}
    for start in range(0, len(runs), chunk):
        pending[task.remote(runs[start:start + chunk])] = start
    by_start: dict[int, list[SimulationResult]] = {}
    with tqdm(total=len(runs), desc=desc + " (ray)", unit="run", disable=not progress) as bar:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                start = pending.pop(ref)
                by_start[start] = ray.get(ref)
                bar.update(len(by_start[start]))
    return [r for start in sorted(by_start) for r in by_start[start]]


def run_all(runs: list[dict[str, Any]], backend: str = DEFAULT_BACKEND, desc: str = "runs",
            progress: bool = True, address: str | None = None) -> list[SimulationResult]:
    """Runs ``runs`` on ``backend`` (``"local"`` or ``"ray"``)."""
    if backend == "local":
        return run_local(runs, desc=desc, progress=progress)
    if backend == "ray":
        return run_ray(runs, address=address, desc=desc, progress=progress)
    raise _core.UnknownNameError(f"unknown backend {backend!r}: allowed {', '.join(BACKENDS)}")
