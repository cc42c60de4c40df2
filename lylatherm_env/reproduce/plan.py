"""The runs a reproduction needs, each tagged with where its numbers go.

A :class:`Run` is one :func:`~lylatherm_env.simulate` call (its keyword arguments) plus a key
``(section, row, case, seed)``. Three sections:

- ``"published"``: the published-code preset with the shipped initial weights; S1 once, S2..S4
  with the published Wiener increments where torch is importable (seed ``None``), otherwise
  once per noise seed.
- ``"road"``: the walk from the published code to the paper, one convention of
  ``docs/model.md`` section 2 per rung (:data:`ROAD`), every rung with the shipped initial
  weights; S1 once, S2..S4 per noise seed.
- ``"paper"``: the paper preset, every case per seed (Kaiming initial weights from the seed).
- ``"ablation/<preset>"``: what the improvement of S2..S4 over S1 is made of, per seed, for
  the paper and the published-code preset (:data:`ABLATIONS`): the deterministic loop with the
  same Ito compensation gain, the noise without the compensation, and the paper's noise with it;
  for S2 also S1 with the equivalent feedback gain ``k_e + 1/2 (p+1) gamma kT c0`` at the
  paper's ``kT`` and at ``kT = 1`` (:data:`GAIN_CHECK_K_T`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lylatherm_env.presets import CASES, case_action

#: The paper's four runs.
CASE_NAMES = tuple(CASES)


@dataclass(frozen=True)
class Rung:
    """One step of the road: its name, what it changes, and the overrides that do it."""

    name: str
    change: str
    overrides: dict[str, Any]


#: From the published code to the paper, one convention of ``docs/model.md`` section 2 at a
#: time. Each
#: rung's overrides are applied on top of all earlier rungs; the last rung is the paper preset.
ROAD: tuple[Rung, ...] = (
    Rung("published code", "the authors' script (docs/model.md section 2)", {}),
    Rung("gradient term", "Phi'^T e acts, exact mu4 gradient (items 5, 6)",
         {"adaptation_gradient": True, "mu_gradient_scale": 1.0}),
    Rung("Ito compensation", "u gains -1/2 (p+1) gamma kT mu (item 4)", {"ito_compensation": True}),
    Rung("analytic feed-forward", "x_d and x_d' from the formulas (item 3)",
         {"feedforward": "analytic"}),
    Rung("swish", "swish hidden layers (item 1)", {"activation": "swish"}),
    Rung("Krstic projection", "projection with boundary layer and post-step clamp (item 7)",
         {"projection": "krstic", "post_step_clamp": True}),
    Rung("paper loop and metrics", "step k uses state k; off-trajectory points in [-0.5, 0.5] "
         "at the end (items 2, 11, 12)",
         {"published_step_count": False, "off_trajectory_after_update": None,
          "off_trajectory_box": (-0.5, 0.5)}),
    Rung("dt = 1e-4", "the paper's step (item 1): this is the paper preset", {"dt": 1e-4}),
)


def rung_overrides(index: int) -> dict[str, Any]:
    """The overrides of rung ``index`` on top of the published-code preset (cumulative)."""
    out: dict[str, Any] = {}
    for rung in ROAD[: index + 1]:
        out.update(rung.overrides)
    return out


@dataclass(frozen=True)
class Run:
    """One simulate call and where its numbers go."""

    section: str
    row: str
    case: str
    seed: int | None
    kwargs: dict[str, Any]


def published_runs(weights: np.ndarray, increments: np.ndarray | None, seeds: int) -> list[Run]:
    """The published-code rows: S1, and S2..S4 with the published increments or over seeds."""
    runs = [Run("published", "published code", "S1", None,
                {"preset": "published-code", "case": "S1", "initial_weights": weights})]
    for case in CASE_NAMES[1:]:
        if increments is not None:
            runs.append(Run("published", "published code", case, None,
                            {"preset": "published-code", "case": case, "initial_weights": weights,
                             "increments": increments}))
        else:
            runs.extend(
                Run("published", "published code", case, seed,
                    {"preset": "published-code", "case": case, "initial_weights": weights,
                     "seed": seed})
                for seed in range(seeds)
            )
    return runs


def road_runs(weights: np.ndarray, seeds: int) -> list[Run]:
    """Every rung of :data:`ROAD`: S1 once, S2..S4 per noise seed, shipped initial weights."""
    runs = []
    for index, rung in enumerate(ROAD):
        base = {"preset": "published-code", "initial_weights": weights, **rung_overrides(index)}
        runs.append(Run("road", rung.name, "S1", None, {**base, "case": "S1"}))
        for case in CASE_NAMES[1:]:
            runs.extend(Run("road", rung.name, case, seed, {**base, "case": case, "seed": seed})
                        for seed in range(seeds))
    return runs


def paper_runs(seeds: int) -> list[Run]:
    """The paper preset: every case under every seed."""
    return [Run("paper", "paper preset", case, seed, {"preset": "paper", "case": case, "seed": seed})
            for seed in range(seeds) for case in CASE_NAMES]


@dataclass(frozen=True)
class Ablation:
    """One variant of a noisy case: its name, what it is, and its overrides."""

    name: str
    meaning: str
    overrides: dict[str, Any]


#: The ablations of S2..S4, each paired by seed with S1 and with each other.
ABLATIONS: tuple[Ablation, ...] = (
    Ablation("gain-matched", "Ito compensation on, weight noise off: the deterministic loop with "
             "the same extra feedback gain", {"ito_compensation": True, "weight_noise": False}),
    Ablation("noise only", "weight noise at the paper's kT, Ito compensation off",
             {"ito_compensation": False, "weight_noise": True}),
    Ablation("noise with compensation", "the paper: weight noise and Ito compensation",
             {"ito_compensation": True, "weight_noise": True}),
)

#: The ``kT`` values at which S2 is compared with S1 at the equivalent gain.
GAIN_CHECK_K_T = (0.03, 1.0)

#: The presets the ablations run under.
ABLATION_PRESETS = ("paper", "published-code")


def equivalent_gain(preset: str, k_t: float, c0: float) -> float:
    """The feedback gain of S1 that equals S2's compensation.

    ``k_e + 1/2 (p+1) gamma kT c0``: the feedback gain of S1 that equals S2's loop without
    its weight noise (the Ito compensation term ``-1/2 (p+1) gamma kT c0 e``).
    """
    from lylatherm_env import resolve_config

    config = resolve_config(preset)
    return config.k_e + 0.5 * (config.parameter_count + 1) * config.gamma * k_t * c0


def ablation_runs(seeds: int) -> list[Run]:
    """The ablation runs.

    Per preset and seed: S1, every :data:`ABLATIONS` variant of S2..S4, and S2 against S1 at
    the equivalent gain for every :data:`GAIN_CHECK_K_T`. The published-code preset uses its
    shipped initial weights (the seed sets the noise); the paper preset draws them from the
    seed. Under the paper preset the S1 and paper rows are the ``"paper"`` section's runs.
    """
    runs = []
    c0 = case_action("S2")[1]["c0"]
    for preset in ABLATION_PRESETS:
        section = f"ablation/{preset}"
        for seed in range(seeds):
            base = {"preset": preset, "seed": seed}
            if preset != "paper":
                runs.append(Run(section, "S1", "S1", seed, {**base, "case": "S1"}))
            for case in CASE_NAMES[1:]:
                for ablation in ABLATIONS:
                    if preset == "paper" and ablation.name == "noise with compensation":
                        continue
                    runs.append(Run(section, ablation.name, case, seed, {**base, "case": case, **ablation.overrides}))
            for k_t in GAIN_CHECK_K_T:
                if k_t != case_action("S2")[0] or preset != "paper":
                    runs.append(Run(section, f"S2 at kT = {k_t:g}", "S2", seed,
                                    {**base, "case": "S2", "k_t": k_t, "ito_compensation": True}))
                runs.append(Run(section, f"S1 at the gain of kT = {k_t:g}", "S1", seed,
                                {**base, "case": "S1", "k_e": equivalent_gain(preset, k_t, c0)}))
    return runs
