"""Scripted rollouts: one whole run (:func:`simulate`) or many in parallel (:func:`simulate_many`).

Both run entirely in Rust with the GIL released; ``simulate_many`` spreads the runs over threads
and returns the same bits as calling ``simulate`` on each.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from lylatherm_env import _core
from lylatherm_env._validation import as_count, as_float_array, as_real, as_seed
from lylatherm_env.limits import available_cores, memory_limit
from lylatherm_env.presets import case_action, check_preset, law_tuple
from lylatherm_env.published import PUBLISHED_PARAMETERS, published_initial_weights

#: The result of one run: ``rms_e``, ``rms_f``, ``final_e``, ``final_f``, ``off_rms``, ``clamps``,
#: ``projected_steps``, ``max_theta_norm``, ``max_temperature``, ``steps``, ``diverged``,
#: ``divergence``, ``initial_weights``, ``final_weights``, ``config`` and ``trajectories``
#: (a typed record of the engine; see ``_core.pyi``).
SimulationResult = _core.RunResult

#: Recorded trajectories: ``t``, ``x``, ``x_d``, ``e``, ``u``, ``T``, ``theta_norm``, ``f_error``
#: and ``stride``.
Trajectories = _core.Trajectories

#: The :func:`simulate` arguments that are not configuration fields.
RUN_ARGUMENTS = ("preset", "case", "k_t", "law", "seed", "initial_weights", "increments",
                 "off_trajectory_points", "record_stride")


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
) -> _core.RunRequest:
    """The checked request of one run (every error raised here, before any run starts)."""
    check_preset(preset)
    overrides = dict(overrides)
    if case is not None:
        case_k_t, case_law = case_action(case)
        overrides.setdefault("k_t", case_k_t)
        overrides.update({k: v for k, v in case_law.items() if k not in overrides})
    if k_t is not None:
        overrides["k_t"] = as_real("k_t", k_t, 0.0, 1e12)
    if law is not None:
        overrides.update(zip(("c0", "cx", "ctheta", "ce"), law_tuple(law)))
    config = _core.resolve_config(preset, overrides)
    steps, p, n = config.steps, config.parameter_count, config.dimension
    if initial_weights is None and preset == "published-code" and (p, n) == (PUBLISHED_PARAMETERS, 5):
        initial_weights = published_initial_weights()  # the preset's own weights (Table 1's runs)
    weights = None if initial_weights is None else as_float_array("initial_weights", initial_weights, (p,))
    dw = None if increments is None else as_float_array("increments", increments, (steps, p))
    points = (
        None
        if off_trajectory_points is None
        else as_float_array("off_trajectory_points", off_trajectory_points, (None, n))
    )
    if points is not None and points.shape[0] == 0:
        raise _core.ShapeError("off_trajectory_points is empty: expected at least one point")
    stride = None
    if record_stride is not None:
        stride = as_count("record_stride", record_stride, low=1)
    return _core.RunRequest(config, as_seed("seed", seed), weights, dw, points, stride, memory_limit())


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
        preset: ``"paper"`` or ``"published-code"`` (``docs/model.md``, sections 1 and 2).
        case: ``"S1"``..``"S4"``: the paper's ``kT`` and law (``None``: the preset's S2).
        k_t: overrides the case's temperature gain ``kT``.
        law: overrides the law coefficients ``{"c0", "cx", "ctheta", "ce"}`` (missing keys 0).
        seed: seeds the initial-weight and Wiener-increment streams.
        initial_weights: explicit initial weights, canonical layout, shape (p,). Default: a
            Kaiming-normal draw from ``seed``; under ``"published-code"`` (with its network)
            the published initial weights, so ``simulate("published-code", "S1")`` is
            Table 1's S1 row.
        increments: explicit Wiener increments ``dW`` (already scaled by ``sqrt(dt)``),
            shape (steps, p); row k is used in step k.
        off_trajectory_points: points (m, n) for ``off_rms`` instead of the fixed 90.
        record_stride: record trajectories every this many steps.
        **overrides: any configuration field (``plant``, ``dt``, ``t_f``, ``k_e``,
            ``activation``, ``lorenz_rho``, ...; see ``lylatherm_env.CONFIG_FIELDS``).

    Returns:
        The run's :class:`SimulationResult`. Divergence is reported in ``divergence``.

    Raises:
        LyLAThermError: (a ``ValueError``) for any invalid input, naming the field, or a request
            above the memory limit (``lylatherm_env.set_memory_limit``).
        KeyboardInterrupt: Ctrl-C stops the run within milliseconds.
    """
    request = _request(preset, case, k_t, law, seed, initial_weights, increments,
                       off_trajectory_points, record_stride, overrides)
    return _core.run(request)


def simulate_many(
    runs: list[dict[str, Any]], threads: int | None = None, progress: bool | str = False
) -> list[SimulationResult]:
    """Runs many independent runs in parallel in Rust (GIL released).

    Args:
        runs: one dict of :func:`simulate` keyword arguments per run
            (``{"preset": "paper", "case": "S2", "seed": 3}``, ...).
        threads: worker threads (default: one per core; never more than the runs or the cores).
        progress: show a progress bar, labelled with the string if one is given (the runs then
            go to Rust in chunks of ``threads``; the results are the same).

    Returns:
        The results in the order of ``runs``, bit-identical to calling :func:`simulate` on each.
    """
    threads = available_cores() if threads is None else as_count("threads", threads, low=1)
    if isinstance(runs, (str, bytes, dict)) or not hasattr(runs, "__iter__"):
        raise _core.WrongTypeError(f"runs must be a list of dicts of simulate's arguments, got {type(runs).__name__}")
    runs = list(runs)
    for i, spec in enumerate(runs):
        if not isinstance(spec, Mapping):
            raise _core.WrongTypeError(f"runs[{i}] must be a dict of simulate's arguments, got {spec!r}")
    # More threads than runs or cores only cost start-up (2000 threads: seconds for nothing).
    threads = max(1, min(threads, len(runs), available_cores()))
    requests = []
    for spec in runs:
        spec = dict(spec)
        options = {k: spec.pop(k) for k in list(spec) if k in RUN_ARGUMENTS}
        requests.append(_request(
            options.get("preset", "paper"), options.get("case"), options.get("k_t"),
            options.get("law"), options.get("seed", 0), options.get("initial_weights"),
            options.get("increments"), options.get("off_trajectory_points"),
            options.get("record_stride"), spec,
        ))
    if not progress:
        return _core.run_many(requests, int(threads))
    from tqdm import tqdm

    results: list[SimulationResult] = []
    label = progress if isinstance(progress, str) else "simulate_many"
    with tqdm(total=len(requests), desc=label, unit="run") as bar:
        for start in range(0, len(requests), int(threads)):
            chunk = requests[start:start + int(threads)]
            results.extend(_core.run_many(chunk, int(threads)))
            bar.update(len(chunk))
    return results
