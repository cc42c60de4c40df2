"""Failure behaviour: Ctrl-C during long core calls, output that survives a full disk or a file
in the way, requests too large for memory, closed envs, and the edge results of the core.

The interrupt tests run the work in a child process and send it a real SIGINT; the full-disk
test lowers the child's file-size limit (RLIMIT_FSIZE), so a write fails part-way the way it
does on a full disk.
"""

import json
import pickle
import signal
import subprocess
import sys
import time
from importlib import metadata

import gymnasium as gym
import numpy as np
import pytest

import lylatherm_env as L
from lylatherm_env.outputs import OutputError, atomic_directory, check_destination

# -- Ctrl-C ----------------------------------------------------------------------------------

# The child restores Python's SIGINT handler: a process started in the background by a
# non-interactive shell inherits SIGINT ignored, and Python then installs no handler.
CHILD = """
import signal, sys, time
signal.signal(signal.SIGINT, signal.default_int_handler)
import numpy as np
import gymnasium as gym
import lylatherm_env as L
{setup}
print("ready", flush=True)
try:
    {work}
except KeyboardInterrupt:
    print("interrupted", time.monotonic(), flush=True)
    sys.exit(0)
print("finished", flush=True)
"""

#: Work that takes tens of seconds: each must stop within 0.5 s of SIGINT.
LONG_WORK = {
    "simulate_many": ("", "L.simulate_many([{'case': 'S2', 'seed': s} for s in range(200)])"),
    "simulate": ("", "L.simulate('paper', 'S2', t_f=600)"),
    "env.step": ("env = L.LyLAThermEnv(t_f=600, control_interval=600); env.reset(seed=0)",
                 "env.step(np.array([0.0], np.float32))"),
    "vector env.step": ("envs = gym.make_vec('LyLATherm-v0', num_envs=2, vectorization_mode='vector_entry_point', "
                        "t_f=600, control_interval=600); envs.reset(seed=0)",
                        "envs.step(np.zeros((2, 1), np.float32))"),
    # A wide network (725,705 parameters): one interval of 1,000 steps takes seconds, and the
    # engine looks at the flag by work, not by step count (7cedf0a ignored Ctrl-C for 4 s).
    "wide env.step": ("env = L.LyLAThermEnv(width=300); env.reset(seed=0)", "env.step(np.array([0.0], np.float32))"),
    "wide vector env.step": ("envs = L.LyLAThermVectorEnv(2, width=300); envs.reset(seed=0)",
                             "envs.step(np.zeros((2, 1), np.float32))"),
}


def interrupt(setup: str, work: str, *args: str) -> tuple[float, str]:
    """Runs ``work`` in a child, sends SIGINT 0.3 s after it starts; returns the delay until
    the child caught the ``KeyboardInterrupt`` and the child's stderr."""
    code = CHILD.format(setup=setup, work=work)
    child = subprocess.Popen([sys.executable, "-c", code, *args], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "ready", child.stderr.read() if child.stderr else ""
        time.sleep(0.3)
        sent = time.monotonic()
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=120)
    finally:
        child.kill()
    words = out.split()
    assert words and words[0] == "interrupted", (out, err)
    return float(words[1]) - sent, err


#: The promptness bound, and how many tries a call gets to meet it. The engine answers within
#: about 30 ms (a 20 ms poll plus 10 ms of work between two looks at the flag); a loaded
#: 2-core CI machine can delay the child's scheduling by as much again as that bound, so a
#: call that misses it once is tried again. A call that ignores the flag misses it every time.
PROMPT, TRIES = 0.5, 3


def prompt_interrupt(setup: str, work: str) -> tuple[float, str]:
    """The shortest delay of up to ``TRIES`` interrupted runs of ``work`` (stopping at the
    first within ``PROMPT``), with that run's stderr."""
    delays = []
    for _ in range(TRIES):
        delay, err = interrupt(setup, work)
        assert "PanicException" not in err and "panicked" not in err, err
        delays.append(delay)
        if delay < PROMPT:
            break
    return min(delays), err


