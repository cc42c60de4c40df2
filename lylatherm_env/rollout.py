"""Scripted rollouts: one whole run (:func:`simulate`) or many in parallel (:func:`simulate_many`).

Both run entirely in Rust with the GIL released; ``simulate_many`` spreads the runs over threads
and returns the same bits as calling ``simulate`` on each.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lylatherm_env import _core
from lylatherm_env._validation import as_float_array, as_real, as_seed
from lylatherm_env.presets import case_action, check_preset, law_tuple


@dataclass(frozen=True)
class Trajectories:
    """Recorded values at the start of every ``stride``-th step (rows are time)."""

    t: np.ndarray
    """Time ``t_k`` (s), shape (m,)."""
    x: np.ndarray
    """Plant state, (m, 5)."""
    x_d: np.ndarray
    """Desired state, (m, 5)."""
    e: np.ndarray
    """Tracking error ``x - x_d``, (m, 5)."""
    u: np.ndarray
    """Control input, (m, 5)."""
    T: np.ndarray
    """Temperature ``e^T mu``, (m,)."""
    theta_norm: np.ndarray
    """``|theta|``, (m,)."""
    f_error: np.ndarray
    """``|f(x) - Phi(x, theta)|``, (m,)."""
    stride: int = 1
    """Recording stride in inner steps."""


@dataclass(frozen=True)
class SimulationResult:
    """The SPEC metrics of one run, its weights and (optionally) its trajectories."""

    rms_e: float
    """``sqrt(mean_k |e_k|^2)``."""
    rms_f: float
    """``sqrt(mean_k |f(x_k) - Phi(x_k, theta_k)|^2)``."""
    final_e: float
    """``|e|`` at the last step."""
    final_f: float
    """``|f - Phi|`` at the last step."""
    off_rms: float
    """Off-trajectory RMS of ``|f - Phi|`` over the fixed points."""
    clamps: int
    """Post-step clamps onto ``|theta|^2 = theta_bar^2 + eps``."""
    projected_steps: int
    """Steps in which a projection acted."""
    max_theta_norm: float
    """``max |theta|`` over the run."""
    max_temperature: float
    """``max T`` over the run."""
    steps: int
    """Steps taken (fewer than the run's count when it diverged)."""
    divergence: dict[str, Any] | None
    """``{"step", "time", "reason"}`` when the run diverged, else None."""
    initial_weights: np.ndarray = field(repr=False)
    """Initial weights, canonical layout."""
    final_weights: np.ndarray = field(repr=False)
    """Weights after the last step, canonical layout."""
    config: dict[str, Any] = field(repr=False)
    """The resolved configuration."""
    trajectories: Trajectories | None = field(default=None, repr=False)
    """Recorded trajectories when ``record_stride`` was given."""

    @property
    def diverged(self) -> bool:
        """Whether the run diverged."""
        return self.divergence is not None


def _request(
    preset: str,
    case: str | None,
    k_t: float | None,
    law: dict[str, float] | None,
    seed: int,
    initial_weights: Any,
    increments: Any,
    off_trajectory_points: Any,
    record_stride: int | None,
    overrides: dict[str, Any],
) -> tuple[Any, ...]:
    check_preset(preset)
    overrides = dict(overrides)
    unknown = set(overrides) - set(_core.CONFIG_FIELDS)
    if unknown:
        raise _core.UnknownNameError(
            f"unknown configuration field {sorted(unknown)[0]!r}: "
            f"allowed {', '.join(_core.CONFIG_FIELDS)}"
        )
    if case is not None:
        case_k_t, case_law = case_action(case)
        overrides.setdefault("k_t", case_k_t)
        overrides.update({k: v for k, v in case_law.items() if k not in overrides})
    if k_t is not None:
        overrides["k_t"] = as_real("k_t", k_t, 0.0, 1e12)
    if law is not None:
        overrides.update(zip(("c0", "cx", "ctheta", "ce"), law_tuple(law)))
    config = _core.resolve_config(preset, overrides)
    steps, p = config["steps"], config["parameter_count"]
    weights = None if initial_weights is None else as_float_array("initial_weights", initial_weights, (p,))
    dw = None if increments is None else as_float_array("increments", increments, (steps, p))
    points = (
        None
        if off_trajectory_points is None
        else as_float_array("off_trajectory_points", off_trajectory_points, (None, 5))
    )
    if points is not None and points.shape[0] == 0:
        raise _core.ShapeError("off_trajectory_points is empty: expected at least one point")
    stride = None
    if record_stride is not None:
        integer = isinstance(record_stride, (int, np.integer)) and not isinstance(record_stride, bool)
        if not integer or record_stride < 1:
            raise _core.OutOfRangeError(
                f"record_stride = {record_stride!r} is out of range: allowed [1, inf)")
        stride = int(record_stride)
    return (preset, overrides, as_seed("seed", seed), weights, dw, points, stride)


def _result(raw: dict[str, Any], config: dict[str, Any]) -> SimulationResult:
    trajectories = raw.pop("trajectories", None)
    return SimulationResult(
        **raw,
        config=config,
        trajectories=None if trajectories is None else Trajectories(**trajectories),
    )


def simulate(
    preset: str = "paper",
    case: str | None = None,
    *,
    k_t: float | None = None,
    law: dict[str, float] | None = None,
    seed: int = 0,
    initial_weights: Any = None,
    increments: Any = None,
    off_trajectory_points: Any = None,
    record_stride: int | None = None,
    **overrides: Any,
) -> SimulationResult:
    """Runs one whole closed-loop run and returns its metrics.

    Args:
        preset: ``"paper"`` (SPEC section 1) or ``"published-code"`` (SPEC section 2).
        case: ``"S1"``..``"S4"``: the paper's ``kT`` and law (``None``: the preset's S2).
        k_t: overrides the case's temperature gain ``kT``.
        law: overrides the law coefficients ``{"c0", "cx", "ctheta", "ce"}`` (missing keys 0).
        seed: seeds the initial-weight and Wiener-increment streams.
        initial_weights: explicit initial weights, canonical layout, shape (p,).
        increments: explicit Wiener increments ``dW`` (already scaled by ``sqrt(dt)``),
            shape (steps, p); row k is used in step k.
        off_trajectory_points: points (m, 5) for ``off_rms`` instead of the fixed 90.
        record_stride: record trajectories every this many steps.
        **overrides: any configuration field (``dt``, ``t_f``, ``k_e``, ``activation``, ...;
            see ``lylatherm_env.CONFIG_FIELDS``).

    Returns:
        The run's :class:`SimulationResult`. Divergence is reported in ``divergence``.

    Raises:
        LyLAThermError: (a ``ValueError``) for any invalid input, naming the field.
    """
    request = _request(preset, case, k_t, law, seed, initial_weights, increments,
                       off_trajectory_points, record_stride, overrides)
    config = _core.resolve_config(request[0], request[1])
    return _result(_core.run(*request), config)


def simulate_many(
    runs: list[dict[str, Any]], threads: int | None = None, progress: bool | str = False
) -> list[SimulationResult]:
    """Runs many independent runs in parallel in Rust (GIL released).

    Args:
        runs: one dict of :func:`simulate` keyword arguments per run
            (``{"preset": "paper", "case": "S2", "seed": 3}``, ...).
        threads: worker threads (default: one per core).
        progress: show a progress bar, labelled with the string if one is given (the runs then
            go to Rust in chunks of ``threads``; the results are the same).

    Returns:
        The results in the order of ``runs``, bit-identical to calling :func:`simulate` on each.
    """
    if threads is None:
        threads = os.cpu_count() or 1
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise _core.OutOfRangeError(f"threads = {threads!r} is out of range: allowed [1, inf)")
    requests, configs = [], []
    allowed = {"preset", "case", "k_t", "law", "seed", "initial_weights", "increments",
               "off_trajectory_points", "record_stride"}
    for spec in runs:
        spec = dict(spec)
        options = {k: spec.pop(k) for k in list(spec) if k in allowed}
        request = _request(
            options.get("preset", "paper"), options.get("case"), options.get("k_t"),
            options.get("law"), options.get("seed", 0), options.get("initial_weights"),
            options.get("increments"), options.get("off_trajectory_points"),
            options.get("record_stride"), spec,
        )
        requests.append(request)
        configs.append(_core.resolve_config(request[0], request[1]))
    if not progress:
        raw = _core.run_many(requests, int(threads))
    else:
        from tqdm import tqdm

        raw = []
        label = progress if isinstance(progress, str) else "simulate_many"
        with tqdm(total=len(requests), desc=label, unit="run") as bar:
            for start in range(0, len(requests), int(threads)):
                chunk = requests[start:start + int(threads)]
                raw.extend(_core.run_many(chunk, int(threads)))
                bar.update(len(chunk))
    return [_result(r, c) for r, c in zip(raw, configs)]
