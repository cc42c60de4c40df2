"""Deprecated: moved to :mod:`lylatherm_env.integrations.safety`; importing from here still works."""

from __future__ import annotations

import warnings

from lylatherm_env.integrations.safety import *  # noqa: F403
from lylatherm_env.integrations.safety import __all__  # noqa: F401

warnings.warn("lylatherm_env.safety is deprecated: use lylatherm_env.integrations.safety",
              DeprecationWarning, stacklevel=2)
