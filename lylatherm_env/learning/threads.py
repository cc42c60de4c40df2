"""Deprecated: moved to :mod:`lylatherm_env.threads`; importing from here still works."""

from __future__ import annotations

import warnings

from lylatherm_env.threads import *  # noqa: F403
from lylatherm_env.threads import __all__  # noqa: F401

warnings.warn("lylatherm_env.learning.threads is deprecated: use lylatherm_env.threads",
              DeprecationWarning, stacklevel=2)
