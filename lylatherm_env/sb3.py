"""Deprecated: moved to :mod:`lylatherm_env.integrations.sb3`; importing from here still works."""

from __future__ import annotations

import warnings

from lylatherm_env.integrations.sb3 import *  # noqa: F403
from lylatherm_env.integrations.sb3 import __all__  # noqa: F401

warnings.warn("lylatherm_env.sb3 is deprecated: use lylatherm_env.integrations.sb3",
              DeprecationWarning, stacklevel=2)
