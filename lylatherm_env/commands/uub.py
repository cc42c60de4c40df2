"""``lylatherm uub``: UUB-p measured as the theorem states it, P(sup |z| <= l) over a kT grid.

The help text is :mod:`lylatherm_env.uub`'s documentation.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lylatherm_env import uub
from lylatherm_env._help import plain
from lylatherm_env.tasks.registry import TASKS
from lylatherm_env.uub import (
    CONFIGURATIONS,
    DEFAULT_CONFIGURATIONS,
    DEFAULT_TASKS,
    POINTS,
    RUNS,
    T0,
    T_F_CONFIGURATIONS,
    T_F_TASKS,
    markdown,
    study,
    write,
)

#: The subcommand's name and its line in ``lylatherm --help``.
NAME, HELP = "uub", "UUB-p measured: P(sup |z| <= l) over a kT grid, beside the theorem's bound"


def description() -> str:
    """The ``lylatherm uub --help`` text.

    Returns:
        The documentation of :mod:`lylatherm_env.uub`, without markup.
    """
    return plain(uub.__doc__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``lylatherm uub``."""
    parser.add_argument(
        "--task",
        nargs="+",
        default=None,
        choices=tuple(TASKS),
        help="the registered tasks (default, with neither --task nor --configuration: the paper's, "
        "Noisy-v0, Disturbed-v0 and Disturbed-v1, and the certified configuration)",
    )
    parser.add_argument(
        "--configuration",
        nargs="+",
        default=None,
        choices=tuple(CONFIGURATIONS),
        help="named configurations of lylatherm_env.uub.settings (certified-toy: the one the certificate certifies)",
    )
    parser.add_argument("--runs", type=int, default=RUNS, help=f"runs per kT (default {RUNS})")
    parser.add_argument(
        "--points", type=int, default=POINTS, help=f"kT values: 0 and points - 1 up to k_t_max (default {POINTS})"
    )
    parser.add_argument(
        "--t0", type=float, default=T0, help=f"the supremum starts here, the theorem's t (s, default {T0:g})"
    )
    parser.add_argument(
        "--t-f",
        type=float,
        default=None,
        help=f"and ends here (s; default {T_F_TASKS:g} for tasks, {T_F_CONFIGURATIONS:g} for configurations)",
    )
    parser.add_argument("--threads", type=int, default=None, help="engine threads (default: one per core)")
    parser.add_argument("--out", type=Path, default=Path("results/uub"), help="output folder (default results/uub)")


def main(args: argparse.Namespace) -> int:
    """Runs the study and writes it."""
    tasks, configurations = args.task, args.configuration
    if tasks is None and configurations is None:
        tasks, configurations = list(DEFAULT_TASKS), list(DEFAULT_CONFIGURATIONS)
    report = study(
        tasks or [], args.runs, args.points, args.t0, args.t_f, args.threads, configurations=configurations or []
    )
    write(report, args.out)
    print(markdown(report))
    print(f"wrote {args.out}/uub.md, uub.json, uub.png")
    return 0
