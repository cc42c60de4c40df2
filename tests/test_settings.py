"""Every default written once (``lylatherm_env/settings.py``): the command line, ``train()`` and
the verdict's ``lylatherm train`` words read the same values, and the deprecated names still work.
"""

import dataclasses
import inspect

import pytest

import lylatherm_env as L
from lylatherm_env.settings import HYPERPARAMETERS, TrainSettings


def test_the_command_line_defaults_are_the_settings_defaults():
    from lylatherm_env.cli import parser
    from lylatherm_env.commands.train import settings_from
    from lylatherm_env.learning.options import default_env_kwargs

    args = parser().parse_args(["train"])
    assert settings_from(args) == TrainSettings(env_kwargs=default_env_kwargs("LyLATherm-v0"))
    assert TrainSettings().total_timesteps == 60_000  # the documented budget, train() included
    assert dict(TrainSettings().hyperparameters) == HYPERPARAMETERS


def test_train_takes_settings_or_the_old_keywords():
    from lylatherm_env.learning.training import train

    signature = inspect.signature(train)
    assert list(signature.parameters) == ["out", "settings", "resume", "force", "changes"]
    assert TrainSettings.of({"algo": "sac"}, num_envs=2) == TrainSettings(algo="sac", num_envs=2)
    with pytest.raises(L.UnknownNameError, match="training setting 'total_steps'"):
        TrainSettings.of(total_steps=10)
    with pytest.raises(L.UnknownNameError, match="hyperparameter 'lr'"):
        TrainSettings(hyperparameters={"lr": 1e-3})
    settings = TrainSettings(hyperparameters={"gamma": 0.9})
    assert settings.hyperparameters == {**HYPERPARAMETERS, "gamma": 0.9}
    with pytest.raises(dataclasses.FrozenInstanceError):
        settings.algo = "sac"  # type: ignore[misc]


def test_the_default_settings_give_no_train_words():
    from lylatherm_env.learning.options import default_env_kwargs, train_options

    meta = {"algo": "ppo", "task": "LyLATherm-v0", "num_envs": TrainSettings.num_envs,
            "env_kwargs": default_env_kwargs("LyLATherm-v0"), "hyperparameters": dict(HYPERPARAMETERS)}
    assert train_options(meta) == ["lylatherm", "train", "--task", "LyLATherm-v0", "--algo", "ppo"]
    assert train_options({**meta, "num_envs": 4})[-2:] == ["--num-envs", "4"]


def test_evaluate_takes_tuning_seeds_and_still_the_sweep_seeds(tmp_path, capsys):
    from lylatherm_env.cli import parser
    from lylatherm_env.learning.evaluation import evaluate

    assert parser().parse_args(["evaluate", "run", "--tuning-seeds", "2"]).tuning_seeds == 2
    assert parser().parse_args(["evaluate", "run"]).tuning_seeds == 4
    assert parser().parse_args(["evaluate", "run", "--sweep-seeds", "3"]).tuning_seeds == 3
    assert "--sweep-seeds is deprecated: use --tuning-seeds" in capsys.readouterr().err
    with pytest.warns(DeprecationWarning, match="sweep_seeds"), pytest.raises(FileNotFoundError):
        evaluate(tmp_path, sweep_seeds=1)
    with pytest.raises(TypeError, match="bogus"):
        evaluate(tmp_path, bogus=1)
    with pytest.raises(L.OutOfRangeError, match="tuning_seeds"):
        evaluate(tmp_path, tuning_seeds=0)


def test_one_home_for_the_backends():
    from lylatherm_env.reproduce import backends
    from lylatherm_env.settings import BACKENDS

    assert backends.BACKENDS is BACKENDS
    with pytest.raises(L.UnknownNameError, match="allowed local, ray"):
        backends.run_all([], backend="slurm")
