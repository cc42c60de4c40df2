"""A trained policy as something to use: load a run folder, act on observations, roll out episodes.

    from lylatherm_env.learning import load_policy

    policy = load_policy("runs/ppo")          # what lylatherm train wrote
    env = policy.make_env()                   # the run's task, with the run's arguments
    obs, _ = env.reset(seed=10_000)
    action = policy.act(obs)                  # deterministic, behind the run's normalisation
    episode = policy.rollout(seed=10_000)     # one whole episode: kT, |e|, rewards per step

The run folder holds everything: the model (``model.zip``, or the newest checkpoint that loads
for a run that did not finish), the observation statistics (``vecnormalize.npz``) and the task
with its arguments (``training.json``). Nothing is unpickled.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from lylatherm_env.settings import DEFAULT_TASK


@dataclass(frozen=True)
class Rollout:
    """One episode of a policy.

    Per environment step the time at its end, the applied ``kT``, the interval's RMS tracking
    error and the reward; the return, whether the loop diverged and the episode's RMS tracking
    error.
    """

    seed: int
    time: np.ndarray
    k_t: np.ndarray
    rms_e: np.ndarray
    rewards: np.ndarray
    episode_return: float
    diverged: bool
    episode_rms_e: float


@dataclass
class TrainedPolicy:
    """A policy from a run folder.

    A policy from a run folder (:func:`load_policy`): the SB3 model, its observation
    normalisation and the run's ``training.json``.
    """

    model: Any
    normalize: Any
    meta: dict[str, Any] = field(repr=False)

    @property
    def env_id(self) -> str:
        """The task the policy was trained on."""
        return str(self.meta.get("task", DEFAULT_TASK))

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """The environment arguments of the run (the task's own, with the run's on top)."""
        return dict(self.meta["env_kwargs"])

    def act(self, observation: Any) -> np.ndarray:
        """The deterministic action for one observation or a batch.

        The deterministic action for one observation ``(3n + 4,)`` or a batch ``(N, 3n + 4)``,
        the observation normalised with the run's statistics, the action clipped into the box.

        Args:
            observation: One observation ``(3n + 4,)`` or a batch ``(N, 3n + 4)``.

        Returns:
            The action (or the batch of actions), in the action box.
        """
        observation = np.asarray(observation, dtype=np.float32)
        single = observation.ndim == 1
        batch = observation[None] if single else observation
        actions, _ = self.model.predict(self.normalize.normalize_obs(batch), deterministic=True)
        actions = np.clip(np.asarray(actions, np.float32), -1.0, 1.0)
        return actions[0] if single else actions

    def make_env(self, **overrides: Any) -> gym.Env:
        """``gym.make`` of the run's task with the run's arguments (``overrides`` on top).

        Args:
            **overrides: Environment arguments on top of the run's.

        Returns:
            The environment.
        """
        return gym.make(self.env_id, **{**self.env_kwargs, **overrides})

    def rollout(self, seed: int = 0, env: gym.Env | None = None) -> Rollout:
        """One episode with the policy choosing every action.

        One episode from ``env.reset(seed=seed)`` (default: :meth:`make_env`'s env) with
        the policy choosing every action.

        Args:
            seed: The seed of ``env.reset``.
            env: The environment (None: :meth:`make_env`'s, closed at the end).

        Returns:
            The episode, step by step.
        """
        own = env is None
        env = self.make_env() if env is None else env
        try:
            observation, _ = env.reset(seed=seed)
            times, k_t, rms_e, rewards = [], [], [], []
            while True:
                observation, reward, terminated, truncated, info = env.step(self.act(observation))
                times.append(info["time"])
                k_t.append(info["k_t"])
                rms_e.append(info["rms_e"])
                rewards.append(float(reward))
                if terminated or truncated:
                    break
            return Rollout(seed=seed, time=np.array(times), k_t=np.array(k_t), rms_e=np.array(rms_e),
                           rewards=np.array(rewards), episode_return=float(np.sum(rewards)),
                           diverged=bool(terminated), episode_rms_e=float(info["episode_rms_e"]))
        finally:
            if own:
                env.close()


def load_policy(run: Path | str) -> TrainedPolicy:
    """The policy of a run folder.

    The policy of a run folder written by ``lylatherm train``: its final model, or the newest
    checkpoint that loads. A damaged or missing file raises a one-line ``RunFolderError`` naming
    it.

    Args:
        run: The run folder.

    Returns:
        The policy, ready to act.

    Raises:
        RunFolderError: A damaged or missing file, named.
    """
    from lylatherm_env.learning.run_folder import load

    model, normalize, meta = load(run)
    return TrainedPolicy(model, normalize, meta)
