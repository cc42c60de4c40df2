"""``lylatherm train``, ``lylatherm evaluate`` and ``lylatherm tasks``.

    lylatherm train [--task ID] [--algo ppo|sac|ppo-lag] [--timesteps N] [--num-envs N] [--out DIR] [env options]
    lylatherm train --seeds 0 1 2 3 4 --out DIR [...]   (one run folder per seed: DIR/seed-<s>)
    lylatherm train --resume RUN_DIR [--timesteps N]
    lylatherm train --task LyLATherm-Changing-v0 --instances train [...]   (the task's train instances)
    lylatherm evaluate RUN_DIR [--seeds 16] [--out DIR]
    lylatherm verdict RUN_DIR [RUN_DIR ...] [--seeds 16] [--out DIR]
    lylatherm tasks [--task ID ...] [--seeds 16] [--out DIR]

The documented small-budget run (under 10 minutes on a 2-core machine):

    lylatherm train --algo ppo --timesteps 60000 --num-envs 8 --t-f 10 --out runs/ppo
    lylatherm evaluate runs/ppo

A run folder gets its ``training.json`` at the start and a checkpoint every
``--checkpoint-every`` steps: a killed or interrupted run continues with ``--resume``, and
``evaluate`` works on the latest checkpoint of a run that did not finish. ``train`` refuses a
folder that already holds a run unless ``--resume`` or ``--force`` (start over) is given.
With ``--seeds``, each seed trains into its own folder, one after another; running the same
command again resumes the unfinished ones and skips the finished ones (a larger ``--timesteps``
extends them). With ``--instances train|test|FILE`` the episodes run on those instances in turn
(training.json records the set, so ``--resume`` and ``evaluate`` rebuild the same env).
``verdict`` aggregates run folders across training seeds with rliable (IQM, intervals,
probability of improvement, performance profiles, normalised scores).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lylatherm_env._core import MATH_LIBRARIES, NOISE_STREAMS, LyLAThermError, resolve_config
from lylatherm_env._help import plain
from lylatherm_env.learning.instance_options import add_instances_option
from lylatherm_env.learning.options import env_kwargs_from
from lylatherm_env.settings import (
    ALGORITHMS,
    BACKENDS,
    BATCH_SIZES,
    DEFAULT_TASK,
    ENV_OPTION_DEFAULTS,
    HYPERPARAMETERS,
    N_STEPS_RANGE,
    TrainSettings,
)
from lylatherm_env.tasks.actions import ACTION_MODES
from lylatherm_env.tasks.registry import TASKS

#: The subcommand's name and its line in ``lylatherm --help``.
NAME, HELP = "train", "train a temperature policy (PPO or SAC)"


def description() -> str:
    """The ``lylatherm train --help`` text.

    Returns:
        This module's documentation, without markup.
    """
    return plain(__doc__)


def task_horizons() -> str:
    """Each task's own ``t_f``, grouped: "30 for LyLATherm-v0, 10 for the other tasks".

    Returns:
        The horizons, the most common one last.
    """
    paper = resolve_config("paper", {})["t_f"]
    own = {spec.id: float(spec.kwargs.get("t_f", paper)) for spec in TASKS.values()}
    values = sorted(set(own.values()), key=lambda v: -sum(1 for t in own.values() if t == v))
    common = values[0]
    rare = [f"{v:g} for {', '.join(i for i, t in own.items() if t == v)}" for v in values[1:]]
    return ", ".join([*rare, f"{common:g} for the other tasks"]) if rare else f"{common:g}"


def add_env_options(parser: argparse.ArgumentParser) -> None:
    """Adds the environment's options (the task's arguments, with the options on top).

    Args:
        parser: The ``lylatherm train`` parser.
    """
    env = ENV_OPTION_DEFAULTS
    group = parser.add_argument_group("environment (LyLATherm-v0 arguments)")
    group.add_argument("--task", default=DEFAULT_TASK, choices=tuple(TASKS),
                       help="the registered task (its arguments, with the options below on top)")
    group.add_argument("--preset", default=env["preset"], choices=("paper", "published-code"),
                       help=f"the parameter preset (default {env['preset']})")
    group.add_argument("--action-mode", default=env["action_mode"], choices=tuple(ACTION_MODES),
                       help=f"what the action sets: kT, kT and the law, or a schedule (default {env['action_mode']})")
    group.add_argument("--case", default=env["case"], choices=("S1", "S2", "S3", "S4"),
                       help="the law held in k_t mode (default S2)")
    group.add_argument("--shield", default=env["shield"], choices=("clip", "report", "off"),
                       help="keep actions in the certificate's admissible set (clip, default), or only report")
    group.add_argument("--k-t-max", type=float, default=env["k_t_max"],
                       help="top of the kT range (default: the largest admissible kT)")
    group.add_argument("--t-f", type=float, default=env["t_f"],
                       help=f"episode length in s (default: the task's own; {task_horizons()})")
    group.add_argument("--control-interval", type=float, default=env["control_interval"],
                       help=f"simulated seconds per env step (default {env['control_interval']:g})")
    group.add_argument("--reward-weights", nargs="+", default=None, metavar="TERM=W",
                       help="reward term weights, e.g. tracking_rms=1 effort=1e-6 (default: the task's)")
    group.add_argument("--noise-stream", default=env["noise_stream"], choices=NOISE_STREAMS,
                       help="the Wiener increments' generator: lanes draws them about twice as fast, "
                            "other numbers of the same distribution (default: the task's, sequential)")
    group.add_argument("--math-library", default=env["math_library"], choices=MATH_LIBRARIES,
                       help="where sin, cos, exp, ln and tanh come from: portable gives the same bits on "
                            "every platform (default: system, the platform's libm)")
    group.add_argument("--plant", type=Path, default=None, metavar="FILE",
                       help="a plant of your own, declared in a TOML file (docs/own_plant.md): the task runs "
                            "it instead of its own plant; its parameters are fields for --set")
    group.add_argument("--set", nargs="+", default=None, metavar="FIELD=VALUE", dest="overrides",
                       help="engine configuration fields on top of the task's (lylatherm_env.CONFIG_FIELDS), "
                            "e.g. weight_noise=false (the deterministic loop: kT only sets the Ito "
                            "compensation gain) or u_max=300; values are read as JSON, else as text")


def add_arguments(train: argparse.ArgumentParser) -> None:
    """Adds the options of ``lylatherm train``, with their defaults from :mod:`lylatherm_env.settings`.

    Args:
        train: The subcommand's parser.
    """
    run, hyperparameters = TrainSettings(), HYPERPARAMETERS
    train.add_argument("--algo", default=run.algo, choices=ALGORITHMS,
                       help=f"the algorithm (default {run.algo}; ppo-lag: PPO-Lagrangian under --cost-limit, "
                            "docs/constrained.md)")
    train.add_argument("--timesteps", type=int, default=None, help=f"env steps (default {run.total_timesteps})")
    train.add_argument("--num-envs", type=int, default=run.num_envs,
                       help=f"environments stepped together (default {run.num_envs})")
    train.add_argument("--threads", type=int, default=run.threads,
                       help="the batch's worker threads (default: every core; they step while the learner waits)")
    train.add_argument("--learner-threads", type=int, default=run.learner_threads,
                       help="torch's threads for the policy update (default 1: a small MLP has nothing to share "
                            "out, and more threads spin on the batch's cores)")
    train.add_argument("--seed", type=int, default=run.seed,
                       help=f"seed of the policy and the training episodes (default {run.seed})")
    train.add_argument("--seeds", type=int, nargs="+", default=None, metavar="SEED",
                       help="several training seeds, one run folder each (OUT/seed-<s>), one after another; "
                            "the same command again resumes the unfinished ones, skips the finished ones and "
                            "extends them to a larger --timesteps")
    train.add_argument("--dry-run", action="store_true",
                       help="with --seeds: train nothing; say what each run would do (start, resume at its latest "
                            "checkpoint, skip) and how many env steps are left")
    train.add_argument("--backend", default=run.backend, choices=BACKENDS,
                       help="with --seeds: train them one after another here (local, default), or side by side "
                            "as Ray tasks (ray; the run folders must be on storage every node sees)")
    train.add_argument("--ray-address", default=None,
                       help="with --backend ray: the cluster to join (default: start a local Ray)")
    train.add_argument("--out", type=Path, default=Path("runs/ppo"), help="the run folder (default runs/ppo)")
    train.add_argument("--resume", type=Path, default=None, metavar="RUN_DIR",
                       help="continue RUN_DIR from its latest checkpoint, with its own settings "
                            "(--timesteps, when given, is the new total)")
    train.add_argument("--force", action="store_true", help="replace the run already in --out")
    train.add_argument("--checkpoint-every", type=int, default=run.checkpoint_every,
                       help=f"env steps between checkpoints (default {run.checkpoint_every})")
    train.add_argument("--keep-checkpoints", type=int, default=run.keep_checkpoints, metavar="N",
                       help="keep only the N newest checkpoints (default: all)")
    train.add_argument("--tensorboard", action="store_true", help="log to OUT/tensorboard")
    hyper = train.add_argument_group("hyperparameters")
    hyper.add_argument("--learning-rate", type=float, default=hyperparameters["learning_rate"],
                       help=f"optimizer step size (default {hyperparameters['learning_rate']:g})")
    hyper.add_argument("--n-steps", type=int, default=hyperparameters["n_steps"],
                       help=f"PPO: steps per env per update (default min({N_STEPS_RANGE[1]}, timesteps / num_envs))")
    hyper.add_argument("--batch-size", type=int, default=hyperparameters["batch_size"],
                       help=f"minibatch size (default PPO {BATCH_SIZES['ppo']}, SAC {BATCH_SIZES['sac']})")
    hyper.add_argument("--gamma", type=float, default=hyperparameters["gamma"],
                       help=f"discount factor (default {hyperparameters['gamma']:g})")
    hyper.add_argument("--net-arch", type=int, nargs="+", default=list(hyperparameters["net_arch"]),
                       help="hidden layer sizes of the policy and value networks "
                            f"(default {' '.join(map(str, hyperparameters['net_arch']))})")
    hyper.add_argument("--cost-limit", type=float, default=hyperparameters["cost_limit"],
                       help=f"ppo-lag: the mean episode cost allowed (default {hyperparameters['cost_limit']:g}: "
                            "intervals outside the admissible set or with the approximation blown up)")
    hyper.add_argument("--multiplier-lr", type=float, default=hyperparameters["multiplier_lr"],
                       help="ppo-lag: the Lagrange multiplier's dual step "
                            f"(default {hyperparameters['multiplier_lr']:g})")
    train.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_env_options(train)
    add_instances_option(train)


def settings_from(args: argparse.Namespace) -> TrainSettings:
    """The settings the parsed options give.

    Args:
        args: The parsed ``lylatherm train`` options.

    Returns:
        The run's settings (its ``seed`` from ``--seed``).
    """
    run = TrainSettings()
    return TrainSettings(
        algo=args.algo, total_timesteps=run.total_timesteps if args.timesteps is None else args.timesteps,
        num_envs=args.num_envs, seed=args.seed, task=args.task, env_kwargs=env_kwargs_from(args),
        hyperparameters={"learning_rate": args.learning_rate, "n_steps": args.n_steps, "batch_size": args.batch_size,
                         "gamma": args.gamma, "net_arch": tuple(args.net_arch), "cost_limit": args.cost_limit,
                         "multiplier_lr": args.multiplier_lr},
        checkpoint_every=args.checkpoint_every, keep_checkpoints=args.keep_checkpoints, tensorboard=args.tensorboard,
        progress=not args.no_progress, threads=args.threads, learner_threads=args.learner_threads,
        backend=args.backend, instances=args.instances)


def main(args: argparse.Namespace) -> int:
    """Runs ``lylatherm train``.

    Args:
        args: The parsed options.

    Returns:
        The exit status, 0.

    Raises:
        LyLAThermError: ``--dry-run`` without ``--seeds``, or a bad setting (named, with its range).
    """
    from lylatherm_env.learning.training import train

    if args.resume is not None:
        out = train(args.resume, total_timesteps=args.timesteps or 0, resume=True,
                    progress=not args.no_progress, threads=args.threads, learner_threads=args.learner_threads)
        print(f"resumed run written to {out}/")
        return 0
    settings = settings_from(args)
    if args.seeds is not None:
        return _train_seeds(args, settings)
    if args.dry_run:
        raise LyLAThermError("--dry-run goes with --seeds (one run folder per seed, each resumed or skipped)")
    out = train(args.out, settings, force=args.force)
    print(f"trained policy written to {out}/ (model.zip, vecnormalize.npz, training.json, "
          "monitor.csv, checkpoints/)")
    return 0


def _train_seeds(args: argparse.Namespace, settings: TrainSettings) -> int:
    """``--seeds``: one folder per seed, each trained, resumed or skipped, here or on Ray."""
    from lylatherm_env.learning.seeds import train_seeds

    runs = train_seeds(args.out, args.seeds, settings, force=args.force, address=args.ray_address,
                       dry_run=args.dry_run)
    if args.dry_run:
        return 0
    print(f"{len(runs)} runs in {args.out}/ (seed-<s>/); aggregate them with lylatherm verdict {args.out}/seed-*")
    return 0