@pytest.mark.parametrize("name", list(LONG_WORK))
def test_ctrl_c_stops_a_long_core_call_within_half_a_second(name):
    delay, _ = prompt_interrupt(*LONG_WORK[name])
    assert delay < PROMPT, f"{name}: {delay:.3f} s in each of {TRIES} tries"


def test_ctrl_c_stops_reproduce_and_keeps_the_previous_report(tmp_path):
    out = tmp_path / "report"
    out.mkdir()
    (out / "report.md").write_text("the previous report")
    # torch is imported first: reproduce needs it for Table 1, and a signal that arrives while
    # the interpreter loads torch's C extension waits for the loader (0.6 s on a slow day).
    setup = ("from lylatherm_env.reproduce.command import reproduce\n"
             "try:\n    import torch\nexcept ImportError:\n    pass")
    delay, _ = prompt_interrupt(setup, f"reproduce(seeds=200, out={str(out)!r}, progress=False)")
    assert delay < PROMPT
    assert [p.name for p in tmp_path.iterdir()] == ["report"]  # no partial directory left
    assert [p.name for p in out.iterdir()] == ["report.md"]
    assert (out / "report.md").read_text() == "the previous report"


def test_the_command_line_ends_an_interrupt_with_one_line_and_status_130(monkeypatch, capsys):
    from lylatherm_env import cli
    from lylatherm_env.reproduce import command

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(command, "reproduce", interrupted)
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["reproduce", "--quick", "--no-progress"])
    assert exit_info.value.code == 130
    assert capsys.readouterr().err == "lylatherm reproduce: interrupted\n"


# -- Output that survives failure ------------------------------------------------------------

FULL_DISK = """
import resource, signal, sys
from lylatherm_env.reproduce.command import reproduce
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # a write past the limit fails with EFBIG
resource.setrlimit(resource.RLIMIT_FSIZE, (16_000, resource.RLIM_INFINITY))
try:
    reproduce(seeds=2, out=sys.argv[1], progress=False, make_figures=False)
except OSError as error:
    print("failed", error.errno, flush=True)
"""


def test_a_disk_that_fills_part_way_leaves_the_previous_report_intact(tmp_path):
    out = tmp_path / "report"
    out.mkdir()
    previous = {"report.md": "old report", "runs.csv": "a,b\n1,2\n", "trajectories.png": "old figure"}
    for name, text in previous.items():
        (out / name).write_text(text)
    done = subprocess.run([sys.executable, "-c", FULL_DISK, str(out)], capture_output=True, text=True, timeout=300)
    assert done.stdout.startswith("failed 27"), (done.stdout, done.stderr)  # EFBIG: the write failed
    assert {p.name: p.read_text() for p in out.iterdir()} == previous
    assert [p.name for p in tmp_path.iterdir()] == ["report"]


def test_an_unusable_destination_fails_before_any_work(tmp_path, capsys):
    from lylatherm_env.cli import main

    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    cases = {str(a_file): "is an existing file", str(a_file / "report"): "is a file, not a directory",
             "/proc/lylatherm-report": "cannot write in /proc"}
    for out, message in cases.items():
        start = time.perf_counter()
        with pytest.raises(SystemExit) as exit_info:
            main(["reproduce", "--seeds", "200", "--no-progress", "--out", out])
        assert exit_info.value.code == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err
        assert time.perf_counter() - start < 5  # refused up front, not after 200 seeds of work
    for command in (["tasks", "--out", str(a_file)], ["train", "--out", str(a_file)]):
        with pytest.raises(SystemExit):
            main([*command, "--no-progress"])
        assert "is an existing file" in capsys.readouterr().err


