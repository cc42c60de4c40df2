"""The ``lylatherm`` command (also ``python -m lylatherm_env``).

lylatherm reproduce [--seeds N] [--quick] [--out DIR] [--backend local|ray]
lylatherm train ...       (see lylatherm train --help)
lylatherm evaluate ...    (see lylatherm evaluate --help)
lylatherm tasks ...       (see lylatherm tasks --help)
lylatherm uub ...         (see lylatherm uub --help)
"""

from __future__ import annotations

import argparse
import errno
import re
import sys

#: The errors of a file system that refuses a write: a one-line message, not a traceback.
WRITE_ERRORS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.EFBIG})


def plain(doc: str | None) -> str:
    """A module docstring as ``--help`` text: without reST markup (````x````, ``:class:`x```)."""
    text = re.sub(r":[a-z]+:`~?([^`]+)`", r"\1", doc or "")
    return text.replace("``", "")


def parser() -> argparse.ArgumentParser:
    """The command line with its subcommands."""
    from lylatherm_env.reproduce import command as reproduce_command

    top = argparse.ArgumentParser(prog="lylatherm", description="LyLA-Therm: reproduce the paper, "
                                  "train and evaluate temperature policies.")
    sub = top.add_subparsers(dest="command", required=True, metavar="{reproduce,train,evaluate,tasks,uub}")
    reproduce = sub.add_parser("reproduce", help="Table 1, the road to the paper, Monte Carlo",
                               description=plain(reproduce_command.__doc__),
                               formatter_class=argparse.RawDescriptionHelpFormatter)
    reproduce_command.add_arguments(reproduce)
    reproduce.set_defaults(run=reproduce_command.main)
    from lylatherm_env.learning import command as learning_command

    learning_command.add_subcommands(sub)
    from lylatherm_env import uub

    uub_parser = sub.add_parser("uub", help="UUB-p measured: P(sup |e| <= l) over a kT grid",
                                description=plain(uub.__doc__),
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    uub.add_arguments(uub_parser)
    uub_parser.set_defaults(run=uub.main)
    return top


def main(argv: list[str] | None = None) -> int:
    """Parses ``argv`` and runs the chosen subcommand; returns its exit status.

    A bad value (a ``LyLAThermError``, which names the field and the allowed range), a missing
    file or a file system that refuses a write (a full disk, a read-only folder, a quota) ends
    the command with that message and status 2, like an argparse error; Ctrl-C ends it with one
    line and status 130 (outputs are only ever renamed into place when complete).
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


if __name__ == "__main__":
    sys.exit(main())
