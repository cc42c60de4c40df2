"""The runs of the UUB-p study (``docs/model.md``, section 8.5).

The suprema of ``|e|``, of ``|z|``'s two bounds and of ``|f - Phi|`` after ``t0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env import _core
from lylatherm_env._validation import as_count, as_real
from lylatherm_env.limits import available_cores
from lylatherm_env.presets import case_action, law_tuple
from lylatherm_env.tasks import Task
from lylatherm_env.tasks.actions import constant_grid
from lylatherm_env.tasks.registry import TASKS, task_kwargs
from lylatherm_env.uub.bound import certified_levels, certified_lower_bound, clopper_pearson, sound_eps_bar
from lylatherm_env.uub.settings import CHUNK, CONFIDENCE, CONFIGURATIONS, LEVEL_GRID, POINTS, RUNS, SEED_OFFSET, T0

#: The shield's ``"clip"`` lowers a ``kT`` above the admissible maximum to this fraction of it.
SHIELD_FACTOR = 1.0 - 1e-9


@dataclass(frozen=True)
class Target:
    """What is measured: a registered task or a named configuration, resolved to the engine's terms."""

    name: str
    kind: str
    config: Any
    law: tuple[float, float, float, float]
    shield: str
    k_t_max: float
    notes: str = ""


def resolve(name: str, t_f: float) -> Target:
    """The :class:`Target` of a task ID or a configuration of :data:`CONFIGURATIONS`, with ``t_f``."""
    if name in TASKS:
        kwargs = task_kwargs(TASKS[name], {"t_f": t_f})
        task = Task(**{k: v for k, v in kwargs.items() if k != "render_mode"})
        return Target(name, "task", task.config, tuple(task.default_law), task.shield, task.k_t_max)
    if name not in CONFIGURATIONS:
        raise _core.UnknownNameError(
            f"unknown task or configuration {name!r}: allowed {', '.join([*TASKS, *CONFIGURATIONS])}"
        )
    spec = CONFIGURATIONS[name]
    law = law_tuple(case_action(spec["case"])[1])
    overrides = {**spec["overrides"], "t_f": t_f}
    config = _core.resolve_config(spec["preset"], overrides)
    notes = ""
    if spec.get("eps_bar") == "sound":
        eps_bar = sound_eps_bar(config, 0.0, law)  # Omega is largest at kT = 0: valid for every kT
        if math.isfinite(eps_bar):
            config = _core.resolve_config(spec["preset"], {**overrides, "eps_bar": eps_bar})
            notes = f"eps_bar = {eps_bar:.6g}, the a-priori bound of sup |f - Phi(x, theta*)| over Omega"
    k_t_max = _core.admissible_k_t_for(config, law)
    if not 0 < k_t_max < math.inf:
        raise _core.OutOfRangeError(f"configuration {name!r}: its admissible kT range [0, {k_t_max}] has no grid")
    return Target(name, "configuration", config, law, "clip", k_t_max, notes)


def levels_for(certificate: Any, config: Any) -> tuple[list[float], str]:
    """The levels of one ``(configuration, kT)``, fixed before its runs, and where they come from."""
    if certificate.level == "certified":
        return certified_levels(certificate, config), "certificate"
    return list(LEVEL_GRID), "grid"