def test_atomic_directory_replaces_on_success_and_keeps_the_old_one_on_failure(tmp_path):
    out = tmp_path / "out"
    with atomic_directory(out) as work:
        (work / "a").write_text("1")
    assert (out / "a").read_text() == "1"
    with pytest.raises(RuntimeError), atomic_directory(out) as work:
        (work / "b").write_text("2")
        raise RuntimeError("failed half-way")
    assert sorted(p.name for p in out.iterdir()) == [".lylatherm-output.json", "a"]
    with atomic_directory(out) as work:
        (work / "c").write_text("3")
    # our own earlier file goes, only on success
    assert sorted(p.name for p in out.iterdir()) == [".lylatherm-output.json", "c"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    with pytest.raises(OutputError, match="existing file"):
        check_destination(out / "c")


def test_an_output_never_removes_what_it_did_not_write(tmp_path):
    """Issue 27, item 1: at 7cedf0a the folder was replaced as a whole, deleting notes.txt."""
    out = tmp_path / "results"
    out.mkdir()
    (out / "notes.txt").write_text("precious")
    (out / "mine").mkdir()
    (out / "mine" / "data.csv").write_text("1,2")
    with atomic_directory(out) as work:
        (work / "report.md").write_text("r")
        (work / "figures").mkdir()
        (work / "figures" / "a.png").write_bytes(b"png")
    assert (out / "notes.txt").read_text() == "precious"
    assert (out / "mine" / "data.csv").read_text() == "1,2"
    assert (out / "report.md").read_text() == "r" and (out / "figures" / "a.png").exists()
    with atomic_directory(out) as work:
        (work / "report.md").write_text("r2")
    assert (out / "notes.txt").read_text() == "precious"
    assert not (out / "figures" / "a.png").exists()  # ours, and not written again
    assert not any(p.name.endswith(".partial") for p in out.iterdir())


def test_an_output_folder_keeps_the_users_umask(tmp_path):
    import os
    import stat

    previous = os.umask(0o022)
    try:
        with atomic_directory(tmp_path / "served" / "report") as work:
            (work / "report.md").write_text("r")
            (work / "figures").mkdir()
    finally:
        os.umask(previous)
    out = tmp_path / "served" / "report"
    assert stat.S_IMODE(out.stat().st_mode) == 0o755
    assert stat.S_IMODE((out / "report.md").stat().st_mode) == 0o644


def test_report_json_is_strict_json(tmp_path):
    from lylatherm_env.reproduce.command import reproduce

    reproduce(seeds=2, out=tmp_path, progress=False, make_figures=False)

    def refuse(constant):
        raise ValueError(f"non-standard JSON constant {constant}")

    report = json.loads((tmp_path / "report.json").read_text(), parse_constant=refuse)
    assert report["paper"]["cases"]["S2"]["runs"] == 2


# -- Requests too large for memory -----------------------------------------------------------

def test_a_huge_recording_is_refused_up_front_naming_its_size():
    with pytest.raises(L.OutOfRangeError, match=r"recording every 1 steps over 100000000000 steps needs 17.5 TiB"):
        L.simulate("paper", "S1", t_f=1e7, record_stride=1)


@pytest.mark.parametrize("num_envs", [10**5, 10**7])
def test_a_huge_vector_env_is_refused_up_front(num_envs):
    start = time.perf_counter()
    with pytest.raises(L.OutOfRangeError, match=f"a batch of {num_envs} runs needs .* GiB of memory"):
        gym.make_vec("LyLATherm-v0", num_envs=num_envs, vectorization_mode="vector_entry_point")
    assert time.perf_counter() - start < 5  # before allocating, not after minutes


def test_the_memory_limit_can_be_lowered_and_raised():
    limit = L.memory_limit()
    try:
        L.set_memory_limit(1 << 20)
        with pytest.raises(L.OutOfRangeError, match="above the limit of 1.0 MiB"):
            L.simulate("paper", "S1", t_f=2.0, record_stride=1)
        with pytest.raises(L.OutOfRangeError, match="above the limit"):
            L.LyLAThermVectorEnv(200)
        L.set_memory_limit(1 << 30)
        assert L.simulate("paper", "S1", t_f=2.0, record_stride=1).trajectories.t.shape == (20_000,)
        with pytest.raises(L.OutOfRangeError, match="memory limit"):
            L.set_memory_limit(10)
    finally:
        L.set_memory_limit(limit)


def test_the_memory_limit_comes_from_the_environment_variable():
    code = "import lylatherm_env as L; print(L.memory_limit())"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={"LYLATHERM_MEMORY_LIMIT": "2e9", "PATH": ""}, timeout=60)
    assert done.stdout.strip() == "2000000000", done.stderr
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={"LYLATHERM_MEMORY_LIMIT": "lots", "PATH": ""}, timeout=60)
    assert "LYLATHERM_MEMORY_LIMIT = 'lots' is not a number of bytes" in done.stderr


