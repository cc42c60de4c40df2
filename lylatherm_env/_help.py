"""Module docstrings as command-line help text."""

from __future__ import annotations

import re


def plain(doc: str | None) -> str:
    """A module docstring as ``--help`` text, without reST markup.

    Args:
        doc: The docstring (None gives the empty text).

    Returns:
        The text with ````x```` and ``:role:`x``` reduced to ``x``.
    """
    text = re.sub(r":[a-z]+:`~?([^`]+)`", r"\1", doc or "")
    return text.replace("``", "")


__all__ = ["plain"]
