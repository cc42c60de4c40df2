"""``lylatherm evaluate``, ``tasks`` and ``verdict`` on a plant of your own (issue 47).

Oracle: episodes replayed here by hand in one environment of the user's plant (a constant kT,
the same seed), which every report's return must equal, and which differ from the task's own
plant's.
"""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from lylatherm_env import Plant
from lylatherm_env.settings import FIRST_HELD_OUT_SEED, FIRST_TUNING_SEED

RUN_ENV = {"t_f": 0.5, "control_interval": 0.05}


def pendulum() -> Plant:
    """A damped pendulum (``tests/test_own_plant.py``'s)."""
    return Plant("pendulum", states=["theta", "omega"],
                 drift={"theta": "omega", "omega": "-(g / l) * sin(theta) - c * omega"},
                 reference=["A * sin(t)", "A * cos(t)"], x0=[0.2, 0.0],
                 parameters={"g": (9.81, 0, 100), "l": (1.0, 0.1, 10), "c": (0.5, 0, 5), "A": (1.0, 0, 3)})


def by_hand(k_t: float, seed: int, env_id: str = "LyLATherm-v0", **kwargs: object) -> float:
    """The return of one episode at the constant ``k_t``, stepped by hand."""
    one = gym.make(env_id, **kwargs)
    one.reset(seed=seed)
    action = np.clip(np.array([2.0 * k_t / one.unwrapped.k_t_max - 1.0], np.float32), -1.0, 1.0)
    total, done = 0.0, False
    while not done:
        _, reward, terminated, truncated, _ = one.step(action)
        total, done = total + float(reward), terminated or truncated
    return total


@pytest.fixture(scope="module")
def plant_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("plant") / "pendulum.toml"
    path.write_text(pendulum().to_toml())
    return path


