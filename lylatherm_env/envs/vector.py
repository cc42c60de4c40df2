"""The native batched LyLATherm-v0: N closed loops stepped together in Rust.

``gymnasium.make_vec("LyLATherm-v0", num_envs=N)`` returns :class:`LyLAThermVectorEnv`. Its N
runs live in one ``_core.SimulationBatch``; a step checks the whole batch of actions, then advances
every sub-environment by a control interval on worker threads with the GIL released. Decoding,
reward, observation and info are the :class:`~lylatherm_env.tasks.Task`'s, the same methods the
single environment calls, here on arrays.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from lylatherm_env import _core
from lylatherm_env._validation import as_count
from lylatherm_env.envs import snapshots
from lylatherm_env.envs.infos import info_of, vector_info
from lylatherm_env.envs.lylatherm import (
    INTERRUPTED,
    RENDER_HISTORY,
    RENDER_MODES,
    check_render_mode,
    check_seed,
    one_thread_per_env,
)
from lylatherm_env.envs.sub_environment import SubEnvironment, SubEnvironmentAccess
from lylatherm_env.envs.task_settings import TaskSettings
from lylatherm_env.limits import memory_limit
from lylatherm_env.presets import law_tuple
from lylatherm_env.tasks import Task, no_schedule
from lylatherm_env.tasks.task import options_dict


class LyLAThermVectorEnv(TaskSettings, SubEnvironmentAccess, VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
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
    (what ``gym.make(..., max_episode_steps=...)`` does for the single env).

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
        **task_kwargs: Any,
    ) -> None:
        num_envs = as_count("num_envs", num_envs, low=1)
        if threads is not None:
            threads = as_count("threads", threads, low=1)
        try:
            if isinstance(autoreset_mode, str) and not isinstance(autoreset_mode, AutoresetMode):
                mode = AutoresetMode(AutoresetMode.__members__.get(autoreset_mode.upper(), autoreset_mode))
            else:
                mode = AutoresetMode(autoreset_mode)
        except ValueError:
            allowed = ", ".join(repr(m.value) for m in AutoresetMode)
            raise _core.UnknownNameError(
                f"unknown autoreset_mode {autoreset_mode!r}: allowed {allowed}"
            ) from None
        self.render_mode = check_render_mode(render_mode)
        if max_episode_steps is not None:
            max_episode_steps = as_count("max_episode_steps", max_episode_steps, low=1)
        #: The horizon in env steps (None: the episode ends at ``t_f`` only).
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        #: The shared task: configuration, action mode, reward, observation, shield.
        self.task = Task(**task_kwargs)
        self.num_envs = int(num_envs)
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        # The batch first: it refuses a request above the memory limit before anything is allocated.
        self._batch = _core.SimulationBatch(self.task.config, self.num_envs, threads or 0, memory_limit())
        self.single_action_space = self.task.action_space
        self.single_observation_space = self.task.observation_space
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
        sub-environment. Other ``options`` are those of ``LyLAThermEnv.reset`` and apply to
        every sub-environment reset. Everything is checked before any run is touched.
        """
        n = self.num_envs
        self._check_open()
        seeds = self._seeds(seed)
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
        law, weights, x0 = self.task.reset_options(options)
        if self._interrupted and not mask.all():
            raise _core.RunFinishedError(INTERRUPTED.replace("call reset()", "call reset() on every sub-environment"))
        indices = np.flatnonzero(mask)
        infos: dict[str, Any] = {}
        for i in indices.tolist():
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
            infos = self._add_info(infos, self._reset_one(i, law, weights, x0), i)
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
        k_t, law, schedules = task.decode(columns, held, self._times, self._schedules)  # type: ignore[arg-type]
        laws = np.column_stack(law)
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
            reward, step_info = task.outcome(report)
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
            self._observations[stepped] = task.observe_report(report)[stepped]
            ended = terminations | truncations
            # Gymnasium's convention: an env reset in this step reports its reset info instead.
            shown = stepped & ~ended if self.autoreset_mode == AutoresetMode.SAME_STEP else stepped
            infos = vector_info(step_info, shown, diverged)
            self._record_history(report, stepped)
            if self.autoreset_mode == AutoresetMode.SAME_STEP:
                full = vector_info(step_info, stepped, diverged)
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
            infos = self._add_info(infos, self._reset_one(i, task.default_law, None, None), i)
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

    # -- snapshots -------------------------------------------------------------------------

    def get_state(self) -> dict[str, Any]:
        """Every sub-environment's state and the batch's own; :meth:`set_state` continues from it."""
        self._check_open()
        if self._interrupted:
            raise _core.RunFinishedError(INTERRUPTED)
        return {
            "version": snapshots.STATE_VERSION,
            "sub_envs": [self.state_of(i) for i in range(self.num_envs)],
            "started": self._started.tolist(),
            "autoreset": self._autoreset.tolist(),
            "episode_steps": self._episode_steps.tolist(),
            "observations": self._observations.copy(),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restores a :meth:`get_state` dict; everything is checked before anything changes."""
        self._check_open()
        n = self.num_envs
        parts, observations, episode_steps = snapshots.unpack_batch(state, n, self.task.config,
                                                                     self._observations.shape)
        batch = _core.SimulationBatch(self.task.config, n, self.threads, memory_limit())
        for i, (run, *_rest) in enumerate(parts):
            if run is not None:
                batch.set(i, run)
        self._batch = batch
        self._interrupted = False
        for i, (run, generator, law, schedule, k_t, temperature, history) in enumerate(parts):
            self._rngs[i] = generator
            self._laws[i] = law
            self._schedules[i] = schedule
            self._times[i] = 0.0 if run is None else run.time
            self._k_t[i] = k_t
            self._temperature[i] = temperature
            self._histories[i].clear()
            self._histories[i].extend(history)
        self._started = np.array(state["started"], dtype=bool)
        self._autoreset = np.array(state["autoreset"], dtype=bool)
        self._episode_steps = episode_steps
        self._observations = observations.copy()

    # -- internals -------------------------------------------------------------------------

    def _seeds(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        n = self.num_envs
        if seed is None:
            return [None] * n
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            check_seed(seed)
            check_seed(int(seed) + n - 1, f"seed + {n - 1}")
            return [int(seed) + i for i in range(n)]
        if not isinstance(seed, (list, tuple, np.ndarray)):
            raise _core.OutOfRangeError(f"seed must be None, an integer or a list of them, got {seed!r}")
        seeds = list(seed)
        if len(seeds) != n:
            raise _core.ShapeError(f"seed has length {len(seeds)}, expected num_envs = {n}")
        return [check_seed(s, f"seed[{i}]") for i, s in enumerate(seeds)]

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
        self._batch.reset(i, run_seed, weights, x0)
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
        return self.task.reset_info(run_seed, run.weight_norm)

    def _observe_states(self, indices: np.ndarray) -> None:
        """Refreshes the observations of ``indices`` from their runs' current states."""
        if len(indices) == 0:
            return
        states = self._batch.states()
        self._observations[indices] = self.task.observe(
            states.x_measured[indices], states.x_d[indices], self._k_t[indices],
            self._temperature[indices], states.theta_norm[indices], states.time[indices],
        )

    def _record_history(self, report: Any, stepped: np.ndarray) -> None:
        times, rms, k_t = report.time.tolist(), report.rms_e.tolist(), report.k_t.tolist()
        temperatures = report.mean_temperature.tolist()
        for i in np.flatnonzero(stepped).tolist():
            self._histories[i].append((times[i], rms[i], k_t[i], temperatures[i]))

    def state_of(self, i: int) -> dict[str, Any]:
        """Sub-environment ``i``'s state, as ``LyLAThermEnv.get_state`` gives it."""
        return snapshots.pack(self._batch.get(i), self._rngs[i], tuple(self._laws[i].tolist()),
                              self._schedules[i], self._k_t[i], self._temperature[i],
                              list(self._histories[i]))

    def render_of(self, index: int) -> np.ndarray | None:
        """Sub-environment ``index``'s frame (``render_mode="rgb_array"``), else None."""
        if self.render_mode != "rgb_array":
            return None
        from lylatherm_env.plotting import render_history

        return render_history(list(self._histories[index]))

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
