"""A run's settings as ``lylatherm train`` words, and the words' environment options as arguments.

:func:`env_kwargs_from` turns parsed ``lylatherm train`` options into the environment's
arguments; :func:`train_options` is its inverse, the words that set a recorded run's settings
apart from the defaults (:mod:`lylatherm_env.settings`), which the verdict prints beside each
row (:func:`train_command`).
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path
from typing import Any

from lylatherm_env.learning.run_folder import as_recorded, budget_of, read_meta
from lylatherm_env.plants import Plant
from lylatherm_env.settings import DEFAULT_TASK, ENV_OPTION_DEFAULTS, HYPERPARAMETERS, TrainSettings
from lylatherm_env.tasks.registry import TASKS, task_kwargs

#: The environment arguments with a ``lylatherm train`` option of their own (the others go
#: through ``--set``, reward weights through ``--reward-weights``).
ENV_OPTIONS = {name: f"--{name.replace('_', '-')}" for name in ENV_OPTION_DEFAULTS}


def env_kwargs_from(args: argparse.Namespace) -> dict[str, Any]:
    """The environment arguments the options give: the task's, with the options on top."""
    # Each option of ENV_OPTIONS is stored under its argument's name; None: not given.
    kwargs: dict[str, Any] = {name: getattr(args, name) for name in ENV_OPTIONS if getattr(args, name) is not None}
    if args.reward_weights is not None:
        kwargs["reward_weights"] = reward_weights_from(args.reward_weights)
    kwargs.update(plant_overrides(getattr(args, "plant", None), args.overrides or []))
    return task_kwargs(TASKS[args.task], kwargs)


def plant_overrides(plant: Path | None, pairs: list[str]) -> dict[str, Any]:
    """The environment arguments of ``--plant FILE`` and ``--set`` (``lylatherm train`` and ``tasks``).

    Args:
        plant: A plant file (``Plant.from_toml``), or None: the task's own plant.
        pairs: The ``--set`` pairs; the plant's parameters are fields for them.

    Returns:
        ``{"plant": <the plant as data>, **fields}`` (the plant as data: ``training.json`` and the
        open-loop tunings' keys hold it, so a tuning of another plant never matches).
    """
    kwargs: dict[str, Any] = {}
    fields: tuple[str, ...] = ()
    if plant is not None:
        declared = Plant.from_toml(plant)
        kwargs["plant"], fields = declared.to_dict(), tuple(declared.fields)
    kwargs.update(overrides_from(pairs, fields))
    return kwargs


def overrides_from(pairs: list[str], declared: tuple[str, ...] = ()) -> dict[str, Any]:
    """``--set`` pairs as configuration fields.

    ``["weight_noise=false", "u_max=300"]`` as ``{"weight_noise": False, "u_max": 300}``: each
    value read as JSON, else kept as text; the names are checked against the engine's fields and
    ``declared``, the parameters of a ``--plant`` file, and those of a plant given as data
    (``plant={...}``, as :func:`train_options` writes it); the values by the Task, before anything
    is written.
    """
    import json

    from lylatherm_env import CONFIG_FIELDS, OutOfRangeError, UnknownNameError

    overrides: dict[str, Any] = {}
    for pair in pairs:
        name, sep, text = pair.partition("=")
        if not sep or not name:
            raise OutOfRangeError(f"--set {pair!r}: expected FIELD=VALUE, e.g. weight_noise=false")
        try:
            overrides[name] = json.loads(text)
        except ValueError:
            overrides[name] = text
    data = overrides.get("plant")
    if isinstance(data, dict) and isinstance(data.get("parameters"), dict):
        declared = (*declared, *data["parameters"])
    for pair in pairs:
        name = pair.partition("=")[0]
        if name not in CONFIG_FIELDS and name not in declared:
            raise UnknownNameError(f"--set {pair!r}: unknown configuration field {name!r} "
                                   "(see lylatherm_env.CONFIG_FIELDS)")
    return overrides


