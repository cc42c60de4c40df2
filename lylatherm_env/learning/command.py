"""``lylatherm train``, ``lylatherm evaluate`` and ``lylatherm tasks``.

    lylatherm train [--task ID] [--algo ppo|sac|ppo-lag] [--timesteps N] [--num-envs N] [--out DIR] [env options]
    lylatherm train --seeds 0 1 2 3 4 --out DIR [...]   (one run folder per seed: DIR/seed-<s>)
    lylatherm train --resume RUN_DIR [--timesteps N]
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
extends them). ``verdict`` aggregates run folders across training seeds with rliable (IQM,
intervals, probability of improvement, performance profiles, normalised scores).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from lylatherm_env._core import MATH_LIBRARIES, NOISE_STREAMS, LyLAThermError, resolve_config
from lylatherm_env.cli import plain
from lylatherm_env.learning.training import ALGORITHMS, HYPERPARAMETERS, as_recorded
from lylatherm_env.tasks.actions import ACTION_MODES
from lylatherm_env.tasks.registry import TASKS, task_kwargs


def task_horizons() -> str:
    """Each task's own ``t_f``, grouped: "30 for LyLATherm-v0, 10 for the other tasks"."""
    paper = resolve_config("paper", {})["t_f"]
    own = {spec.id: float(spec.kwargs.get("t_f", paper)) for spec in TASKS.values()}
    values = sorted(set(own.values()), key=lambda v: -sum(1 for t in own.values() if t == v))
    common = values[0]
    rare = [f"{v:g} for {', '.join(i for i, t in own.items() if t == v)}" for v in values[1:]]
    return ", ".join([*rare, f"{common:g} for the other tasks"]) if rare else f"{common:g}"


def _env_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("environment (LyLATherm-v0 arguments)")
    group.add_argument("--task", default="LyLATherm-v0", choices=tuple(TASKS),
                       help="the registered task (its arguments, with the options below on top)")
    group.add_argument("--preset", default="paper", choices=("paper", "published-code"),
                       help="the parameter preset (default paper)")
    group.add_argument("--action-mode", default="k_t", choices=tuple(ACTION_MODES),
                       help="what the action sets: kT, kT and the law, or a schedule (default k_t)")
    group.add_argument("--case", default=None, choices=("S1", "S2", "S3", "S4"),
                       help="the law held in k_t mode (default S2)")
    group.add_argument("--shield", default="clip", choices=("clip", "report", "off"),
                       help="keep actions in the certificate's admissible set (clip, default), or only report")
    group.add_argument("--k-t-max", type=float, default=None,
                       help="top of the kT range (default: the largest admissible kT)")
    group.add_argument("--t-f", type=float, default=None,
                       help=f"episode length in s (default: the task's own; {task_horizons()})")
    group.add_argument("--control-interval", type=float, default=0.1,
                       help="simulated seconds per env step (default 0.1)")
    group.add_argument("--reward-weights", nargs="+", default=None, metavar="TERM=W",
                       help="reward term weights, e.g. tracking_rms=1 effort=1e-6 (default: the task's)")
    group.add_argument("--noise-stream", default=None, choices=NOISE_STREAMS,
                       help="the Wiener increments' generator: lanes draws them about twice as fast, "
                            "other numbers of the same distribution (default: the task's, sequential)")
    group.add_argument("--math-library", default=None, choices=MATH_LIBRARIES,
                       help="where sin, cos, exp, ln and tanh come from: portable gives the same bits on "
                            "every platform (default: system, the platform's libm)")
    group.add_argument("--set", nargs="+", default=None, metavar="FIELD=VALUE", dest="overrides",
                       help="engine configuration fields on top of the task's (lylatherm_env.CONFIG_FIELDS), "
                            "e.g. weight_noise=false (the deterministic loop: kT only sets the Ito "
                            "compensation gain) or u_max=300; values are read as JSON, else as text")


