"""``lylatherm evaluate``: a trained policy against tuned baselines, on held-out seeds.

    lylatherm evaluate RUN_DIR [--seeds 16] [--tuning-seeds 4] [--sweep-points 9] [--out DIR]

The run folder is one written by ``lylatherm train``; a run that did not finish is evaluated at
its latest checkpoint. The baselines (the best constant kT of a sweep, the best hand schedule,
the best constant with a robust modification, the gain-matched controller, S1, the paper's laws,
and the open-loop schedules: the two-level step, the CMA-ES piecewise-constant schedule and the
refined decay, from their committed tunings where those match, else tuned here and cached) are
tuned on the tuning seeds in the policy's own task, and every controller runs the same held-out
seeds, paired by seed. The strongest baseline is the one of the highest mean return on the
tuning seeds. The feedback test: the policy minus its own mean kT(t) played back open-loop on
the same seeds. Writes RUN_DIR/evaluation (or --out): the report, its JSON, the episodes and the
figures.
(--sweep-seeds, the earlier name of --tuning-seeds, still works.)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from lylatherm_env._help import add_open_loop_arguments, add_seed_arguments, plain
from lylatherm_env.learning.instance_options import add_instances_option, instances_of
from lylatherm_env.settings import (
    FIRST_TUNING_SEED,
    HELD_OUT_SEEDS,
    SWEEP_POINTS,
    TUNING_SEEDS,
)

#: The subcommand's name and its line in ``lylatherm --help``.
NAME, HELP = "evaluate", "a trained policy against fixed baselines"


def description() -> str:
    """The ``lylatherm evaluate --help`` text.

    Returns:
        This module's documentation, without markup.
    """
    return plain(__doc__)


class DeprecatedAlias(argparse.Action):
    """An option's earlier name: stores the value under the new name, with a line on stderr."""

    def __init__(self, *args: Any, new: str, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.new = new

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        """Stores ``values`` and says the option's new name."""
        print(f"{parser.prog}: {option_string} is deprecated: use {self.new}", file=sys.stderr)
        setattr(namespace, self.dest, values)


def add_arguments(evaluate: argparse.ArgumentParser) -> None:
    """Adds the options of ``lylatherm evaluate``.

    Args:
        evaluate: The subcommand's parser.
    """
    evaluate.add_argument("run_dir", type=Path, help="directory written by lylatherm train")
    add_seed_arguments(evaluate, HELD_OUT_SEEDS)
    evaluate.add_argument("--tuning-seeds", type=int, default=TUNING_SEEDS,
                          help=f"tuning seeds of the baselines: the constant-kT sweep and the schedules "
                               f"(default {TUNING_SEEDS})")
    evaluate.add_argument("--tuning-first-seed", type=int, default=FIRST_TUNING_SEED,
                          help=f"the first tuning seed (default {FIRST_TUNING_SEED})")
    add_open_loop_arguments(evaluate)
    evaluate.add_argument("--sweep-seeds", type=int, dest="tuning_seeds", action=DeprecatedAlias,
                          default=argparse.SUPPRESS, new="--tuning-seeds", help="deprecated: --tuning-seeds")
    evaluate.add_argument("--sweep-points", type=int, default=SWEEP_POINTS,
                          help=f"constant kT values of the sweep, both ends of the range included "
                               f"(default {SWEEP_POINTS})")
    add_instances_option(evaluate)
    evaluate.add_argument("--out", type=Path, default=None, help="default RUN_DIR/evaluation")
    evaluate.add_argument("--no-progress", action="store_true", help="no progress bar")


def main(args: argparse.Namespace) -> int:
    """Runs ``lylatherm evaluate`` and prints its report.

    Args:
        args: The parsed options.

    Returns:
        The exit status, 0.
    """
    from lylatherm_env.learning.evaluation import evaluate, markdown

    report = evaluate(args.run_dir, out=args.out, seeds=args.seeds, first_seed=args.first_seed,
                      tuning_seeds=args.tuning_seeds, tuning_first_seed=args.tuning_first_seed,
                      sweep_points=args.sweep_points, progress=not args.no_progress, open_loop=not args.no_open_loop,
                      open_loop_cache=args.open_loop_cache, instances=instances_of(args.instances))
    print(markdown(report))
    print(f"evaluation written to {args.out or args.run_dir / 'evaluation'}/")
    return 0
