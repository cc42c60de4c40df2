"""A Lagrangian PPO on stable-baselines3 for the constrained formulation.

A Lagrangian PPO on stable-baselines3 for the constrained formulation (``docs/constrained.md``):
maximise the return subject to ``E[episode cost] <= cost_limit``.

OmniSafe does not install beside this project (``docs/constrained.md`` says why), so this is the
constrained learner: the Lagrangian relaxation ``max_pi min_{lambda >= 0} J_r - lambda (J_c - d)``
(Altman, *Constrained Markov Decision Processes*, 1999; the PPO-Lagrangian baseline of Ray,
Achiam and Amodei, "Benchmarking Safe Exploration in Deep RL", 2019), with

- the policy step: PPO on the penalised reward ``(r - lambda c) / (1 + lambda)`` (one critic on
  the penalised return; OmniSafe's PPOLag keeps a second critic for the cost, which this
  simplification folds into the first);
- the multiplier step: after each rollout, projected gradient ascent on the dual,
  ``lambda <- max(0, lambda + lr_lambda (mean episode cost - d))``, over the episodes that ended
  in the rollout.

    from lylatherm_env.learning.lagrangian import LagrangianPPO
    from lylatherm_env.integrations.sb3 import LyLAThermVecEnv
    env = LyLAThermVecEnv(8, env_id="LyLATherm-Disturbed-v2", shield="report")
    model = LagrangianPPO(env, cost_limit=5.0)
    model.learn(100_000)
    model.multiplier, model.history[-1]

``lylatherm train --algo ppo-lag --cost-limit 5`` trains the same learner in a resumable run
folder (``lylatherm_env.learning.training``), with :class:`LagrangianState` carrying the
multiplier across checkpoints.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from lylatherm_env._validation import as_real
from lylatherm_env.outputs import write_json_atomically
from lylatherm_env.settings import HYPERPARAMETERS


class EpisodeCost(VecEnvWrapper):
    """Adds the episode's cost to its last info.

    Adds ``info["episode_cost"]``, the sum of ``info["cost"]`` over the episode, to the last
    info of every episode (where ``VecMonitor``'s ``info_keywords`` read it). Rewards,
    observations and the other info entries pass unchanged.
    """

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv)
        self._cost = np.zeros(self.num_envs)

    def reset(self) -> Any:
        """Resets every env and the running sums."""
        self._cost[:] = 0.0
        return self.venv.reset()

    def step_wait(self) -> Any:
        """One step; the episode's cost in the last info of each finished episode."""
        obs, rewards, dones, infos = self.venv.step_wait()
        self._cost += [float(info.get("cost", 0.0)) for info in infos]
        for i in np.flatnonzero(dones):
            infos[i]["episode_cost"] = float(self._cost[i])
            self._cost[i] = 0.0
        return obs, rewards, dones, infos


class CostPenalty(VecEnvWrapper):
    """A VecEnv whose reward is penalised by the cost.

    A VecEnv whose reward is ``(r - lambda c) / (1 + lambda)``, ``c = info["cost"]``; it keeps
    every finished episode's cost (and return) for the multiplier's update.
    """

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv)
        #: The Lagrange multiplier lambda.
        self.multiplier = 0.0
        self._cost = np.zeros(self.num_envs)
        self._return = np.zeros(self.num_envs)
        #: Cost and return of every episode finished since the last :meth:`take_finished`.
        self.finished: list[tuple[float, float]] = []

    def reset(self) -> Any:
        """Resets every env and the running sums."""
        self._cost[:] = 0.0
        self._return[:] = 0.0
        return self.venv.reset()

    def step_wait(self) -> Any:
        """One step; the reward penalised by the cost."""
        obs, rewards, dones, infos = self.venv.step_wait()
        costs = np.array([float(info.get("cost", 0.0)) for info in infos])
        self._cost += costs
        self._return += rewards
        for i in np.flatnonzero(dones):
            self.finished.append((float(self._cost[i]), float(self._return[i])))
            self._cost[i] = self._return[i] = 0.0
        penalised = (rewards - self.multiplier * costs) / (1.0 + self.multiplier)
        return obs, penalised.astype(np.float32), dones, infos

    def take_finished(self) -> list[tuple[float, float]]:
        """The episodes finished since the last call (cost, return), and forgets them."""
        finished, self.finished = self.finished, []
        return finished


class DualAscent(BaseCallback):
    """After each rollout: ``lambda <- max(0, lambda + lr (mean episode cost - limit))``."""

    def __init__(self, penalty: CostPenalty, cost_limit: float, learning_rate: float, history: list[dict[str, float]]):
        super().__init__()
        self.penalty, self.cost_limit, self.lr, self.history = penalty, cost_limit, learning_rate, history

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        finished = self.penalty.take_finished()
        if not finished:
            return
        mean_cost = float(np.mean([c for c, _ in finished]))
        mean_return = float(np.mean([r for _, r in finished]))
        self.penalty.multiplier = max(0.0, self.penalty.multiplier + self.lr * (mean_cost - self.cost_limit))
        self.history.append({"timesteps": float(self.num_timesteps), "episodes": float(len(finished)),
                             "mean_cost": mean_cost, "mean_return": mean_return,
                             "multiplier": self.penalty.multiplier})
        self.logger.record("lagrangian/multiplier", self.penalty.multiplier)
        self.logger.record("lagrangian/episode_cost", mean_cost)