def reward_weights_from(pairs: list[str]) -> dict[str, float]:
    """``["tracking_rms=1", "effort=1e-6"]`` as a dict (the terms are checked by the Task)."""
    from lylatherm_env import OutOfRangeError

    weights = {}
    for pair in pairs:
        term, _, value = pair.partition("=")
        try:
            weights[term] = float(value)
        except ValueError:
            raise OutOfRangeError(f"--reward-weights {pair!r}: expected TERM=WEIGHT, e.g. effort=1e-6") from None
    return weights


def train_options(meta: dict[str, Any]) -> list[str]:
    """The ``lylatherm train`` words that set a run's settings apart from the defaults.

    The ``lylatherm train`` words that set a run's algorithm, task, hyperparameters and
    environment arguments (``meta``: its ``training.json``) apart from the defaults: the inverse
    of :func:`env_kwargs_from` and the hyperparameter options.
    """
    import json

    def text(value: Any) -> str:  # floats in full: the command must give the same bits
        return repr(value) if isinstance(value, float) else str(value)

    task = meta.get("task", DEFAULT_TASK)
    words = ["lylatherm", "train", "--task", task, "--algo", meta["algo"]]
    if meta["num_envs"] != TrainSettings.num_envs:
        words += ["--num-envs", str(meta["num_envs"])]
    for name, value in as_recorded({**HYPERPARAMETERS, **meta.get("hyperparameters", {})}).items():
        if value != as_recorded(HYPERPARAMETERS[name]):
            words += [f"--{name.replace('_', '-')}", *map(text, value if isinstance(value, list) else [value])]
    default_env = as_recorded(default_env_kwargs(task))
    fields = []  # one --set for all of them: a second --set would replace the first
    for name, value in as_recorded(meta["env_kwargs"]).items():
        if value == default_env.get(name):
            continue
        if name in ENV_OPTIONS:
            words += [ENV_OPTIONS[name], text(value)]
        elif name == "reward_weights":
            words += ["--reward-weights", *(f"{term}={weight!r}" for term, weight in value.items())]
        else:
            fields.append(f"{name}={json.dumps(value)}")
    instances = (meta.get("instances") or {}).get("spec")
    return words + (["--set", *fields] if fields else []) + (["--instances", instances] if instances else [])


def train_command(options: list[str], seeds: list[int], timesteps: int, out: Path | None = None) -> str:
    """The ``lylatherm train --seeds`` command of some settings.

    The ``lylatherm train --seeds`` command that trains runs of the settings ``options``
    (:func:`train_options`) on ``seeds`` to ``timesteps`` env steps, into ``out/seed-<s>``.
    """
    import shlex

    words = [*options, "--seeds", *map(str, seeds), "--timesteps", str(timesteps)]
    return shlex.join(words + (["--out", str(out)] if out is not None else []))



def default_env_kwargs(task: str) -> dict[str, Any]:
    """The environment arguments ``lylatherm train --task TASK`` trains on with no other option.

    Args:
        task: The registered task.

    Returns:
        The task's arguments with the defaults of the environment options on top.
    """
    given = {name: value for name, value in ENV_OPTION_DEFAULTS.items() if value is not None}
    return task_kwargs(TASKS[task], given)


def row_commands(runs: list[Path]) -> list[str]:
    """The ``lylatherm train --seeds`` commands that train a row's runs.

    The ``lylatherm train --seeds`` commands that train a row's runs (one per set of settings;
    one for a row of ``lylatherm train --seeds`` folders), with their budget
    (:func:`lylatherm_env.learning.options.train_command`).
    """
    alike: dict[tuple[tuple[str, ...], int], list[tuple[Path, int]]] = defaultdict(list)
    for run in runs:
        meta = read_meta(run)
        alike[(tuple(train_options(meta)), budget_of(meta))].append((run, int(meta["seed"])))
    commands = []
    for (options, budget), group in alike.items():
        folders = {run.parent for run, _ in group}
        seeded = len(folders) == 1 and all(run.name == f"seed-{seed}" for run, seed in group)
        commands.append(train_command(list(options), sorted(seed for _, seed in group), budget,
                                      folders.pop() if seeded else None))
    return commands
