"""The task's settings as attributes of an environment, for users of the old attribute names.

Both environments keep their settings in one :class:`~lylatherm_env.tasks.Task` (``env.task``);
these read-only properties are that task's, so that ``env.k_t_max`` and ``env.task.k_t_max`` are
one value in one place.
"""

from __future__ import annotations

from lylatherm_env import _core
from lylatherm_env.tasks import Task


class TaskSettings:
    """Read-only views of ``self.task``'s settings (mixed into both environments)."""

    task: Task

    @property
    def config(self) -> _core.Config:
        """The engine configuration."""
        return self.task.config

    @property
    def k_t_max(self) -> float:
        """Top of the ``kT`` range."""
        return self.task.k_t_max

    @property
    def inner_steps(self) -> int:
        """Inner steps per environment step."""
        return self.task.inner_steps

    @property
    def control_interval(self) -> float:
        """Simulated time per environment step (s)."""
        return self.task.control_interval

    @property
    def action_mode(self) -> str:
        """The action mode's name."""
        return self.task.action_mode

    @property
    def shield(self) -> str:
        """The shield mode."""
        return self.task.shield

    @property
    def preset(self) -> str:
        """The preset name."""
        return self.task.preset
