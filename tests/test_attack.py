"""The defects an attack on 7cedf0a found (issue "Reliability"), each a test that failed there:
Ctrl-C part-way through a step, Ctrl-C with a wide network, damaged checkpoints, a full disk,
memory limits, thread counts, blown-up approximations, settings that cannot work, and the
smaller ones. (An output that deletes a user's files: tests/test_failures.py.)"""

import gc
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import lylatherm_env as L

# -- Ctrl-C part-way through a step (item 2) ---------------------------------------------------

HALF_STEP = """
import os, signal, threading, sys
signal.signal(signal.SIGINT, signal.default_int_handler)
import numpy as np, gymnasium as gym
import lylatherm_env as L
{make}
env.reset(seed=0)
a = {action}
env.step(a)
threading.Timer(0.1, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
try:
    env.step(a)
    print("not interrupted")
except KeyboardInterrupt:
    pass
for call in (lambda: env.step(a), env.get_state):
    try:
        call()
        print("went on")
    except L.RunFinishedError as error:
        print("refused:", "interrupted" in str(error))
env.reset(seed=0)
print("time after reset and one step:", {time})
"""


@pytest.mark.parametrize("kind", ["single", "vector"])
def test_an_interrupted_step_marks_the_episode_and_reset_clears_it(kind):
    if kind == "single":
        make = "env = gym.make('LyLATherm-v0', control_interval=10.0, t_f=100.0).unwrapped"
        action, time_of = "np.zeros(1, np.float32)", "env.step(a)[4]['time']"
    else:
        make = ("env = gym.make_vec('LyLATherm-v0', num_envs=2, vectorization_mode='vector_entry_point', "
                "control_interval=10.0, t_f=100.0)")
        action, time_of = "np.zeros((2, 1), np.float32)", "env.step(a)[4]['time'].tolist()"
    code = HALF_STEP.format(make=make, action=action, time=time_of)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    lines = out.stdout.splitlines()
    assert "not interrupted" not in lines, out.stdout
    assert lines[:2] == ["refused: True", "refused: True"], (out.stdout, out.stderr)
    assert lines[2] in ("time after reset and one step: 10.0", "time after reset and one step: [10.0, 10.0]")


# -- settings that cannot work (item 9) --------------------------------------------------------

@pytest.mark.parametrize("kwargs", [{"theta_bar": 1.0}, {"weight_scale_range": (1e3, 1e3)}])
def test_a_ball_too_small_for_the_initial_weights_is_refused_at_construction(kwargs):
    with pytest.raises(L.OutOfRangeError, match="theta_bar") as error:
        gym.make("LyLATherm-v0", **kwargs)
    assert "weight_scale_range" in str(error.value)


def test_a_tiny_dt_gets_a_capped_k_t_max_not_an_error_about_an_unset_field():
    env = gym.make("LyLATherm-v0", dt=1e-12, t_f=1e-9, control_interval=1e-10)
    assert env.unwrapped.k_t_max == 1e6


def test_a_horizon_shorter_than_a_step_or_an_interval_names_t_f():
    with pytest.raises(L.OutOfRangeError, match=r"^t_f = 6e-05 .*one Euler step"):
        gym.make("LyLATherm-v0", t_f=6e-5)
    with pytest.raises(L.OutOfRangeError, match=r"^t_f = 0.05 is shorter than the default control_interval"):
        gym.make("LyLATherm-v0", t_f=0.05)
    assert gym.make("LyLATherm-v0", t_f=0.05, control_interval=0.01).unwrapped.control_interval == pytest.approx(0.01)


# -- a blown-up approximation (item 8) --------------------------------------------------------

def test_a_run_whose_approximation_blew_up_says_so():
    wound_up = L.simulate("paper", "S2", seed=3, t_f=2, k_t=0.3, u_max=300)
    assert not wound_up.diverged and wound_up.approximation_blown_up
    limit = L.certify("paper", u_max=300).approximation_limit
    assert 1e3 < limit < wound_up.rms_f
    plain = L.simulate("paper", "S2", seed=3, t_f=2, k_t=0.3)
    assert not plain.approximation_blown_up


def test_every_reward_is_finite_and_bounded_under_an_actuator_limit():
    env = gym.make("LyLATherm-v0", u_max=1.0, t_f=3.0)
    env.reset(seed=0)
    penalty = 100.0
    flagged = False
    for _ in range(30):
        _, reward, terminated, truncated, info = env.step(np.zeros(1, np.float32))
        assert np.isfinite(reward) and -2 * penalty <= reward <= 0
        assert "approximation_blown_up" in info
        flagged |= info["approximation_blown_up"]
        if info["approximation_blown_up"]:
            assert reward >= -penalty
        if terminated or truncated:
            break
    assert flagged


