"""``lylatherm tasks``: per task, the constant-kT sweep and the tuned baselines.

The help text is :mod:`lylatherm_env.learning.overview`'s documentation.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from lylatherm_env._help import add_open_loop_arguments, plain
from lylatherm_env.learning.instance_options import add_instances_option, instances_of
from lylatherm_env.settings import FIRST_TUNING_SEED, HELD_OUT_SEEDS, SWEEP_POINTS, TUNING_SEEDS
from lylatherm_env.tasks.instance_splits import SPLITS
from lylatherm_env.tasks.registry import TASKS

#: The subcommand's name and its line in ``lylatherm --help``.
NAME, HELP = "tasks", "per task: the constant-kT sweep and the tuned baselines"


def description() -> str:
    """The ``lylatherm tasks --help`` text.

    Returns:
        The documentation of :mod:`lylatherm_env.learning.overview`, without markup.
    """
    from lylatherm_env.learning import overview

    return plain(overview.__doc__)


def add_arguments(tasks: argparse.ArgumentParser) -> None:
    """Adds the options of ``lylatherm tasks``.

    Args:
        tasks: The subcommand's parser.
    """
    tasks.add_argument("--task", action="append", choices=tuple(TASKS), default=None,
                       help="a task to include (repeatable; default: every task, with --instances every task "
                            "with registered instances)")
    tasks.add_argument("--seeds", type=int, default=HELD_OUT_SEEDS, help=f"held-out seeds (default {HELD_OUT_SEEDS})")
    tasks.add_argument("--tuning-seeds", type=int, default=TUNING_SEEDS, help=f"tuning seeds (default {TUNING_SEEDS})")
    tasks.add_argument("--tuning-first-seed", type=int, default=FIRST_TUNING_SEED,
                       help=f"the first tuning seed (default {FIRST_TUNING_SEED})")
    add_open_loop_arguments(tasks)
    tasks.add_argument("--points", type=int, default=SWEEP_POINTS,
                       help=f"constant kT values of the sweep (default {SWEEP_POINTS})")
    add_instances_option(tasks)
    tasks.add_argument("--plant", type=Path, default=None, metavar="FILE",
                       help="a plant of your own, declared in a TOML file (docs/own_plant.md): every chosen task "
                            "(default: every task that takes it) runs it instead of its own plant; its "
                            "parameters are fields for --set")
    tasks.add_argument("--set", nargs="+", default=None, metavar="FIELD=VALUE", dest="overrides",
                       help="engine configuration fields on top of each task's (lylatherm_env.CONFIG_FIELDS), "
                            "e.g. t_f=2 or a --plant parameter; values are read as JSON, else as text")
    tasks.add_argument("--out", type=Path, default=Path("lylatherm-tasks"),
                       help="the report folder (default lylatherm-tasks)")
    tasks.add_argument("--no-progress", action="store_true", help="no progress bar")


def main(args: argparse.Namespace) -> int:
    """Runs ``lylatherm tasks``, writes and prints its report.

    Args:
        args: The parsed options.

    Returns:
        The exit status, 0.
    """
    from lylatherm_env import UnknownNameError
    from lylatherm_env.learning.options import plant_overrides
    from lylatherm_env.learning.overview import markdown, overview, refused, write
    from lylatherm_env.outputs import check_destination

    check_destination(args.out)
    overrides = plant_overrides(args.plant, args.overrides or [])  # the plant file read, the fields checked
    every = list(TASKS) if args.instances is None else list(SPLITS)  # --instances: the tasks with registered sets
    if args.task is None and args.plant is not None:  # every task that takes the plant; the others said
        for task_id, error in refused(every, overrides).items():
            every.remove(task_id)
            print(f"lylatherm tasks: {task_id} left out: {error}", file=sys.stderr)
        if not every:
            raise UnknownNameError(f"--plant {args.plant}: no task takes this plant (each one's error above)")
    report = overview(args.task or every, seeds=args.seeds, tuning_seeds=args.tuning_seeds,
                      points=args.points, tuning_first_seed=args.tuning_first_seed, progress=not args.no_progress,
                      open_loop=not args.no_open_loop, open_loop_cache=args.open_loop_cache,
                      instances=instances_of(args.instances), env_overrides=overrides)
    write(report, args.out)
    print(markdown(report))
    print(f"overview written to {args.out}/ (tasks.md, tasks.json, tasks.png)")
    return 0
