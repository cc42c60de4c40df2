"""Every default of ``lylatherm uub``, written once: what is measured, where, and at which levels.

The levels are fixed here and by the certificate, before any run (``docs/model.md``, section
8.5): a configuration the certificate certifies is measured at radii from its allowed ``lambda``
range (:data:`LAMBDA_FRACTIONS`); every other one at the grid :data:`LEVEL_GRID`. No level is
taken from the runs' results.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

#: The registered tasks of the default study: the paper's (nominal), sensor noise (does P fall
#: with kT?), and the disturbed task without and with the anti-windup (does it restore P?).
DEFAULT_TASKS = ("LyLATherm-v0", "LyLATherm-Noisy-v0", "LyLATherm-Disturbed-v0", "LyLATherm-Disturbed-v1")

#: The configuration the certificate certifies (``docs/model.md``, section 3.2): one hidden layer
#: of two in the ball ``theta_bar = 1``, ``ke = sigma = 2000``, ``b2 = 100``, the paper's S2 law;
#: the initial weights scaled by 0.1 so that they start inside the projection ball. ``eps_bar``
#: ``"sound"``: set before the runs to the a-priori bound of ``sup |f - Phi(x, theta*)|`` over
#: ``Omega`` that holds for every ``theta*`` in the ball (:func:`lylatherm_env.uub.bound.sound_eps_bar`),
#: so the certificate holds without an assumed approximation bound.
CONFIGURATIONS: Mapping[str, Mapping[str, Any]] = MappingProxyType(
    {
        "certified-toy": MappingProxyType(
            {
                "preset": "paper",
                "case": "S2",
                "eps_bar": "sound",
                "overrides": MappingProxyType(
                    {
                        "hidden_layers": 1,
                        "width": 2,
                        "theta_bar": 1.0,
                        "k_e": 2000.0,
                        "sigma": 2000.0,
                        "certificate_rate": 100.0,
                        "weight_scale_range": (0.1, 0.1),
                    }
                ),
            }
        ),
    }
)

#: The configurations of the default study.
DEFAULT_CONFIGURATIONS = ("certified-toy",)

#: Runs per ``kT`` and ``kT`` values (0 and ``POINTS - 1`` geometric values up to ``k_t_max``).
RUNS, POINTS = 200, 5

#: Where the supremum starts (s): the theorem's ``t``.
T0 = 1.0

#: Where it ends (s) for the registered tasks (the paper's network: about 0.05 s of compute per
#: run-second on one core) and for the configurations (one hidden layer of two: 0.005 s), so
#: the horizon is as long as the study can afford. ``--t-f`` sets one horizon for all.
T_F_TASKS, T_F_CONFIGURATIONS = 3.0, 30.0

#: The suprema are taken over chunks of this many seconds (each chunk's largest ``|e|``,
#: ``|theta_hat|`` and ``|f - Phi|`` over every inner step), so ``|z|``'s bounds are per chunk.
CHUNK = 0.1

#: The fixed grid of levels ``l`` (for ``|e|``, ``|z|`` and ``|f - Phi|``) of a configuration the
#: certificate does not certify, chosen before any run: the decades from 1e-3 to 1e3.
LEVEL_GRID = (1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0, 1000.0)

#: Where it certifies: ``lambda = lambda_min + f (lambda_max - lambda_min)`` for these ``f``, and
#: the level ``l = sqrt(lambda / alpha1)``.
LAMBDA_FRACTIONS = (0.25, 0.5, 0.75, 1.0)

#: Runs of the study use seeds from here on (disjoint from training and the evaluation's seeds).
SEED_OFFSET = 50_000

#: Coverage of the Clopper-Pearson intervals.
CONFIDENCE = 0.95
