"""The learner's and the environment's threads (lylatherm_env.threads), and the engine's
worker pool sleeping when idle."""

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

import lylatherm_env as L
from lylatherm_env.limits import available_cores
from lylatherm_env.threads import DEFAULT_LEARNER_THREADS, plan_threads


def test_the_default_plan_is_one_torch_thread_and_every_core_for_the_batch():
    plan = plan_threads()
    assert plan.learner == DEFAULT_LEARNER_THREADS == 1
    assert plan.env == available_cores() >= 1
    assert plan_threads(learner=3, env=np.int64(2)) == type(plan)(learner=3, env=2)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_bad_thread_counts_are_refused_with_their_name(bad):
    with pytest.raises(ValueError, match="learner_threads"):
        plan_threads(learner=bad)
    with pytest.raises(ValueError, match="threads"):
        plan_threads(env=bad)


def test_apply_threads_sets_torch_in_a_fresh_process():
    pytest.importorskip("torch")
    code = ("import os, torch; before = torch.get_num_threads(); "
            "from lylatherm_env.threads import apply_threads, plan_threads; "
            "apply_threads(plan_threads()); print(before, torch.get_num_threads())")
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env,
                         cwd="/").stdout.split()
    assert int(out[1]) == 1
    # Without the plan torch would take every core: the test would mean nothing on one core.
    if available_cores() > 1:
        assert int(out[0]) > 1


def test_train_records_and_applies_its_thread_plan(tmp_path):
    pytest.importorskip("stable_baselines3")
    import torch

    from lylatherm_env.learning.training import train

    before = torch.get_num_threads()
    try:
        run = train(tmp_path / "run", total_timesteps=64, num_envs=2, env_kwargs={"t_f": 0.2,
                    "control_interval": 0.05}, progress=False, threads=1)
        meta = json.loads((run / "training.json").read_text())
        assert meta["threads"] == {"learner": 1, "env": 1}
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


def test_the_batch_pool_sleeps_when_idle():
    """Between two steps the engine's workers must not spin on the cores the learner needs:
    over a second of idling, the process uses under 10% of one core (measured: 0.02%)."""
    env = L.LyLAThermVectorEnv(4, threads=2, t_f=1.0, control_interval=0.05)
    env.reset(seed=0)
    actions = np.zeros((4, 1), np.float32)
    for _ in range(3):
        env.step(actions)
    cpu, wall = time.process_time(), time.perf_counter()
    time.sleep(1.0)
    assert (time.process_time() - cpu) / (time.perf_counter() - wall) < 0.1
    env.close()


def test_the_sb3_adapter_takes_a_task_id():
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym

    from lylatherm_env.integrations.sb3 import LyLAThermVecEnv

    venv = LyLAThermVecEnv(2, seed=3, env_id="LyLATherm-Noisy-v0", t_f=0.3)
    assert venv.vector_env.task.config.sensor_noise_std == 0.01
    assert venv.vector_env.task.config.t_f == 0.3  # the user's argument on top of the task's
    observations = venv.reset()
    single = gym.make("LyLATherm-Noisy-v0", t_f=0.3)
    first, _ = single.reset(seed=4)
    np.testing.assert_array_equal(observations[1], first)
    with pytest.raises(ValueError, match="env_id"):
        LyLAThermVecEnv(1, env_id="LyLATherm-Nope-v0")
