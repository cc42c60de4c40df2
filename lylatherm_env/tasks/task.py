"""The task of a LyLATherm environment: everything but the engine's state.

A :class:`Task` holds the validated configuration, the action mode, the reward, the
observation layout, the shield and the control interval. The single environment and the
batched one each hold a Task and call the same methods: :meth:`Task.decode`,
:meth:`Task.observe`, :meth:`Task.outcome` (the reward and ``info``), with floats for one run and arrays
for a batch. The engine applies the shield and decides the certificate; a Task never
re-derives them.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from lylatherm_env import _core
from lylatherm_env._validation import as_float_array, as_real
from lylatherm_env.plants import Plant
from lylatherm_env.presets import LAW_FIELDS, case_action, check_preset, law_tuple
from lylatherm_env.tasks import fast_path, info_entries
from lylatherm_env.tasks.actions import ACTION_MODES, ActionMode, Law
from lylatherm_env.tasks.costs import Cost
from lylatherm_env.tasks.noise_levels import check_levels
from lylatherm_env.tasks.observations import ObservationLayout
from lylatherm_env.tasks.rewards import Reward

#: The ``shield`` modes: clip actions into the admissible set, only report, or neither.
SHIELDS = ("clip", "report", "off")

#: ``k_t_max`` when no condition bounds ``kT`` (a law that is identically zero).
K_T_CAP = 10.0

#: The largest ``k_t_max`` a task takes (given, or the admissible ``kT`` capped at it).
K_T_MAX_LIMIT = 1e6

#: Simulated time per environment step when none is given (s).
DEFAULT_CONTROL_INTERVAL = 0.1

def any_true(flags: Any) -> bool:
    """Whether a flag, or any flag of an array, is set.

    Whether a flag (one run) or any flag of an array (a batch) is set (``np.any`` costs
    microseconds on a plain bool).
    """
    return flags if isinstance(flags, bool) else bool(flags.any())


#: The keys ``reset(options=...)`` accepts (besides the vector env's ``reset_mask``).
RESET_OPTIONS = ("initial_weights", "law", "case", "x0")


def options_dict(options: Any) -> dict[str, Any]:
    """``reset``'s ``options`` as a new dict.

    ``reset``'s ``options`` as a new dict: None gives ``{}``, anything but a mapping raises
    ``WrongTypeError``.
    """
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise _core.WrongTypeError(f"options must be a dict (of {', '.join(RESET_OPTIONS)}), got {options!r}")
    return dict(options)


class Task:
    """The validated arguments of a LyLATherm environment and the formulas they fix.

    Args:
        preset: ``"paper"`` or ``"published-code"``.
        control_interval: simulated time per environment step (s), rounded to whole ``dt``
            (default 0.1).
        action_mode: ``"k_t"`` or ``"k_t+law"`` (:mod:`lylatherm_env.tasks.actions`).
        k_t_max: top of the ``kT`` range; default the largest admissible ``kT`` of the default
            law, or 10 when nothing bounds it.
        law: the law held in ``"k_t"`` mode (``{"c0", "cx", "ctheta", "ce"}``).
        case: ``"S1"``..``"S4"``: the held law of a paper case (default S2).
        reward_weights: ``{term: weight}`` (:mod:`lylatherm_env.tasks.rewards`) or ``(w_e, w_f)``.
        cost_weights: ``{term: weight}`` of the cost signal (:mod:`lylatherm_env.tasks.costs`;
            default one unit per interval outside the admissible set or with the approximation
            blown up).
        divergence_penalty: weight of the ``divergence`` term (default 100).
        shield: ``"clip"``, ``"report"`` or ``"off"``.
        clip_actions: clip finite actions outside ``[-1, 1]`` into the box (for policies that
            sample outside it) instead of raising.
        noise_levels: draw each episode's ``sensor_noise_std`` from these levels
            (:mod:`lylatherm_env.tasks.noise_levels`; the envs do the draw), or None.
        instances, instance_selector, obs_context: the environment's instance set, its selector
            and its visible context (:mod:`lylatherm_env.envs.instance_selection`), which the envs
            act on: a Task keeps them in ``instance_arguments`` and acts on none, so that every
            environment argument builds a Task (``Task(**env_kwargs)``, as the learning tools do).
        overrides: engine configuration fields (``lylatherm_env.CONFIG_FIELDS``).
        **more_overrides: more configuration fields, as keywords.
    """

    def __init__(
        self,
        preset: str = "paper",
        control_interval: float | None = None,
        action_mode: str = "k_t",
        k_t_max: float | None = None,
        law: dict[str, float] | None = None,
        case: str | None = None,
        reward_weights: dict[str, float] | tuple[float, float] | None = None,
        divergence_penalty: float | None = None,
        cost_weights: dict[str, float] | None = None,
        shield: str = "clip",
        clip_actions: bool = False,
        noise_levels: Sequence[float] | None = None,
        instances: Any = None,
        instance_selector: Any = "round_robin",
        obs_context: Any = None,
        overrides: dict[str, Any] | None = None,
        **more_overrides: Any,
    ) -> None:
        self.preset = check_preset(preset)
        if action_mode not in ACTION_MODES:
            raise _core.UnknownNameError(
                f"unknown action_mode {action_mode!r}: allowed {', '.join(repr(m) for m in ACTION_MODES)}"
            )
        if shield not in SHIELDS:
            raise _core.UnknownNameError(
                f"unknown shield {shield!r}: allowed {', '.join(repr(m) for m in SHIELDS)}"
            )
        self.shield = shield
        #: The levels each episode's ``sensor_noise_std`` is drawn from (None: no draw).
        self.noise_levels = check_levels(noise_levels)
        #: The environment's instance arguments (the envs act on them; ``{}`` without an instance set).
        self.instance_arguments: dict[str, Any] = {} if instances is None else {
            "instances": instances, "instance_selector": instance_selector, "obs_context": obs_context}
        if case is not None and law is not None:
            raise _core.OutOfRangeError("give either case or law, not both")
        self.default_law: Law = law_tuple(law if law is not None else case_action(case or "S2")[1])
        self.overrides = {**(overrides or {}), **more_overrides}
        if isinstance(self.overrides.get("plant"), Mapping):  # a declared plant as data (training.json)
            self.overrides["plant"] = Plant.from_dict(self.overrides["plant"])
        self.config = _core.resolve_config(self.preset, self.overrides)
        #: The largest admissible ``kT`` of the default law (``docs/model.md``, section 3).
        self.admissible_k_t_max = _core.admissible_k_t_for(self.config, self.default_law)
        if shield == "clip" and self.admissible_k_t_max < 0:
            raise _core.OutOfRangeError(
                f"no kT is admissible for the law {dict(zip(LAW_FIELDS, self.default_law))} under "
                "this configuration (dt * k_e >= 1, or sigma/2 or k_e/2 <= certificate_rate): "
                "fix the configuration or use shield='report' or 'off'"
            )
        if k_t_max is None:
            admissible = self.admissible_k_t_max
            # A configuration whose admissible kT runs past the range a kT may take (a tiny dt)
            # gets the top of that range, not an error about a field nobody set.
            k_t_max = min(admissible, K_T_MAX_LIMIT) if 0.0 < admissible < math.inf else K_T_CAP
        self.k_t_max = as_real("k_t_max", k_t_max, 1e-12, K_T_MAX_LIMIT)
        if not isinstance(clip_actions, (bool, np.bool_)):
            raise _core.WrongTypeError(f"clip_actions must be True or False, got {clip_actions!r}")
        self.action: ActionMode = ACTION_MODES[action_mode](self.k_t_max, bool(clip_actions))
        self.action_mode = action_mode
        dt, t_f = self.config.dt, self.config.t_f
        if t_f < dt:
            raise _core.OutOfRangeError(f"t_f = {t_f:g} is out of range: allowed at least one Euler step, "
                                        f"dt = {dt:g}")
        if control_interval is None:
            if t_f < DEFAULT_CONTROL_INTERVAL:
                raise _core.OutOfRangeError(
                    f"t_f = {t_f:g} is shorter than the default control_interval = {DEFAULT_CONTROL_INTERVAL:g}: "
                    f"allowed t_f >= {DEFAULT_CONTROL_INTERVAL:g}, or give control_interval in [{dt:g}, {t_f:g}]")
            control_interval = DEFAULT_CONTROL_INTERVAL
        interval = as_real("control_interval", control_interval, dt, t_f)
        #: Inner Euler-Maruyama steps per environment step.
        self.inner_steps = max(1, round(interval / dt))
        self.control_interval = self.inner_steps * dt
        #: Environment steps in an episode that does not diverge: the run's inner steps in
        #: intervals of ``inner_steps`` (the last one shorter when they do not divide).
        self.horizon = -(-self.config.steps // self.inner_steps)
        self.reward = Reward(reward_weights, divergence_penalty, dt)
        #: The cost signal of the constrained formulation (``info["cost"]``, ``info["cost_terms"]``).
        self.cost = Cost(cost_weights, self.admissible_k_t_of)
        certificate = _core.certify(self.config, 0.0, self.default_law)
        #: Above this interval RMS of ``|f - Phi|`` the approximation has blown up
        #: (``Certificate.approximation_limit``: 100 times the drift bound inside the state bound).
        self.approximation_limit = certificate.approximation_limit
        #: Whether the shield uses the certificate extended to the ingredients (docs/model.md, 8.4).
        self.extended_certificate = self.config.certificate_scope == "extended"
        self.observation = ObservationLayout(
            self.config.dimension, self.config.state_bound, certificate.reference_bound,
            self.k_t_max, self.config.theta_bar, self.config.eps_rel, self.config.t_f,
        )
        self.action_space = self.action.space
        self.observation_space = self.observation.space
        self._check_initial_weights_fit()
        #: The scenario ingredients and modifications that are on, as the engine reports them.
        self.ingredients = tuple(certificate.ingredients)
        #: The ``info`` entries of every step (``lylatherm_env.tasks.info_entries``).
        self.info_entries = info_entries.present(self.ingredients, self.extended_certificate)
        self._info = info_entries.info_function(self.info_entries)
        self._diverged_info = info_entries.info_function(
            [e for e in info_entries.ENTRIES if e.when == "diverged"])
        #: One run's step in one function (``lylatherm_env.tasks.fast_path``); None where the
        #: observation's bounds reach past float32 (its values are clipped on the general path).
        self._one_run_step = None if self.observation.clipped else fast_path.one_run_step(
            self.reward.block, self.cost.block, self.observation.one_run_block, self.info_entries)

    def admissible_k_t_of(self, law: tuple[float, float, float, float]) -> float:
        """The largest admissible ``kT`` of ``law`` under this task's configuration."""
        return _core.admissible_k_t_for(self.config, law)

    @property
    def formulas(self) -> tuple[Any, ...]:
        """What fixes the step's formulas but not their numbers: tasks with equal ones stack.

        The task's class, the action mode, the reward's and the cost's weights, the ``info``
        entries, the observation's layout and the interval (:meth:`stacked`).
        """
        return (type(self), self.action_mode, self.action.clip, tuple(self.reward.weights.items()), self.reward.dt,
                tuple(self.cost.weights.items()), tuple(e.name for e in self.info_entries), self.observation.clipped,
                self.observation_space.shape, self.inner_steps, self.shield)

    def stacked(self, tasks: Sequence[Task]) -> Task:
        """One task that steps a batch whose row ``i`` runs ``tasks[i]``, in one pass.

        The slots of a vector env with several configurations (``lylatherm_env.envs.instances``):
        :meth:`decode`, :meth:`outcome` and :meth:`observe_report` of the result evaluate each
        formula once over every row, with each task's numbers as arrays: the top of the ``kT``
        range (the action mode's and the observation's), the approximation limit, the
        observation's constants and each row's admissible ``kT`` (the cost's limit). The formulas
        are elementwise, so row ``i`` has the bits ``tasks[i]`` gives on its own. Every task must
        have this one's :attr:`formulas`; the result is for stepping only (its configuration is
        this task's). ``tasks`` all this task: this task itself.
        """
        if all(task is self for task in tasks):
            return self
        if any(task.formulas != self.formulas for task in tasks):
            raise ValueError("tasks with other step formulas than this one's do not stack")
        out = copy.copy(self)
        out.k_t_max = np.array([task.k_t_max for task in tasks])  # type: ignore[assignment]
        out.action = self.action.stacked(out.k_t_max)  # type: ignore[arg-type]
        out.approximation_limit = np.array([task.approximation_limit for task in tasks])  # type: ignore[assignment]
        out.cost = self.cost.stacked([task.cost for task in tasks])
        out.observation = self.observation.stacked([task.observation for task in tasks])
        out._one_run_step = None
        return out

    def _check_initial_weights_fit(self) -> None:
        """Refuses a projection ball too small for the initial weights.

        Refuses, at construction, a projection ball too small for the Kaiming initial weights
        (``theta_bar``, or ``weight_scale_range``'s top scale): otherwise every ``reset`` would
        fail. The draw of seed 0 at the largest scale is checked (the norm of ``p`` Kaiming
        normals varies by about ``1/sqrt(2p)`` between seeds); networks of more than a million
        parameters are left to ``reset``, whose error names the same fields.
        """
        config = self.config
        if config.parameter_count > 1_000_000:
            return
        low, high = config.weight_scale_range
        worst = config if low == high else _core.resolve_config(
            self.preset, {**self.overrides, "weight_scale_range": (high, high)})
        _core.Simulation(worst, 0, None, None)  # the engine's error names theta_bar and weight_scale_range

    # -- one interval (floats for one run, arrays for a batch) -----------------------------

    def decode(self, columns: list[Any], held_law: Law, time: Any,
               schedule: np.ndarray) -> tuple[Any, Law, np.ndarray]:
        """The ``(kT, law, schedule)`` the action columns request.

        ``(kT, law, schedule)`` requested by checked action columns at the interval's start
        ``time`` (see ``ActionMode.columns`` and ``ActionMode.decode``).
        """
        return self.action.decode(columns, held_law, time, schedule)

    def observe(self, x: Any, x_d: Any, k_t: Any, temperature: Any, theta_norm: Any,
                time: Any) -> np.ndarray:
        """The observation (see :class:`~lylatherm_env.tasks.observations.ObservationLayout`)."""
        return self.observation(x, x_d, k_t, temperature, theta_norm, time)

    def observe_report(self, report: Any) -> np.ndarray:
        """The observation after an interval.

        The observation after an interval, from its report (the measured state: under sensor
        noise the agent sees what the controller sees).
        """
        return self.observation.of_report(report)

    def outcome(self, report: Any) -> tuple[Any, dict[str, Any]]:
        """The reward and the ``info`` of one interval.

        The reward and the ``info`` of one interval, from its report: the reward
        (:class:`~lylatherm_env.tasks.rewards.Reward`, bounded also where the approximation blew
        up) and ``info``'s entries (:mod:`~lylatherm_env.tasks.info_entries`: the applied and
        requested action, what the shield and the certificate said, the interval's metrics,
        every reward and cost term; ``divergence`` only when the loop diverged). Floats for one
        run, arrays for a batch.
        """
        blown_up = self.approximation_blown_up(report)
        reward, reward_terms = self.reward(report, capped=blown_up)
        cost, cost_terms = self.cost(report, blown_up)
        info = self._info.function(report, blown_up, reward_terms, cost, cost_terms)
        if any_true(report.diverged):
            info.update(self._diverged_info.function(report, blown_up, reward_terms, cost, cost_terms))
        return reward, info

    def step_of_one_run(self, report: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One run's interval report as a step's outcome.

        ``(observation, reward, terminated, truncated, info)`` of one run's interval report
        (``IntervalReport``): the fast path of :mod:`~lylatherm_env.tasks.fast_path` where it
        applies, else :meth:`outcome` and :meth:`observe_report` (the same bits).
        """
        diverged = report.diverged
        if self._one_run_step is not None and not diverged and not self.approximation_blown_up(report):
            return self._one_run_step.function(report, self.cost.law_limit)  # type: ignore[no-any-return]
        reward, info = self.outcome(report)
        return self.observe_report(report), float(reward), diverged, report.finished and not diverged, info

    def approximation_blown_up(self, report: Any) -> Any:
        """Whether the approximation blew up in the interval.

        Whether the interval's RMS of ``|f - Phi|`` is above :attr:`approximation_limit` in a
        run that has not diverged (a bool for one run, an array for a batch).
        """
        rms_f = report.rms_f
        if isinstance(rms_f, float):  # one run: plain floats, no array machinery on the step's path
            return (rms_f > self.approximation_limit or rms_f == math.inf) and not report.diverged
        rms_f = np.asarray(rms_f)
        blown = (rms_f > self.approximation_limit) | np.isinf(rms_f)
        blown = blown & ~np.asarray(report.diverged)
        return bool(blown) if blown.ndim == 0 else blown

    # -- episodes --------------------------------------------------------------------------

    def reset_options(
        self, options: dict[str, Any] | None
    ) -> tuple[Law, np.ndarray | None, np.ndarray | None]:
        """The law, initial weights and initial state ``reset(options=...)`` asks for.

        The law, initial weights and initial state that ``reset(options=...)`` asks for
        (checked before anything changes).
        """
        options = options_dict(options)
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
            weights = as_float_array("initial_weights", weights, (self.config.parameter_count,))
        x0 = options.get("x0")
        if x0 is not None:
            x0 = as_float_array("x0", x0, (self.config.dimension,))
            self.config.check_initial_state(x0)  # the engine's check, before any state changes
        return law, weights, x0

    @staticmethod
    def run_seed(np_random: np.random.Generator) -> int:
        """The seed of the next run, drawn from an environment's generator."""
        return int(np_random.integers(0, 2**63))

    @staticmethod
    def reset_info(run_seed: int, theta_norm: float) -> dict[str, Any]:
        """The ``info`` of a reset."""
        return {"time": 0.0, "run_seed": run_seed, "theta_norm": theta_norm}
