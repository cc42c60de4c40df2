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


__all__ = ["add_open_loop_arguments", "plain"]