def suprema(target: Target, k_t: float, runs: int, t0: float, threads: int, seed_offset: int) -> dict[str, np.ndarray]:
    """The suprema over ``[t0, t_f]`` of ``runs`` runs at ``k_t`` (inf for a run that diverged).

    Per chunk of :data:`CHUNK` seconds the engine reports the largest ``|e|``, ``|theta_hat|`` and
    ``|f - Phi|`` over every inner step. With ``|theta*| <= theta_bar``, ``|theta~|`` lies in
    ``[|theta_hat| - theta_bar, |theta_hat| + theta_bar]``, so per chunk
    ``sqrt(max|e|^2 + (max|theta_hat| + theta_bar)^2)`` bounds ``sup |z|`` above (``z_upper``) and
    ``max(max|e|, max|theta_hat| - theta_bar)`` below (``z_lower``), whatever ``theta*`` is.
    """
    config = target.config
    batch = _core.SimulationBatch(config, runs, threads)
    for i in range(runs):
        batch.reset(i, seed_offset + i)
    k_ts = np.full(runs, float(k_t))
    law = np.tile(np.asarray(target.law, dtype=np.float64), (runs, 1))
    alive = np.ones(runs, dtype=bool)
    t0_steps = round(t0 / config.dt)
    if t0_steps > 0:
        alive &= ~np.asarray(batch.advance(t0_steps, k_ts, law, alive, target.shield).diverged)
    names = ("e", "z_upper", "z_lower", "f", "theta")
    acting, level = np.full(runs, np.nan), np.full(runs, -1)
    sup = {name: np.zeros(runs) for name in names}
    rest, chunk = config.steps - t0_steps, max(1, round(CHUNK / config.dt))
    while rest > 0:
        steps = min(chunk, rest)
        report = batch.advance(steps, k_ts, law, alive, target.shield)
        rest -= steps
        counted = alive & ~np.asarray(report.diverged)
        e, theta = np.asarray(report.max_e_norm), np.asarray(report.max_theta_norm)
        chunk_values = {
            "e": e,
            "theta": theta,
            "f": np.asarray(report.max_f_norm),
            "z_upper": np.hypot(e, theta + config.theta_bar),
            "z_lower": np.maximum(e, theta - config.theta_bar),
        }
        for name in names:
            sup[name] = np.where(counted, np.maximum(sup[name], chunk_values[name]), sup[name])
        alive = counted
        acting, level = np.asarray(report.k_t), np.asarray(report.certificate_level)
    for name in names:
        sup[name] = np.where(alive, sup[name], np.inf)
    return {**sup, "k_t_acting": acting, "engine_level": level}


def probabilities(sup: np.ndarray, levels: list[float]) -> list[dict[str, float]]:
    """``P(sup <= l)`` per level with its Clopper-Pearson interval (a diverged run, inf, is never inside)."""
    cells = []
    for level in levels:
        inside = int(np.sum(sup <= level))
        low, high = clopper_pearson(inside, sup.size)
        cells.append(
            {"level": level, "p": inside / sup.size, "low": low, "high": high, "inside": inside, "runs": int(sup.size)}
        )
    return cells


def measure_target(
    target: Target,
    runs: int,
    points: int,
    t0: float,
    threads: int,
    seed_offset: int = SEED_OFFSET,
    bar: tqdm | None = None,
) -> dict[str, Any]:
    """The study of one target: ``runs`` runs at each ``kT`` of its grid, levels fixed beforehand."""
    config = target.config
    grid = constant_grid(target.k_t_max, points)
    # The certificate of the action that acts: the shield lowers kT_max to (1 - 1e-9) times it.
    certificates = [_core.certify(config, min(k_t, SHIELD_FACTOR * target.k_t_max), target.law, None) for k_t in grid]
    planned = [levels_for(c, config) for c in certificates]  # before any run
    rows = []
    for k_t, certificate, (levels, source) in zip(grid, certificates, planned, strict=True):
        measured = suprema(target, k_t, runs, t0, threads, seed_offset)
        acting, engine_level = measured.pop("k_t_acting"), measured.pop("engine_level")
        sup = measured
        time_constant = certificate.alpha2 / config.certificate_rate
        finite = sup["e"][np.isfinite(sup["e"])]
        rows.append(
            {
                "k_t": float(k_t),
                "k_t_acting": float(np.nanmax(acting)) if np.isfinite(acting).any() else math.nan,
                "engine_level": int(engine_level.max()),
                "certificate_level": certificate.level,
                "blocking_term": certificate.blocking_term,
                "time_constant": time_constant,
                "horizon_time_constants": (config.t_f - t0) / time_constant,
                "diverged": int(np.sum(np.isinf(sup["e"]))),
                "sup_e_median": float(np.median(sup["e"])),
                "sup_e_max_finite": float(finite.max()) if finite.size else math.nan,
                "levels": levels,
                "levels_from": source,
                "error": probabilities(sup["e"], levels),
                "z_upper": probabilities(sup["z_upper"], levels),
                "z_lower": probabilities(sup["z_lower"], levels),
                "approximation": probabilities(sup["f"], list(LEVEL_GRID)),
                "certified": [{"level": lv, **certified_lower_bound(certificate, config, lv, t0)} for lv in levels],
                "ultimate_error_bound": certificate.ultimate_error_bound,
                "covered": certificate.covered,
                "not_covered": sorted(certificate.not_covered),
                **{f"sup_{name}": values.tolist() for name, values in sup.items()},
            }
        )
        if bar is not None:
            bar.update(1)
    return {
        "task": target.name,
        "kind": target.kind,
        "notes": target.notes,
        "runs": runs,
        "t0": t0,
        "t_f": config.t_f,
        "k_t_max": target.k_t_max,
        "eps_bar": config.eps_bar,
        "theta_bar": config.theta_bar,
        "rows": rows,
    }


