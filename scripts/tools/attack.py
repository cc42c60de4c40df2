"""Attacks the installed package as a demanding user would (bad input at every door, signals, a
full disk, threads, damaged files) and prints one table row per probe: what was done, what
happened, and whether that is what should happen. Exit status 1 if any probe failed.

    python3 scripts/tools/attack.py            # run from outside the repository (the installed package)

The full-disk probes mount a 2 MiB tmpfs and need root; without it they are reported as not run.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

ROWS: list[tuple[str, str, bool]] = []


def python(code: str, env: dict[str, str] | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=timeout, cwd="/", env={**os.environ, **(env or {})})


def probe(name: str, code: str, expect: str, env: dict[str, str] | None = None) -> None:
    """Runs ``code`` in a fresh interpreter; it prints one line, which must contain ``expect``."""
    done = python(code, env)
    lines = done.stdout.strip().splitlines() or done.stderr.strip().splitlines() or [""]
    said = lines[-1]
    ROWS.append((name, said[:110], expect in said))


DOORS = {
    "gym.make theta_bar=1": "gym.make('LyLATherm-v0', theta_bar=1.0)",
    "gym.make weight_scale_range=(1e3, 1e3)": "gym.make('LyLATherm-v0', weight_scale_range=(1e3, 1e3))",
    "gym.make t_f=6e-5": "gym.make('LyLATherm-v0', t_f=6e-5)",
    "gym.make dt=-1": "gym.make('LyLATherm-v0', dt=-1.0)",
    "gym.make control_interval=nan": "gym.make('LyLATherm-v0', control_interval=float('nan'))",
    "reset(options=[1, 2])": "e = gym.make('LyLATherm-v0'); e.reset(options=[1, 2])",
    "step(bool action)": "e = gym.make('LyLATherm-v0'); e.reset(seed=0); e.step(np.array([True]))",
    "step(action 2.0)": "e = gym.make('LyLATherm-v0'); e.reset(seed=0); e.step(np.array([2.0], np.float32))",
    "simulate_many([1, 2])": "L.simulate_many([1, 2])",
    "simulate_many threads=2**64": "assert len(L.simulate_many([{'t_f': 0.01}] * 2, threads=2**64)) == 2",
    "set_memory_limit(2**70)": "L.set_memory_limit(2**70)",
    "LyLAThermVectorEnv(0)": "L.LyLAThermVectorEnv(0)",
    "simulate k_t=-1": "L.simulate('paper', 'S2', k_t=-1.0)",
}


def doors() -> None:
    for name, call in DOORS.items():
        code = f"""
            import numpy as np, gymnasium as gym, lylatherm_env as L
            try:
                {call}
                print('accepted')
            except ValueError as error:
                print(type(error).__name__ + ': ' + str(error))
        """
        expect = "accepted" if "2**64" in name else "Error: "
        probe(name, code, expect)


def signals_and_threads() -> None:
    probe("Ctrl-C mid-step, then step", """
        import os, signal, threading, numpy as np, gymnasium as gym, lylatherm_env as L
        signal.signal(signal.SIGINT, signal.default_int_handler)
        e = gym.make('LyLATherm-v0', control_interval=10.0, t_f=100.0); e.reset(seed=0); a = np.zeros(1, np.float32)
        e.step(a); threading.Timer(0.1, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
        try: e.step(a)
        except KeyboardInterrupt: pass
        try: e.step(a); print('stepped on')
        except L.RunFinishedError as error: print('refused: ' + str(error)[:60])
    """, "refused")
    probe("Ctrl-C in a width=300 step (s to stop)", """
        import os, signal, threading, time, numpy as np, lylatherm_env as L
        signal.signal(signal.SIGINT, signal.default_int_handler)
        e = L.LyLAThermEnv(width=300); e.reset(seed=0)
        sent = []
        threading.Timer(0.3, lambda: (sent.append(time.monotonic()), os.kill(os.getpid(), signal.SIGINT))).start()
        try: e.step(np.zeros(1, np.float32)); print('finished')
        except KeyboardInterrupt: d = time.monotonic() - sent[0]; print(f'{d:.3f} s ' + ('ok' if d < 0.5 else 'late'))
    """, "ok")
    probe("two threads step one env", """
        import threading, time, numpy as np, gymnasium as gym, lylatherm_env as L
        e = gym.make('LyLATherm-v0', control_interval=30.0).unwrapped; e.reset(seed=0)
        t = threading.Thread(target=e.step, args=(np.zeros(1, np.float32),)); t.start(); time.sleep(0.2)
        try: e.step(np.zeros(1, np.float32)); print('both stepped')
        except RuntimeError as error: print(str(error)[-60:])
        t.join()
    """, "environment per thread")
    probe("vector close() ends its threads", """
        import gc, os, time, numpy as np, lylatherm_env as L
        gc.disable(); before = len(os.listdir('/proc/self/task'))
        for _ in range(20):
            e = L.LyLAThermVectorEnv(4, threads=2, t_f=0.3); e.reset(seed=0)
            e.step(np.zeros((4, 1), np.float32)); e.close()
        time.sleep(0.2)  # a released pool's threads exit on their own, within milliseconds
        after = len(os.listdir('/proc/self/task'))
        print(f'{before} -> {after} threads ' + ('ok' if after <= before else 'leak'))
    """, "ok")
    probe("LYLATHERM_MEMORY_LIMIT=inf import", "import lylatherm_env as L; print('imported, limit', L.memory_limit())",
          "imported", env={"LYLATHERM_MEMORY_LIMIT": "inf"})
    probe("u_max=1: worst reward of 30 steps", """
        import numpy as np, gymnasium as gym, lylatherm_env as L
        e = gym.make('LyLATherm-v0', u_max=1.0, t_f=3.0); e.reset(seed=0); worst, flagged = 0.0, False
        for _ in range(30):
            _, r, te, tr, i = e.step(np.zeros(1, np.float32))
            worst, flagged = min(worst, r), flagged or i['approximation_blown_up']
            if te or tr: break
        print(f'{worst:.4g}, blown up flagged: {flagged} ' + ('ok' if worst >= -200 and flagged else 'bad'))
    """, "ok")


def files() -> None:
    from lylatherm_env.outputs import atomic_directory

    folder = Path(tempfile.mkdtemp())
    (folder / "notes.txt").write_text("precious")
    with atomic_directory(folder) as work:
        (work / "report.md").write_text("r")
    kept = (folder / "notes.txt").exists()
    ROWS.append(("--out into a folder with a user's file", "notes.txt kept" if kept else "notes.txt DELETED", kept))
    shutil.rmtree(folder)


def lylatherm(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "lylatherm_env", *args], capture_output=True, text=True,
                          timeout=900, cwd="/")


def full_disk() -> None:
    if os.geteuid() != 0:
        ROWS.append(("full disk (2 MiB tmpfs)", "not run: needs root to mount a tmpfs", True))
        return
    base = Path(tempfile.mkdtemp())
    tiny = base / "tiny"
    tiny.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(tiny)], check=True)
    try:
        env = ["--t-f", "0.5", "--control-interval", "0.05", "--no-progress"]
        run = base / "run"
        lylatherm("train", "--out", str(run), "--timesteps", "128", "--num-envs", "2", "--checkpoint-every", "64", *env)
        commands = {
            "train": ["train", "--out", str(tiny / "run"), "--timesteps", "4096", "--num-envs", "2",
                      "--checkpoint-every", "64", *env],
            "evaluate": ["evaluate", str(run), "--out", str(tiny / "evaluation"), "--seeds", "2", "--tuning-seeds", "1",
                         "--sweep-points", "2", "--no-progress"],
            "reproduce --quick": ["reproduce", "--quick", "--out", str(tiny / "report")],
        }
        (tiny / "filler").write_bytes(b"\0" * (2 * 1024 * 1024 - 256 * 1024))
        for name, args in commands.items():
            done = lylatherm(*args)
            lines = done.stderr.strip().split("\n")  # the progress bar's redraws end in \r, not \n
            litter = [p.name for p in tiny.rglob("*") if ".partial" in p.name]
            good = done.returncode == 2 and "Traceback" not in done.stderr and not litter
            ROWS.append((f"full disk: {name}", f"rc {done.returncode}, traceback: {'Traceback' in done.stderr}, "
                         f"litter {litter}: " + lines[-1][:60], good))
    finally:
        subprocess.run(["umount", "-l", str(tiny)], check=False)
        shutil.rmtree(base, ignore_errors=True)


def main() -> int:
    doors()
    signals_and_threads()
    files()
    full_disk()
    print("| probe | what happened | as it should |")
    print("|---|---|---|")
    for name, said, good in ROWS:
        print(f"| {name} | {said.replace('|', '/')} | {'yes' if good else 'NO'} |")
    return 0 if all(good for _, _, good in ROWS) else 1


if __name__ == "__main__":
    sys.exit(main())
