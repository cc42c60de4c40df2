"""Module docstrings as command-line help text."""

from __future__ import annotations

import argparse
import re
from pathlib import Path


def plain(doc: str | None) -> str:
    """A module docstring as ``--help`` text, without reST markup.

    Args:
        doc: The docstring (None gives the empty text).

    Returns:
        The text with ````x```` and ``:role:`x``` reduced to ``x``.
    """
    text = re.sub(r":[a-z]+:`~?([^`]+)`", r"\1", doc or "")
    return text.replace("``", "")


def add_open_loop_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds the open-loop baselines' options of ``evaluate``, ``tasks`` and ``verdict`` (issue 50).

    Args:
        parser: The subcommand's parser.
    """
    parser.add_argument("--open-loop-cache", type=Path, default=None,
                        help="the folder of the open-loop baselines tuned here (default "
                             "$XDG_CACHE_HOME/lylatherm_env/open_loop); the committed ones are read where they match")
    parser.add_argument("--no-open-loop", action="store_true",
                        help="without the open-loop baselines (two-level step, CMA-ES schedule, refined decay)")


def add_seed_arguments(parser: argparse.ArgumentParser, seeds: int | None = None,
                       seeds_help: str | None = None) -> None:
    """Adds ``--seeds N`` and ``--first-seed S``, the held-out seeds of ``evaluate``, ``verdict`` and ``score``.

    Args:
        parser: The subcommand's parser.
        seeds: The default count (None: the caller's own seeds, said in ``seeds_help``).
        seeds_help: The help of ``--seeds`` (default: "held-out seeds (default N)").
    """
    from lylatherm_env.settings import FIRST_HELD_OUT_SEED

    parser.add_argument("--seeds", type=int, default=seeds, help=seeds_help or f"held-out seeds (default {seeds})")
    parser.add_argument("--first-seed", type=int, default=FIRST_HELD_OUT_SEED,
                        help=f"the first held-out seed (default {FIRST_HELD_OUT_SEED})")


def seeds_of(args: argparse.Namespace) -> list[int] | None:
    """The seeds ``--seeds N --first-seed S`` name: ``S, ..., S + N - 1`` (None without ``--seeds``)."""
    return None if args.seeds is None else list(range(args.first_seed, args.first_seed + args.seeds))


__all__ = ["add_open_loop_arguments", "add_seed_arguments", "plain", "seeds_of"]
