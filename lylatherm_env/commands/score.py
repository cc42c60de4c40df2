"""``lylatherm score``: any policy scored against the tuned baselines, on held-out seeds and instances.

    lylatherm score --policy MODULE:FUNCTION [--task ID] [--instances train|test|FILE] [--seeds 16]
                    [--first-seed 10000] [--obs-context FIELD ...] [--out score.json]
                    [--tuning-seeds 4] [--tuning-first-seed 20000] [--sweep-points 9] [--no-open-loop]

The policy is a batched callable from observations (N, d) to actions (N, m) in [-1, 1], named as
module:function (a module on the path, or path/to/file.py:function): a CleanRL or RLlib network, a
hand-written schedule, anything. It runs one episode per seed on each instance of the task's
environment, against the best constant kT and the strongest non-learned baseline, tuned on the
tuning seeds: on the task's own instance the shipped baselines of the open-loop study; with
--instances, of a task with registered train instances, the baselines tuned on the train instances
(as lylatherm verdict --instances does: the classic ones tuned here, minutes; the --tuning-*
options, --sweep-points and --no-open-loop set that tuning). Writes the report as JSON (the package,
task and schema versions, the seeds and instances, the normalised score: 0 the best constant, 1 the
strongest baseline, with its IQM and mean over the episodes and their 95% bootstrap intervals, and
the paired differences per instance and over all) and prints its table.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lylatherm_env._help import add_seed_arguments, plain, seeds_of
from lylatherm_env.learning.instance_options import add_instances_option, instances_of
from lylatherm_env.settings import FIRST_TUNING_SEED, SWEEP_POINTS, TUNING_SEEDS

#: The subcommand's name and its line in ``lylatherm --help``.
NAME, HELP = "score", "any policy (module:function) against the tuned baselines"

#: The task scored by default.
DEFAULT_TASK = "LyLATherm-Changing-v0"


def description() -> str:
    """The ``lylatherm score --help`` text.

    Returns:
        This module's documentation, without markup.
    """
    return plain(__doc__)


def add_arguments(score: argparse.ArgumentParser) -> None:
    """Adds the options of ``lylatherm score``.

    Args:
        score: The subcommand's parser.
    """
    score.add_argument("--policy", required=True, metavar="MODULE:FUNCTION",
                       help="the batched callable from observations to actions")
    score.add_argument("--task", default=DEFAULT_TASK, help=f"a task with shipped baselines (default {DEFAULT_TASK})")
    add_instances_option(score)
    add_seed_arguments(score, None, "episodes per instance (default: the 16 held-out seeds)")
    score.add_argument("--obs-context", nargs="+", default=None, metavar="FIELD",
                       help="instance fields appended to the observation (needs --instances)")
    score.add_argument("--tuning-seeds", type=int, default=None,
                       help=f"tuning seeds of the baselines on the train instances (default {TUNING_SEEDS}; "
                            "needs --instances)")
    score.add_argument("--tuning-first-seed", type=int, default=None,
                       help=f"the first tuning seed (default {FIRST_TUNING_SEED})")
    score.add_argument("--sweep-points", type=int, default=SWEEP_POINTS,
                       help=f"constant kT values of that tuning's sweep (default {SWEEP_POINTS})")
    score.add_argument("--no-open-loop", action="store_true",
                       help="that tuning without the open-loop schedules (two-level step, CMA-ES, refined decay)")
    score.add_argument("--name", default=None, help="the policy's name in the report (default: MODULE:FUNCTION)")
    score.add_argument("--out", type=Path, default=Path("score.json"), help="the report (default score.json)")
    score.add_argument("--no-progress", action="store_true", help="no progress bar")


def main(args: argparse.Namespace) -> int:
    """Runs ``lylatherm score``, writes and prints its report.

    Args:
        args: The parsed options.

    Returns:
        The exit status, 0.
    """
    from lylatherm_env.learning.score import load_policy, markdown, score
    from lylatherm_env.outputs import write_json_atomically

    policy = load_policy(args.policy)
    tuning = None
    if args.tuning_seeds is not None or args.tuning_first_seed is not None:
        first = FIRST_TUNING_SEED if args.tuning_first_seed is None else args.tuning_first_seed
        tuning = list(range(first, first + (TUNING_SEEDS if args.tuning_seeds is None else args.tuning_seeds)))
    report = score(policy, args.task, instances=instances_of(args.instances), seeds=seeds_of(args),
                   obs_context=args.obs_context, name=args.name or args.policy, progress=not args.no_progress,
                   tuning_seeds=tuning, sweep_points=args.sweep_points, open_loop=not args.no_open_loop)
    report["command"] = {"policy": args.policy, "instances": args.instances}
    write_json_atomically(args.out, report)
    print(markdown(report))
    print(f"score written to {args.out}")
    return 0
