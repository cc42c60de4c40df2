"""The native batched LyLATherm-v0: N closed loops stepped together in Rust.

``gymnasium.make_vec("LyLATherm-v0", num_envs=N)`` returns :class:`LyLAThermVectorEnv`. Its N
runs live in one ``_core.LoopBatch``; a step validates the whole batch of actions, then advances
every sub-environment by a control interval on worker threads with the GIL released.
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
from lylatherm_env.envs import snapshots
from lylatherm_env.envs.lylatherm import RENDER_HISTORY
from lylatherm_env.envs.settings import OBSERVATION_SIZE, EnvSettings, Law, check_seed, interval_info
from lylatherm_env.presets import LAW_FIELDS, law_tuple

#: The per-step info keys that are plain numbers, in the order of ``interval_info``.
INFO_COLUMNS = (
    "time", "k_t", "k_t_requested", "shielded", "admissible", "rms_e", "rms_f",
    "mean_temperature", "max_temperature", "clamps", "projected_steps", "theta_norm",
    "gain_margin", "step_margin", "step_margin_measured",
)


class BatchStep:
    """What one step of the batch produced, per sub-environment, as columns.

    ``vector_info()`` gives Gymnasium's aggregated info dict straight from the columns;
    ``info(i)`` gives sub-environment ``i``'s own dict (what a single env returns), for the
    stable-baselines3 adapter and for ``final_info``.
    """

    def __init__(self, n: int, stepped: np.ndarray) -> None:
        self.stepped = stepped
        self.observations: np.ndarray = np.zeros((0, OBSERVATION_SIZE), np.float32)
        self.rewards = np.zeros(n)
        self.terminations = np.zeros(n, dtype=bool)
        self.truncations = np.zeros(n, dtype=bool)
        #: ``INFO_COLUMNS`` as arrays over all sub-environments (valid where ``stepped``).
        self.columns: dict[str, np.ndarray] = {}
        self.laws = np.zeros((n, 4))
        self.divergence: list[dict[str, Any] | None] = [None] * n
        #: Observation at the end of the episode, for the sub-environments reset in this step
        #: because they ended in it (``SAME_STEP``).
        self.final_observations: dict[int, np.ndarray] = {}
        #: Reset infos of the sub-environments reset in this step.
        self.reset_infos: dict[int, dict[str, Any]] = {}

    def info(self, i: int) -> dict[str, Any]:
        """Sub-environment ``i``'s info of this step (empty when it was not stepped)."""
        if not self.stepped[i]:
            return {}
        c = self.columns
        law: Law = tuple(self.laws[i].tolist())  # type: ignore[assignment]
        raw = {k: c[k][i].item() for k in ("max_temperature", "clamps", "projected_steps",
                                            "gain_margin", "step_margin", "step_margin_measured")}
        return interval_info(
            c["time"][i].item(), c["k_t"][i].item(), law, c["rms_e"][i].item(),
            c["rms_f"][i].item(), raw, c["mean_temperature"][i].item(),
            c["theta_norm"][i].item(), self.divergence[i], c["k_t_requested"][i].item(),
            bool(c["shielded"][i]),
        )

    def vector_info(self) -> dict[str, Any]:
        """The step infos of the stepped sub-environments in Gymnasium's vector form
        (``info[key][i]`` with the mask ``info["_" + key]``), built from the columns.
        """
        mask = self.stepped
        if not mask.any():
            return {}
        info: dict[str, Any] = {}
        for key in INFO_COLUMNS:
            column = self.columns[key]
            info[key] = np.where(mask, column, np.zeros((), column.dtype))
            info["_" + key] = mask.copy()
        law: dict[str, Any] = {}
        for j, name in enumerate(LAW_FIELDS):
            law[name] = np.where(mask, self.laws[:, j], 0.0)
            law["_" + name] = mask.copy()
        info["law"] = law
        info["_law"] = mask.copy()
        diverged = np.array([d is not None for d in self.divergence]) & mask
        if diverged.any():
            n = len(mask)
            steps = np.zeros(n, dtype=np.int64)
            times = np.zeros(n)
            reasons = np.full(n, None, dtype=object)
            for i in np.flatnonzero(diverged).tolist():
                d = self.divergence[i]
                assert d is not None
                steps[i], times[i], reasons[i] = d["step"], d["time"], d["reason"]
            info["divergence"] = {"step": steps, "_step": diverged.copy(), "time": times,
                                  "_time": diverged.copy(), "reason": reasons,
                                  "_reason": diverged.copy()}
            info["_divergence"] = diverged
        return info


