"""``lylatherm verdict``: runs across training seeds, aggregated with rliable.

The help text is :mod:`lylatherm_env.learning.verdict`'s documentation.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lylatherm_env._help import add_open_loop_arguments, add_seed_arguments, plain
from lylatherm_env.learning.instance_options import add_instances_option, instances_of
from lylatherm_env.settings import (
    BOOTSTRAP_REPS,
    FIRST_TUNING_SEED,
    HELD_OUT_SEEDS,
    SWEEP_POINTS,
    TUNING_SEEDS,
)

#: The subcommand's name and its line in ``lylatherm --help``.
NAME, HELP = "verdict", "runs across training seeds, aggregated with rliable"


def description() -> str:
    """The ``lylatherm verdict --help`` text.

    Returns:
        The documentation of :mod:`lylatherm_env.learning.verdict`, without markup.
    """
    from lylatherm_env.learning import verdict

    return plain(verdict.__doc__)


def add_arguments(verdict: argparse.ArgumentParser) -> None:
    """Adds the options of ``lylatherm verdict``.

    Args:
        verdict: The subcommand's parser.
    """
    verdict.add_argument("runs", type=Path, nargs="+", help="run folders written by lylatherm train")
    add_seed_arguments(verdict, HELD_OUT_SEEDS)
    verdict.add_argument("--tuning-seeds", type=int, default=TUNING_SEEDS,
                         help=f"tuning seeds of the baselines (default {TUNING_SEEDS})")
    verdict.add_argument("--tuning-first-seed", type=int, default=FIRST_TUNING_SEED,
                         help=f"the first tuning seed (default {FIRST_TUNING_SEED})")
    add_open_loop_arguments(verdict)
    verdict.add_argument("--sweep-points", type=int, default=SWEEP_POINTS,
                         help=f"constant kT values of the sweep (default {SWEEP_POINTS})")
    verdict.add_argument("--reps", type=int, default=BOOTSTRAP_REPS,
                         help=f"bootstrap resamples (default {BOOTSTRAP_REPS})")
    add_instances_option(verdict)
    verdict.add_argument("--out", type=Path, default=Path("verdict"), help="the report folder (default verdict)")
    verdict.add_argument("--no-progress", action="store_true", help="no progress bar")


def main(args: argparse.Namespace) -> int:
    """Runs ``lylatherm verdict``, writes and prints its report.

    Args:
        args: The parsed options.

    Returns:
        The exit status, 0.
    """
    from lylatherm_env.learning.verdict import verdict
    from lylatherm_env.learning.verdict_report import markdown, write
    from lylatherm_env.outputs import check_destination

    check_destination(args.out)
    report = verdict(args.runs, seeds=args.seeds, first_seed=args.first_seed, tuning_seeds=args.tuning_seeds,
                     tuning_first_seed=args.tuning_first_seed, sweep_points=args.sweep_points, reps=args.reps,
                     progress=not args.no_progress, open_loop=not args.no_open_loop,
                     open_loop_cache=args.open_loop_cache, instances=instances_of(args.instances))
    write(report, args.out)
    print(markdown(report))
    print(f"verdict written to {args.out}/ (verdict.md, verdict.json, verdict.png, learning_curves.png, k_t.png)")
    return 0
