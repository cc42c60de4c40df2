"""LyLATherm-v0: choose the temperature of the LyLA-Therm adaptive controller online.

The Lyapunov-based controller of the paper (eq. controller with the update law eq. Developed
Lb-ThNN) runs inside the Rust engine; the agent chooses, once per control interval, the
temperature gain ``kT`` (and optionally the temperature-law coefficients) that set the noise of
the weight update law. What the action means, the reward and the observation are the
:class:`~lylatherm_env.tasks.Task`'s; this module keeps one run and its episode.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from lylatherm_env import _core
from lylatherm_env._validation import as_seed
from lylatherm_env.envs import snapshots
from lylatherm_env.envs.task_settings import TaskSettings
from lylatherm_env.tasks import Task, no_schedule

#: Samples of recent history kept for ``render``.
RENDER_HISTORY = 300

#: The render modes both environments offer.
RENDER_MODES = ("rgb_array",)

#: Why an env whose step Ctrl-C stopped part-way refuses to go on.
INTERRUPTED = ("the last step was interrupted (Ctrl-C) part-way through its control interval, so the "
               "episode no longer lines up with its intervals: call reset()")


def one_thread_per_env(error: RuntimeError) -> RuntimeError:
    """One env stepped by two threads, said plainly.

    PyO3's "Already borrowed" when two threads step one env, said plainly (other errors
    unchanged).
    """
    if "borrowed" in str(error):
        return RuntimeError("this environment is being stepped by another thread: an environment "
                            "is stepped by one thread at a time (use one environment per thread, or "
                            "the batched LyLAThermVectorEnv)")
    return error


def check_render_mode(render_mode: str | None) -> str | None:
    """``render_mode`` if it is None or one of :data:`RENDER_MODES`."""
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise _core.UnknownNameError(f"unknown render_mode {render_mode!r}: allowed None, 'rgb_array'")
    return render_mode


def check_seed(seed: Any, name: str = "seed") -> int | None:
    """``seed`` if it is None or an integer in ``[0, 2**64)`` (what ``reset`` accepts)."""
    return None if seed is None else as_seed(name, seed)


class LyLAThermEnv(TaskSettings, gym.Env[np.ndarray, np.ndarray]):
    """The paper's closed loop as a Gymnasium environment: the agent chooses the temperature online.

    ## Description

    A plant ``x' = f(x) + u`` (by default the paper's five-dimensional plant; ``plant="lorenz"``
    the Lorenz system, ``plant="vdp-ring-<n>"`` a ring of ``n / 2`` Van der Pol oscillators) is
    controlled by the LyLA-Therm adaptive controller: a deep network
    ``Phi(x, theta)`` (995 parameters for the paper's plant) cancels the unknown drift ``f`` while
    its weights follow a Langevin-type stochastic update law whose noise intensity is
    ``sqrt(kT T)`` with temperature ``T = e^T mu``. The Lyapunov controller itself is fixed; the
    agent only chooses the temperature. One environment step advances the loop by a control
    interval (default 0.1 s, 1,000 Euler-Maruyama steps at ``dt = 1e-4``); an episode is the
    paper's 30 s (300 steps). The model is described in ``docs/model.md``.

    ## Action Space

    ``Box(-1, 1, (m,), float32)``, each component mapped affinely to ``[0, max]`` (action ``-1``
    is ``kT = 0``, action ``0`` is ``kT = k_t_max / 2``, action ``1`` is ``kT = k_t_max``):

    | index | `action_mode="k_t"` | `action_mode="k_t+law"` | range after mapping |
    |-------|---------------------|--------------------------|---------------------|
    | 0     | ``kT``              | ``kT``                   | ``[0, k_t_max]``, then shielded |
    | 1     |                     | ``c0``                   | ``[0, 20]``         |
    | 2     |                     | ``cx``                   | ``[0, 0.1]``        |
    | 3     |                     | ``ctheta``               | ``[0, 0.01]``       |
    | 4     |                     | ``ce``                   | ``[0, 1]``          |

    Each component maps affinely from ``[-1, 1]`` onto its range: ``-1`` is ``kT = 0``, ``0``
    is the middle ``k_t_max / 2`` (1.10 for the paper preset's S2 law), ``1`` is ``k_t_max``.
    In ``"k_t"`` mode the law is fixed by ``law`` (default the paper's S2, ``mu = 9 e``).
    An action outside the box, of the wrong shape, or with NaN raises ``ValueError``
    (``lylatherm_env.OutOfRangeError`` / ``ShapeError``) and the state is unchanged; with
    ``clip_actions=True`` finite actions outside the box are clipped into it instead.

    ## Observation Space

    ``Box(low, high, (3n + 4,), float32)`` with finite bounds, ``n`` the plant's dimension
    (``(19,)`` for the paper's plant, ``(13,)`` for the Lorenz system, ``(34,)`` for the ring of
    ``LyLATherm-Ring-v0``):

    <!-- generated by scripts/tools/generate_stubs.py: observation -->
    | index | name | observation | bounds |
    |---|---|---|---|
    | 0 .. n-1 | `e` | tracking error ``e = x - x_d`` | ``±(state_bound + x_d_bar)`` |
    | n .. 2n-1 | `x` | plant state ``x`` as measured (what the controller sees) | ``±state_bound`` |
    | 2n .. 3n-1 | `x_d` | desired state ``x_d`` | ``±x_d_bar`` |
    | 3n | `k_t` | applied ``kT / k_t_max`` over the last interval | ``[0, 1]`` |
    | 3n + 1 | `log_temperature` | ``log1p(T)``, the last interval's largest ``T`` | ``[0, 100]`` (clipped) |
    | 3n + 2 | `theta_norm` | ``|theta| / theta_bar`` | ``[0, sqrt(1 + eps_rel)]`` |
    | 3n + 3 | `time` | ``t / t_f`` | ``[0, 1]`` |
    <!-- end of generated observation -->

    ``x_d_bar`` is the reference's bound (``sqrt(11) = 3.32`` for the paper's trajectory).

    The bounds are what the loop can reach before it counts as diverged (``|x| <= state_bound``,
    1000 by default), hence ``±1003`` for the tracking error, while a run that tracks has entries
    of order 1-3. They are honest limits, not a scale: normalise the observations (SB3's
    ``VecNormalize``, as ``lylatherm train`` does) rather than divide by the box.

    ## Rewards

    Named, weighted terms over the interval just simulated, ``r = -sum_k w_k term_k``
    (``lylatherm_env.tasks.rewards``). By default
    ``r = -(tracking_rms + 0.01 approximation_rms + 100 divergence)``: ``tracking_rms`` and
    ``approximation_rms`` are the RMS of ``|e|`` and of ``|f(x) - Phi(x, theta)|`` over the
    interval's inner steps, ``divergence`` is 1 in the interval in which the loop diverged.
    The other terms are ``tracking`` (mean ``|e|^2``), ``approximation`` (mean
    ``|f - Phi|^2``), ``effort`` (mean ``|u|^2``) and ``chatter`` (mean ``|du/dt|^2``); every
    term's value is in ``info["reward_terms"]``. ``reward_weights`` sets the weights, as a dict
    of terms or as the pair ``(w_tracking_rms, w_approximation_rms)``.

    The scale (action 0, ``kT = k_t_max / 2``, seed 0): in ``LyLATherm-v0`` the median step costs
    -0.06 (most of it ``0.01 approximation_rms``) and the 300-step episode -20; in
    ``LyLATherm-Noisy-v0`` (tracking only) -0.013 and -1.5 over its 100 steps; the first step,
    the transient, costs -0.16 to -0.19. A divergence costs -100 to -200, the price of 5 to 100
    whole episodes, on purpose: a policy that trades a risk of divergence for a little tracking
    loses.

    The reward is bounded on the step in which the loop diverges: there the other terms count
    together at most the divergence penalty ``P``, so that step's reward lies in ``[-2P, -P]``
    (``[-200, -100]`` by default). The same cap holds on a step whose approximation blew up
    without the state diverging (``info["approximation_blown_up"]``: the interval's RMS of
    ``|f - Phi|`` above 100 times the a-priori drift bound inside ``state_bound``, as when the
    weights wind up under an actuator limit); that step's reward lies in ``[-P, 0]``. Every
    other step's reward is the plain sum.

    ## Starting State

    The plant's ``x0`` (the paper's ``[0, -1, 3, -3, 3]``) and Kaiming-normal initial weights
    drawn from a seed that ``reset`` takes from ``self.np_random`` (so ``reset(seed=s)`` fixes the
    episode), or the weights given in ``options["initial_weights"]``.

    ## Episode End

    - Termination: the closed loop diverged (``x`` or ``theta`` not finite, or
      ``|x| > state_bound``); ``info["divergence"]`` says when and why.
    - Truncation: ``t`` reached ``t_f`` (30 s).

    ## Arguments

    ``gymnasium.make("LyLATherm-v0", preset="paper", control_interval=0.1, action_mode="k_t",
    k_t_max=None, law=None, case=None, reward_weights=None, divergence_penalty=None,
    cost_weights=None, render_mode=None, shield="clip", clip_actions=False, **overrides)``: the
    arguments of :class:`lylatherm_env.tasks.Task` plus ``render_mode``; ``overrides`` are engine
    configuration fields (``plant``, ``dt``, ``t_f``, ``k_e``, ``lorenz_rho``, ...; see
    ``lylatherm_env.CONFIG_FIELDS``).

    ``k_t_max`` (the top of the ``kT`` range) defaults to the largest admissible ``kT`` of the
    default law (``docs/model.md`` section 3; 2.2088 for the paper preset's S2 law), or 10 when no
    condition bounds ``kT`` (the zero law).

    ``shield`` guards the Lyapunov certificate. ``"clip"`` (default): each action's ``kT`` is
    lowered, when needed, to just inside the admissible set of its law before it acts
    (``info["shielded"]`` says it was, ``info["k_t_requested"]`` holds what the agent asked).
    ``"report"``: actions act unchanged, ``info["admissible"]`` says whether the certificate
    covers them. ``"off"``: the same as ``"report"``, named for runs that mean to leave the
    admissible set (divergence studies). The a-priori bound behind the set takes
    ``|x| <= state_bound`` and ``|theta| <= sqrt(theta_bar^2 + eps)``, so it is conservative for
    laws with ``cx`` or ``ce`` (the paper's S3 at ``kT = 0.03`` lies outside it) and the paper's
    S4 violates the gain condition at any ``kT > 2.34e-4``.

    ``reset(options=...)`` accepts ``"initial_weights"`` (canonical layout, shape (p,)),
    ``"law"`` (a dict of coefficients) or ``"case"`` (``"S1"``..``"S4"``: its law).

    ``info`` holds, per step, the entries of ``lylatherm_env.tasks.info_entries`` (values
    floats; arrays in the batch). The keys are the same on every step but the one in which the
    loop diverged, so Gymnasium's vector envs can aggregate them:

    <!-- generated by scripts/tools/generate_stubs.py: info -->
    - ``time`` (every step): the time at the interval's end (s).
    - ``k_t`` (every step): the applied ``kT`` (after the shield).
    - ``k_t_requested`` (every step): the ``kT`` the action asked for.
    - ``shielded`` (every step): the shield lowered the requested ``kT``.
    - ``admissible`` (every step): the applied action lies in the certificate's admissible set: the
      necessary part of the gain condition only, no guarantee by itself.
    - ``certificate_level`` (every step): which level of the theorem holds for the applied action: 0
      inadmissible, 1 necessary-only (nothing is guaranteed), 2 certified
      (``lylatherm_env.certificate.LEVELS``; ``docs/model.md`` section 3.2).
    - ``law`` (every step): the applied law: a dict of ``c0``, ``cx``, ``ctheta``, ``ce``.
    - ``rms_e`` (every step): RMS of ``|e|`` over the interval.
    - ``rms_f`` (every step): RMS of ``|f - Phi|`` over the interval.
    - ``episode_rms_e`` (every step): RMS of ``|e|`` over the episode so far.
    - ``episode_rms_f`` (every step): RMS of ``|f - Phi|`` over the episode so far.
    - ``mean_temperature`` (every step): the interval's mean temperature ``T``.
    - ``max_temperature`` (every step): the interval's largest temperature ``T``.
    - ``clamps`` (every step): post-step clamps in the interval.
    - ``projected_steps`` (every step): inner steps in which a projection acted.
    - ``theta_norm`` (every step): ``|theta|`` at the interval's end.
    - ``gain_margin`` (every step): ``b0 - b2`` of the gain condition for the applied action (holds when
      positive; ``docs/model.md`` section 3).
    - ``step_margin`` (every step): ``1 - dt g`` with the law coefficient at its a-priori bound (holds
      when positive).
    - ``step_margin_measured`` (every step): ``1 - dt g`` with the largest law coefficient measured over
      the interval.
    - ``approximation_blown_up`` (every step): the interval's RMS of ``|f - Phi|`` is above
      ``Task.approximation_limit``.
    - ``reward_terms`` (every step): every reward term's value (``lylatherm_env.tasks.rewards``).
    - ``cost`` (every step): the cost of the constrained formulation (``docs/constrained.md``; weights
      ``cost_weights``).
    - ``cost_terms`` (every step): every cost term's value.
    - ``saturated_fraction`` (with ``saturation``): the fraction of the interval's steps in which the
      actuator limit cut ``u``.
    - ``disturbance_norm`` (with ``disturbance_events`` or ``disturbance_noise``): ``|d|``, the plant
      disturbance at the interval's end.
    - ``plant_parameter`` (with ``plant_jumps`` or ``plant_drift``): the changing plant parameter
      (``change_field``) at the interval's end.
    - ``reference_amplitude`` (with ``reference_switches``): the switching reference's amplitude factor
      at the interval's end.
    - ``reference_frequency`` (with ``reference_switches``): the switching reference's frequency factor
      at the interval's end.
    - ``covered`` (under ``certificate_scope="extended"``): the extended certificate covers every active
      ingredient (``docs/model.md`` section 8.4).
    - ``ultimate_error_bound`` (under ``certificate_scope="extended"``): the extended certificate's
      computable ultimate bound of ``|e|``.
    - ``divergence`` (only the step the loop diverged): a dict: ``step``, ``time``, ``reason``.
    <!-- end of generated info -->

    ## Vectorized environment

    ``gymnasium.make_vec("LyLATherm-v0", num_envs=N)`` returns the native batched
    :class:`~lylatherm_env.envs.vector.LyLAThermVectorEnv`, which steps all sub-environments in
    Rust on worker threads; sub-environment ``i`` is bit-identical to this env reset with
    ``seed + i``. ``lylatherm_env.integrations.sb3.LyLAThermVecEnv`` is the same batch as a
    stable-baselines3 ``VecEnv``.

    ## Version History

    - v0: first release. The same v0 gained the Lorenz plant, named reward terms and
      ``info["reward_terms"]``; the paper task's numbers are unchanged.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 10}

    @property  # type: ignore[override]
    def spec(self) -> gym.envs.registration.EnvSpec | None:
        """The env's ``EnvSpec``, with the task's horizon.

        The env's ``EnvSpec``, its ``max_episode_steps`` the task's horizon (``t_f`` in control
        intervals, 300 for the paper's task). The env ends its episodes itself, so ``gym.make``
        adds no ``TimeLimit``; the spec only says how long they are.
        """
        return self.__dict__.get("_spec")

    @spec.setter
    def spec(self, value: gym.envs.registration.EnvSpec | None) -> None:
        if value is not None and value.max_episode_steps is None:
            value = dataclasses.replace(value, max_episode_steps=self.task.horizon)
        self.__dict__["_spec"] = value

    def __init__(self, render_mode: str | None = None, **task_kwargs: Any) -> None:
        self.render_mode = check_render_mode(render_mode)
        #: The task: configuration, action mode, reward, observation, shield.
        self.task = Task(**task_kwargs)
        self.action_space = self.task.action_space
        self.observation_space = self.task.observation_space
        self._simulation: _core.Simulation | None = None
        self._law = self.task.default_law
        self._schedule = no_schedule()
        self._k_t = 0.0
        self._temperature = 0.0
        self._history: deque[tuple[float, float, float, float]] = deque(maxlen=RENDER_HISTORY)
        self._closed = False
        #: Set when Ctrl-C stopped a step part-way (see :meth:`step`); cleared by ``reset``.
        self._interrupted = False

    # -- Gymnasium API -------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts a new episode; see the class docstring for ``options``."""
        # Everything is checked before the generator is touched.
        self._check_open()
        law, weights, x0 = self.task.reset_options(options)
        super().reset(seed=check_seed(seed))
        run_seed = self.task.run_seed(self.np_random)
        self._simulation = _core.Simulation(self.task.config, run_seed, weights, x0)
        self._law = law
        self._schedule = no_schedule()
        self._k_t = 0.0
        self._temperature = 0.0
        self._history.clear()
        self._interrupted = False
        return self._observation(), self.task.reset_info(run_seed, self._simulation.weight_norm)

    def step(
        self, action: Any
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Advances the loop by one control interval holding the chosen temperature.

        A step that Ctrl-C stops part-way has advanced the run by part of an interval; the
        episode is then marked, and ``step`` and ``get_state`` refuse to go on until ``reset``.
        """
        if self._simulation is None:
            self._check_open()
            raise _core.RunFinishedError("call reset() before step()")
        if self._interrupted:
            raise _core.RunFinishedError(INTERRUPTED)
        task, run = self.task, self._simulation
        try:
            k_t, law, schedule = task.decode(task.action.columns(action), self._law, run.time, self._schedule)
            report = run.advance(task.inner_steps, k_t, law, task.shield)
        except KeyboardInterrupt:
            self._interrupted = True
            raise
        except RuntimeError as error:
            raise one_thread_per_env(error) from None
        try:
            return self._finish_step(report, law, schedule)
        except KeyboardInterrupt:
            self._interrupted = True
            raise

    def _finish_step(
        self, report: Any, law: tuple[float, float, float, float], schedule: Any
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        step = self.task.step_of_one_run(report)
        info = step[4]
        self._schedule = schedule
        self._law, self._k_t, self._temperature = law, info["k_t"], info["max_temperature"]
        self._history.append((info["time"], info["rms_e"], info["k_t"], info["mean_temperature"]))
        return step

    def close(self) -> None:
        """Releases the run; ``reset`` and ``step`` then raise ``RunFinishedError``."""
        self._simulation = None
        self._closed = True
        super().close()

    def _check_open(self) -> None:
        if self._closed:
            raise _core.RunFinishedError("the environment is closed: make a new one")

    def _check_not_interrupted(self) -> None:
        if self._interrupted:
            raise _core.RunFinishedError(INTERRUPTED)

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """Draws recent ``rms |e|``, ``kT`` and ``T`` per interval as an RGB array."""
        if self.render_mode != "rgb_array":
            return None
        from lylatherm_env.plotting import render_history

        return render_history(list(self._history))

    # -- snapshots -------------------------------------------------------------------------

    def get_state(self) -> dict[str, Any]:
        """The env's evolving state as a plain dict.

        The env's evolving state (run, generator, law, history) as a plain dict;
        :meth:`set_state` continues from it bit-identically. See ``envs.snapshots``.
        """
        self._check_open()
        self._check_not_interrupted()
        return snapshots.pack(self._simulation, self._np_random, self._law, self._schedule, self._k_t,
                              self._temperature, list(self._history))

    def set_state(self, state: dict[str, Any]) -> None:
        """Restores a :meth:`get_state` dict (taken from an env with the same arguments).

        Everything is checked first; on error the env is unchanged. A closed env stays closed.
        """
        self._check_open()
        run, generator, law, schedule, k_t, temperature, history = snapshots.unpack(state, self.task.config)
        self._interrupted = False
        self._simulation = run
        self._np_random = generator
        self._law, self._schedule, self._k_t, self._temperature = law, schedule, k_t, temperature
        self._history.clear()
        self._history.extend(history)

    # -- helpers --------------------------------------------------------------------------

    def _observation(self) -> np.ndarray:
        assert self._simulation is not None
        return self.task.observe(self._simulation.measured_state, self._simulation.desired_state, self._k_t,
                                 self._temperature, self._simulation.weight_norm, self._simulation.time)