#: The environment arguments with a ``lylatherm train`` option of their own (the others go
#: through ``--set``, reward weights through ``--reward-weights``).
ENV_OPTIONS = {"preset": "--preset", "action_mode": "--action-mode", "case": "--case", "shield": "--shield",
               "k_t_max": "--k-t-max", "t_f": "--t-f", "control_interval": "--control-interval",
               "noise_stream": "--noise-stream", "math_library": "--math-library"}


def env_kwargs_from(args: argparse.Namespace) -> dict[str, Any]:
    """The environment arguments the options give: the task's, with the options on top."""
    # Each option of ENV_OPTIONS is stored under its argument's name; None: not given.
    kwargs: dict[str, Any] = {name: getattr(args, name) for name in ENV_OPTIONS if getattr(args, name) is not None}
    if args.reward_weights is not None:
        kwargs["reward_weights"] = reward_weights_from(args.reward_weights)
    kwargs.update(overrides_from(args.overrides or []))
    return task_kwargs(TASKS[args.task], kwargs)


def overrides_from(pairs: list[str]) -> dict[str, Any]:
    """``["weight_noise=false", "u_max=300"]`` as ``{"weight_noise": False, "u_max": 300}``: each
    value read as JSON, else kept as text; the names are checked against the engine's fields
    (the values by the Task, before anything is written).
    """
    import json

    from lylatherm_env import CONFIG_FIELDS, OutOfRangeError, UnknownNameError

    overrides: dict[str, Any] = {}
    for pair in pairs:
        name, sep, text = pair.partition("=")
        if not sep or not name:
            raise OutOfRangeError(f"--set {pair!r}: expected FIELD=VALUE, e.g. weight_noise=false")
        if name not in CONFIG_FIELDS:
            raise UnknownNameError(f"--set {pair!r}: unknown configuration field {name!r} "
                                   "(see lylatherm_env.CONFIG_FIELDS)")
        try:
            overrides[name] = json.loads(text)
        except ValueError:
            overrides[name] = text
    return overrides


def reward_weights_from(pairs: list[str]) -> dict[str, float]:
    """``["tracking_rms=1", "effort=1e-6"]`` as a dict (the terms are checked by the Task)."""
    from lylatherm_env import OutOfRangeError

    weights = {}
    for pair in pairs:
        term, _, value = pair.partition("=")
        try:
            weights[term] = float(value)
        except ValueError:
            raise OutOfRangeError(f"--reward-weights {pair!r}: expected TERM=WEIGHT, e.g. effort=1e-6") from None
    return weights


def train_options(meta: dict[str, Any]) -> list[str]:
    """The ``lylatherm train`` words that set a run's algorithm, task, hyperparameters and
    environment arguments (``meta``: its ``training.json``) apart from the defaults: the inverse
    of :func:`env_kwargs_from` and the hyperparameter options.
    """
    import json

    from lylatherm_env.cli import parser

    def text(value: Any) -> str:  # floats in full: the command must give the same bits
        return repr(value) if isinstance(value, float) else str(value)

    task = meta.get("task", "LyLATherm-v0")
    defaults = parser().parse_args(["train", "--task", task])
    words = ["lylatherm", "train", "--task", task, "--algo", meta["algo"]]
    if meta["num_envs"] != defaults.num_envs:
        words += ["--num-envs", str(meta["num_envs"])]
    for name, value in as_recorded({**HYPERPARAMETERS, **meta.get("hyperparameters", {})}).items():
        if value != as_recorded(HYPERPARAMETERS[name]):
            words += [f"--{name.replace('_', '-')}", *map(text, value if isinstance(value, list) else [value])]
    default_env = as_recorded(env_kwargs_from(defaults))
    fields = []  # one --set for all of them: a second --set would replace the first
    for name, value in as_recorded(meta["env_kwargs"]).items():
        if value == default_env.get(name):
            continue
        if name in ENV_OPTIONS:
            words += [ENV_OPTIONS[name], text(value)]
        elif name == "reward_weights":
            words += ["--reward-weights", *(f"{term}={weight!r}" for term, weight in value.items())]
        else:
            fields.append(f"{name}={json.dumps(value)}")
    return words + (["--set", *fields] if fields else [])


