"""The ``lylatherm`` command (also ``python -m lylatherm_env``).

    lylatherm reproduce [--seeds N] [--quick] [--out DIR] [--backend local|ray]
    lylatherm train ...       (see lylatherm train --help)
    lylatherm evaluate ...    (see lylatherm evaluate --help)
    lylatherm verdict ...     (see lylatherm verdict --help)
    lylatherm tasks ...       (see lylatherm tasks --help)
    lylatherm uub ...         (see lylatherm uub --help)
    lylatherm score ...       (see lylatherm score --help)

Each subcommand is a module of :mod:`lylatherm_env.commands`; this one is their table.
"""

from __future__ import annotations

import argparse
import errno
import sys

from lylatherm_env._help import plain  # its home before lylatherm_env._help
from lylatherm_env.commands import evaluate, reproduce, score, tasks, train, uub, verdict

#: The subcommands, in the order ``lylatherm --help`` lists them.
COMMANDS = (reproduce, train, evaluate, verdict, tasks, uub, score)

#: The errors of a file system that refuses a write: a one-line message, not a traceback.
WRITE_ERRORS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.EFBIG})


def parser() -> argparse.ArgumentParser:
    """The command line with its subcommands.

    Returns:
        The ``lylatherm`` parser; each subcommand's ``run`` default is its ``main``.
    """
    top = argparse.ArgumentParser(prog="lylatherm", description="LyLA-Therm: reproduce the paper, "
                                  "train and evaluate temperature policies.")
    sub = top.add_subparsers(dest="command", required=True, metavar="{" + ",".join(c.NAME for c in COMMANDS) + "}")
    for command in COMMANDS:
        one = sub.add_parser(command.NAME, help=command.HELP, description=command.description(),
                             formatter_class=argparse.RawDescriptionHelpFormatter)
        command.add_arguments(one)
        one.set_defaults(run=command.main)
    return top


def main(argv: list[str] | None = None) -> int:
    """Parses ``argv`` and runs the chosen subcommand.

    A bad value (a ``LyLAThermError``, which names the field and the allowed range), a missing
    file or a file system that refuses a write (a full disk, a read-only folder, a quota) ends
    the command with that message and status 2, like an argparse error; Ctrl-C ends it with one
    line and status 130 (outputs are only ever renamed into place when complete).

    Args:
        argv: The words after ``lylatherm`` (None: the process's own).

    Returns:
        The subcommand's exit status.
    """
    from lylatherm_env import LyLAThermError

    command_line = parser()
    args = command_line.parse_args(argv)
    try:
        return int(args.run(args))
    except (LyLAThermError, FileNotFoundError) as error:
        command_line.exit(2, f"lylatherm {args.command}: error: {error}\n")
    except OSError as error:
        if error.errno not in WRITE_ERRORS:
            raise
        where = f" ({error.filename})" if error.filename else ""
        command_line.exit(2, f"lylatherm {args.command}: error: cannot write{where}: {error.strerror}; "
                             "nothing already written was changed\n")
    except KeyboardInterrupt:
        hint = ""
        if args.command == "train":
            run = getattr(args, "resume", None) or args.out
            hint = f"; {run} keeps its latest checkpoint: continue with lylatherm train --resume {run}"
        command_line.exit(130, f"lylatherm {args.command}: interrupted{hint}\n")


__all__ = ["COMMANDS", "WRITE_ERRORS", "main", "parser", "plain"]

if __name__ == "__main__":
    sys.exit(main())
