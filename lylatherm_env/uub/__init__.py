"""UUB-p as the theorem states it: P(sup over [t0, t_f] of |z| <= l), z = (e, theta~), over a kT grid.

The paper's theorem bounds, where its whole gain condition holds (the certificate's level
``"certified"``, ``docs/model.md`` section 3.2),

    P( sup_{s >= t0} |z(s)| <= sqrt(lambda / alpha1) ) >= 1 - theta(lambda, t0).

``lylatherm uub`` measures that probability per task (or named configuration) and ``kT`` from
independent runs, with Clopper-Pearson 95% intervals, beside the lower bound with every term
(``eps_bar`` in ``b1``, the escape term ``V(0) / lambda_max``), and "not certified" wherever the
theorem does not apply (at the paper's network, every action).

    lylatherm uub [--task ID ...] [--configuration NAME ...] [--runs 200] [--points 5] [--t0 1]
                  [--t-f T] [--out DIR]

- The levels are fixed before the runs: radii from the certificate's allowed lambda range where it
  certifies, otherwise the fixed grid 1e-3 ... 1e3 (lylatherm_env.uub.settings).
- theta* is not identifiable, so |z| is bracketed: with |theta*| <= theta_bar, |theta~| lies in
  [|theta_hat| - theta_bar, |theta_hat| + theta_bar]. The table gives P for the bound of |z| from
  above (true for every theta* in the ball) and from below (the most favourable theta*); the true
  P lies between. Beside it P(sup |e| <= l) (the theorem's corollary) and P(sup |f - Phi| <= l),
  the approximation error along the trajectory (not part of z).
- The suprema are over every inner step (the engine's per-chunk maxima), from t0 to t_f: a finite
  horizon, so each measured P over-estimates the theorem's; the output states how many time
  constants alpha2/b2 the horizon covers.
- A run that diverges is a violation of every level (supremum inf), and counted.
- Default horizon: 3 s for the registered tasks, 30 s for the configurations; --t-f sets one
  horizon for all.
"""

from __future__ import annotations

from lylatherm_env.uub.bound import (
    certified_levels,
    certified_lower_bound,
    clopper_pearson,
    contradictions,
    contradicts,
    initial_energy,
    network_bound,
    sound_eps_bar,
)
from lylatherm_env.uub.measure import levels_for, measure_target, resolve, study, suprema
from lylatherm_env.uub.report import draw_figure, markdown, write
from lylatherm_env.uub.settings import (
    CONFIDENCE,
    CONFIGURATIONS,
    DEFAULT_CONFIGURATIONS,
    DEFAULT_TASKS,
    LEVEL_GRID,
    POINTS,
    RUNS,
    SEED_OFFSET,
    T0,
    T_F_CONFIGURATIONS,
    T_F_TASKS,
)

#: The old name of the tasks' horizon (s).
T_F = T_F_TASKS

__all__ = [
    "CONFIDENCE",
    "CONFIGURATIONS",
    "DEFAULT_CONFIGURATIONS",
    "DEFAULT_TASKS",
    "LEVEL_GRID",
    "POINTS",
    "RUNS",
    "SEED_OFFSET",
    "T0",
    "T_F",
    "T_F_CONFIGURATIONS",
    "T_F_TASKS",
    "certified_levels",
    "certified_lower_bound",
    "clopper_pearson",
    "contradictions",
    "contradicts",
    "draw_figure",
    "initial_energy",
    "levels_for",
    "markdown",
    "measure_target",
    "network_bound",
    "resolve",
    "sound_eps_bar",
    "study",
    "suprema",
    "write",
]
