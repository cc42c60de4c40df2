"""``lylatherm train`` and ``lylatherm evaluate``.

    lylatherm train [--algo ppo|sac] [--timesteps N] [--num-envs N] [--out DIR] [env options]
    lylatherm evaluate RUN_DIR [--seeds 16] [--out DIR]

The documented small-budget run (under 10 minutes on a 2-core machine):

    lylatherm train --algo ppo --timesteps 60000 --num-envs 8 --t-f 10 --out runs/ppo
    lylatherm evaluate runs/ppo
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def _env_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("environment (LyLATherm-v0 arguments)")
    group.add_argument("--preset", default="paper", choices=("paper", "published-code"))
    group.add_argument("--action-mode", default="k_t", choices=("k_t", "k_t+law"))
    group.add_argument("--case", default=None, choices=("S1", "S2", "S3", "S4"),
                       help="the law held in k_t mode (default S2)")
    group.add_argument("--shield", default="clip", choices=("clip", "report", "off"))
    group.add_argument("--k-t-max", type=float, default=None,
                       help="top of the kT range (default: the largest admissible kT)")
    group.add_argument("--t-f", type=float, default=None, help="episode length in s (default 30)")
    group.add_argument("--control-interval", type=float, default=0.1)


def env_kwargs_from(args: argparse.Namespace) -> dict[str, Any]:
    """The LyLATherm-v0 arguments the options give."""
    kwargs: dict[str, Any] = {"preset": args.preset, "action_mode": args.action_mode,
                              "shield": args.shield, "control_interval": args.control_interval}
    if args.case is not None:
        kwargs["case"] = args.case
    if args.k_t_max is not None:
        kwargs["k_t_max"] = args.k_t_max
    if args.t_f is not None:
        kwargs["t_f"] = args.t_f
    return kwargs


def add_subcommands(sub: Any) -> None:
    """Adds ``train`` and ``evaluate`` to the ``lylatherm`` command."""
    train = sub.add_parser("train", help="train a temperature policy (PPO or SAC)",
                           description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    train.add_argument("--algo", default="ppo", choices=("ppo", "sac"))
    train.add_argument("--timesteps", type=int, default=60_000, help="env steps (default 60000)")
    train.add_argument("--num-envs", type=int, default=8)
    train.add_argument("--threads", type=int, default=None, help="worker threads (default: cores)")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--out", type=Path, default=Path("runs/ppo"))
    train.add_argument("--checkpoint-every", type=int, default=10_000)
    train.add_argument("--tensorboard", action="store_true", help="log to OUT/tensorboard")
    train.add_argument("--no-progress", action="store_true")
    _env_options(train)
    train.set_defaults(run=_train)

    evaluate = sub.add_parser("evaluate", help="a trained policy against fixed baselines",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    evaluate.add_argument("run_dir", type=Path, help="directory written by lylatherm train")
    evaluate.add_argument("--seeds", type=int, default=16, help="held-out seeds (default 16)")
    evaluate.add_argument("--first-seed", type=int, default=10_000)
    evaluate.add_argument("--sweep-seeds", type=int, default=4,
                          help="tuning seeds of the constant-kT sweep (default 4)")
    evaluate.add_argument("--sweep-points", type=int, default=8)
    evaluate.add_argument("--out", type=Path, default=None, help="default RUN_DIR/evaluation")
    evaluate.add_argument("--no-progress", action="store_true")
    evaluate.set_defaults(run=_evaluate)


def _train(args: argparse.Namespace) -> int:
    from lylatherm_env.learning.training import train

    out = train(args.out, algo=args.algo, total_timesteps=args.timesteps, num_envs=args.num_envs,
                seed=args.seed, env_kwargs=env_kwargs_from(args),
                checkpoint_every=args.checkpoint_every, tensorboard=args.tensorboard,
                progress=not args.no_progress, threads=args.threads)
    print(f"trained policy written to {out}/ (model.zip, vecnormalize.pkl, training.json, "
          "monitor.csv, checkpoints/)")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from lylatherm_env.learning.evaluation import evaluate, markdown

    report = evaluate(args.run_dir, out=args.out, seeds=args.seeds, first_seed=args.first_seed,
                      sweep_seeds=args.sweep_seeds, sweep_points=args.sweep_points,
                      progress=not args.no_progress)
    print(markdown(report))
    print(f"evaluation written to {args.out or args.run_dir / 'evaluation'}/")
    return 0
