"""A CleanRL-style PPO (continuous actions) on ``gym.make_vec``: the whole algorithm in one file.

    python examples/cleanrl_ppo.py               # 100k steps on LyLATherm-Noisy-v0, 8 sub-envs
    python examples/cleanrl_ppo.py --short       # 2 updates of 8 x 32 steps (what CI runs)
    python examples/cleanrl_ppo.py --score 16    # then the policy scored against the tuned baselines

The batch is the native one (``vectorization_mode="vector_entry_point"``: all sub-envs stepped
in Rust, in parallel); Gymnasium's own vector wrappers add episode statistics, action clipping
and observation / reward normalisation. Follows CleanRL's ``ppo_continuous_action.py`` (Huang et
al., JMLR 2022), with one change for Gymnasium 1.x's default ``autoreset_mode="next_step"``: the
step after an episode's end only resets that sub-env (its action is ignored), so that step is
masked out of the loss; its ``done`` flag already stops the advantage at the episode's end.

``--score K`` scores the trained policy (its mean action, on the observations normalised by the
statistics training ended with, clipped as in training) with ``lylatherm_env.learning.score`` on
the first ``K`` held-out seeds of the task's own instance (``--instances test``: its registered
test instances), against the tuned baselines (with ``--instances``, tuned on the task's train
instances), and writes ``cleanrl_score.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from torch.distributions.normal import Normal

import lylatherm_env  # noqa: F401  (registers the tasks)
from lylatherm_env.threads import apply_threads, plan_threads


def layer(inputs: int, outputs: int, std: float = float(np.sqrt(2))) -> nn.Linear:
    """A linear layer with CleanRL's orthogonal initialisation."""
    linear = nn.Linear(inputs, outputs)
    nn.init.orthogonal_(linear.weight, std)
    nn.init.constant_(linear.bias, 0.0)
    return linear


class Agent(nn.Module):
    """Separate tanh MLPs for the value and the Gaussian policy's mean; a state-free log std."""

    def __init__(self, observations: int, actions: int) -> None:
        super().__init__()
        self.critic = nn.Sequential(layer(observations, 64), nn.Tanh(), layer(64, 64), nn.Tanh(), layer(64, 1, 1.0))
        self.actor_mean = nn.Sequential(layer(observations, 64), nn.Tanh(), layer(64, 64), nn.Tanh(),
                                        layer(64, actions, 0.01))
        self.actor_logstd = nn.Parameter(torch.zeros(1, actions))

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """The critic's value."""
        return self.critic(obs)

    def act(self, obs: torch.Tensor, action: torch.Tensor | None = None):  # type: ignore[no-untyped-def]
        """A sampled (or given) action, its log-probability, the entropy and the value."""
        mean = self.actor_mean(obs)
        dist = Normal(mean, self.actor_logstd.expand_as(mean).exp())
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action).sum(1), dist.entropy().sum(1), self.critic(obs)


def make_envs(task: str, num_envs: int, gamma: float, **task_kwargs: float) -> gym.vector.VectorEnv:
    """The native batch with Gymnasium's vector wrappers, as CleanRL wraps its envs."""
    envs = gym.make_vec(task, num_envs=num_envs, vectorization_mode="vector_entry_point", **task_kwargs)
    envs = gym.wrappers.vector.RecordEpisodeStatistics(envs)
    envs = gym.wrappers.vector.ClipAction(envs)
    envs = gym.wrappers.vector.NormalizeObservation(envs)
    envs = gym.wrappers.vector.TransformObservation(envs, lambda o: np.clip(o, -10, 10))
    envs = gym.wrappers.vector.NormalizeReward(envs, gamma=gamma)
    return gym.wrappers.vector.TransformReward(envs, lambda r: np.clip(r, -10, 10))


def frozen_policy(agent: Agent, envs: gym.vector.VectorEnv):  # type: ignore[no-untyped-def]
    """The trained policy as a batched callable: the mean action on observations normalised by the
    statistics training ended with (Gymnasium's ``NormalizeObservation``), clipped to [-10, 10] as
    in training; the action clipped to [-1, 1], as ``ClipAction`` did."""
    wrapper = envs
    while not isinstance(wrapper, gym.wrappers.vector.NormalizeObservation):
        wrapper = wrapper.env
    mean, std = wrapper.obs_rms.mean.copy(), np.sqrt(wrapper.obs_rms.var + wrapper.epsilon)

    def policy(observations: np.ndarray) -> np.ndarray:
        normalised = np.clip((observations - mean) / std, -10, 10)
        with torch.no_grad():
            action = agent.actor_mean(torch.tensor(normalised, dtype=torch.float32)).numpy()
        return np.clip(action, -1.0, 1.0)

    return policy