class SubEnvironment:
    """A read-mostly view of sub-environment ``index`` of a :class:`LyLAThermVectorEnv`.

    It answers ``get_attr`` / ``set_attr`` / ``call`` (and the stable-baselines3 adapter's
    ``get_attr`` / ``env_method``) the way a single ``LyLAThermEnv`` would: per-run attributes
    (``np_random``, ``law``, ``k_t``, ``time``, ``state``, ``weights``, ...) come from the run,
    the rest (``k_t_max``, ``config``, ``action_space``, ...) from the shared settings.
    """

    #: Attributes ``set_attr`` may change, per sub-environment.
    WRITABLE = ("law",)

    def __init__(self, vector_env: LyLAThermVectorEnv, index: int) -> None:
        object.__setattr__(self, "_vector_env", vector_env)
        object.__setattr__(self, "_index", index)

    @property
    def np_random(self) -> np.random.Generator:
        """The sub-environment's Gymnasium generator (the source of its run seeds)."""
        return self._vector_env._rng(self._index)

    @property
    def law(self) -> dict[str, float]:
        """The temperature law held in ``action_mode="k_t"``."""
        return dict(zip(LAW_FIELDS, self._vector_env._laws[self._index]))

    @property
    def k_t(self) -> float:
        """The ``kT`` applied over the last interval."""
        return float(self._vector_env._k_t[self._index])

    @property
    def run(self) -> _core.Loop | None:
        """A copy of the run (``_core.Loop``), or None before the first reset."""
        return self._vector_env._batch.get(self._index)

    @property
    def time(self) -> float:
        """Simulated time of the run (s)."""
        run = self.run
        return 0.0 if run is None else run.time

    @property
    def state(self) -> np.ndarray:
        """Plant state ``x`` (5,)."""
        run = self.run
        return np.zeros(5) if run is None else run.state

    @property
    def weights(self) -> np.ndarray | None:
        """Current weights, canonical layout, or None before the first reset."""
        run = self.run
        return None if run is None else run.weights

    @property
    def render_mode(self) -> str | None:
        """The vector env's render mode."""
        return self._vector_env.render_mode

    @property
    def action_space(self) -> Any:
        """The single action space."""
        return self._vector_env.single_action_space

    @property
    def observation_space(self) -> Any:
        """The single observation space."""
        return self._vector_env.single_observation_space

    def render(self) -> np.ndarray | None:
        """This sub-environment's frame (see ``LyLAThermEnv.render``)."""
        return self._vector_env._render_one(self._index)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):  # never reached for our own fields; keeps pickle/copy safe
            raise AttributeError(name)
        settings = self._vector_env.settings
        if hasattr(settings, name):
            return getattr(settings, name)
        raise AttributeError(f"sub-environment has no attribute {name!r}")

    def __setattr__(self, name: str, value: Any) -> None:
        if name == "law":
            self._vector_env._laws[self._index] = law_tuple(value)
            return
        raise AttributeError(
            f"{name!r} cannot be set on one sub-environment: allowed {', '.join(self.WRITABLE)}"
        )


