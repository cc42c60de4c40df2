"""What the single and the batched LyLATherm-v0 environments share.

:class:`EnvSettings` holds the validated constructor arguments, the spaces, the mapping from a
normalised action to ``(kT, law)``, and the observation and reward formulas. Both
:class:`~lylatherm_env.envs.lylatherm.LyLAThermEnv` and
:class:`~lylatherm_env.envs.vector.LyLAThermVectorEnv` use it, which is what makes sub-environment
``i`` of the batch bit-identical to a single environment: one formula, applied element-wise.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from lylatherm_env import _core
from lylatherm_env._validation import as_float_array, as_real, as_seed
from lylatherm_env.presets import LAW_FIELDS, case_action, check_preset, law_tuple

#: Upper ends of the law coefficients in ``action_mode="k_t+law"`` (lower ends are 0).
LAW_MAXIMA = {"c0": 20.0, "cx": 0.1, "ctheta": 0.01, "ce": 1.0}

#: Bound of ``|x_d|`` (``sqrt(1 + 1 + 4 + 4 + 1)``).
DESIRED_BOUND = 3.3167

#: Upper end of the ``log1p(T)`` observation.
LOG_TEMPERATURE_MAX = 100.0

#: Length of the observation vector.
OBSERVATION_SIZE = 19

#: The ``shield`` modes: clip actions into the admissible set, only report, or neither.
SHIELDS = ("clip", "report", "off")

#: The shield clips ``kT`` to this fraction of the admissible maximum, strictly inside the set.
SHIELD_INSIDE = 1.0 - 1e-9

#: ``k_t_max`` when no condition bounds ``kT`` (a law that is identically zero).
K_T_CAP = 10.0

#: The keys ``reset(options=...)`` accepts.
RESET_OPTIONS = ("initial_weights", "law", "case")

Law = tuple[float, float, float, float]


def check_seed(seed: Any, name: str = "seed") -> int | None:
    """``seed`` if it is None or an integer in ``[0, 2**64)`` (what ``reset`` accepts)."""
    return None if seed is None else as_seed(name, seed)


class EnvSettings:
    """The validated arguments of a LyLATherm-v0 environment and the formulas they fix."""

    def __init__(
        self,
        preset: str = "paper",
        control_interval: float = 0.1,
        action_mode: str = "k_t",
        k_t_max: float | None = None,
        law: dict[str, float] | None = None,
        case: str | None = None,
        reward_weights: tuple[float, float] = (1.0, 0.01),
        divergence_penalty: float = 100.0,
        overrides: dict[str, Any] | None = None,
        shield: str = "clip",
    ) -> None:
        self.preset = check_preset(preset)
        if action_mode not in ("k_t", "k_t+law"):
            raise _core.UnknownNameError(
                f"unknown action_mode {action_mode!r}: allowed 'k_t', 'k_t+law'"
            )
        self.action_mode = action_mode
        if shield not in SHIELDS:
            raise _core.UnknownNameError(
                f"unknown shield {shield!r}: allowed {', '.join(repr(m) for m in SHIELDS)}"
            )
        self.shield = shield
        if len(reward_weights) != 2:
            raise _core.ShapeError(
                f"reward_weights has length {len(reward_weights)}, expected 2 (w_e, w_f)"
            )
        self.reward_weights = (
            as_real("reward_weights[0]", reward_weights[0], 0.0, 1e9),
            as_real("reward_weights[1]", reward_weights[1], 0.0, 1e9),
        )
        self.divergence_penalty = as_real("divergence_penalty", divergence_penalty, 0.0, 1e12)
        if case is not None and law is not None:
            raise _core.OutOfRangeError("give either case or law, not both")
        self.default_law: Law = law_tuple(law if law is not None else case_action(case or "S2")[1])
        self.overrides = dict(overrides or {})
        self.config = _core.resolve_config(preset, self.overrides)
        self._admissible_cache: dict[Law, float] = {}
        #: The largest admissible ``kT`` of the default law (SPEC section 3).
        self.admissible_k_t_max = self.admissible_k_t(self.default_law)
        if shield == "clip" and self.admissible_k_t_max < 0:
            raise _core.OutOfRangeError(
                f"no kT is admissible for the law {dict(zip(LAW_FIELDS, self.default_law))} under "
                "this configuration (dt * k_e >= 1, or sigma/2 or k_e/2 <= certificate_rate): "
                "fix the configuration or use shield='report' or 'off'"
            )
        if k_t_max is None:
            admissible = self.admissible_k_t_max
            k_t_max = admissible if 0.0 < admissible < math.inf else K_T_CAP
        self.k_t_max = as_real("k_t_max", k_t_max, 1e-12, 1e6)
        dt = self.config["dt"]
        interval = as_real("control_interval", control_interval, dt, self.config["t_f"])
        self.inner_steps = max(1, round(interval / dt))
        self.control_interval = self.inner_steps * dt
        self.theta_bar = float(self.config["theta_bar"])
        self.t_f = float(self.config["t_f"])

        n = 1 if action_mode == "k_t" else 5
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        self.action_high = np.array(
            [self.k_t_max] + [LAW_MAXIMA[k] for k in LAW_FIELDS][: n - 1], dtype=np.float64
        )
        bound = self.config["state_bound"]
        radius = math.sqrt(1.0 + self.config["eps_rel"])
        high = np.array(
            [bound + DESIRED_BOUND] * 5 + [bound] * 5 + [DESIRED_BOUND] * 5
            + [1.0, LOG_TEMPERATURE_MAX, radius, 1.0],
            dtype=np.float32,
        )
        low = -high
        low[15:] = 0.0
        self.observation_space = spaces.Box(low, high, dtype=np.float32)

    # -- actions ---------------------------------------------------------------------------

    def decode_one(self, action: Any, law: Law) -> tuple[float, Law]:
        """``(kT, law)`` of one normalised action; ``law`` is the law of ``"k_t"`` mode.

        Raises ``ShapeError`` or ``OutOfRangeError`` naming the component.
        """
        if (
            self.action_mode == "k_t"
            and type(action) is np.ndarray
            and action.shape == (1,)
            and action.dtype.kind == "f"
        ):
            # Fast path for the common case: one float, checked without array machinery.
            value = float(action[0])
            if not -1.0 <= value <= 1.0:  # also rejects NaN
                raise _core.OutOfRangeError(
                    f"action[0] = {value} is out of range: allowed [-1, 1]"
                )
            return (value + 1.0) * 0.5 * self.k_t_max, law
        k_t, laws = self.decode_batch(action, [law], name="action")
        return float(k_t[0]), (
            float(laws[0, 0]), float(laws[0, 1]), float(laws[0, 2]), float(laws[0, 3])
        )

    def decode_batch(
        self, actions: Any, laws: list[Law], name: str = "actions"
    ) -> tuple[np.ndarray, np.ndarray]:
        """``kT`` (N,) and the laws (N, 4) of a batch of normalised actions (N, n).

        ``laws[i]`` is the law of row ``i`` in ``"k_t"`` mode. Raises naming the entry.
        """
        n = len(laws)
        if name == "action":  # one action, checked against the single action space
            array = as_float_array(name, actions, self.action_space.shape)[None, :]
        else:
            array = as_float_array(name, actions, (n,) + self.action_space.shape)
        outside = (array < -1.0) | (array > 1.0)
        if np.any(outside):
            bad = np.argwhere(outside)[0]
            index = ", ".join(str(int(i)) for i in (bad[1:] if name == "action" else bad))
            raise _core.OutOfRangeError(
                f"{name}[{index}] = {array[tuple(bad)]} is out of range: allowed [-1, 1]"
            )
        mapped = (array + 1.0) * 0.5 * self.action_high
        k_t = np.ascontiguousarray(mapped[:, 0])
        if self.action_mode == "k_t":
            return k_t, np.array(laws, dtype=np.float64).reshape(n, 4)
        return k_t, np.ascontiguousarray(mapped[:, 1:])

    # -- the admissible set (SPEC section 3) ----------------------------------------------

    def admissible_k_t(self, law: Law) -> float:
        """The largest admissible ``kT`` for ``law`` (cached: laws repeat in ``"k_t"`` mode)."""
        value = self._admissible_cache.get(law)
        if value is None:
            value = _core.admissible_k_t_for(self.preset, self.overrides, law)
            if len(self._admissible_cache) < 1024:
                self._admissible_cache[law] = value
        return value

    def shield_batch(
        self, k_t: np.ndarray, admissible: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``kT`` after the shield, and where it acted, given each row's admissible maximum."""
        if self.shield != "clip":
            return k_t, np.zeros(len(k_t), dtype=bool)
        limit = np.maximum(admissible, 0.0) * SHIELD_INSIDE
        shielded = k_t > limit
        return np.where(shielded, limit, k_t), shielded

    def shield_one(self, k_t: float, admissible: float) -> tuple[float, bool]:
        """:meth:`shield_batch` for one action."""
        if self.shield != "clip":
            return k_t, False
        limit = max(admissible, 0.0) * SHIELD_INSIDE
        return (limit, True) if k_t > limit else (k_t, False)

    # -- reset -----------------------------------------------------------------------------

    def reset_options(self, options: dict[str, Any] | None) -> tuple[Law, np.ndarray | None]:
        """The law and initial weights that ``reset(options=...)`` asks for (checked)."""
        options = dict(options or {})
        options.pop("reset_mask", None)
        unknown = set(options) - set(RESET_OPTIONS)
        if unknown:
            allowed = ", ".join(repr(k) for k in RESET_OPTIONS)
            raise _core.UnknownNameError(
                f"unknown reset option {sorted(unknown)[0]!r}: allowed {allowed}"
            )
        if "law" in options and "case" in options:
            raise _core.OutOfRangeError("give either options['law'] or options['case'], not both")
        law = self.default_law
        if "law" in options:
            law = law_tuple(options["law"])
        if "case" in options:
            law = law_tuple(case_action(options["case"])[1])
        weights = options.get("initial_weights")
        if weights is not None:
            weights = as_float_array("initial_weights", weights, (self.config["parameter_count"],))
        return law, weights

    # -- observation and reward ------------------------------------------------------------

    def observations(
        self,
        x: np.ndarray,
        x_d: np.ndarray,
        k_t: np.ndarray,
        temperature: np.ndarray,
        theta_norm: np.ndarray,
        time: np.ndarray,
    ) -> np.ndarray:
        """The float32 observations (N, 19) of N runs (see the env's Observation Space)."""
        n = len(k_t)
        out = np.empty((n, OBSERVATION_SIZE), dtype=np.float32)
        out[:, 0:5] = x - x_d
        out[:, 5:10] = x
        out[:, 10:15] = x_d
        out[:, 15] = k_t / self.k_t_max
        # math.log1p per entry: the same libm call a single env makes.
        out[:, 16] = [min(math.log1p(max(t, 0.0)), LOG_TEMPERATURE_MAX) for t in temperature.tolist()]
        out[:, 17] = theta_norm / self.theta_bar
        out[:, 18] = np.minimum(time / self.t_f, 1.0)
        return out

    def observation(
        self, x: np.ndarray, x_d: np.ndarray, k_t: float, temperature: float,
        theta_norm: float, time: float,
    ) -> np.ndarray:
        """The float32 observation (19,) of one run; the same numbers as :meth:`observations`."""
        extras = (
            k_t / self.k_t_max,
            min(math.log1p(max(temperature, 0.0)), LOG_TEMPERATURE_MAX),
            theta_norm / self.theta_bar,
            min(time / self.t_f, 1.0),
        )
        # |x| <= state_bound is guaranteed by the divergence check, so no clipping is needed.
        return np.concatenate([x - x_d, x, x_d, extras]).astype(np.float32)

    def reward(self, rms_e: Any, rms_f: Any, diverged: Any) -> Any:
        """``-(w_e rms_e + w_f rms_f)``, minus ``divergence_penalty`` on divergence; for one
        run (floats) or element-wise for a batch (arrays), with the same bits either way.
        """
        w_e, w_f = self.reward_weights
        reward = -(w_e * rms_e + w_f * rms_f)
        if isinstance(reward, np.ndarray):
            return np.where(diverged, reward - self.divergence_penalty, reward)
        return reward - self.divergence_penalty if diverged else reward


def interval_info(
    time: float, k_t: float, law: Law, rms_e: float, rms_f: float, raw: dict[str, Any],
    mean_temperature: float, theta_norm: float, divergence: dict[str, Any] | None,
    k_t_requested: float, shielded: bool,
) -> dict[str, Any]:
    """The ``info`` of one env step (plain Python values); ``divergence`` only when set."""
    info = {
        "time": time,
        "k_t": k_t,
        "k_t_requested": k_t_requested,
        "shielded": shielded,
        "admissible": raw["gain_margin"] > 0.0 and raw["step_margin"] > 0.0,
        "law": dict(zip(LAW_FIELDS, law)),
        "rms_e": rms_e,
        "rms_f": rms_f,
        "mean_temperature": mean_temperature,
        "max_temperature": raw["max_temperature"],
        "clamps": raw["clamps"],
        "projected_steps": raw["projected_steps"],
        "theta_norm": theta_norm,
        "gain_margin": raw["gain_margin"],
        "step_margin": raw["step_margin"],
        "step_margin_measured": raw["step_margin_measured"],
    }
    if divergence is not None:
        info["divergence"] = divergence
    return info
