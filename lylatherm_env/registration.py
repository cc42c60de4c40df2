"""Registers ``LyLATherm-v0`` and the task family with Gymnasium (done on ``import lylatherm_env``).

Each ID works plain (``gym.make("LyLATherm-Noisy-v0")``) once the package is imported, and
module-qualified (``gym.make("lylatherm_env:LyLATherm-Noisy-v0")``) wherever it is importable.
:func:`register_task` registers a user's own task (a plant of their own, ``lylatherm_env.Plant``,
and any arguments) under their own ID.
"""

from __future__ import annotations

import re
from typing import Any

import gymnasium as gym

from lylatherm_env import _core
from lylatherm_env.tasks.registry import FAMILY, PAPER, TASKS, TaskSpec

#: The paper's task.
ENV_ID = PAPER.id

#: Every registered ID: the paper's task and the family.
ENV_IDS = (ENV_ID, *(spec.id for spec in FAMILY))


def register_envs() -> None:
    """Registers the environments once; calling it again is harmless."""
    if ENV_ID not in gym.registry:
        gym.register(
            id=ENV_ID,
            entry_point="lylatherm_env.envs.lylatherm:LyLAThermEnv",
            vector_entry_point="lylatherm_env.envs.vector:LyLAThermVectorEnv",
        )
    for spec in FAMILY:
        if spec.id not in gym.registry:
            vector = spec.class_name.removesuffix("Env") + "VectorEnv"
            gym.register(
                id=spec.id,
                entry_point=f"lylatherm_env.envs.family:{spec.class_name}",
                vector_entry_point=f"lylatherm_env.envs.family:{vector}",
            )


#: What a user's task ID looks like: ``[namespace/]Name-v<version>``, as Gymnasium spells IDs.
TASK_ID = re.compile(r"^(?:[\w:.-]+/)?[\w:.-]+-v\d+$")


def register_task(task_id: str, base: str = ENV_ID, summary: str = "", **kwargs: Any) -> TaskSpec:
    """Registers a user's own task: ``base``'s arguments with ``kwargs`` on top, under ``task_id``.

    The task then works as a registered one: ``gym.make(task_id)``, ``gym.make_vec(task_id,
    ...)``, ``LyLAThermVecEnv(env_id=task_id)`` and RLlib (``register_with_rllib((task_id,))``).
    ``kwargs`` are the environment's arguments (``plant=lylatherm_env.Plant(...)``, the plant's
    parameters, ``t_f``, ``reward_weights``, ...); they are checked here by building the task once.
    Registering the same ID again with the same arguments is harmless.

    Args:
        task_id: ``Name-v<version>`` (Gymnasium's form); not a built-in task's ID.
        base: The registered task whose arguments it starts from.
        summary: One line on what the task is.
        **kwargs: The task's arguments on top of ``base``'s.

    Returns:
        The task's :class:`~lylatherm_env.tasks.registry.TaskSpec`.

    Raises:
        UnknownNameError: A malformed ID, an unknown ``base``, or an ID already registered with
            other arguments.
        LyLAThermError: Arguments the task refuses (named).
    """
    if not isinstance(task_id, str) or not TASK_ID.match(task_id):
        raise _core.UnknownNameError(f"task_id {task_id!r} is not a task ID: allowed Name-v<version>, e.g. Pendulum-v0")
    if base not in TASKS:
        raise _core.UnknownNameError(f"unknown base task {base!r}: allowed {', '.join(TASKS)}")
    if task_id in ENV_IDS:
        raise _core.UnknownNameError(f"task_id {task_id!r} is a built-in task: choose another ID")
    from lylatherm_env.tasks import Task

    base_spec = TASKS[base]
    arguments = {**base_spec.kwargs, **kwargs}
    spec = TaskSpec(task_id, summary or f"a user's task on {base}", base_spec.ingredients, base_spec.reward, arguments)
    if task_id in TASKS or task_id in gym.registry:
        if TASKS.get(task_id) == spec:
            return spec
        raise _core.UnknownNameError(f"task_id {task_id!r} is already registered with other arguments")
    task_arguments = {k: v for k, v in arguments.items() if k != "render_mode"}
    Task(**task_arguments)  # every argument checked now, naming the field
    TASKS[task_id] = spec
    gym.register(id=task_id, entry_point="lylatherm_env.envs.lylatherm:LyLAThermEnv",
                 vector_entry_point="lylatherm_env.envs.vector:LyLAThermVectorEnv", kwargs=arguments)
    return spec
