"""The native batched LyLATherm-v0: N closed loops stepped together in Rust.

``gymnasium.make_vec("LyLATherm-v0", num_envs=N)`` returns :class:`LyLAThermVectorEnv`. Its N
runs live in one ``_core.SimulationBatch``; a step checks the whole batch of actions, then advances
every sub-environment by a control interval on worker threads with the GIL released. Decoding,
reward, observation and info are the :class:`~lylatherm_env.tasks.Task`'s, the same methods the
single environment calls, here on arrays.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from lylatherm_env import _core
from lylatherm_env._validation import as_count
from lylatherm_env.envs import instances as per_slot
from lylatherm_env.envs import vector_arguments
from lylatherm_env.envs.infos import info_of, vector_info
from lylatherm_env.envs.instance_selection import InstanceSelection
from lylatherm_env.envs.lylatherm import (
    INTERRUPTED,
    RENDER_HISTORY,
    RENDER_MODES,
    check_render_mode,
    one_thread_per_env,
)
from lylatherm_env.envs.sub_environment import SubEnvironment, SubEnvironmentAccess
from lylatherm_env.envs.task_settings import TaskSettings
from lylatherm_env.envs.vector_snapshots import VectorSnapshots
from lylatherm_env.limits import memory_limit
from lylatherm_env.presets import law_tuple
from lylatherm_env.tasks import Task, no_schedule, noise_levels
from lylatherm_env.tasks.task import options_dict


class LyLAThermVectorEnv(TaskSettings, InstanceSelection, SubEnvironmentAccess, VectorSnapshots,
                         VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """N LyLATherm-v0 environments stepped together in Rust.

    Everything :class:`~lylatherm_env.LyLAThermEnv` documents (action and observation spaces,
    reward, termination, ``info``) holds per sub-environment. Sub-environment ``i`` is
    bit-identical to a ``LyLAThermEnv`` reset with ``seed + i`` (or ``seed[i]``) and fed the same
    actions, whatever the thread count.

    ## Arguments

    ``LyLAThermVectorEnv(num_envs, threads=None, autoreset_mode=AutoresetMode.NEXT_STEP,
    render_mode=None, max_episode_steps=None, **task_kwargs)``: ``task_kwargs`` are those of
    ``LyLAThermEnv`` (the arguments of :class:`lylatherm_env.tasks.Task`). ``threads`` is the
    number of worker threads (default: one per core, never more than ``num_envs``; 1 steps on the
    calling thread). ``autoreset_mode`` is ``NEXT_STEP`` (default), ``SAME_STEP`` (the final
    observation and info are in ``info["final_obs"]`` / ``info["final_info"]``) or ``DISABLED``
    (reset ended sub-environments with ``reset(options={"reset_mask": mask})``), as Gymnasium's
    enum or its name in any case (``"same_step"``). ``max_episode_steps`` is a horizon in env
    steps: an episode is truncated after that many steps, or at ``t_f``, whichever comes first
    (what ``gym.make(..., max_episode_steps=...)`` does for the single env). ``slot_configs``:
    one configuration per sub-environment (a dict of fields over ``task_kwargs``, or None for
    the env's own; :mod:`lylatherm_env.envs.instances`), each with its own certifier, ``kT``
    range and observation scaling; ``reset(options={"config": ...})`` moves sub-environments
    to other configurations, kept until the next such reset. ``instances``, ``instance_selector``
    and ``obs_context``: an instance set, each reset picking every sub-environment's instance
    (autoresets too; :mod:`lylatherm_env.envs.instance_selection`).

    Bad actions (wrong batch shape, NaN, outside ``[-1, 1]``) raise ``ShapeError`` or
    ``OutOfRangeError`` before any sub-environment moves.

    ``sub_envs`` holds one :class:`SubEnvironment` view per sub-environment (its run, law,
    generator and the shared task).
    """

    metadata = {
        "render_modes": list(RENDER_MODES),
        "render_fps": 10,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        threads: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        slot_configs: Sequence[Mapping[str, Any] | None] | None = None,
        instances: Any = None,
        instance_selector: Any = "round_robin",
        obs_context: Sequence[str] | None = None,
        **task_kwargs: Any,
    ) -> None:
        num_envs = as_count("num_envs", num_envs, low=1)
        if threads is not None:
            threads = as_count("threads", threads, low=1)
        mode = vector_arguments.autoreset_mode(autoreset_mode)
        self.render_mode = check_render_mode(render_mode)
        if max_episode_steps is not None:
            max_episode_steps = as_count("max_episode_steps", max_episode_steps, low=1)
        #: The horizon in env steps (None: the episode ends at ``t_f`` only).
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        #: The shared task: configuration, action mode, reward, observation, shield.
        self.task = Task(**task_kwargs)
        self.num_envs = int(num_envs)
        #: Each slot's task (:mod:`lylatherm_env.envs.instances`).
        self._slots = per_slot.SlotTasks(self.task, task_kwargs, self.num_envs)
        levels = self.task.noise_levels
        if levels is not None and (slot_configs is not None or instances is not None):
            raise _core.OutOfRangeError("slot_configs and instances are not allowed with noise_levels: the task "
                                        "draws each slot's")
        self._draws = None if levels is None else [noise_levels.NoiseLevelDraw(levels) for _ in range(self.num_envs)]
        initial = {} if slot_configs is None else self._slots.requested(
            list(slot_configs), range(self.num_envs), self.num_envs)
        if slot_configs is not None and instances is not None:
            raise _core.OutOfRangeError("give either slot_configs or instances, not both")
        context_space = self._setup_instances(self._slots, self.num_envs, instances, instance_selector, obs_context)
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        # The batch first: it refuses a request above the memory limit before anything is allocated.
        self._batch = _core.SimulationBatch(self.task.config, self.num_envs, threads or 0, memory_limit())
        self.single_action_space = self.task.action_space
        self.single_observation_space = context_space or self.task.observation_space
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.threads = self._batch.threads
        n = self.num_envs
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._laws = np.tile(np.array(self.task.default_law, dtype=np.float64), (n, 1))
        self._schedules = no_schedule(n)
        self._times = np.zeros(n)
        self._k_t = np.zeros(n)
        self._temperature = np.zeros(n)
        self._started = np.zeros(n, dtype=bool)
        self._autoreset = np.zeros(n, dtype=bool)
        self._episode_steps = np.zeros(n, dtype=np.int64)
        self._observations = np.zeros((n, self.single_observation_space.shape[0]), np.float32)
        self._histories: list[deque[tuple[float, float, float, float]]] = [
            deque(maxlen=RENDER_HISTORY) for _ in range(n)
        ]
        self.sub_envs = tuple(SubEnvironment(self, i) for i in range(n))
        for i, (slot_task, fields) in initial.items():
            self._slots.assign(i, slot_task, fields)
            self._laws[i] = slot_task.default_law
        #: Set when Ctrl-C stopped a step part-way; cleared by a reset of every sub-environment.
        self._interrupted = False

    # -- Gymnasium VectorEnv API -----------------------------------------------------------

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Resets every sub-environment, or those in ``options["reset_mask"]``.

        ``seed``: None, an int (sub-environment ``i`` gets ``seed + i``) or one seed per
        sub-environment. ``options["config"]``: one configuration (a dict of fields, ``{}`` for
        the env's own) for every sub-environment reset, or a list of ``num_envs`` entries (a dict,
        or None to keep that sub-environment's). Other ``options`` are those of
        ``LyLAThermEnv.reset`` and apply to every sub-environment reset, checked against each
        one's configuration. Everything is checked before any run is touched; an error about a
        configuration names the slot and the field.
        """
        n = self.num_envs
        self._check_open()
        seeds = vector_arguments.seeds(seed, n)
        options = options_dict(options)
        mask = np.ones(n, dtype=bool)
        if "reset_mask" in options:
            mask = options.pop("reset_mask")
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (n,):
                raise _core.ShapeError(
                    f"options['reset_mask'] must be a bool array of shape ({n},), got "
                    f"{getattr(mask, 'dtype', type(mask).__name__)} {getattr(mask, 'shape', '')}"
                )
            if not mask.any():
                raise _core.OutOfRangeError("options['reset_mask'] has no True entry")
        indices = np.flatnonzero(mask)
        options = self._instance_options(options, indices.tolist(), seeds)  # instances: each slot's
        drawn = noise_levels.draw_slots(self._draws, options, seeds, indices.tolist(), n)  # or the task's own
        moves = self._slots.requested(options.pop("config"), indices.tolist(), n) if "config" in options else {}
        requests = {}
        for i in indices.tolist():
            slot_task = moves[i][0] if i in moves else self._slots.tasks[i]
            try:
                requests[i] = slot_task.reset_options(options)
            except ValueError as error:
                raise per_slot.slot_error(i, error) from None
        if self._interrupted and not mask.all():
            raise _core.RunFinishedError(INTERRUPTED.replace("call reset()", "call reset() on every sub-environment"))
        infos: dict[str, Any] = {}
        for i in indices.tolist():
            if i in moves:
                self._slots.assign(i, *moves[i])
            self._commit(i)
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
            infos = self._add_info(infos, self._reset_one(i, *requests[i]), i)
        for i, (rng, _) in drawn.items():
            self._draws[i].commit(rng)  # type: ignore[index]
        self._observe_states(indices)
        self._interrupted = False
        return self._observations.copy(), infos

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Advances every sub-environment by one control interval (see the class docstring).

        A step that Ctrl-C stops part-way marks the batch: ``step`` and ``get_state`` then
        refuse to go on until every sub-environment is reset.
        """
        self._check_open()
        if self._interrupted:
            raise _core.RunFinishedError(INTERRUPTED)
        try:
            return self._step(actions)
        except KeyboardInterrupt:
            self._interrupted = True
            raise

    def _step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        n, task = self.num_envs, self.task
        if not self._started.all():
            missing = np.flatnonzero(~self._started).tolist()
            raise _core.RunFinishedError(f"call reset() before step(): sub-environments {missing}")
        columns = task.action.columns(actions, batch=n)
        if self.autoreset_mode == AutoresetMode.DISABLED and self._autoreset.any():
            over = np.flatnonzero(self._autoreset).tolist()
            raise _core.RunFinishedError(
                f"sub-environments {over} have ended; reset them with "
                "reset(options={'reset_mask': mask}) (autoreset_mode=DISABLED)"
            )
        held = tuple(self._laws[:, j] for j in range(4))
        kinds = self._slots.stacked()  # one task over every slot, but for rare batches
        whole = len(kinds) == 1
        if whole:
            stepping = kinds[0][0]
            k_t, law, schedules = stepping.decode(columns, held, self._times, self._schedules)  # type: ignore[arg-type]
            laws = np.column_stack(law)
        else:
            k_t, laws, schedules = per_slot.decode(kinds, columns, held, self._times, self._schedules)
        stepped = ~self._autoreset if self.autoreset_mode == AutoresetMode.NEXT_STEP else np.ones(n, bool)
        rewards = np.zeros(n)
        terminations = np.zeros(n, dtype=bool)
        truncations = np.zeros(n, dtype=bool)
        infos: dict[str, Any] = {}
        if stepped.any():
            try:
                report = self._batch.advance(task.inner_steps, np.ascontiguousarray(k_t, np.float64),
                                             laws, stepped, task.shield)
            except RuntimeError as error:
                raise one_thread_per_env(error) from None
            diverged = report.diverged & stepped
            if whole:
                reward, step_info = stepping.outcome(report)
                observed = stepping.observe_report(report)
            else:
                reward, observed, parts = per_slot.outcome(kinds, report, n)
            rewards[stepped] = reward[stepped]
            terminations[:] = diverged
            truncations[:] = report.finished & ~diverged & stepped
            self._episode_steps[stepped] += 1
            if self.max_episode_steps is not None:
                truncations |= (self._episode_steps >= self.max_episode_steps) & ~diverged & stepped
            self._laws[stepped] = laws[stepped]
            self._schedules[stepped] = schedules[stepped]
            self._times[stepped] = report.time[stepped]
            self._k_t[stepped] = report.k_t[stepped]
            self._temperature[stepped] = report.max_temperature[stepped]
            self._observations[stepped] = observed[stepped]
            ended = terminations | truncations
            # Gymnasium's convention: an env reset in this step reports its reset info instead.
            shown = stepped & ~ended if self.autoreset_mode == AutoresetMode.SAME_STEP else stepped
            infos = vector_info(step_info, shown, diverged) if whole else per_slot.vector_infos(
                parts, shown, diverged)
            self._record_history(report, stepped)
            if self.autoreset_mode == AutoresetMode.SAME_STEP:
                full = vector_info(step_info, stepped, diverged) if whole else per_slot.vector_infos(
                    parts, stepped, diverged)
                for i in np.flatnonzero(ended).tolist():
                    final = {"final_obs": self._observations[i].copy(), "final_info": info_of(full, i)}
                    infos = self._add_info(infos, final, i)
        ended = terminations | truncations
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            to_reset = np.flatnonzero(self._autoreset)
        elif self.autoreset_mode == AutoresetMode.SAME_STEP:
            to_reset = np.flatnonzero(ended)
        else:
            to_reset = np.zeros(0, dtype=np.intp)
        for i in to_reset.tolist():
            if self._draws is not None:  # the task's own draw of the next episode's instance
                rng, level = self._draws[i].propose(None)
                self._slots.assign(i, *self._slots.task_for(i, noise_levels.instance_of(level)))
                self._draws[i].commit(rng)
            else:
                self._next_instance(i)
            infos = self._add_info(infos, self._reset_one(i, self._slots.tasks[i].default_law, None, None), i)
        self._observe_states(to_reset)
        self._autoreset = ended if self.autoreset_mode != AutoresetMode.SAME_STEP else np.zeros(n, bool)
        return self._observations.copy(), rewards, terminations, truncations, infos

    def _check_open(self) -> None:
        if self.closed:
            raise _core.RunFinishedError("the environment is closed: make a new one")

    def close_extras(self, **kwargs: Any) -> None:
        """Releases the batch, and with it its worker threads, at once (not at garbage collection)."""
        self._batch = None  # type: ignore[assignment]

    def render(self) -> tuple[np.ndarray | None, ...] | None:  # type: ignore[override]
        """One frame per sub-environment (``render_mode="rgb_array"``), else None."""
        if self.render_mode != "rgb_array":
            return None
        return tuple(self.render_of(i) for i in range(self.num_envs))

    # -- internals -------------------------------------------------------------------------

    # -- one sub-environment, for its view (:class:`SubEnvironment`) ------------------------

    def np_random_of(self, index: int) -> np.random.Generator:
        """Sub-environment ``index``'s Gymnasium generator (made on first use, unseeded)."""
        if self._rngs[index] is None:
            self._rngs[index], _ = seeding.np_random(None)
        return self._rngs[index]  # type: ignore[return-value]

    def _reset_one(self, i: int, law: Any, weights: np.ndarray | None,
                   x0: np.ndarray | None) -> dict[str, Any]:
        """Starts run ``i`` afresh, exactly as ``LyLAThermEnv.reset`` does."""
        run_seed = self.task.run_seed(self.np_random_of(i))
        slot_task = self._slots.tasks[i]
        self._batch.reset(i, run_seed, weights, x0, slot_task.config)
        self._laws[i] = law
        self._schedules[i] = no_schedule()
        self._times[i] = 0.0
        self._k_t[i] = 0.0
        self._temperature[i] = 0.0
        self._started[i] = True
        self._autoreset[i] = False
        self._episode_steps[i] = 0
        self._histories[i].clear()
        run = self._batch.get(i)
        assert run is not None
        info = self.instance_info(i, self.task.reset_info(run_seed, run.weight_norm))
        if self._draws is not None:
            info["instance"] = dict(self._slots.fields[i])
        return info

    def _observe_states(self, indices: np.ndarray) -> None:
        """Refreshes the observations of ``indices`` from their runs' current states."""
        if len(indices) == 0:
            return
        states = self._batch.states()
        for task, slots in self._slots.groups(indices):
            self._observations[slots] = task.observe(
                states.x_measured[slots], states.x_d[slots], self._k_t[slots],
                self._temperature[slots], states.theta_norm[slots], states.time[slots],
            )

    def _record_history(self, report: Any, stepped: np.ndarray) -> None:
        times, rms, k_t = report.time.tolist(), report.rms_e.tolist(), report.k_t.tolist()
        temperatures = report.mean_temperature.tolist()
        for i in np.flatnonzero(stepped).tolist():
            self._histories[i].append((times[i], rms[i], k_t[i], temperatures[i]))

    def render_of(self, index: int) -> np.ndarray | None:
        """Sub-environment ``index``'s frame (``render_mode="rgb_array"``), else None."""
        if self.render_mode != "rgb_array":
            return None
        from lylatherm_env.plotting import render_history

        return render_history(list(self._histories[index]))

    def task_of(self, index: int) -> Task:
        """Sub-environment ``index``'s task (its configuration's; the env's own by default)."""
        return self._slots.tasks[index]

    def law_of(self, index: int) -> tuple[float, ...]:
        """The law sub-environment ``index`` holds in ``action_mode="k_t"``."""
        return tuple(self._laws[index].tolist())

    def set_law_of(self, index: int, law: Any) -> None:
        """Sets the law sub-environment ``index`` holds (a mapping or a 4-tuple, checked)."""
        self._laws[index] = law_tuple(law)

    def k_t_of(self, index: int) -> float:
        """The ``kT`` sub-environment ``index`` applied over its last interval."""
        return float(self._k_t[index])

    def run_of(self, index: int) -> _core.Simulation | None:
        """A copy of sub-environment ``index``'s run, or None before its first reset."""
        return self._batch.get(index)
