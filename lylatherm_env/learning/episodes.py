"""Episodes of a controller on held-out or tuning seeds, all stepped together in the native batch.

Every controller runs the same seeds, so its metrics pair with any other controller's by seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm import tqdm

from lylatherm_env import _core
from lylatherm_env.envs.vector import LyLAThermVectorEnv
from lylatherm_env.learning.controllers import Controller

#: Per-episode metrics: the RMS of the true tracking error over the episode and over its steady
#: state (the intervals that start at or after :data:`SETTLING_TIME`), the RMS of the
#: approximation error, the off-trajectory RMS at its end, the return, the mean applied kT, the
#: largest weight norm, whether the approximation blew up, the episode's cost (the sum of
#: ``info["cost"]``, docs/constrained.md) and its certificate violations (the intervals whose
#: applied action lay outside the admissible set of the necessary condition: what the shield prevents).
METRICS = ("rms_e", "steady_rms_e", "rms_f", "off_rms", "return", "mean_k_t", "max_theta_norm",
           "approximation_blown_up", "cost", "violations")

#: Where the steady state starts (s). The episode RMS of ``|e|`` is dominated by the first
#: tenth of a second, the transient from ``x(0)``; the reward, a sum of interval RMS values,
#: weighs every interval alike and so follows the steady state.
SETTLING_TIME = 1.0


@dataclass
class Episodes:
    """Per-seed metrics of one controller, and its per-interval traces (one row per seed)."""

    name: str
    seeds: list[int]
    metrics: dict[str, list[float]] = field(default_factory=dict)
    diverged: list[bool] = field(default_factory=list)
    trace_t: list[float] = field(default_factory=list)
    trace_e: list[list[float]] = field(default_factory=list)
    trace_k_t: list[list[float]] = field(default_factory=list)

    def mean(self, metric: str) -> float:
        """The mean of a metric over the seeds.

        The mean of a metric over the seeds (NaN entries count as minus infinity for the
        return, so a controller that diverges never wins a sweep).
        """
        values = np.asarray(self.metrics[metric], float)
        if metric == "return":
            values = np.nan_to_num(values, nan=-np.inf)
        return float(np.mean(values))


def run_episodes(controller: Controller, env_kwargs: dict[str, Any], seeds: list[int],
                 bar: tqdm | None = None) -> Episodes:
    """One episode per seed of a controller.

    One episode per seed of ``controller`` in its environment (``env_kwargs`` with the
    controller's own overrides), stepped together.

    Args:
        controller: What chooses the actions.
        env_kwargs: The environment's arguments.
        seeds: One episode per seed.
        bar: A progress bar to advance by env steps.

    Returns:
        The episodes' metrics and traces.
    """
    kwargs = {**env_kwargs, **controller.env_overrides}
    envs = LyLAThermVectorEnv(len(seeds), **kwargs)
    points = _core.off_trajectory_points(envs.task.config)
    obs, _ = envs.reset(seed=list(seeds), options=controller.reset_options or None)
    n = len(seeds)
    # On instances whose top of the kT range is not the task's, a kT-valued controller's actions
    # are re-encoded for each slot's range, so they mean the same kT there (Controller.acts_in_k_t).
    tops = np.array([envs.task_of(i).k_t_max for i in range(n)])
    rescale = controller.acts_in_k_t and bool(np.any(tops != envs.task.k_t_max))
    done = np.zeros(n, dtype=bool)
    returns, k_t_sum, intervals = np.zeros(n), np.zeros(n), np.zeros(n)
    costs, violations = np.zeros(n), np.zeros(n)
    result = Episodes(controller.name, list(seeds), {m: [math.nan] * n for m in METRICS}, [False] * n)
    traces_e: list[np.ndarray] = []
    traces_k_t: list[np.ndarray] = []
    interval = envs.task.control_interval
    steady_sq, steady_n = np.zeros(n), np.zeros(n)
    while not done.all():
        actions = controller(obs, envs.task)
        if rescale:
            actions = envs.task.action.rescaled(np.asarray(actions), tops)
        obs, rewards, terminated, truncated, info = envs.step(actions)
        live = ~done
        settled = live & (np.asarray(info["time"]) - interval >= SETTLING_TIME - 1e-9)
        steady_sq += np.where(settled, np.square(info["rms_e"]), 0.0)
        steady_n += settled
        returns += np.where(live, rewards, 0.0)
        costs += np.where(live, info["cost"], 0.0)
        # The action's own admissibility (the necessary condition's margins, what the shield keeps):
        # the coverage of the scenario's ingredients is the configuration's, not the action's.
        acted_inside = (np.asarray(info["gain_margin"]) > 0) & (np.asarray(info["step_margin"]) > 0)
        violations += live & ~acted_inside
        k_t_sum += np.where(live, info["k_t"], 0.0)
        intervals += live
        result.trace_t.append(float(np.max(np.where(live, info["time"], 0.0))))
        traces_e.append(np.where(live, info["rms_e"], np.nan))
        traces_k_t.append(np.where(live, info["k_t"], np.nan))
        for i in np.flatnonzero((terminated | truncated) & live).tolist():
            run = envs.sub_envs[i].run
            assert run is not None
            totals = run.totals()
            result.metrics["rms_e"][i] = totals.rms_e
            result.metrics["steady_rms_e"][i] = math.sqrt(steady_sq[i] / steady_n[i]) if steady_n[i] else math.nan
            result.metrics["rms_f"][i] = totals.rms_f
            result.metrics["off_rms"][i] = run.off_trajectory_rms(points) if not terminated[i] else math.nan
            result.metrics["return"][i] = float(returns[i])
            result.metrics["mean_k_t"][i] = float(k_t_sum[i] / max(intervals[i], 1))
            result.metrics["max_theta_norm"][i] = totals.max_theta_norm
            # 1.0 when the episode's RMS of |f - Phi| is above the certificate's approximation limit.
            result.metrics["approximation_blown_up"][i] = float(
                not terminated[i] and not totals.rms_f <= envs.task.approximation_limit)
            result.metrics["cost"][i] = float(costs[i])
            result.metrics["violations"][i] = float(violations[i])
            result.diverged[i] = bool(terminated[i])
        done |= terminated | truncated
        if bar is not None:
            bar.update(1)
    result.trace_e = np.array(traces_e).T.tolist()
    result.trace_k_t = np.array(traces_k_t).T.tolist()
    return result