# -- Errors and edge results -----------------------------------------------------------------

@pytest.mark.parametrize("cls", [L.LyLAThermError, L.OutOfRangeError, L.ShapeError, L.UnknownNameError,
                                 L.RunFinishedError, L.SnapshotError, L.WrongTypeError, OutputError])
def test_every_error_class_pickles(cls):
    error = pickle.loads(pickle.dumps(cls("k_t = 2 is out of range")))
    assert type(error) is cls and str(error) == "k_t = 2 is out of range"


def test_a_run_that_diverges_at_step_0_has_nan_metrics_and_its_divergence():
    result = L.simulate("paper", "S2", k_t=1e12, t_f=1.0)
    assert result.steps == 0 and result.divergence is not None and result.divergence.step == 0
    assert np.isnan(result.rms_e) and np.isnan(result.rms_f)


def test_off_trajectory_points_beyond_the_state_bound_are_refused():
    with pytest.raises(L.OutOfRangeError, match=r"off_trajectory_points = 2.236068e155 .* state_bound"):
        L.simulate("paper", "S1", t_f=0.01, off_trajectory_points=np.full((3, 5), 1e155))


def test_closed_envs_refuse_to_step():
    env = L.LyLAThermEnv(t_f=0.1)
    env.reset(seed=0)
    env.close()
    for call in (lambda: env.step(np.zeros(1, np.float32)), lambda: env.reset(seed=0)):
        with pytest.raises(L.RunFinishedError, match="closed"):
            call()
    envs = gym.make_vec("LyLATherm-v0", num_envs=2, vectorization_mode="vector_entry_point", t_f=0.1)
    envs.reset(seed=0)
    envs.close()
    for call in (lambda: envs.step(np.zeros((2, 1), np.float32)), lambda: envs.reset(seed=0)):
        with pytest.raises(L.RunFinishedError, match="closed"):
            call()


def test_the_closed_sb3_adapter_refuses_to_step():
    pytest.importorskip("stable_baselines3")
    from lylatherm_env.integrations.sb3 import LyLAThermVecEnv

    venv = LyLAThermVecEnv(2, t_f=0.1)
    venv.reset()
    venv.close()
    with pytest.raises(L.RunFinishedError, match="closed"):
        venv.step(np.zeros((2, 1), np.float32))
    with pytest.raises(L.RunFinishedError, match="closed"):
        venv.reset()


def test_version_is_the_package_metadata():
    assert L.__version__ == metadata.version("lylatherm_env")


def test_every_single_byte_change_of_a_snapshot_is_refused():
    good = L._core.Simulation(L.resolve_config("paper", t_f=0.003), 2).to_snapshot()
    rng = np.random.default_rng(0)
    for position in range(len(good)):
        damaged = bytearray(good)
        damaged[position] ^= int(rng.integers(1, 256))
        with pytest.raises(L.SnapshotError):
            L._core.simulation_from_snapshot(bytes(damaged))


@pytest.mark.parametrize("call, shown", [
    (lambda: L.simulate("paper", "S1", k_t=1e300), "k_t = 1e+300 is out of range: allowed [0, 1e+12]"),
    (lambda: L.resolve_config("paper", dt=1e300), "dt = 1e300"),
    (lambda: L.LyLAThermEnv(k_t_max=-1e300), "-1e+300"),
])
def test_error_messages_print_huge_numbers_readably(call, shown):
    with pytest.raises(L.OutOfRangeError) as error:
        call()
    assert shown in str(error.value) and len(str(error.value)) < 200, str(error.value)
