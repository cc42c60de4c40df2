"""Deprecated: the summaries moved to :mod:`lylatherm_env.statistics`; importing them from here still works."""

from __future__ import annotations

import warnings

from lylatherm_env.statistics import Summary, format_summary, paired_improvement, summarize

warnings.warn("lylatherm_env.reproduce.statistics is deprecated: use lylatherm_env.statistics",
              DeprecationWarning, stacklevel=2)

__all__ = ["Summary", "format_summary", "paired_improvement", "summarize"]