@pytest.fixture(scope="module")
def pendulum_run(plant_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny run trained with ``--plant`` (128 steps of 10-interval episodes)."""
    pytest.importorskip("stable_baselines3")
    from lylatherm_env.cli import main

    run = tmp_path_factory.mktemp("runs") / "run"
    assert main(["train", "--plant", str(plant_file), "--set", "c=0.8", "--timesteps", "128", "--num-envs", "2",
                 "--checkpoint-every", "128", "--out", str(run), "--no-progress", "--t-f", "0.5",
                 "--control-interval", "0.05"]) == 0
    return run


def test_lylatherm_evaluate_of_a_run_trained_with_a_plant_file_runs_that_plant(pendulum_run: Path) -> None:
    """``lylatherm evaluate`` reads the plant from the run folder (``training.json``): its
    constant-kT sweep's return on the tuning seed is the pendulum's, replayed here in one env
    stepped by hand, and not the task's own plant's."""
    from lylatherm_env.learning.evaluation import evaluate

    report = evaluate(pendulum_run, seeds=2, tuning_seeds=1, sweep_points=2, progress=False, open_loop=False)
    assert Plant.from_dict(report["env_kwargs"]["plant"]) == pendulum() and report["env_kwargs"]["c"] == 0.8
    k_t, recorded = report["sweep"][-1]["k_t"], report["sweep"][-1]["mean_return"]
    assert recorded == pytest.approx(by_hand(k_t, FIRST_TUNING_SEED, plant=pendulum(), c=0.8, **RUN_ENV),
                                     rel=1e-9, abs=1e-9)
    assert recorded != pytest.approx(by_hand(k_t, FIRST_TUNING_SEED, **RUN_ENV), rel=1e-3)


def test_lylatherm_verdict_of_a_run_trained_with_a_plant_file_runs_that_plant(pendulum_run: Path, tmp_path) -> None:
    """``lylatherm verdict`` takes the plant from the run folder too: its best constant's
    held-out returns are the pendulum's, replayed by hand."""
    pytest.importorskip("rliable")
    from lylatherm_env.cli import main
    from lylatherm_env.learning.baselines import constant_grid

    out = tmp_path / "verdict"
    assert main(["verdict", str(pendulum_run), "--seeds", "2", "--tuning-seeds", "1", "--sweep-points", "2",
                 "--reps", "10", "--no-open-loop", "--out", str(out), "--no-progress"]) == 0
    entry = json.loads((out / "verdict.json").read_text())["tasks"]["LyLATherm-v0"]
    assert Plant.from_dict(entry["env_kwargs"]["plant"]) == pendulum() and entry["env_kwargs"]["c"] == 0.8
    row = next(r for r in entry["baselines"]["rows"] if r["key"] == "constant")
    top = gym.make("LyLATherm-v0", plant=pendulum(), c=0.8, **RUN_ENV).unwrapped.k_t_max
    k_t = next(k for k in constant_grid(top, 2) if row["name"].endswith(f"kT = {k:.4g}"))
    held_out = [FIRST_HELD_OUT_SEED, FIRST_HELD_OUT_SEED + 1]
    mine = np.mean([by_hand(k_t, s, plant=pendulum(), c=0.8, **RUN_ENV) for s in held_out])
    assert row["held_out_return"]["mean"] == pytest.approx(mine, rel=1e-9, abs=1e-9)
    assert mine != pytest.approx(np.mean([by_hand(k_t, s, **RUN_ENV) for s in held_out]), rel=1e-3)


def test_lylatherm_tasks_with_a_plant_file_runs_that_plant_in_each_task(plant_file: Path, tmp_path) -> None:
    """``lylatherm tasks --plant``: the sweep (tuning seed) and the best constant (held-out
    seeds) are the pendulum's returns, replayed by hand with ``gymnasium.make(task, plant=...)``."""
    from lylatherm_env.cli import main

    out, task = tmp_path / "tasks", "LyLATherm-Noisy-v0"
    assert main(["tasks", "--task", task, "--plant", str(plant_file), "--set", "c=0.8", "t_f=0.5",
                 "--seeds", "2", "--tuning-seeds", "1", "--points", "2", "--no-open-loop", "--out", str(out),
                 "--no-progress"]) == 0
    report = json.loads((out / "tasks.json").read_text())
    entry, mine = report["tasks"][task], {"plant": pendulum(), "c": 0.8, "t_f": 0.5}
    assert Plant.from_dict(report["env_overrides"]["plant"]) == pendulum()
    for point in entry["sweep"]:
        assert point["mean_return"] == pytest.approx(by_hand(point["k_t"], FIRST_TUNING_SEED, task, **mine),
                                                     rel=1e-9, abs=1e-9)
    best = max(entry["sweep"], key=lambda p: p["mean_return"])
    held_out = [FIRST_HELD_OUT_SEED, FIRST_HELD_OUT_SEED + 1]
    returns = [by_hand(best["k_t"], s, task, **mine) for s in held_out]
    assert entry["controllers"][entry["best_constant_k_t"]]["return"]["mean"] == pytest.approx(np.mean(returns),
                                                                                                rel=1e-9)
    assert np.mean(returns) != pytest.approx(np.mean([by_hand(best["k_t"], s, task, t_f=0.5) for s in held_out]),
                                             rel=1e-3)
    assert "runs the plant 'pendulum'" in (out / "tasks.md").read_text()


def test_lylatherm_tasks_refuses_a_bad_plant_before_anything_runs(plant_file: Path, tmp_path, capsys) -> None:
    from lylatherm_env.cli import main

    out = tmp_path / "tasks"
    cases = [(["--plant", str(tmp_path / "missing.toml")], "missing.toml"),
             (["--plant", str(plant_file), "--set", "c=9"], "c = 9"),  # outside the parameter's [0, 5]
             (["--set", "c=0.8"], "unknown configuration field 'c'")]  # c without the plant
    for words, message in cases:
        with pytest.raises(SystemExit) as exit:
            main(["tasks", "--task", "LyLATherm-Noisy-v0", *words, "--out", str(out), "--no-progress"])
        assert exit.value.code == 2 and message in capsys.readouterr().err
        assert not out.exists()
    # A task whose plant-change ingredient changes a parameter of its own plant: named, with the field.
    with pytest.raises(SystemExit):
        main(["tasks", "--task", "LyLATherm-Changing-v0", "--plant", str(plant_file), "--out", str(out)])
    assert 'LyLATherm-Changing-v0: unknown change_field "paper_a1"' in capsys.readouterr().err
    from lylatherm_env.learning.options import plant_overrides
    from lylatherm_env.learning.overview import refused
    from lylatherm_env.tasks.registry import TASKS

    left_out = refused(list(TASKS), plant_overrides(plant_file, []))  # without --task: the others run
    assert "LyLATherm-Changing-v0" in left_out and "LyLATherm-v0" not in left_out
    assert refused(["LyLATherm-Changing-v0"], plant_overrides(plant_file, ["change_field=c"])) == {}


def test_a_plant_s_arguments_never_match_the_committed_open_loop_tunings(plant_file: Path) -> None:
    """The committed tunings are matched by environment arguments: they match the task's own
    and not the task with a plant file's, so ``tasks``/``evaluate``/``verdict`` tune afresh."""
    from lylatherm_env.learning import strongest as S
    from lylatherm_env.learning.open_loop_schedules import task_of
    from lylatherm_env.learning.options import plant_overrides
    from lylatherm_env.settings import TUNING_SEEDS
    from lylatherm_env.tasks.registry import TASKS, task_kwargs

    seeds = list(range(FIRST_TUNING_SEED, FIRST_TUNING_SEED + TUNING_SEEDS))
    own = task_kwargs(TASKS["LyLATherm-Noisy-v0"], {})
    settings = S.plan_for(S.episode_steps(task_of(own)))
    entry, _ = S._committed_entry(S.COMMITTED, "LyLATherm-Noisy-v0", S.normalised_env(own), seeds, settings)
    assert entry is not None
    plant = task_kwargs(TASKS["LyLATherm-Noisy-v0"], plant_overrides(plant_file, []))
    entry, why = S._committed_entry(S.COMMITTED, "LyLATherm-Noisy-v0", S.normalised_env(plant), seeds, settings)
    assert entry is None and why == "its environment arguments differ"