def main() -> None:  # CleanRL keeps its training loop in one function, and so does this copy
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true",
                        help="2 updates of 8 x 32 steps on 2 s episodes, so that episodes finish (for CI)")
    parser.add_argument("--task", default="LyLATherm-Noisy-v0", help="a registered task ID")
    parser.add_argument("--timesteps", type=int, default=100_000, help="env steps to train for")
    parser.add_argument("--seed", type=int, default=0, help="seeds the envs (seed + i) and torch")
    parser.add_argument("--score", type=int, default=0, metavar="K", help="score the policy on K held-out seeds")
    parser.add_argument("--instances", default=None, help="score on train, test or a CSV file's instances")
    args = parser.parse_args()
    apply_threads(plan_threads())  # one torch thread for the small policy; the batch takes the cores
    num_envs, num_steps, epochs, minibatches = 8, (32 if args.short else 256), 10, 4
    gamma, lam, clip, lr, ent_coef, vf_coef, max_grad = 0.99, 0.95, 0.2, 3e-4, 0.0, 0.5, 0.5
    batch = num_envs * num_steps
    updates = 2 if args.short else max(args.timesteps // batch, 1)

    torch.manual_seed(args.seed)
    envs = make_envs(args.task, num_envs, gamma, **({"t_f": 2.0} if args.short else {}))
    obs_size, act_size = envs.single_observation_space.shape[0], envs.single_action_space.shape[0]
    agent = Agent(obs_size, act_size)
    optimizer = torch.optim.Adam(agent.parameters(), lr=lr, eps=1e-5)

    obs = torch.zeros((num_steps, num_envs, obs_size))
    actions = torch.zeros((num_steps, num_envs, act_size))
    logprobs, rewards, dones, values = (torch.zeros((num_steps, num_envs)) for _ in range(4))

    next_obs = torch.tensor(envs.reset(seed=args.seed)[0], dtype=torch.float32)
    next_done = torch.zeros(num_envs)
    start, returns = time.perf_counter(), []
    for update in range(1, updates + 1):
        optimizer.param_groups[0]["lr"] = lr * (1.0 - (update - 1.0) / updates)  # linear annealing
        for step in range(num_steps):
            obs[step], dones[step] = next_obs, next_done
            with torch.no_grad():
                action, logprob, _, value = agent.act(next_obs)
            actions[step], logprobs[step], values[step] = action, logprob, value.flatten()
            next_obs_np, reward, terminated, truncated, infos = envs.step(action.numpy().astype(np.float64))
            rewards[step] = torch.tensor(reward, dtype=torch.float32)
            next_obs = torch.tensor(next_obs_np, dtype=torch.float32)
            next_done = torch.tensor(np.logical_or(terminated, truncated), dtype=torch.float32)
            if "episode" in infos:
                returns += infos["episode"]["r"][infos["_episode"]].tolist()

        with torch.no_grad():  # generalised advantage estimation
            advantages = torch.zeros_like(rewards)
            last = torch.zeros(num_envs)
            next_value = agent.value(next_obs).flatten()
            for t in reversed(range(num_steps)):
                not_done = 1.0 - (next_done if t == num_steps - 1 else dones[t + 1])
                following = next_value if t == num_steps - 1 else values[t + 1]
                delta = rewards[t] + gamma * following * not_done - values[t]
                advantages[t] = last = delta + gamma * lam * not_done * last
            targets = advantages + values

        b_obs, b_actions = obs.reshape(batch, obs_size), actions.reshape(batch, act_size)
        b_logprobs, b_adv, b_targets = logprobs.reshape(-1), advantages.reshape(-1), targets.reshape(-1)
        # obs[t] with dones[t] = 1 is an episode's final observation: the step from it is a reset.
        learned = np.flatnonzero(dones.reshape(-1).numpy() == 0)
        for _ in range(epochs):
            order = np.random.permutation(learned)
            for chunk in np.array_split(order, minibatches):
                _, newlogprob, entropy, newvalue = agent.act(b_obs[chunk], b_actions[chunk])
                ratio = (newlogprob - b_logprobs[chunk]).exp()
                adv = b_adv[chunk]
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                policy_loss = torch.max(-adv * ratio, -adv * ratio.clamp(1 - clip, 1 + clip)).mean()
                value_loss = 0.5 * ((newvalue.flatten() - b_targets[chunk]) ** 2).mean()
                loss = policy_loss - ent_coef * entropy.mean() + vf_coef * value_loss
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), max_grad)
                optimizer.step()

        steps = update * batch
        recent = f"{np.mean(returns[-16:]):.3f}" if returns else "n/a (no episode finished yet)"
        print(f"update {update}/{updates}: {steps} steps, {steps / (time.perf_counter() - start):.0f} steps/s, "
              f"mean return of the last episodes {recent}")
    if args.score:
        from lylatherm_env.learning.score import markdown, score

        seeds = list(range(10_000, 10_000 + args.score))
        report = score(frozen_policy(agent, envs), args.task, instances=args.instances, seeds=seeds,
                       name=f"CleanRL PPO, {updates * batch} steps, seed {args.seed}")
        Path("cleanrl_score.json").write_text(json.dumps(report, indent=1))
        print(markdown(report))
    envs.close()


if __name__ == "__main__":
    main()