def test_the_batch_reports_the_blow_up_as_the_single_env_does():
    single = gym.make("LyLATherm-v0", u_max=1.0, t_f=1.0)
    batch = L.LyLAThermVectorEnv(2, u_max=1.0, t_f=1.0)
    single.reset(seed=5)
    batch.reset(seed=5)
    for _ in range(5):
        _, r1, _, _, i1 = single.step(np.zeros(1, np.float32))
        _, r2, _, _, i2 = batch.step(np.zeros((2, 1), np.float32))
        assert r1 == r2[0] and i1["approximation_blown_up"] == i2["approximation_blown_up"][0]


# -- memory limits and thread counts (items 6, 7) ---------------------------------------------

@pytest.mark.parametrize("value", ["inf", "1e30", "nan", "-5", "many"])
def test_a_bad_memory_limit_in_the_environment_never_breaks_the_import(value):
    env = {**os.environ, "LYLATHERM_MEMORY_LIMIT": value}
    out = subprocess.run([sys.executable, "-c", "import lylatherm_env as L; print(L.memory_limit())"],
                         capture_output=True, text=True, env=env, cwd="/", timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [str(4 << 30)]
    assert "LYLATHERM_MEMORY_LIMIT" in out.stderr
    assert "out of range" in out.stderr or "not a number" in out.stderr


def test_set_memory_limit_refuses_what_the_engine_cannot_count():
    before = L.memory_limit()
    try:
        for bad in (2**70, 1e30, True, 2**19):
            with pytest.raises(ValueError, match="memory limit"):
                L.set_memory_limit(bad)
        assert L.memory_limit() == before
        L.set_memory_limit(2**62)
        assert L.simulate("paper", "S1", t_f=0.001).steps == 10
    finally:
        L.set_memory_limit(before)


def test_simulate_many_starts_no_more_threads_than_runs_or_cores(monkeypatch):
    from lylatherm_env import _core
    from lylatherm_env.limits import available_cores

    seen = []
    real = _core.run_many
    monkeypatch.setattr(_core, "run_many", lambda requests, threads: seen.append(threads) or real(requests, threads))
    results = L.simulate_many([{"t_f": 0.01}] * 2, threads=2000)
    assert len(results) == 2 and seen == [min(2, available_cores())]
    L.simulate_many([{"t_f": 0.01}] * 3, threads=2**64)
    assert seen[-1] <= available_cores()
    for bad in ([1, 2], "runs", {"t_f": 1}):
        with pytest.raises(L.WrongTypeError, match="runs"):
            L.simulate_many(bad)


# -- the smaller ones (item 10) ---------------------------------------------------------------

def test_two_threads_on_one_env_get_a_plain_message():
    env = gym.make("LyLATherm-v0", control_interval=30.0).unwrapped
    env.reset(seed=0)
    worker = threading.Thread(target=env.step, args=(np.zeros(1, np.float32),))
    worker.start()
    time.sleep(0.2)
    try:
        with pytest.raises(RuntimeError, match="one thread at a time"):
            env.step(np.zeros(1, np.float32))
    finally:
        worker.join()


def test_a_closed_env_stays_closed():
    env = gym.make("LyLATherm-v0", t_f=0.3).unwrapped
    env.reset(seed=0)
    state = env.get_state()
    env.close()
    for call in (lambda: env.set_state(state), env.get_state, lambda: env.reset(seed=0)):
        with pytest.raises(L.RunFinishedError, match="closed"):
            call()


def _os_threads() -> int:
    return len(os.listdir("/proc/self/task"))


def test_closing_a_vector_env_ends_its_worker_threads_at_once():
    gc.disable()
    try:
        before = _os_threads()
        for _ in range(5):
            env = L.LyLAThermVectorEnv(4, threads=2, t_f=0.3)
            env.reset(seed=0)
            env.step(np.zeros((4, 1), np.float32))
            env.close()
        time.sleep(0.2)
        assert _os_threads() <= before
    finally:
        gc.enable()


def test_bad_reset_options_and_bool_actions_get_named_errors():
    env = gym.make("LyLATherm-v0", t_f=0.3)
    with pytest.raises(L.WrongTypeError, match="options"):
        env.reset(options=[1, 2])
    batch = L.LyLAThermVectorEnv(2, t_f=0.3)
    with pytest.raises(L.WrongTypeError, match="options"):
        batch.reset(options=[1, 2])
    env.reset(seed=0)
    with pytest.raises(L.WrongTypeError, match="action"):
        env.step(np.array([True]))
    batch.reset(seed=0)
    with pytest.raises(L.WrongTypeError, match="actions"):
        batch.step(np.ones((2, 1), bool))


def test_a_huge_state_bound_keeps_the_observations_finite():
    env = gym.make("LyLATherm-v0", state_bound=1e150, t_f=0.5, k_e=1e4, dt=1e-3, shield="off")
    space = env.observation_space
    assert np.isfinite(space.low).all() and np.isfinite(space.high).all()
    obs, _ = env.reset(seed=0)
    while True:
        obs, _, terminated, truncated, _ = env.step(np.ones(1, np.float32))
        assert np.isfinite(obs).all() and space.contains(obs)
        if terminated or truncated:
            break


# -- checkpoints, resume and a full disk (items 4, 5, 10) -------------------------------------

sb3 = pytest.importorskip("stable_baselines3")

ENV = {"t_f": 0.5, "control_interval": 0.05}


@pytest.fixture(scope="module")
def run_with_checkpoints(tmp_path_factory):
    from lylatherm_env.learning.training import train

    run = tmp_path_factory.mktemp("attack") / "run"
    train(run, total_timesteps=128, num_envs=2, env_kwargs=ENV, checkpoint_every=64, progress=False, threads=1)
    return run


def copy_run(run: Path, to: Path) -> Path:
    import shutil

    shutil.copytree(run, to)
    return to


def test_resume_skips_a_damaged_latest_checkpoint_and_says_so(run_with_checkpoints, tmp_path, capsys):
    from lylatherm_env.learning.training import train

    run = copy_run(run_with_checkpoints, tmp_path / "run")
    newest = run / "checkpoints" / "ppo_128_steps.zip"
    newest.write_bytes(newest.read_bytes()[: newest.stat().st_size // 2])
    train(run, total_timesteps=192, resume=True, progress=False, threads=1)
    err = capsys.readouterr().err
    assert "skipped the damaged checkpoint ppo_128_steps.zip" in err
    meta = json.loads((run / "training.json").read_text())
    assert meta["status"] == "finished" and meta["resumed_from"] == 64 and meta["total_timesteps"] >= 192


def test_load_falls_back_to_the_newest_intact_checkpoint(run_with_checkpoints, tmp_path, capsys):
    from lylatherm_env.learning.training import load

    run = copy_run(run_with_checkpoints, tmp_path / "run")
    (run / "model.zip").unlink()
    statistics = run / "checkpoints" / "ppo_128_steps.npz"
    statistics.write_bytes(statistics.read_bytes()[:100])
    model, _, meta = load(run)
    assert meta["total_timesteps"] == 64 and meta["checkpoint"].endswith("ppo_64_steps.zip")
    assert "ppo_128_steps.zip" in capsys.readouterr().err


def test_a_resumed_run_checkpoints_on_its_schedule_not_at_once(run_with_checkpoints, tmp_path):
    from lylatherm_env.learning.training import train

    run = copy_run(run_with_checkpoints, tmp_path / "run")
    train(run, total_timesteps=192, resume=True, progress=False, threads=1)
    steps = sorted(int(p.stem.split("_")[1]) for p in (run / "checkpoints").glob("*.zip"))
    assert steps[:3] == [64, 128, 192] and all(s % 64 == 0 for s in steps), steps  # 7cedf0a: one at 130


@pytest.fixture
def tiny_disk(tmp_path):
    """A 2 MiB tmpfs (needs root, as CI has: mount is the only way to a really full disk)."""
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    where = tmp_path / "tiny"
    where.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(where)], check=True)
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def lylatherm(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "lylatherm_env", *args], capture_output=True, text=True,
                          timeout=600, cwd="/")


def test_a_full_disk_ends_train_with_one_line_and_leaves_no_litter(tiny_disk, run_with_checkpoints):
    out = lylatherm("train", "--out", str(tiny_disk / "run"), "--timesteps", "4096", "--num-envs", "2",
                    "--checkpoint-every", "64", "--no-progress", "--t-f", "0.5", "--control-interval", "0.05")
    assert out.returncode == 2, out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "No space left" in out.stderr, out.stderr
    litter = [p for p in tiny_disk.rglob("*") if ".partial" in p.name]
    assert not litter


def test_a_full_disk_ends_evaluate_with_one_line(tiny_disk, run_with_checkpoints):
    filler = tiny_disk / "filler"
    filler.write_bytes(b"\0" * (2 * 1024 * 1024 - 64 * 1024))
    out = lylatherm("evaluate", str(run_with_checkpoints), "--out", str(tiny_disk / "evaluation"),
                    "--seeds", "2", "--tuning-seeds", "1", "--sweep-points", "2", "--no-progress", "--no-open-loop")
    assert out.returncode == 2, out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "No space left" in out.stderr, out.stderr
    assert not any(".partial" in p.name for p in tiny_disk.rglob("*"))
