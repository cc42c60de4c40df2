"""Deprecated: moved to :mod:`lylatherm_env.integrations.rllib`; importing from here still works."""

from __future__ import annotations

import warnings

from lylatherm_env.integrations.rllib import *  # noqa: F403
from lylatherm_env.integrations.rllib import __all__  # noqa: F401

warnings.warn("lylatherm_env.learning.rllib is deprecated: use lylatherm_env.integrations.rllib",
              DeprecationWarning, stacklevel=2)
