"""Deprecated: the command line moved to :mod:`lylatherm_env.commands`.

The run settings' words (:func:`train_options`, :func:`env_kwargs_from`, ...) are in
:mod:`lylatherm_env.learning.options`; importing them from here still works, with a
``DeprecationWarning``.
"""

from __future__ import annotations

import warnings

from lylatherm_env.learning.options import (
    ENV_OPTIONS,
    env_kwargs_from,
    overrides_from,
    reward_weights_from,
    train_command,
    train_options,
)

warnings.warn("lylatherm_env.learning.command is deprecated: the command line is lylatherm_env.commands, "
              "the run settings' words lylatherm_env.learning.options", DeprecationWarning, stacklevel=2)

__all__ = ["ENV_OPTIONS", "env_kwargs_from", "overrides_from", "reward_weights_from", "train_command",
           "train_options"]
