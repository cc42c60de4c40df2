"""Tasks: what a LyLATherm environment asks of the agent.

- :mod:`.task`: :class:`Task`, shared by the single and the batched environment.
- :mod:`.registry`: the registered tasks, ``LyLATherm-v0`` and its family, with their arguments.
- :mod:`.actions`: the action modes (space, checks, decoding).
- :mod:`.rewards`: the reward as named, weighted terms.
- :mod:`.costs`: the cost of the constrained formulation, named, weighted terms too.
- :mod:`.observations`: the observation layout, from the plant's dimension, entry by entry.
- :mod:`.info_entries`: a step's ``info``, entry by entry.
- :mod:`.compiled`: one function compiled from the declared expressions.
- :mod:`.noise_levels`: the per-episode draw of the sensor-noise level (``LyLATherm-NoiseLevel-v0``).
- :mod:`.fast_path`: one run's step in one compiled function, from the parts' blocks.
"""

from lylatherm_env.tasks.actions import (
    ACTION_MODES,
    LAW_MAXIMA,
    ActionMode,
    KTAction,
    KTLawAction,
    ScheduleAction,
    no_schedule,
)
from lylatherm_env.tasks.observations import ObservationLayout
from lylatherm_env.tasks.rewards import DEFAULT_WEIGHTS, TERMS, Reward, RewardTerm
from lylatherm_env.tasks.task import SHIELDS, Task

__all__ = [
    "ACTION_MODES", "DEFAULT_WEIGHTS", "LAW_MAXIMA", "SHIELDS", "TERMS", "ActionMode", "KTAction",
    "KTLawAction", "ObservationLayout", "Reward", "RewardTerm", "ScheduleAction", "Task", "no_schedule",
]
