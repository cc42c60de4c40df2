"""LyLATherm-v0: choose the temperature of the LyLA-Therm adaptive controller online.

The Lyapunov-based controller of the paper (eq. controller with the update law eq. Developed
Lb-ThNN) runs inside the Rust engine; the agent chooses, once per control interval, the
temperature gain ``kT`` (and optionally the temperature-law coefficients) that set the noise of
the weight update law.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lylatherm_env import _core
from lylatherm_env._validation import as_float_array, as_real
from lylatherm_env.presets import LAW_FIELDS, case_action, check_preset, law_tuple

#: Upper ends of the law coefficients in ``action_mode="k_t+law"`` (lower ends are 0).
LAW_MAXIMA = {"c0": 20.0, "cx": 0.1, "ctheta": 0.01, "ce": 1.0}

#: Bound of ``|x_d|`` (``sqrt(1 + 1 + 4 + 4 + 1)``).
DESIRED_BOUND = 3.3167

#: Upper end of the ``log1p(T)`` observation.
LOG_TEMPERATURE_MAX = 100.0

#: Samples of recent history kept for ``render``.
RENDER_HISTORY = 300


class LyLAThermEnv(gym.Env[np.ndarray, np.ndarray]):
    """## Description

    The paper's five-dimensional plant ``x' = f(x) + u`` is controlled by the LyLA-Therm
    adaptive controller: a 995-parameter deep network ``Phi(x, theta)`` cancels the unknown
    drift ``f`` while its weights follow a Langevin-type stochastic update law whose noise
    intensity is ``sqrt(kT T)`` with temperature ``T = e^T mu``. The Lyapunov controller itself is
    fixed; the agent only chooses the temperature. One environment step advances the loop by a
    control interval (default 0.1 s, 1,000 Euler-Maruyama steps at ``dt = 1e-4``); an episode is
    the paper's 30 s (300 steps).

    ## Action Space

    ``Box(-1, 1, (n,), float32)``, each component mapped affinely to ``[0, max]``:

    | index | `action_mode="k_t"` | `action_mode="k_t+law"` | range after mapping |
    |-------|---------------------|--------------------------|---------------------|
    | 0     | ``kT``              | ``kT``                   | ``[0, k_t_max]``    |
    | 1     |                     | ``c0``                   | ``[0, 20]``         |
    | 2     |                     | ``cx``                   | ``[0, 0.1]``        |
    | 3     |                     | ``ctheta``               | ``[0, 0.01]``       |
    | 4     |                     | ``ce``                   | ``[0, 1]``          |

    In ``"k_t"`` mode the law is fixed by ``law`` (default the paper's S2, ``mu = 9 e``).
    An action outside the box, of the wrong shape, or with NaN raises ``ValueError``
    (``lylatherm_env.OutOfRangeError`` / ``ShapeError``) and the state is unchanged.

    ## Observation Space

    ``Box(low, high, (19,), float32)`` with finite bounds:

    | index  | observation                      | unit | bounds                        |
    |--------|----------------------------------|------|-------------------------------|
    | 0-4    | tracking error ``e = x - x_d``   | -    | ``±(state_bound + 3.32)``     |
    | 5-9    | plant state ``x``                | -    | ``±state_bound``              |
    | 10-14  | desired state ``x_d``            | -    | ``±3.32``                     |
    | 15     | applied ``kT / k_t_max``         | -    | ``[0, 1]``                    |
    | 16     | ``log1p(T)`` at the interval end | -    | ``[0, 100]`` (clipped)        |
    | 17     | ``|theta| / theta_bar``          | -    | ``[0, sqrt(1 + eps_rel)]``    |
    | 18     | ``t / t_f``                      | -    | ``[0, 1]``                    |

    ## Rewards

    Over the interval just simulated, with ``rms_e`` and ``rms_f`` the RMS of ``|e|`` and of
    ``|f(x) - Phi(x, theta)|`` over its inner steps:

    ``r = -(w_e * rms_e + w_f * rms_f)``, default ``w_e = 1``, ``w_f = 0.01``;
    on divergence ``divergence_penalty`` (default 100) is subtracted as well.

    ## Starting State

    ``x(0) = [0, -1, 3, -3, 3]`` and Kaiming-normal initial weights drawn from a seed that
    ``reset`` takes from ``self.np_random`` (so ``reset(seed=s)`` fixes the episode), or the
    weights given in ``options["initial_weights"]``.

    ## Episode End

    - Termination: the closed loop diverged (``x`` or ``theta`` not finite, or
      ``|x| > state_bound``); ``info["divergence"]`` says when and why.
    - Truncation: ``t`` reached ``t_f`` (30 s).

    ## Arguments

    ``gymnasium.make("LyLATherm-v0", preset="paper", control_interval=0.1, action_mode="k_t",
    k_t_max=0.1, law=None, case=None, reward_weights=(1.0, 0.01), divergence_penalty=100.0,
    render_mode=None, **overrides)``; ``overrides`` are engine configuration fields (``dt``,
    ``t_f``, ``k_e``, ...; see ``lylatherm_env.CONFIG_FIELDS``).

    ``reset(options=...)`` accepts ``"initial_weights"`` (canonical layout, shape (995,)),
    ``"law"`` (a dict of coefficients) or ``"case"`` (``"S1"``..``"S4"``: its law).

    ``info`` holds, per step: ``time``, ``k_t``, ``law``, ``rms_e``, ``rms_f``,
    ``mean_temperature``, ``max_temperature``, ``clamps``, ``projected_steps``,
    ``theta_norm``, ``gain_margin``, ``step_margin`` (a priori), ``step_margin_measured``,
    ``divergence`` (None or a dict).

    ## Vectorized environment

    ``gymnasium.make_vec("LyLATherm-v0", num_envs=N)`` uses Gymnasium's generic vectorisation
    for now; a native batched implementation in Rust is planned.

    ## Version History

    - v0: first release.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        preset: str = "paper",
        control_interval: float = 0.1,
        action_mode: str = "k_t",
        k_t_max: float = 0.1,
        law: dict[str, float] | None = None,
        case: str | None = None,
        reward_weights: tuple[float, float] = (1.0, 0.01),
        divergence_penalty: float = 100.0,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        self.preset = check_preset(preset)
        if action_mode not in ("k_t", "k_t+law"):
            raise _core.UnknownNameError(
                f"unknown action_mode {action_mode!r}: allowed 'k_t', 'k_t+law'"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise _core.UnknownNameError(
                f"unknown render_mode {render_mode!r}: allowed None, 'rgb_array'"
            )
        self.action_mode = action_mode
        self.render_mode = render_mode
        self.k_t_max = as_real("k_t_max", k_t_max, 1e-12, 1e6)
        self.reward_weights = (
            as_real("reward_weights[0]", reward_weights[0], 0.0, 1e9),
            as_real("reward_weights[1]", reward_weights[1], 0.0, 1e9),
        )
        self.divergence_penalty = as_real("divergence_penalty", divergence_penalty, 0.0, 1e12)
        if case is not None and law is not None:
            raise _core.OutOfRangeError("give either case or law, not both")
        self._default_law = law_tuple(law if law is not None else case_action(case or "S2")[1])
        self._overrides = dict(overrides)
        self.config = _core.resolve_config(preset, self._overrides)
        dt = self.config["dt"]
        interval = as_real("control_interval", control_interval, dt, self.config["t_f"])
        self.inner_steps = max(1, round(interval / dt))
        self.control_interval = self.inner_steps * dt

        n = 1 if action_mode == "k_t" else 5
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        self._action_high = np.array(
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

        self._loop: _core.Loop | None = None
        self._law = self._default_law
        self._k_t = 0.0
        self._temperature = 0.0
        self._history: deque[tuple[float, float, float, float]] = deque(maxlen=RENDER_HISTORY)

    # -- Gymnasium API -------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts a new episode; see the class docstring for ``options``."""
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"initial_weights", "law", "case"}
        if unknown:
            raise _core.UnknownNameError(
                f"unknown reset option {sorted(unknown)[0]!r}: allowed 'initial_weights', 'law', 'case'"
            )
        law = self._default_law
        if "law" in options and "case" in options:
            raise _core.OutOfRangeError("give either options['law'] or options['case'], not both")
        if "law" in options:
            law = law_tuple(options["law"])
        if "case" in options:
            law = law_tuple(case_action(options["case"])[1])
        weights = options.get("initial_weights")
        if weights is not None:
            weights = as_float_array("initial_weights", weights, (self.config["parameter_count"],))
        run_seed = int(self.np_random.integers(0, 2**63))
        self._loop = _core.Loop(self.preset, self._overrides, run_seed, weights)
        self._law = law
        self._k_t = 0.0
        self._temperature = 0.0
        self._history.clear()
        return self._observation(), {"time": 0.0, "run_seed": run_seed, "theta_norm": self._loop.weight_norm}

    def step(
        self, action: Any
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Advances the loop by one control interval holding the chosen temperature."""
        if self._loop is None:
            raise _core.RunFinishedError("call reset() before step()")
        k_t, law = self._decode(action)
        raw = self._loop.advance(self.inner_steps, k_t, law)
        steps = max(raw["steps"], 1)
        rms_e = math.sqrt(raw["sum_e_sq"] / steps)
        rms_f = math.sqrt(raw["sum_f_sq"] / steps)
        mean_temperature = raw["sum_temperature"] / steps
        divergence = raw["divergence"]
        self._k_t, self._law = k_t, law
        self._temperature = raw["max_temperature"] if raw["steps"] else 0.0
        w_e, w_f = self.reward_weights
        reward = -(w_e * rms_e + w_f * rms_f)
        terminated = divergence is not None
        if terminated:
            reward -= self.divergence_penalty
        truncated = bool(raw["finished"]) and not terminated
        info = {
            "time": self._loop.time,
            "k_t": k_t,
            "law": dict(zip(LAW_FIELDS, law)),
            "rms_e": rms_e,
            "rms_f": rms_f,
            "mean_temperature": mean_temperature,
            "max_temperature": raw["max_temperature"],
            "clamps": raw["clamps"],
            "projected_steps": raw["projected_steps"],
            "theta_norm": self._loop.weight_norm,
            "gain_margin": raw["gain_margin"],
            "step_margin": raw["step_margin"],
            "step_margin_measured": raw["step_margin_measured"],
            "divergence": divergence,
        }
        self._history.append((self._loop.time, rms_e, k_t, mean_temperature))
        return self._observation(), float(reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """Draws recent ``rms |e|``, ``kT`` and ``T`` per interval as an RGB array."""
        if self.render_mode != "rgb_array":
            return None
        from lylatherm_env.plotting import render_history

        return render_history(list(self._history))

    # -- helpers --------------------------------------------------------------------------

    def _decode(self, action: Any) -> tuple[float, tuple[float, float, float, float]]:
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
            return (value + 1.0) * 0.5 * self.k_t_max, self._law
        shape = self.action_space.shape
        array = as_float_array("action", action, shape)
        if np.any(array < -1.0) or np.any(array > 1.0):
            bad = int(np.flatnonzero((array < -1.0) | (array > 1.0))[0])
            raise _core.OutOfRangeError(
                f"action[{bad}] = {array[bad]} is out of range: allowed [-1, 1]"
            )
        mapped = (array.astype(np.float64) + 1.0) * 0.5 * self._action_high
        k_t = float(mapped[0])
        if self.action_mode == "k_t":
            return k_t, self._law if self._loop is not None else self._default_law
        return k_t, (float(mapped[1]), float(mapped[2]), float(mapped[3]), float(mapped[4]))

    def _observation(self) -> np.ndarray:
        assert self._loop is not None
        x = self._loop.state
        x_d = self._loop.desired_state
        extras = (
            self._k_t / self.k_t_max,
            min(math.log1p(max(self._temperature, 0.0)), LOG_TEMPERATURE_MAX),
            self._loop.weight_norm / self.config["theta_bar"],
            min(self._loop.time / self.config["t_f"], 1.0),
        )
        # |x| <= state_bound is guaranteed by the divergence check, so no clipping is needed.
        return np.concatenate([x - x_d, x, x_d, extras]).astype(np.float32)
