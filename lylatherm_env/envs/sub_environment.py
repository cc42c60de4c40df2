"""A view of one sub-environment of the native batch.

Answering attribute reads and calls the way a single ``LyLAThermEnv`` would (Gymnasium's
``get_attr`` / ``set_attr`` / ``call``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from lylatherm_env import _core
from lylatherm_env.presets import LAW_FIELDS
from lylatherm_env.tasks import Task

if TYPE_CHECKING:
    from lylatherm_env.envs.vector import LyLAThermVectorEnv


class SubEnvironment:
    """A read-mostly view of sub-environment ``index`` of a :class:`LyLAThermVectorEnv`.

    It answers ``get_attr`` / ``set_attr`` / ``call`` (and the stable-baselines3 adapter's
    ``get_attr`` / ``env_method``) the way a single ``LyLAThermEnv`` would: per-run attributes
    (``np_random``, ``law``, ``k_t``, ``time``, ``state``, ``weights``, ...) come from the run,
    the rest (``k_t_max``, ``config``, ``action_space``, ...) from the shared task.
    """

    #: Attributes ``set_attr`` may change, per sub-environment.
    WRITABLE = ("law",)

    def __init__(self, vector_env: LyLAThermVectorEnv, index: int) -> None:
        object.__setattr__(self, "_vector_env", vector_env)
        object.__setattr__(self, "_index", index)

    @property
    def np_random(self) -> np.random.Generator:
        """The sub-environment's Gymnasium generator (the source of its run seeds)."""
        return self._vector_env.np_random_of(self._index)

    @property
    def law(self) -> dict[str, float]:
        """The temperature law held in ``action_mode="k_t"``."""
        return dict(zip(LAW_FIELDS, self._vector_env.law_of(self._index)))

    @property
    def k_t(self) -> float:
        """The ``kT`` applied over the last interval."""
        return self._vector_env.k_t_of(self._index)

    @property
    def run(self) -> _core.Simulation | None:
        """A copy of the run (``_core.Simulation``), or None before the first reset."""
        return self._vector_env.run_of(self._index)

    @property
    def time(self) -> float:
        """Simulated time of the run (s)."""
        run = self.run
        return 0.0 if run is None else run.time

    @property
    def state(self) -> np.ndarray:
        """Plant state ``x`` (n,)."""
        run = self.run
        return np.zeros(self._vector_env.task.config.dimension) if run is None else run.state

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

    @property
    def task(self) -> Task:
        """This sub-environment's task (its configuration's; the vector env's own by default)."""
        return self._vector_env.task_of(self._index)

    def get_state(self) -> dict[str, Any]:
        """This sub-environment's state, as ``LyLAThermEnv.get_state`` gives it."""
        return self._vector_env.state_of(self._index)

    def render(self) -> np.ndarray | None:
        """This sub-environment's frame (see ``LyLAThermEnv.render``)."""
        return self._vector_env.render_of(self._index)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):  # never reached for our own fields; keeps pickle/copy safe
            raise AttributeError(name)
        task = self._vector_env.task_of(self._index)
        if hasattr(task, name):
            return getattr(task, name)
        raise AttributeError(f"sub-environment has no attribute {name!r}")

    def __setattr__(self, name: str, value: Any) -> None:
        if name == "law":
            self._vector_env.set_law_of(self._index, value)
            return
        raise AttributeError(
            f"{name!r} cannot be set on one sub-environment: allowed {', '.join(self.WRITABLE)}"
        )


class SubEnvironmentAccess:
    """Gymnasium's ``get_attr`` / ``set_attr`` / ``call`` over a vector env's ``sub_envs`` views."""

    sub_envs: tuple[SubEnvironment, ...]
    num_envs: int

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
