"""A constrained learner on the certificate: PPO-Lagrangian (stable-baselines3) holding the episode
cost, the intervals outside the admissible set or with the approximation blown up
(``docs/constrained.md``), under a limit, with the shield off (``shield="report"``).

    python examples/constrained_ppo.py                 # 100k steps on LyLATherm-Disturbed-v2
    python examples/constrained_ppo.py --short         # 512 steps (what CI runs)

OmniSafe does not install beside this project's Gymnasium (``docs/constrained.md``), so the learner
is ``lylatherm_env.learning.lagrangian.LagrangianPPO``: PPO on ``(r - lambda c) / (1 + lambda)``
with ``lambda`` following dual ascent on the mean episode cost. The action range reaches past the
admissible set (``k_t_max`` twice the admissible maximum), so the constraint has something to do.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from stable_baselines3.common.vec_env import VecMonitor

import lylatherm_env as L
from lylatherm_env.integrations.sb3 import LyLAThermVecEnv
from lylatherm_env.learning.lagrangian import LagrangianPPO
from lylatherm_env.threads import apply_threads, plan_threads


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="512 steps on 1 s episodes (for CI)")
    parser.add_argument("--task", default="LyLATherm-Disturbed-v2", help="a registered task ID")
    parser.add_argument("--timesteps", type=int, default=100_000, help="env steps to train for")
    parser.add_argument("--cost-limit", type=float, default=5.0, help="episode cost allowed (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="training seed")
    parser.add_argument("--out", type=Path, default=None, help="folder for the model and history")
    args = parser.parse_args()
    if args.out is None:
        args.out = Path(tempfile.mkdtemp(prefix="constrained_ppo_")) if args.short else Path("runs/constrained_ppo")
    timesteps, n_steps, batch = (512, 32, 64) if args.short else (args.timesteps, 256, 256)
    extra = {"t_f": 1.0} if args.short else {}

    apply_threads(plan_threads())
    admissible = L.admissible_k_t("paper", case="S2")
    env = VecMonitor(LyLAThermVecEnv(num_envs=8, seed=args.seed, env_id=args.task, shield="report",
                                     k_t_max=2 * admissible, **extra))
    model = LagrangianPPO(env, cost_limit=args.cost_limit, n_steps=n_steps, batch_size=batch,
                          seed=args.seed, verbose=0)
    model.learn(timesteps)
    args.out.mkdir(parents=True, exist_ok=True)
    model.save(args.out / "model.zip")
    (args.out / "lagrangian.json").write_text(json.dumps(
        {"task": args.task, "cost_limit": args.cost_limit, "timesteps": timesteps, "history": model.history},
        indent=1))
    last = model.history[-1] if model.history else {"mean_cost": float("nan"), "mean_return": float("nan")}
    print(f"trained {timesteps} steps: lambda = {model.multiplier:.4g}, last rollout's episodes: "
          f"cost {last['mean_cost']:.3g} (limit {args.cost_limit:g}), return {last['mean_return']:.4g}")
    print(f"wrote {args.out}/model.zip and lagrangian.json")


if __name__ == "__main__":
    main()