def study(
    task_ids: list[str],
    runs: int = RUNS,
    points: int = POINTS,
    t0: float = T0,
    t_f: float | None = None,
    threads: int | None = None,
    progress: bool = True,
    configurations: list[str] | tuple[str, ...] = (),
    seed_offset: int = SEED_OFFSET,
) -> dict[str, Any]:
    """The UUB-p study of every task in ``task_ids`` and configuration in ``configurations``.

    Args:
        task_ids: Registered tasks.
        runs: Runs per ``kT``.
        points: ``kT`` values: 0 and ``points - 1`` up to ``k_t_max``.
        t0: Where the supremum starts (s), the theorem's ``t``.
        t_f: Where it ends (s); None: :data:`~lylatherm_env.uub.settings.T_F_TASKS` for the tasks
            and :data:`~lylatherm_env.uub.settings.T_F_CONFIGURATIONS` for the configurations.
        threads: Engine threads (None: one per core).
        progress: Show a progress bar.
        configurations: Names of :data:`~lylatherm_env.uub.settings.CONFIGURATIONS`.
        seed_offset: The first run's seed.

    Returns:
        The study as a JSON-ready dict.
    """
    from lylatherm_env.uub.settings import T_F_CONFIGURATIONS, T_F_TASKS

    runs = as_count("runs", runs, low=2)
    points = as_count("points", points, low=2)
    horizons = [T_F_TASKS] * len(task_ids) + [T_F_CONFIGURATIONS] * len(configurations)
    if t_f is not None:
        horizons = [as_real("t_f", t_f, 1e-6, 1e7)] * len(horizons)
    t0 = as_real("t0", t0, 0.0, min(horizons, default=math.inf))
    threads = available_cores() if threads is None else as_count("threads", threads, low=1)
    seed_offset = as_count("seed_offset", seed_offset)
    for name in task_ids:
        if name not in TASKS:
            raise _core.UnknownNameError(f"unknown task {name!r}: allowed {', '.join(TASKS)}")
    for name in configurations:
        if name not in CONFIGURATIONS:
            raise _core.UnknownNameError(f"unknown configuration {name!r}: allowed {', '.join(CONFIGURATIONS)}")
    targets = [resolve(name, horizon) for name, horizon in zip([*task_ids, *configurations], horizons, strict=True)]
    with tqdm(total=len(targets) * points, desc="uub", unit="point", disable=not progress) as bar:
        measured = [measure_target(target, runs, points, t0, threads, seed_offset, bar) for target in targets]
    return {
        "runs": runs,
        "points": points,
        "t0": t0,
        "t_f": t_f,
        "seed_offset": seed_offset,
        "confidence": CONFIDENCE,
        "level_grid": list(LEVEL_GRID),
        "tasks": measured,
    }