class LagrangianState:
    """The dual side of the Lagrangian.

    The dual side of the Lagrangian: the multiplier (kept in ``penalty``), the cost limit, the
    dual step and the history, saved to and loaded from a JSON file (beside each checkpoint), so
    a resumed run continues with the multiplier it stopped at.
    """

    def __init__(self, penalty: CostPenalty, cost_limit: float, multiplier_lr: float) -> None:
        self.penalty = penalty
        self.cost_limit = as_real("cost_limit", cost_limit, 0.0, 1e12)
        self.multiplier_lr = as_real("multiplier_lr", multiplier_lr, 0.0, 1e6)
        #: One entry per rollout with finished episodes: their mean cost and return, and lambda after.
        self.history: list[dict[str, float]] = []

    def callback(self) -> DualAscent:
        """The callback that updates the multiplier after each rollout."""
        return DualAscent(self.penalty, self.cost_limit, self.multiplier_lr, self.history)

    def as_dict(self) -> dict[str, Any]:
        """What :meth:`save` writes."""
        return {"cost_limit": self.cost_limit, "multiplier_lr": self.multiplier_lr,
                "multiplier": self.penalty.multiplier, "history": self.history}

    def save(self, path: Path) -> None:
        """Writes :meth:`as_dict` to ``path`` atomically."""
        write_json_atomically(path, self.as_dict())

    def load(self, path: Path) -> None:
        """Restores the multiplier and its history.

        Restores the multiplier and the history saved at ``path`` (a checkpoint's sidecar; a
        checkpoint without one, or with a damaged one, keeps lambda = 0 and says so on stderr).
        """
        import sys

        try:
            saved = json.loads(path.read_text())
            self.penalty.multiplier = as_real("multiplier", saved["multiplier"], 0.0, 1e12)
            self.history[:] = list(saved.get("history", []))
        except (OSError, ValueError, KeyError, TypeError) as error:
            print(f"lylatherm: {path} could not be read ({type(error).__name__}: {error}); "
                  "the multiplier restarts at 0", file=sys.stderr)


class LagrangianPPO:
    """PPO under ``E[episode cost] <= cost_limit`` by the Lagrangian relaxation (see the module).

    Args:
        env: a stable-baselines3 VecEnv whose infos hold ``"cost"`` (``LyLAThermVecEnv``).
        cost_limit: ``d``, the episode cost allowed (>= 0).
        multiplier_lr: the dual step ``lr_lambda`` (default 0.05).
        initial_multiplier: ``lambda`` at the start (default 0).
        **ppo_kwargs: stable-baselines3 ``PPO`` arguments (``n_steps``, ``seed``, ...).
    """

    def __init__(self, env: VecEnv, cost_limit: float, multiplier_lr: float = HYPERPARAMETERS["multiplier_lr"],
                 initial_multiplier: float = 0.0, policy: str = "MlpPolicy", **ppo_kwargs: Any) -> None:
        initial = as_real("initial_multiplier", initial_multiplier, 0.0, 1e12)
        self.penalty = CostPenalty(env)
        self.state = LagrangianState(self.penalty, cost_limit, multiplier_lr)
        self.penalty.multiplier = initial
        self.cost_limit, self.multiplier_lr = self.state.cost_limit, self.state.multiplier_lr
        self.model = PPO(policy, self.penalty, **ppo_kwargs)
        #: One entry per rollout with finished episodes: their mean cost and return, and lambda after.
        self.history = self.state.history

    @property
    def multiplier(self) -> float:
        """The Lagrange multiplier lambda now."""
        return self.penalty.multiplier

    def learn(self, total_timesteps: int, callback: Any = None, **kwargs: Any) -> LagrangianPPO:
        """Trains for ``total_timesteps``; ``callback`` runs beside the multiplier's update."""
        dual = self.state.callback()
        callbacks: list[Any] = [dual, *(callback if isinstance(callback, list) else [callback] if callback else [])]
        self.model.learn(total_timesteps, callback=callbacks, **kwargs)
        return self

    def predict(self, observation: Any, deterministic: bool = True) -> Any:
        """The policy's action (``PPO.predict``)."""
        return self.model.predict(observation, deterministic=deterministic)

    def save(self, path: Any) -> None:
        """Saves the PPO model (the multiplier is in :attr:`history`)."""
        self.model.save(path)


__all__ = ["CostPenalty", "DualAscent", "EpisodeCost", "LagrangianPPO", "LagrangianState"]