def train_command(options: list[str], seeds: list[int], timesteps: int, out: Path | None = None) -> str:
    """The ``lylatherm train --seeds`` command that trains runs of the settings ``options``
    (:func:`train_options`) on ``seeds`` to ``timesteps`` env steps, into ``out/seed-<s>``.
    """
    import shlex

    words = [*options, "--seeds", *map(str, seeds), "--timesteps", str(timesteps)]
    return shlex.join(words + (["--out", str(out)] if out is not None else []))


def add_subcommands(sub: Any) -> None:
    """Adds ``train`` and ``evaluate`` to the ``lylatherm`` command."""
    train = sub.add_parser("train", help="train a temperature policy (PPO or SAC)",
                           description=plain(__doc__), formatter_class=argparse.RawDescriptionHelpFormatter)
    train.add_argument("--algo", default="ppo", choices=ALGORITHMS,
                       help="the algorithm (default ppo; ppo-lag: PPO-Lagrangian under --cost-limit, "
                            "docs/constrained.md)")
    train.add_argument("--timesteps", type=int, default=None, help="env steps (default 60000)")
    train.add_argument("--num-envs", type=int, default=8, help="environments stepped together (default 8)")
    train.add_argument("--threads", type=int, default=None,
                       help="the batch's worker threads (default: every core; they step while the learner waits)")
    train.add_argument("--learner-threads", type=int, default=None,
                       help="torch's threads for the policy update (default 1: a small MLP has nothing to share "
                            "out, and more threads spin on the batch's cores)")
    train.add_argument("--seed", type=int, default=0, help="seed of the policy and the training episodes (default 0)")
    train.add_argument("--seeds", type=int, nargs="+", default=None, metavar="SEED",
                       help="several training seeds, one run folder each (OUT/seed-<s>), one after another; "
                            "the same command again resumes the unfinished ones, skips the finished ones and "
                            "extends them to a larger --timesteps")
    train.add_argument("--dry-run", action="store_true",
                       help="with --seeds: train nothing; say what each run would do (start, resume at its latest "
                            "checkpoint, skip) and how many env steps are left")
    train.add_argument("--backend", default="local", choices=("local", "ray"),
                       help="with --seeds: train them one after another here (local, default), or side by side "
                            "as Ray tasks (ray; the run folders must be on storage every node sees)")
    train.add_argument("--ray-address", default=None,
                       help="with --backend ray: the cluster to join (default: start a local Ray)")
    train.add_argument("--out", type=Path, default=Path("runs/ppo"), help="the run folder (default runs/ppo)")
    train.add_argument("--resume", type=Path, default=None, metavar="RUN_DIR",
                       help="continue RUN_DIR from its latest checkpoint, with its own settings "
                            "(--timesteps, when given, is the new total)")
    train.add_argument("--force", action="store_true", help="replace the run already in --out")
    train.add_argument("--checkpoint-every", type=int, default=10_000,
                       help="env steps between checkpoints (default 10000)")
    train.add_argument("--keep-checkpoints", type=int, default=None, metavar="N",
                       help="keep only the N newest checkpoints (default: all)")
    train.add_argument("--tensorboard", action="store_true", help="log to OUT/tensorboard")
    hyper = train.add_argument_group("hyperparameters")
    hyper.add_argument("--learning-rate", type=float, default=3e-4, help="optimizer step size (default 3e-4)")
    hyper.add_argument("--n-steps", type=int, default=None,
                       help="PPO: steps per env per update (default min(256, timesteps / num_envs))")
    hyper.add_argument("--batch-size", type=int, default=None, help="minibatch size (default PPO 64, SAC 256)")
    hyper.add_argument("--gamma", type=float, default=0.99, help="discount factor (default 0.99)")
    hyper.add_argument("--net-arch", type=int, nargs="+", default=[64, 64],
                       help="hidden layer sizes of the policy and value networks (default 64 64)")
    hyper.add_argument("--cost-limit", type=float, default=HYPERPARAMETERS["cost_limit"],
                       help="ppo-lag: the mean episode cost allowed (default 5: intervals outside the "
                            "admissible set or with the approximation blown up)")
    hyper.add_argument("--multiplier-lr", type=float, default=HYPERPARAMETERS["multiplier_lr"],
                       help="ppo-lag: the Lagrange multiplier's dual step (default 0.05)")
    train.add_argument("--no-progress", action="store_true", help="no progress bar")
    _env_options(train)
    train.set_defaults(run=_train)

    evaluate = sub.add_parser("evaluate", help="a trained policy against fixed baselines",
                              description=plain(__doc__), formatter_class=argparse.RawDescriptionHelpFormatter)
    evaluate.add_argument("run_dir", type=Path, help="directory written by lylatherm train")
    evaluate.add_argument("--seeds", type=int, default=16, help="held-out seeds (default 16)")
    evaluate.add_argument("--first-seed", type=int, default=10_000, help="the first held-out seed (default 10000)")
    evaluate.add_argument("--sweep-seeds", type=int, default=4,
                          help="tuning seeds of the constant-kT sweep (default 4)")
    evaluate.add_argument("--sweep-points", type=int, default=9,
                          help="constant kT values of the sweep, both ends of the range included (default 9)")
    evaluate.add_argument("--out", type=Path, default=None, help="default RUN_DIR/evaluation")
    evaluate.add_argument("--no-progress", action="store_true", help="no progress bar")
    evaluate.set_defaults(run=_evaluate)

    verdict = sub.add_parser("verdict", help="runs across training seeds, aggregated with rliable",
                             description=plain(verdict_doc()), formatter_class=argparse.RawDescriptionHelpFormatter)
    verdict.add_argument("runs", type=Path, nargs="+", help="run folders written by lylatherm train")
    verdict.add_argument("--seeds", type=int, default=16, help="held-out seeds (default 16)")
    verdict.add_argument("--first-seed", type=int, default=10_000, help="the first held-out seed (default 10000)")
    verdict.add_argument("--tuning-seeds", type=int, default=4, help="tuning seeds of the baselines (default 4)")
    verdict.add_argument("--sweep-points", type=int, default=9, help="constant kT values of the sweep (default 9)")
    verdict.add_argument("--reps", type=int, default=2000, help="bootstrap resamples (default 2000)")
    verdict.add_argument("--out", type=Path, default=Path("verdict"), help="the report folder (default verdict)")
    verdict.add_argument("--no-progress", action="store_true", help="no progress bar")
    verdict.set_defaults(run=_verdict)

    tasks = sub.add_parser("tasks", help="per task: the constant-kT sweep and the tuned baselines",
                           description=plain(overview_doc()), formatter_class=argparse.RawDescriptionHelpFormatter)
    tasks.add_argument("--task", action="append", choices=tuple(TASKS), default=None,
                       help="a task to include (repeatable; default: every task)")
    tasks.add_argument("--seeds", type=int, default=16, help="held-out seeds (default 16)")
    tasks.add_argument("--tuning-seeds", type=int, default=4, help="tuning seeds (default 4)")
    tasks.add_argument("--points", type=int, default=9, help="constant kT values of the sweep (default 9)")
    tasks.add_argument("--out", type=Path, default=Path("lylatherm-tasks"),
                       help="the report folder (default lylatherm-tasks)")
    tasks.add_argument("--no-progress", action="store_true", help="no progress bar")
    tasks.set_defaults(run=_tasks)


