"""The native LyLATherm-v0 batch as a stable-baselines3 ``VecEnv``.

stable-baselines3 cannot take a Gymnasium ``VectorEnv``; :class:`LyLAThermVecEnv` puts the same
Rust batch behind SB3's interface, with SB3's conventions: ``reset()`` returns only
observations (reset infos in ``reset_infos``), seeds are set with ``seed()`` for the next reset,
a finished sub-environment is reset in the same step with its last observation in
``info["terminal_observation"]`` and ``info["TimeLimit.truncated"]`` set when the episode hit
``t_f`` rather than diverging. It drives the vector env through its public API only.

    from stable_baselines3 import PPO
    from lylatherm_env.integrations.sb3 import LyLAThermVecEnv

    env = LyLAThermVecEnv(num_envs=8, env_id="LyLATherm-Noisy-v0")   # a registered task ID
    PPO("MlpPolicy", env).learn(10_000)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from lylatherm_env import _core
from lylatherm_env.envs.infos import info_of
from lylatherm_env.envs.instance_sets import registered
from lylatherm_env.envs.vector import LyLAThermVectorEnv
from lylatherm_env.registration import ENV_ID
from lylatherm_env.tasks.registry import TASKS
from lylatherm_env.tasks.registry import task_kwargs as task_kwargs_of

#: The keys of a reset's info.
RESET_KEYS = ("time", "run_seed", "theta_norm")


class LyLAThermVecEnv(VecEnv):
    """``num_envs`` LyLATherm-v0 environments stepped together in Rust, for stable-baselines3.

    ``LyLAThermVecEnv(num_envs=1, threads=None, seed=None, env_id="LyLATherm-v0", **task_kwargs)``:
    ``env_id`` is a registered task (as ``gym.make`` takes it) and ``task_kwargs`` are the
    arguments of :class:`~lylatherm_env.LyLAThermEnv` given on top of the task's own, as
    ``gym.make(env_id, **task_kwargs)`` would take them. Sub-environment ``i`` after ``seed(s)``
    (or ``seed=s`` here, as SB3's ``make_vec_env`` takes it) and ``reset()`` is bit-identical to
    ``gym.make(env_id, **task_kwargs)`` reset with ``seed=s + i``.
    """

    def __init__(self, num_envs: int = 1, threads: int | None = None, seed: int | None = None,
                 env_id: str = ENV_ID, **task_kwargs: Any) -> None:
        if "autoreset_mode" in task_kwargs:
            raise _core.UnknownNameError(
                "autoreset_mode is fixed to SAME_STEP in the stable-baselines3 adapter"
            )
        if env_id not in TASKS:
            raise _core.UnknownNameError(f"unknown env_id {env_id!r}: allowed {', '.join(TASKS)}")
        #: The registered task the sub-environments run.
        self.env_id = env_id
        task_kwargs = task_kwargs_of(TASKS[env_id], task_kwargs)
        if task_kwargs.get("instances") in ("train", "test"):  # the registered sets of env_id's task
            task_kwargs["instances"] = registered(env_id, task_kwargs["instances"])
        #: The Gymnasium vector env behind the adapter.
        self.vector_env = LyLAThermVectorEnv(
            num_envs, threads=threads, autoreset_mode=AutoresetMode.SAME_STEP, **task_kwargs
        )
        self.vector_env.registered_task_id = env_id  # for use_test_set()
        super().__init__(
            num_envs,
            self.vector_env.single_observation_space,
            self.vector_env.single_action_space,
        )
        self._actions: np.ndarray | None = None
        self._observations: np.ndarray | None = None
        if seed is not None:
            self.seed(seed)

    # -- VecEnv API ------------------------------------------------------------------------

    def reset(self) -> VecEnvObs:
        """Resets every sub-environment with the seeds and options set for this reset."""
        seeds: list[int | None] = list(self._seeds)
        groups: dict[str, list[int]] = {}
        for i, options in enumerate(self._options):
            groups.setdefault(repr(sorted(options.items(), key=lambda kv: kv[0])), []).append(i)
        # Check every group's options before any sub-environment is reset.
        for members in groups.values():
            self.vector_env.task.reset_options(self._options[members[0]])
        observations = None
        for members in groups.values():
            mask = np.zeros(self.num_envs, dtype=bool)
            mask[members] = True
            options = {**self._options[members[0]], "reset_mask": mask}
            observations, infos = self.vector_env.reset(seed=seeds, options=options)
            for i in members:
                self.reset_infos[i] = info_of(infos, i)
        self._reset_seeds()
        self._reset_options()
        assert observations is not None
        self._observations = observations
        return observations

    def step_async(self, actions: np.ndarray) -> None:
        """Stores the actions of the next ``step_wait``."""
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """Steps the batch; ended sub-environments are reset in the same step."""
        if self._actions is None:
            raise _core.RunFinishedError("step_async() must come before step_wait()")
        actions, self._actions = self._actions, None
        observations, rewards, terminations, truncations, vector_info = self.vector_env.step(actions)
        dones = terminations | truncations
        infos: list[dict[str, Any]] = []
        for i in range(self.num_envs):
            info = info_of(vector_info, i)
            if dones[i]:
                reset_info = {k: info[k] for k in RESET_KEYS}
                terminal_observation = info["final_obs"]
                info = info["final_info"]
                info["terminal_observation"] = terminal_observation
                info["TimeLimit.truncated"] = bool(truncations[i] and not terminations[i])
                self.reset_infos[i] = reset_info
            infos.append(info)
        self._observations = observations
        return observations, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        """Closes the vector env (nothing else to release: the runs live in this process)."""
        self.vector_env.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """``attr_name`` of the selected sub-environments."""
        return [getattr(self.vector_env.sub_envs[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Sets ``attr_name`` on the selected sub-environments (only the per-run ``law``)."""
        for i in self._get_indices(indices):
            setattr(self.vector_env.sub_envs[i], attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Calls ``method_name`` of the selected sub-environments."""
        return [
            getattr(self.vector_env.sub_envs[i], method_name)(*method_args, **method_kwargs)
            for i in self._get_indices(indices)
        ]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """Always False: the sub-environments are runs in one Rust batch, not wrapped envs."""
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One frame per sub-environment (``render_mode="rgb_array"``)."""
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        return [env.render() for env in self.vector_env.sub_envs]


__all__ = ["RESET_KEYS", "LyLAThermVecEnv"]