class LyLAThermVectorEnv(VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """N LyLATherm-v0 environments stepped together in Rust.

    Everything :class:`~lylatherm_env.LyLAThermEnv` documents (action and observation spaces,
    reward, termination, ``info``) holds per sub-environment. Sub-environment ``i`` is
    bit-identical to a ``LyLAThermEnv`` reset with ``seed + i`` (or ``seed[i]``) and fed the same
    actions, whatever the thread count.

    ## Arguments

    ``LyLAThermVectorEnv(num_envs, threads=None, autoreset_mode=AutoresetMode.NEXT_STEP,
    **env_kwargs)``: ``env_kwargs`` are those of ``LyLAThermEnv``. ``threads`` is the number of
    worker threads (default: one per core, never more than ``num_envs``; 1 steps on the calling
    thread). ``autoreset_mode`` is ``NEXT_STEP`` (default), ``SAME_STEP`` (the final observation
    and info are in ``info["final_obs"]`` / ``info["final_info"]``) or ``DISABLED`` (reset ended
    sub-environments with ``reset(options={"reset_mask": mask})``).

    Bad actions (wrong batch shape, NaN, outside ``[-1, 1]``) raise ``ShapeError`` or
    ``OutOfRangeError`` before any sub-environment moves.
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 10,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        threads: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        preset: str = "paper",
        control_interval: float = 0.1,
        action_mode: str = "k_t",
        k_t_max: float | None = None,
        law: dict[str, float] | None = None,
        case: str | None = None,
        reward_weights: tuple[float, float] = (1.0, 0.01),
        divergence_penalty: float = 100.0,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        shield: str = "clip",
        **overrides: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise _core.OutOfRangeError(f"num_envs = {num_envs!r} is out of range: allowed [1, inf)")
        if threads is not None and (
            isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1
        ):
            raise _core.OutOfRangeError(f"threads = {threads!r} is out of range: allowed None or [1, inf)")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            allowed = ", ".join(repr(m.value) for m in AutoresetMode)
            raise _core.UnknownNameError(
                f"unknown autoreset_mode {autoreset_mode!r}: allowed {allowed}"
            ) from None
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise _core.UnknownNameError(
                f"unknown render_mode {render_mode!r}: allowed None, 'rgb_array'"
            )
        if max_episode_steps is not None:
            raise _core.OutOfRangeError(
                "max_episode_steps is not supported: an episode ends at t_f (set t_f instead)"
            )
        self.settings = EnvSettings(
            preset, control_interval, action_mode, k_t_max, law, case, reward_weights,
            divergence_penalty, overrides, shield,
        )
        self.shield = self.settings.shield
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.single_action_space = self.settings.action_space
        self.single_observation_space = self.settings.observation_space
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.config = self.settings.config
        self.action_mode = self.settings.action_mode
        self.k_t_max = self.settings.k_t_max
        self.inner_steps = self.settings.inner_steps
        self.control_interval = self.settings.control_interval

        self._batch = _core.LoopBatch(
            self.settings.preset, self.settings.overrides, self.num_envs, threads or 0
        )
        self.threads = self._batch.threads
        n = self.num_envs
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._laws: list[Law] = [self.settings.default_law] * n
        self._k_t = np.zeros(n)
        self._temperature = np.zeros(n)
        self._started = np.zeros(n, dtype=bool)
        self._autoreset = np.zeros(n, dtype=bool)
        self._observations = np.zeros((n, self.single_observation_space.shape[0]), np.float32)
        self._histories: list[deque[tuple[float, float, float, float]]] = [
            deque(maxlen=RENDER_HISTORY) for _ in range(n)
        ]
        self.sub_envs = tuple(SubEnvironment(self, i) for i in range(n))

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
        every sub-environment reset.
        """
        infos: dict[str, Any] = {}
        for i, info in self._reset_batch(self._seeds(seed), options):
            infos = self._add_info(infos, info, i)
        return self._observations.copy(), infos

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Advances every sub-environment by one control interval (see the class docstring)."""
        result = self._step_batch(actions)
        infos = result.vector_info()
        for i, final_obs in result.final_observations.items():
            final = {"final_obs": final_obs, "final_info": result.info(i)}
            infos = self._add_info(infos, final, i)
        for i, info in result.reset_infos.items():
            infos = self._add_info(infos, info, i)
        return (
            result.observations, result.rewards, result.terminations, result.truncations, infos
        )

    def render(self) -> tuple[np.ndarray | None, ...] | None:  # type: ignore[override]
        """One frame per sub-environment (``render_mode="rgb_array"``), else None."""
        if self.render_mode != "rgb_array":
            return None
        return tuple(self._render_one(i) for i in range(self.num_envs))

    # -- per-sub-environment access (like SyncVectorEnv) -----------------------------------

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """``name`` of every sub-environment (see :class:`SubEnvironment`)."""
        return tuple(getattr(env, name) for env in self.sub_envs)

    def set_attr(self, name: str, values: Any) -> None:
        """Sets ``name`` on every sub-environment: one value for all, or a list of N values."""
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise _core.ShapeError(f"values has length {len(values)}, expected {self.num_envs}")
        for env, value in zip(self.sub_envs, values):
            setattr(env, name, value)

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Calls method ``name`` (or reads attribute ``name``) of every sub-environment."""
        out = []
        for env in self.sub_envs:
            attribute = getattr(env, name)
            out.append(attribute(*args, **kwargs) if callable(attribute) else attribute)
        return tuple(out)

    # -- snapshots -------------------------------------------------------------------------

    def get_state(self) -> dict[str, Any]:
        """Every sub-environment's state (see ``envs.snapshots``) plus the batch's autoreset
        flags and last observations; :meth:`set_state` continues from it bit-identically.
        """
        return {
            "version": snapshots.STATE_VERSION,
            "sub_envs": [
                snapshots.pack(self._batch.get(i), self._rngs[i], self._laws[i], self._k_t[i],
                               self._temperature[i], list(self._histories[i]))
                for i in range(self.num_envs)
            ],
            "started": self._started.tolist(),
            "autoreset": self._autoreset.tolist(),
            "observations": self._observations.copy(),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restores a :meth:`get_state` dict; everything is checked before anything changes."""
        n = self.num_envs
        keys = {"version", "sub_envs", "started", "autoreset", "observations"}
        if not isinstance(state, dict) or set(state) != keys:
            raise _core.UnknownNameError("state must be a dict from LyLAThermVectorEnv.get_state()")
        if len(state["sub_envs"]) != n or len(state["started"]) != n or len(state["autoreset"]) != n:
            raise _core.ShapeError(f"state holds {len(state['sub_envs'])} sub-environments, expected {n}")
        parts = [snapshots.unpack(sub, self.config) for sub in state["sub_envs"]]
        observations = np.asarray(state["observations"], dtype=np.float32)
        if observations.shape != self._observations.shape:
            raise _core.ShapeError(f"state['observations'] has shape {observations.shape}, "
                                   f"expected {self._observations.shape}")
        batch = _core.LoopBatch(self.settings.preset, self.settings.overrides, n, self.threads)
        for i, (run, *_rest) in enumerate(parts):
            if run is not None:
                batch.set(i, run)
        self._batch = batch
        for i, (_run, generator, law, k_t, temperature, history) in enumerate(parts):
            self._rngs[i] = generator
            self._laws[i] = law
            self._k_t[i] = k_t
            self._temperature[i] = temperature
            self._histories[i].clear()
            self._histories[i].extend(history)
        self._started = np.array(state["started"], dtype=bool)
        self._autoreset = np.array(state["autoreset"], dtype=bool)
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

    def _reset_batch(
        self, seeds: list[int | None], options: dict[str, Any] | None
    ) -> list[tuple[int, dict[str, Any]]]:
        """Resets the sub-environments selected by ``options["reset_mask"]`` (default all);
        returns their ``(index, info)``. Every option is checked before any run is touched.
        """
        n = self.num_envs
        options = dict(options or {})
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
        law, weights = self.settings.reset_options(options)
        indices = np.flatnonzero(mask)
        out = []
        for i in indices.tolist():
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
            out.append((i, self._reset_one(i, law, weights)))
        self._refresh_observations(indices, self._batch.states())
        return out

    def _step_batch(self, actions: Any) -> BatchStep:
        """One step of every sub-environment, with autoreset as ``autoreset_mode`` says."""
        n = self.num_envs
        if not self._started.all():
            missing = np.flatnonzero(~self._started).tolist()
            raise _core.RunFinishedError(f"call reset() before step(): sub-environments {missing}")
        k_t_requested, laws = self.settings.decode_batch(actions, self._laws)
        if self.action_mode == "k_t":
            admissible = np.array([self.settings.admissible_k_t(law) for law in self._laws])
        else:
            admissible = self._batch.admissible_k_t(laws)
        k_t, shielded = self.settings.shield_batch(k_t_requested, admissible)
        if self.autoreset_mode == AutoresetMode.DISABLED and self._autoreset.any():
            over = np.flatnonzero(self._autoreset).tolist()
            raise _core.RunFinishedError(
                f"sub-environments {over} have ended; reset them with "
                "reset(options={'reset_mask': mask}) (autoreset_mode=DISABLED)"
            )
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            stepped = ~self._autoreset
        else:
            stepped = np.ones(n, dtype=bool)
        result = BatchStep(n, stepped)
        if stepped.any():
            raw = self._batch.advance(self.inner_steps, k_t, laws, stepped)
            self._apply_interval(raw, stepped, k_t, laws, result, k_t_requested, shielded)
        ended = result.terminations | result.truncations
        to_reset: np.ndarray
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            to_reset = np.flatnonzero(self._autoreset)
        elif self.autoreset_mode == AutoresetMode.SAME_STEP:
            to_reset = np.flatnonzero(ended)
            for i in to_reset.tolist():
                result.final_observations[i] = self._observations[i].copy()
        else:
            to_reset = np.zeros(0, dtype=np.intp)
        for i in to_reset.tolist():
            result.reset_infos[i] = self._reset_one(i, self.settings.default_law, None)
        self._refresh_observations(to_reset, self._batch.states() if len(to_reset) else {})
        self._autoreset = ended if self.autoreset_mode != AutoresetMode.SAME_STEP else np.zeros(n, bool)
        result.observations = self._observations.copy()
        return result

    def _rng(self, index: int) -> np.random.Generator:
        if self._rngs[index] is None:
            self._rngs[index], _ = seeding.np_random(None)
        return self._rngs[index]  # type: ignore[return-value]

    def _reset_one(self, i: int, law: Law, weights: np.ndarray | None) -> dict[str, Any]:
        """Starts run ``i`` afresh, exactly as ``LyLAThermEnv.reset`` does."""
        run_seed = int(self._rng(i).integers(0, 2**63))
        self._batch.reset(i, run_seed, weights)
        self._laws[i] = law
        self._k_t[i] = 0.0
        self._temperature[i] = 0.0
        self._started[i] = True
        self._autoreset[i] = False
        self._histories[i].clear()
        run = self._batch.get(i)
        assert run is not None
        return {"time": 0.0, "run_seed": run_seed, "theta_norm": run.weight_norm}

    def _refresh_observations(self, indices: np.ndarray, states: dict[str, Any]) -> None:
        if len(indices) == 0:
            return
        self._observations[indices] = self.settings.observations(
            states["x"][indices], states["x_d"][indices], self._k_t[indices],
            self._temperature[indices], states["theta_norm"][indices], states["time"][indices],
        )

    def _apply_interval(
        self, raw: dict[str, Any], stepped: np.ndarray, k_t: np.ndarray, laws: np.ndarray,
        result: BatchStep, k_t_requested: np.ndarray, shielded: np.ndarray,
    ) -> None:
        """Folds the batch's interval sums into rewards, flags, observations and infos."""
        steps = raw["steps"]
        safe_steps = np.maximum(steps, 1)
        rms_e = np.sqrt(raw["sum_e_sq"] / safe_steps)
        rms_f = np.sqrt(raw["sum_f_sq"] / safe_steps)
        mean_temperature = raw["sum_temperature"] / safe_steps
        divergence = raw["divergence"]
        diverged = np.array([d is not None for d in divergence]) & stepped
        reward = self.settings.reward(rms_e, rms_f, diverged)
        result.rewards[stepped] = reward[stepped]
        result.terminations[:] = diverged
        result.truncations[:] = raw["finished"] & ~diverged & stepped
        self._k_t[stepped] = k_t[stepped]
        self._temperature[stepped] = np.where(steps > 0, raw["max_temperature"], 0.0)[stepped]
        result.columns = {
            "time": raw["time"], "k_t": k_t, "k_t_requested": k_t_requested,
            "shielded": shielded,
            "admissible": (raw["gain_margin"] > 0.0) & (raw["step_margin"] > 0.0),
            "rms_e": rms_e, "rms_f": rms_f, "mean_temperature": mean_temperature,
            "max_temperature": raw["max_temperature"],
            "clamps": raw["clamps"].astype(np.int64),
            "projected_steps": raw["projected_steps"].astype(np.int64),
            "theta_norm": raw["theta_norm"], "gain_margin": raw["gain_margin"],
            "step_margin": raw["step_margin"], "step_margin_measured": raw["step_margin_measured"],
        }
        result.laws = laws
        result.divergence = [d if stepped[i] else None for i, d in enumerate(divergence)]
        indices = np.flatnonzero(stepped)
        time_list, rms_list, k_t_list = raw["time"].tolist(), rms_e.tolist(), k_t.tolist()
        temperature_list = mean_temperature.tolist()
        law_rows = laws.tolist()
        for i in indices.tolist():
            self._laws[i] = tuple(law_rows[i])  # type: ignore[assignment]
            self._histories[i].append((time_list[i], rms_list[i], k_t_list[i], temperature_list[i]))
        self._refresh_observations(indices, raw)

    def _render_one(self, index: int) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from lylatherm_env.plotting import render_history

        return render_history(list(self._histories[index]))