def _train(args: argparse.Namespace) -> int:
    from lylatherm_env.learning.training import train

    if args.resume is not None:
        out = train(args.resume, total_timesteps=args.timesteps or 0, resume=True,
                    progress=not args.no_progress, threads=args.threads, learner_threads=args.learner_threads)
        print(f"resumed run written to {out}/")
        return 0
    timesteps = 60_000 if args.timesteps is None else args.timesteps
    settings = dict(algo=args.algo, total_timesteps=timesteps, num_envs=args.num_envs,
                    env_kwargs=env_kwargs_from(args), task=args.task,
                    hyperparameters={"learning_rate": args.learning_rate, "n_steps": args.n_steps,
                                     "batch_size": args.batch_size, "gamma": args.gamma,
                                     "net_arch": tuple(args.net_arch), "cost_limit": args.cost_limit,
                                     "multiplier_lr": args.multiplier_lr},
                    checkpoint_every=args.checkpoint_every, keep_checkpoints=args.keep_checkpoints,
                    tensorboard=args.tensorboard,
                    progress=not args.no_progress, threads=args.threads, learner_threads=args.learner_threads)
    if args.seeds is not None:
        return _train_seeds(args, settings)
    if args.dry_run:
        raise LyLAThermError("--dry-run goes with --seeds (one run folder per seed, each resumed or skipped)")
    out = train(args.out, seed=args.seed, force=args.force, **settings)
    print(f"trained policy written to {out}/ (model.zip, vecnormalize.npz, training.json, "
          "monitor.csv, checkpoints/)")
    return 0


