"""The environment classes of the task family.

The environment classes of the task family (``lylatherm_env.tasks.registry.FAMILY``): for
every task a single env, a subclass of :class:`~lylatherm_env.LyLAThermEnv`, and a native vector
env, a subclass of :class:`~lylatherm_env.LyLAThermVectorEnv`, each with the task's arguments as
defaults and a docstring that states its ingredients and its reward.
"""

from __future__ import annotations

from typing import Any

from gymnasium.vector import AutoresetMode

from lylatherm_env.envs.lylatherm import LyLAThermEnv
from lylatherm_env.envs.vector import LyLAThermVectorEnv
from lylatherm_env.tasks.registry import FAMILY, TaskSpec, task_kwargs

DOCSTRING = """{id}: {summary}

## Description

``LyLATherm-v0`` (:class:`~lylatherm_env.LyLAThermEnv`, whose docstring has the spaces, the
starting state, the episode end and ``info``) with these scenario ingredients: {ingredients}.
{certificate}

## Rewards

``{reward}`` (``lylatherm_env.tasks.rewards``; every term's value is in ``info["reward_terms"]``).

## Arguments

Those of ``LyLATherm-v0``. This task sets {kwargs}; any argument given overrides the task's.

## Version History

{versions}
"""

NOMINAL = """The certificate's shield works as in ``LyLATherm-v0``; it covers the gain conditions of the
paper's theorem, which does not account for sensor noise, disturbances or saturation
(``docs/model.md``, section 6)."""

EXTENDED = """The shield works on the certificate extended to the task's ingredients (``docs/model.md``,
section 8.4): ``info["covered"]`` says whether it covers every active one, and
``info["ultimate_error_bound"]`` is its computable ultimate bound of ``|e|`` (of
``|eps| = |e - e_D|`` under the augmented anti-windup, as in Disturbed-v1/v2)."""


def docstring(spec: TaskSpec) -> str:
    """The docstring of a task's environment classes."""
    kwargs = ", ".join(f"``{k}={v!r}``" for k, v in spec.kwargs.items())
    return DOCSTRING.format(id=spec.id, summary=spec.summary, ingredients=spec.ingredients,
                            reward=spec.reward, kwargs=kwargs,
                            certificate=EXTENDED if spec.extended_certificate else NOMINAL,
                            versions="\n".join(f"- {v}" for v in spec.versions))


def single_env_class(spec: TaskSpec) -> type[LyLAThermEnv]:
    """The task's single environment: ``LyLAThermEnv`` with the task's arguments."""

    def __init__(self: LyLAThermEnv, render_mode: str | None = None, **kwargs: Any) -> None:
        LyLAThermEnv.__init__(self, render_mode=render_mode, **task_kwargs(spec, kwargs))

    namespace = {"__init__": __init__, "__doc__": docstring(spec), "__module__": __name__,
                 "__qualname__": spec.class_name, "task_spec": spec}
    return type(spec.class_name, (LyLAThermEnv,), namespace)


def vector_env_class(spec: TaskSpec) -> type[LyLAThermVectorEnv]:
    """The task's native vector environment."""
    name = spec.class_name.removesuffix("Env") + "VectorEnv"

    def __init__(self: LyLAThermVectorEnv, num_envs: int = 1, threads: int | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 render_mode: str | None = None, max_episode_steps: int | None = None,
                 **kwargs: Any) -> None:
        LyLAThermVectorEnv.__init__(self, num_envs, threads, autoreset_mode, render_mode,
                                    max_episode_steps, **task_kwargs(spec, kwargs))

    namespace = {"__init__": __init__, "__doc__": docstring(spec), "__module__": __name__,
                 "__qualname__": name, "task_spec": spec}
    return type(name, (LyLAThermVectorEnv,), namespace)


#: The single env class of every task of the family, by task ID.
SINGLE_ENVS: dict[str, type[LyLAThermEnv]] = {}
#: The vector env class of every task of the family, by task ID.
VECTOR_ENVS: dict[str, type[LyLAThermVectorEnv]] = {}

for _spec in FAMILY:
    SINGLE_ENVS[_spec.id] = globals()[_spec.class_name] = single_env_class(_spec)
    _vector = vector_env_class(_spec)
    VECTOR_ENVS[_spec.id] = globals()[_vector.__name__] = _vector
