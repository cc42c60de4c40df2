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

from lylatherm_env import _core
from lylatherm_env.envs import snapshots
from lylatherm_env.envs.settings import EnvSettings, check_seed, interval_info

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
    | 0     | ``kT``              | ``kT``                   | ``[0, k_t_max]``, then shielded |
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
    k_t_max=None, law=None, case=None, reward_weights=(1.0, 0.01), divergence_penalty=100.0,
    render_mode=None, shield="clip", **overrides)``; ``overrides`` are engine configuration
    fields (``dt``, ``t_f``, ``k_e``, ...; see ``lylatherm_env.CONFIG_FIELDS``).

    ``k_t_max`` (the top of the ``kT`` range) defaults to the largest admissible ``kT`` of the
    default law (SPEC section 3; 2.2088 for the paper preset's S2 law), or 10 when no condition
    bounds ``kT`` (the zero law).

    ``shield`` guards the Lyapunov certificate. ``"clip"`` (default): each action's ``kT`` is
    lowered, when needed, to just inside the admissible set of its law before it acts
    (``info["shielded"]`` says it was, ``info["k_t_requested"]`` holds what the agent asked).
    ``"report"``: actions act unchanged, ``info["admissible"]`` says whether the certificate
    covers them. ``"off"``: the same as ``"report"``, named for runs that mean to leave the
    admissible set (divergence studies). The a-priori bound behind the set takes
    ``|x| <= state_bound`` and ``|theta| <= sqrt(theta_bar^2 + eps)``, so it is conservative for
    laws with ``cx`` or ``ce`` (the paper's S3 at ``kT = 0.03`` lies outside it) and the paper's
    S4 violates the gain condition at any ``kT > 2.4e-4``.

    ``reset(options=...)`` accepts ``"initial_weights"`` (canonical layout, shape (995,)),
    ``"law"`` (a dict of coefficients) or ``"case"`` (``"S1"``..``"S4"``: its law).

    ``info`` holds, per step: ``time``, ``k_t`` (applied), ``k_t_requested``, ``shielded``,
    ``admissible``, ``law``, ``rms_e``, ``rms_f``, ``mean_temperature``, ``max_temperature``,
    ``clamps``, ``projected_steps``, ``theta_norm``, ``gain_margin``, ``step_margin`` (a priori),
    ``step_margin_measured`` (with the law coefficient measured over the interval),
    and, only on the step the loop diverged, ``divergence`` (a dict: ``step``, ``time``,
    ``reason``); keys are the same on every other step, so Gymnasium's vector envs can
    aggregate them.

    ## Vectorized environment

    ``gymnasium.make_vec("LyLATherm-v0", num_envs=N)`` returns the native batched
    :class:`~lylatherm_env.envs.vector.LyLAThermVectorEnv`, which steps all sub-environments in
    Rust on worker threads; sub-environment ``i`` is bit-identical to this env reset with
    ``seed + i``. ``lylatherm_env.sb3.LyLAThermVecEnv`` is the same batch as a
    stable-baselines3 ``VecEnv``.

    ## Version History

    - v0: first release.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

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
        render_mode: str | None = None,
        shield: str = "clip",
        **overrides: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise _core.UnknownNameError(
                f"unknown render_mode {render_mode!r}: allowed None, 'rgb_array'"
            )
        self.settings = EnvSettings(
            preset, control_interval, action_mode, k_t_max, law, case, reward_weights,
            divergence_penalty, overrides, shield,
        )
        self.render_mode = render_mode
        self.shield = self.settings.shield
        self.preset = self.settings.preset
        self.action_mode = self.settings.action_mode
        self.k_t_max = self.settings.k_t_max
        self.config = self.settings.config
        self.inner_steps = self.settings.inner_steps
        self.control_interval = self.settings.control_interval
        self.action_space = self.settings.action_space
        self.observation_space = self.settings.observation_space

        self._loop: _core.Loop | None = None
        self._law = self.settings.default_law
        self._k_t = 0.0
        self._temperature = 0.0
        self._history: deque[tuple[float, float, float, float]] = deque(maxlen=RENDER_HISTORY)

    # -- Gymnasium API -------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts a new episode; see the class docstring for ``options``."""
        # Everything is checked before the generator is touched.
        law, weights = self.settings.reset_options(options)
        super().reset(seed=check_seed(seed))
        run_seed = int(self.np_random.integers(0, 2**63))
        self._loop = _core.Loop(self.preset, self.settings.overrides, run_seed, weights)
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
        k_t_requested, law = self.settings.decode_one(action, self._law)
        if self.action_mode == "k_t":
            admissible = self.settings.admissible_k_t(law)
        else:
            admissible = self._loop.admissible_k_t(law)
        k_t, shielded = self.settings.shield_one(k_t_requested, admissible)
        raw = self._loop.advance(self.inner_steps, k_t, law)
        steps = max(raw["steps"], 1)
        rms_e = math.sqrt(raw["sum_e_sq"] / steps)
        rms_f = math.sqrt(raw["sum_f_sq"] / steps)
        mean_temperature = raw["sum_temperature"] / steps
        divergence = raw["divergence"]
        self._k_t, self._law = k_t, law
        self._temperature = raw["max_temperature"] if raw["steps"] else 0.0
        terminated = divergence is not None
        reward = self.settings.reward(rms_e, rms_f, terminated)
        truncated = bool(raw["finished"]) and not terminated
        info = interval_info(
            self._loop.time, k_t, law, rms_e, rms_f, raw, mean_temperature,
            self._loop.weight_norm, divergence, k_t_requested, shielded,
        )
        self._history.append((self._loop.time, rms_e, k_t, mean_temperature))
        return self._observation(), float(reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """Draws recent ``rms |e|``, ``kT`` and ``T`` per interval as an RGB array."""
        if self.render_mode != "rgb_array":
            return None
        from lylatherm_env.plotting import render_history

        return render_history(list(self._history))

    # -- snapshots -------------------------------------------------------------------------

    def get_state(self) -> dict[str, Any]:
        """The env's evolving state (run, generator, law, history) as a plain dict;
        :meth:`set_state` continues from it bit-identically. See ``envs.snapshots``.
        """
        return snapshots.pack(self._loop, self._np_random, self._law, self._k_t,
                              self._temperature, list(self._history))

    def set_state(self, state: dict[str, Any]) -> None:
        """Restores a :meth:`get_state` dict (taken from an env with the same arguments).

        Everything is checked first; on error the env is unchanged.
        """
        run, generator, law, k_t, temperature, history = snapshots.unpack(state, self.config)
        self._loop = run
        self._np_random = generator
        self._law, self._k_t, self._temperature = law, k_t, temperature
        self._history.clear()
        self._history.extend(history)

    # -- helpers --------------------------------------------------------------------------

    def _observation(self) -> np.ndarray:
        assert self._loop is not None
        return self.settings.observation(
            self._loop.state, self._loop.desired_state, self._k_t, self._temperature,
            self._loop.weight_norm, self._loop.time,
        )