def _train_seeds(args: argparse.Namespace, settings: dict[str, Any]) -> int:
    """``--seeds``: one folder per seed, each trained, resumed or skipped, here or on Ray."""
    from lylatherm_env.learning.training import train_seeds

    runs = train_seeds(args.out, args.seeds, settings, force=args.force, backend=args.backend,
                       address=args.ray_address, dry_run=args.dry_run)
    if args.dry_run:
        return 0
    print(f"{len(runs)} runs in {args.out}/ (seed-<s>/); aggregate them with lylatherm verdict {args.out}/seed-*")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from lylatherm_env.learning.evaluation import evaluate, markdown

    report = evaluate(args.run_dir, out=args.out, seeds=args.seeds, first_seed=args.first_seed,
                      sweep_seeds=args.sweep_seeds, sweep_points=args.sweep_points,
                      progress=not args.no_progress)
    print(markdown(report))
    print(f"evaluation written to {args.out or args.run_dir / 'evaluation'}/")
    return 0


def _verdict(args: argparse.Namespace) -> int:
    from lylatherm_env.learning.verdict import verdict
    from lylatherm_env.learning.verdict_report import markdown, write
    from lylatherm_env.outputs import check_destination

    check_destination(args.out)
    report = verdict(args.runs, seeds=args.seeds, first_seed=args.first_seed, tuning_seeds=args.tuning_seeds,
                     sweep_points=args.sweep_points, reps=args.reps, progress=not args.no_progress)
    write(report, args.out)
    print(markdown(report))
    print(f"verdict written to {args.out}/ (verdict.md, verdict.json, verdict.png, learning_curves.png, k_t.png)")
    return 0


def verdict_doc() -> str:
    """The ``lylatherm verdict`` help text."""
    from lylatherm_env.learning import verdict

    return verdict.__doc__ or ""


def overview_doc() -> str:
    """The ``lylatherm tasks`` help text."""
    from lylatherm_env.learning import overview

    return overview.__doc__ or ""


def _tasks(args: argparse.Namespace) -> int:
    from lylatherm_env.learning.overview import markdown, overview, write
    from lylatherm_env.outputs import check_destination

    check_destination(args.out)
    report = overview(args.task or list(TASKS), seeds=args.seeds, tuning_seeds=args.tuning_seeds,
                      points=args.points, progress=not args.no_progress)
    write(report, args.out)
    print(markdown(report))
    print(f"overview written to {args.out}/ (tasks.md, tasks.json, tasks.png)")
    return 0
