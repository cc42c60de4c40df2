"""Smoke test of ``lylatherm train`` and ``lylatherm evaluate`` (a few hundred steps), and the
evaluation's numbers against single-env episodes run here."""

import csv
import json
import math
import shlex

import numpy as np
import pytest

import lylatherm_env as L

pytest.importorskip("stable_baselines3")

ENV = ["--t-f", "0.5", "--control-interval", "0.05"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    from lylatherm_env.cli import main

    run = tmp_path_factory.mktemp("run")
    assert main(["train", "--timesteps", "256", "--num-envs", "2", "--out", str(run),
                 "--checkpoint-every", "128", "--no-progress", *ENV]) == 0
    assert main(["evaluate", str(run), "--seeds", "3", "--tuning-seeds", "1", "--sweep-points", "3",
                 "--open-loop-cache", str(run.parent / "open-loop-cache"), "--no-progress"]) == 0
    return run


def hand_replay(env_kwargs, seed, k_t):
    """The return of one episode of ``env_kwargs`` on ``seed`` under the open-loop schedule ``k_t`` (one
    kT per interval, the last held), a single environment stepped here: the feedback test's oracle."""
    env = L.LyLAThermEnv(**env_kwargs)
    env.reset(seed=seed)
    total, i = 0.0, 0
    while True:
        value = k_t[min(i, len(k_t) - 1)]
        action = np.clip(np.array([2.0 * value / env.k_t_max - 1.0], np.float32), -1.0, 1.0)
        _, reward, terminated, truncated, _ = env.step(action)
        total += reward
        i += 1
        if terminated or truncated:
            return total


def test_train_writes_model_statistics_monitor_and_checkpoints(trained):
    for name in ("model.zip", "vecnormalize.npz", "training.json", "monitor.csv"):
        assert (trained / name).stat().st_size > 0
    checkpoints = sorted(p.name for p in (trained / "checkpoints").iterdir())
    assert "ppo_128_steps.zip" in checkpoints and "ppo_128_steps.npz" in checkpoints
    meta = json.loads((trained / "training.json").read_text())
    assert meta["algo"] == "ppo" and meta["total_timesteps"] >= 256 and meta["status"] == "finished"
    assert meta["env_kwargs"]["t_f"] == 0.5
    lines = (trained / "monitor.csv").read_text().splitlines()
    assert json.loads(lines[0][1:])["env_id"] == "LyLATherm-v0"
    episodes = list(csv.DictReader(lines[1:]))
    assert len(episodes) >= 256 // 10 - 2  # 10 steps an episode
    assert all(float(e["episode_rms_e"]) > 0 and float(e["l"]) == 10 for e in episodes)


def test_evaluation_report_and_its_numbers(trained):
    out = trained / "evaluation"
    for name in ("evaluation.md", "evaluation.json", "episodes.csv", "evaluation.png"):
        assert (out / name).stat().st_size > 0
    report = json.loads((out / "evaluation.json").read_text())
    names = list(report["controllers"])
    assert names[0] == "policy (ppo)" and names[1].startswith("best constant kT")
    assert names[2].startswith("best schedule: ") and names[3].startswith("best constant + robust: ")
    assert names[4].startswith("gain-matched S1")
    assert names[5:9] == ["S1 (kT = 0)", "mu2, kT = 0.03", "mu3, kT = 0.03", "mu4, kT = 0.03"]
    assert [n.split(" (")[0].split(":")[0] for n in names[9:]] == [
        "best two-level step", "best CMA-ES schedule", "best refined decay"]
    # Every baseline's row: its tuning mean, budget and command; the strongest is the highest
    # tuning mean. S1's (run on the tuning seed, untuned) is the sweep's kT = 0, the same controller.
    rows = report["baselines"]["rows"]
    assert [r["name"] for r in rows] == names[1:]
    assert [r["key"] for r in rows][8:] == ["two_level", "cma", "decay"]
    assert report["strongest_baseline"] == max(rows, key=lambda r: r["tuning_mean"])["name"]
    s1 = next(r for r in rows if r["key"] == "s1")
    assert s1["tuning_mean"] == pytest.approx(report["sweep"][0]["mean_return"], rel=1e-12)
    assert all(r["source"] == "tuned" for r in rows[8:])  # the tiny task has no committed tuning
    assert "schedules x 1 tuning seeds" in rows[9]["search_budget"] and "CMA-ES, 10 pieces" in rows[9]["search_budget"]
    assert set(report["verdicts"]) >= {"two-level step", "CMA-ES schedule", "refined decay", "strongest baseline"}
    # Does feedback matter: the policy minus its own mean kT(t), replayed open-loop, against a
    # single environment stepped here on each held-out seed.
    feedback = report["feedback"]
    policy = [float(r["return"]) for r in csv.DictReader((out / "episodes.csv").open())
              if r["controller"] == "policy (ppo)"]
    replay = [hand_replay(report["env_kwargs"], seed, feedback["mean_k_t"]) for seed in report["held_out_seeds"]]
    assert feedback["open_loop_returns"] == pytest.approx(replay, rel=1e-12)
    assert feedback["policy_minus_open_loop"]["mean"] == pytest.approx(np.mean(np.subtract(policy, replay)),
                                                                       rel=1e-9, abs=1e-12)
    assert "Does feedback matter?" in (out / "evaluation.md").read_text()
    assert report["noise_minus_no_noise"]["return"]["n"] == 3
    # The robust baseline was tuned over the dead zones and e-modifications at the best constant.
    assert len(report["robust_modifications"]) == 6
    # The sweep holds both ends of the kT range, and the verdict is stated per metric.
    assert report["sweep"][0]["k_t"] == 0.0 and report["sweep"][-1]["k_t"] == pytest.approx(
        L.LyLAThermEnv(t_f=0.5).k_t_max)
    assert {"best constant kT", "best schedule", "best constant + robust modification"} <= set(report["verdicts"])
    assert report["held_out_seeds"] == [10_000, 10_001, 10_002]
    # The S1 baseline on seed 10001, recomputed with a single env stepped here.
    env = L.LyLAThermEnv(t_f=0.5, control_interval=0.05, shield="off", k_t_max=0.06)
    env.reset(seed=10_001, options={"case": "S1"})
    sum_e_sq, steps, total = 0.0, 0, 0.0
    while True:
        _, reward, terminated, truncated, info = env.step(np.array([-1.0], np.float32))
        n = env.inner_steps
        sum_e_sq += info["rms_e"] ** 2 * n
        steps += n
        total += reward
        if terminated or truncated:
            break
    rows = [r for r in csv.DictReader((out / "episodes.csv").open())
            if r["controller"] == "S1 (kT = 0)" and r["seed"] == "10001"]
    assert float(rows[0]["rms_e"]) == pytest.approx(math.sqrt(sum_e_sq / steps), rel=1e-9)
    assert float(rows[0]["return"]) == pytest.approx(total, rel=1e-12)


def test_bad_command_line_values_end_with_a_message(tmp_path, capsys):
    from lylatherm_env.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--timesteps", "0", "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert "total_timesteps = 0 is out of range" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["evaluate", str(tmp_path / "missing")])
    assert "training.json" in capsys.readouterr().err


def test_bad_training_arguments_are_refused(tmp_path):
    from lylatherm_env.learning.training import train

    with pytest.raises(L.UnknownNameError, match="algorithm"):
        train(tmp_path, algo="dqn")
    with pytest.raises(L.OutOfRangeError, match="total_timesteps"):
        train(tmp_path, total_timesteps=0)
    with pytest.raises(FileNotFoundError, match="training.json"):
        from lylatherm_env.learning.evaluation import evaluate

        evaluate(tmp_path)


def test_sac_trains_and_its_run_loads(tmp_path):
    from lylatherm_env.learning.training import load, train

    train(tmp_path, algo="sac", total_timesteps=64, num_envs=2, progress=False,
          env_kwargs={"t_f": 0.3, "control_interval": 0.05})
    model, normalize, meta = load(tmp_path)
    assert meta["algo"] == "sac"
    obs = normalize.normalize_obs(np.zeros((1, 19), np.float32))
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (1, 1) and np.all(np.abs(action) <= 1)


def test_a_resumed_sac_run_keeps_its_replay_buffer(tmp_path, capsys):
    from lylatherm_env.learning.training import checkpoints, train

    settings = dict(algo="sac", num_envs=2, progress=False, checkpoint_every=32, keep_checkpoints=1,
                    env_kwargs={"t_f": 0.3, "control_interval": 0.05})
    train(tmp_path, total_timesteps=64, **settings)
    first = tmp_path / "checkpoints" / "sac_64_steps.replay.npz"
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == [
        "sac_64_steps.npz", "sac_64_steps.replay.npz", "sac_64_steps.zip"]  # the 32-step one pruned with its buffer
    with np.load(first) as data:
        collected, pos = data["observations"], int(data["pos"])
    # The checkpoint is written in step 64's callback, before SB3 stores that step's transitions.
    assert pos == 31 and collected.shape == (31, 2, 19) and np.any(collected != 0)
    train(tmp_path, total_timesteps=96, resume=True, **settings)
    assert "continuing with an empty one" not in capsys.readouterr().err
    assert [steps for *_, steps in checkpoints(tmp_path)] == [96]
    with np.load(tmp_path / "checkpoints" / "sac_96_steps.replay.npz") as data:
        # The 31 rows it had collected, then 15 more; an empty buffer would hold 15.
        assert int(data["pos"]) == 46 and np.array_equal(data["observations"][:31], collected)
    # Without the buffer (a run carried to another machine) it says so, and continues.
    (tmp_path / "checkpoints" / "sac_96_steps.replay.npz").unlink()
    train(tmp_path, total_timesteps=128, resume=True, **settings)
    assert "no replay buffer beside the checkpoint" in capsys.readouterr().err


# -- runs that are stopped, continued, reused or damaged --------------------------------------

def _train_args(out, *extra):
    return ["train", "--timesteps", "256", "--num-envs", "2", "--out", str(out), "--checkpoint-every", "64",
            "--no-progress", *ENV, *extra]


def test_a_killed_run_can_be_evaluated_and_resumed(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    from lylatherm_env.learning.training import latest_checkpoint, load

    run = tmp_path / "run"
    log = (tmp_path / "train.log").open("w")
    child = subprocess.Popen([sys.executable, "-m", "lylatherm_env", *_train_args(run)[:2], "1000000",
                              *_train_args(run)[3:]], stdout=log, stderr=log)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            checkpoint = latest_checkpoint(run) if run.exists() else None
            if checkpoint is not None and checkpoint[2] >= 128:
                break
            assert child.poll() is None, (tmp_path / "train.log").read_text()
            time.sleep(0.05)
    finally:
        os.kill(child.pid, signal.SIGKILL)
        child.wait()
        log.close()
    meta = json.loads((run / "training.json").read_text())
    assert meta["status"] == "running" and meta["total_timesteps"] == 1_000_000
    assert not (run / "model.zip").exists()
    # evaluate works on the latest checkpoint
    _, _, loaded = load(run)
    assert loaded["total_timesteps"] >= 128 and loaded["checkpoint"].endswith("_steps.zip")
    # resume continues from it to a new total, keeping the run's settings and its monitor up to
    # the checkpoint (the episodes after it are trained again, and dropped)
    before = (run / "monitor.csv").read_text().splitlines()
    lengths = np.cumsum([int(float(row.split(",")[1])) for row in before[2:]])
    kept = 2 + int(np.sum(lengths <= loaded["total_timesteps"]))
    from lylatherm_env.cli import main

    assert main(["train", "--resume", str(run), "--timesteps", str(loaded["total_timesteps"] + 64),
                 "--no-progress"]) == 0
    meta = json.loads((run / "training.json").read_text())
    assert meta["status"] == "finished" and meta["resumed_from"] == loaded["total_timesteps"]
    assert meta["total_timesteps"] >= loaded["total_timesteps"] + 64
    assert meta["env_kwargs"]["t_f"] == 0.5 and (run / "model.zip").exists()
    after = (run / "monitor.csv").read_text().splitlines()
    assert after[:kept] == before[:kept] and len(after) > kept
    assert sum(int(float(row.split(",")[1])) for row in after[2:]) <= meta["total_timesteps"]


def test_trim_monitor_drops_the_episodes_after_the_checkpoint_in_place(tmp_path):
    from lylatherm_env.learning.training import trim_monitor

    path = tmp_path / "monitor.csv"
    rows = [f"-1.{i},10,{i}.0,0.1,0.2,0.0" for i in range(10)]
    path.write_text('#{"t_start": 0}\nr,l,t,episode_rms_e,episode_rms_f,episode_cost\n' + "\n".join(rows) + "\n")
    writer = path.open("a")  # the monitor's writer, opened before the trim (append mode)
    assert trim_monitor(path, 55) == 5
    writer.write("-2.0,10,0.5,0.1,0.2,0.0\n")
    writer.close()
    lines = path.read_text().splitlines()
    assert lines[2:] == rows[:5] + ["-2.0,10,0.5,0.1,0.2,0.0"]
    assert trim_monitor(path, 1000) == 0 and trim_monitor(tmp_path / "absent.csv", 0) == 0
    assert trim_monitor(path, 0) == 6 and path.read_text().splitlines()[1].startswith("r,l,t")


def test_a_folder_holding_a_run_is_refused_unless_resume_or_force(tmp_path, capsys):
    from lylatherm_env.cli import main

    run = tmp_path / "run"
    assert main(_train_args(run)) == 0
    stamp = (run / "model.zip").stat().st_mtime_ns
    with pytest.raises(SystemExit) as exit_info:
        main(_train_args(run))
    assert exit_info.value.code == 2
    assert "already holds a run: give --resume to continue it or --force" in capsys.readouterr().err
    assert (run / "model.zip").stat().st_mtime_ns == stamp
    (run / "checkpoints" / "ppo_999999_steps.zip").write_bytes(b"stale")
    assert main([*_train_args(run), "--force"]) == 0
    assert not (run / "checkpoints" / "ppo_999999_steps.zip").exists()


DAMAGE = {
    "truncated model.zip": (lambda r: (r / "model.zip").write_bytes((r / "model.zip").read_bytes()[:300]),
                            "model.zip cannot be loaded as a PPO model"),
    "empty model.zip": (lambda r: (r / "model.zip").write_bytes(b""), "model.zip is empty"),
    "no model at all": (lambda r: [p.unlink() for p in [r / "model.zip", *(r / "checkpoints").iterdir()]],
                        "has no model.zip and no checkpoint"),
    "malformed training.json": (lambda r: (r / "training.json").write_text("{\"algo\": "),
                                "training.json is not valid JSON"),
    "truncated statistics": (lambda r: (r / "vecnormalize.npz").write_bytes(
        (r / "vecnormalize.npz").read_bytes()[:100]), "vecnormalize.npz is damaged"),
    "PPO model, SAC in training.json": (lambda r: (r / "training.json").write_text(
        (r / "training.json").read_text().replace('"ppo"', '"sac"')), "model.zip cannot be loaded as a SAC model"),
}


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_a_damaged_run_folder_gives_one_line_naming_the_file(trained, tmp_path, damage, capsys):
    import shutil

    from lylatherm_env.cli import main

    run = tmp_path / "run"
    shutil.copytree(trained, run, ignore=shutil.ignore_patterns("evaluation"))
    spoil, message = DAMAGE[damage]
    spoil(run)
    with pytest.raises(SystemExit) as exit_info:
        main(["evaluate", str(run), "--seeds", "2", "--no-progress"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err, err


def test_a_run_folder_with_the_legacy_pickled_statistics_still_loads(trained, tmp_path):
    import shutil

    from lylatherm_env.learning.training import load

    run = tmp_path / "run"
    shutil.copytree(trained, run)
    _, normalize, _ = load(run)
    normalize.save(str(run / "vecnormalize.pkl"))
    (run / "vecnormalize.npz").unlink()
    _, legacy, _ = load(run)
    assert np.array_equal(legacy.obs_rms.mean, normalize.obs_rms.mean)
    assert np.array_equal(legacy.obs_rms.var, normalize.obs_rms.var)


class Trap:
    """Unpickling this object writes a file: proof that a loader ran the pickle."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_loading_a_run_unpickles_nothing_in_model_zip(trained, tmp_path):
    """Every cloudpickled entry of model.zip's data is replaced by an object built from the run's
    training.json, so a booby-trapped model.zip loads without running its pickle, and the policy
    acts exactly as SB3's own (unpickling) loader makes it act."""
    import base64
    import shutil
    import zipfile

    import cloudpickle
    from stable_baselines3 import PPO

    from lylatherm_env.learning.training import load

    run = tmp_path / "run"
    shutil.copytree(trained, run)
    marker = tmp_path / "pickle-ran"
    with zipfile.ZipFile(trained / "model.zip") as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(members["data"])
    serialized = [k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v]
    assert {"observation_space", "action_space", "policy_class", "lr_schedule"} <= set(serialized)
    for key in serialized:
        data[key][":serialized:"] = base64.b64encode(cloudpickle.dumps(Trap(marker))).decode()
    members["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(run / "model.zip", "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)

    model, normalize, _ = load(run)
    assert not marker.exists()
    reference = PPO.load(trained / "model.zip", device="cpu")
    obs = normalize.normalize_obs(np.zeros((4, *model.observation_space.shape), np.float32) + 0.1)
    assert np.array_equal(model.predict(obs, deterministic=True)[0], reference.predict(obs, deterministic=True)[0])
    assert model.observation_space == reference.observation_space and model.action_space == reference.action_space
    # SB3's own loader does run it: the trap is real (what fails after that does not matter here).
    try:
        PPO.load(run / "model.zip", device="cpu")
    except Exception:
        pass
    assert marker.exists()


def test_help_text_has_no_rest_markup_and_every_option_has_help(capsys):
    from lylatherm_env.cli import main, parser

    for command in ("reproduce", "train", "evaluate", "tasks"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = capsys.readouterr().out
        assert "``" not in text and ":class:" not in text, command
    top = parser()
    sub = next(a for a in top._actions if a.dest == "command")
    for name, command in sub.choices.items():
        for action in command._actions:
            assert action.help, f"lylatherm {name} {action.option_strings or action.dest} has no help"


def test_reward_weights_on_the_command_line(tmp_path, capsys):
    from lylatherm_env.cli import main
    from lylatherm_env.learning.options import reward_weights_from

    assert reward_weights_from(["tracking_rms=1", "effort=1e-6"]) == {"tracking_rms": 1.0, "effort": 1e-6}
    with pytest.raises(SystemExit):
        main(["train", "--out", str(tmp_path / "a"), "--reward-weights", "effort=lots"])
    assert "expected TERM=WEIGHT" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["train", "--out", str(tmp_path / "b"), "--reward-weights", "comfort=1"])
    assert "unknown reward term 'comfort'" in capsys.readouterr().err


def test_the_stream_and_math_library_options_reach_the_environment(tmp_path, capsys):
    import argparse

    from lylatherm_env.cli import main
    from lylatherm_env.commands.train import add_env_options
    from lylatherm_env.learning.options import env_kwargs_from

    parser = argparse.ArgumentParser()
    add_env_options(parser)
    kwargs = env_kwargs_from(parser.parse_args(["--noise-stream", "lanes", "--math-library", "portable"]))
    assert kwargs["noise_stream"] == "lanes" and kwargs["math_library"] == "portable"
    assert "math_library" not in env_kwargs_from(parser.parse_args([]))
    assert L.MATH_LIBRARIES == ("system", "portable")
    with pytest.raises(SystemExit):
        main(["train", "--out", str(tmp_path / "a"), "--math-library", "musl"])
    assert "invalid choice: 'musl'" in capsys.readouterr().err


# -- several training seeds and the verdict across them ---------------------------------------

def _settings(words):
    """What ``lylatherm train`` WORDS would train, as ``training.json`` records it."""
    from lylatherm_env.cli import parser
    from lylatherm_env.learning.options import env_kwargs_from

    args = parser().parse_args(words)
    return json.loads(json.dumps({
        "algo": args.algo, "task": args.task, "num_envs": args.num_envs, "env_kwargs": env_kwargs_from(args),
        "hyperparameters": {"learning_rate": args.learning_rate, "n_steps": args.n_steps, "batch_size": args.batch_size,
                            "gamma": args.gamma, "net_arch": args.net_arch, "cost_limit": args.cost_limit,
                            "multiplier_lr": args.multiplier_lr}}))


@pytest.mark.parametrize("words", [
    ["--task", "LyLATherm-Changing-v0", "--learning-rate", "0.001", "--n-steps", "128", "--set", "weight_noise=false"],
    ["--task", "LyLATherm-Noisy-v0", "--algo", "sac", "--num-envs", "4", "--learning-rate", "0.000123", "--gamma",
     "0.95", "--net-arch", "32", "16", "--batch-size", "128", "--t-f", "0.7", "--control-interval", "0.05",
     "--k-t-max", "1.5", "--reward-weights", "tracking_rms=1", "effort=1e-6", "--set", "weight_noise=false",
     "u_max=300"],
    ["--algo", "ppo-lag", "--cost-limit", "2.5", "--multiplier-lr", "0.1", "--case", "S3", "--shield", "report",
     "--noise-stream", "lanes", "--math-library", "portable"],
    [],
])
def test_train_options_give_back_the_settings_they_are_read_from(words):
    from lylatherm_env.learning.options import train_options

    settings = _settings(["train", *words])
    options = train_options(settings)
    assert options[:2] == ["lylatherm", "train"] and _settings(options[1:]) == settings
    assert len(options) <= len(words) + 6  # only what differs from the defaults, with --task and --algo


# arch's warning about the seeded RandomState rliable hands it stays out of the user's output.
@pytest.mark.filterwarnings("error:random_state is deprecated:FutureWarning")
def test_train_seeds_then_verdict_aggregates_them_with_rliable(tmp_path, capsys):
    pytest.importorskip("rliable")
    from lylatherm_env.cli import main
    from lylatherm_env.learning.baselines import tuned_baselines
    from lylatherm_env.learning.episodes import run_episodes
    from lylatherm_env.learning.training import read_meta

    args = ["train", "--seeds", "3", "4", "--timesteps", "128", "--num-envs", "2", "--out", str(tmp_path / "runs"),
            "--checkpoint-every", "64", "--no-progress", *ENV]
    assert main(args) == 0
    runs = sorted((tmp_path / "runs").glob("seed-*"))
    assert [r.name for r in runs] == ["seed-3", "seed-4"]
    assert [read_meta(r)["seed"] for r in runs] == [3, 4] and all(read_meta(r)["status"] == "finished" for r in runs)
    capsys.readouterr()
    assert main(args) == 0  # the same command again: both finished, nothing trained
    assert capsys.readouterr().err.count("finished, skipped") == 2
    # A dry run says what each run would do and trains nothing.
    before = (runs[0] / "training.json").read_bytes()
    dry = ["train", "--seeds", "3", "4", "5", "--timesteps", "256", "--num-envs", "2", "--out", str(tmp_path / "runs"),
           "--dry-run", *ENV]
    assert main(dry) == 0
    said = capsys.readouterr().err
    assert f"seed-3: would resume at {read_meta(runs[0])['total_timesteps']:,} of 256 steps" in said
    assert "seed-5: would start: 256 steps" in said and "env steps left" in said
    # ... and how long that takes at the speed the finished runs of the folder measured.
    speed = float(np.median([read_meta(r)["env_steps_per_s"] for r in runs]))
    assert f"h at the {speed:,.0f} env steps/s its finished runs measured" in said
    # A dry run of a seed not yet started goes by the folder's finished runs too.
    assert main([*dry[:2], "5", *dry[5:]]) == 0
    said = capsys.readouterr().err
    assert "seed-5: would start: 256 steps" in said and f"h at the {speed:,.0f} env steps/s" in said
    assert not (tmp_path / "runs" / "seed-5").exists() and (runs[0] / "training.json").read_bytes() == before
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--out", str(tmp_path / "one"), "--dry-run"])
    assert exit_info.value.code == 2 and "--dry-run goes with --seeds" in capsys.readouterr().err
    # The same folders with other settings are refused, not resumed or skipped as if they were
    # these runs (a dry run says so per run); --force starts them over.
    other = [*args, "--learning-rate", "0.001"]
    with pytest.raises(SystemExit) as exit_info:
        main(other)
    said = capsys.readouterr().err
    assert exit_info.value.code == 2 and "seed-3 holds a run with other settings" in said
    assert "hyperparameters.learning_rate: 0.0003 in the folder, 0.001 here" in said
    assert (runs[0] / "training.json").read_bytes() == before
    assert main([*other, "--dry-run"]) == 0
    assert capsys.readouterr().err.count("would refuse: it holds a run with other settings") == 2
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--seeds", "1", "1", "--out", str(tmp_path / "again"), "--no-progress"])
    assert exit_info.value.code == 2 and "repeats a seed" in capsys.readouterr().err
    assert not (tmp_path / "again").exists()

    # Two runs trained on the gain alone (the weight noise off) join the same task's verdict.
    gain_args = ["train", "--seeds", "5", "6", "--timesteps", "128", "--num-envs", "2", "--out", str(tmp_path / "gain"),
                 "--checkpoint-every", "64", "--no-progress", "--set", "weight_noise=false", *ENV]
    assert main(gain_args) == 0
    gain_runs = sorted((tmp_path / "gain").glob("seed-*"))
    out = tmp_path / "verdict"
    assert main(["verdict", *map(str, runs + gain_runs), "--seeds", "3", "--tuning-seeds", "1", "--sweep-points", "3",
                 "--reps", "100", "--out", str(out), "--open-loop-cache", str(tmp_path / "open-loop"),
                 "--no-progress"]) == 0
    report = json.loads((out / "verdict.json").read_text())
    assert (out / "verdict.md").exists() and (out / "verdict.png").stat().st_size > 0
    assert (out / "learning_curves.png").stat().st_size > 10_000
    entry = report["tasks"]["LyLATherm-v0"]
    assert list(entry["algorithms"]) == ["ppo", "ppo-gain"] and "weight_noise" not in entry["env_kwargs"]
    ppo, gain = entry["algorithms"]["ppo"], entry["algorithms"]["ppo-gain"]
    # The gain's runs have no noise to turn off; the comparison of the two sets of runs is the
    # difference of their run means, inside its bootstrap interval, and rliable's P(T > G).
    assert gain["noise_minus_no_noise"] is None
    assert set(json.loads((gain_runs[0] / "verdict_episodes.json").read_text())) == {"key", "policy", "k_t"}
    against = entry["temperature_against_gain"]["ppo"]
    assert against["runs"] == [2, 2]
    difference = against["return_difference"]
    assert difference["mean"] == pytest.approx(np.mean(ppo["run_returns"]) - np.mean(gain["run_returns"]))
    assert difference["low"] <= difference["mean"] <= difference["high"]
    wins = np.mean([(t > g) + 0.5 * (t == g) for t in ppo["run_returns"] for g in gain["run_returns"]])
    assert against["probability_of_improvement"]["mean"] == pytest.approx(wins)
    # The schedules alone: the temperature's runs replayed without the noise against the gain's.
    assert gain["run_returns_noise_off"] is None
    off = [np.mean(json.loads((r / "verdict_episodes.json").read_text())["noise off"]["return"]) for r in runs]
    assert ppo["run_returns_noise_off"] == pytest.approx(off, rel=1e-15)
    schedules = against["schedule_difference"]
    assert schedules["mean"] == pytest.approx(np.mean(off) - np.mean(gain["run_returns"]))
    assert schedules["low"] <= schedules["mean"] <= schedules["high"]
    markdown_text = (out / "verdict.md").read_text()
    assert "| LyLATherm-v0 | PPO (gain) | 2 |" in markdown_text and "Temperature against gain, trained" in markdown_text
    cell = f"{schedules['mean']:.3g} [{schedules['low']:.3g}, {schedules['high']:.3g}]"
    assert f"| {against['says']} | {cell} | {against['schedule_says']} |" in markdown_text
    # Each row names the command that trained its runs, with their budget: given again (a dry
    # run), it skips both, which it does only for folders of the same settings and budget.
    capsys.readouterr()
    for row in (ppo, gain):
        [command] = row["commands"]
        assert f"`{command}`" in markdown_text and shlex.split(command)[:2] == ["lylatherm", "train"]
        assert main([*shlex.split(command)[1:], "--dry-run"]) == 0
        assert capsys.readouterr().err.count("would skip") == 2
    assert "--set weight_noise=false --seeds 5 6 --timesteps 128" in gain["commands"][0]
    # Learning curves: each run's training returns binned by env step, averaged per bin.
    from lylatherm_env.learning.curves import BINS, binned, read_monitor

    curve = ppo["learning_curve"]
    assert len(curve["steps"]) == BINS and curve["complete_runs"] <= 2
    steps, returns = read_monitor(runs[0])
    budget = read_meta(runs[0])["total_timesteps"]
    first_run = np.array(curve["runs"][0], dtype=float)  # JSON's null: a span without an episode
    assert steps.size > 0 and np.allclose(first_run, binned(steps, returns, budget), equal_nan=True, rtol=0, atol=0)
    span = (steps > budget * 4 / BINS) & (steps <= budget * 5 / BINS)
    assert first_run[4] == pytest.approx(returns[span].mean()) if span.any() else np.isnan(first_run[4])
    # Runs of one task with other environment arguments (but the weight noise) are refused.
    from lylatherm_env.learning.training import RunFolderError
    from lylatherm_env.learning.verdict import group_runs

    other = tmp_path / "other"
    assert main(["train", "--seeds", "0", "--timesteps", "64", "--num-envs", "2", "--out", str(other),
                 "--checkpoint-every", "64", "--no-progress", "--t-f", "0.4", "--control-interval", "0.05"]) == 0
    with pytest.raises(RunFolderError, match="different environment arguments"):
        group_runs([runs[0], other / "seed-0"])
    # ... and so is a run that has not finished (its checkpoint is not the budget's policy).
    meta = json.loads((other / "seed-0" / "training.json").read_text())
    (other / "seed-0" / "training.json").write_text(json.dumps({**meta, "status": "running"}))
    with pytest.raises(RunFolderError, match="has not finished .status 'running'"):
        group_runs([other / "seed-0"])
    assert ppo["training_seeds"] == [3, 4] and len(ppo["run_scores"]) == 2
    # The strongest baseline is the one of the highest tuning mean, the open-loop schedules among
    # the candidates, and the scale is its held-out gap over the best constant (or 1: raw).
    rows = entry["baselines"]["rows"]
    assert [r["key"] for r in rows if r["key"] in ("two_level", "cma", "decay")] == ["two_level", "cma", "decay"]
    assert entry["best_baseline"] == max(rows, key=lambda r: r["tuning_mean"])["name"]
    returns = entry["baseline_returns"]
    if entry["normalised"]:
        assert entry["scale"] == pytest.approx(returns[entry["best_baseline"]]["mean"]
                                               - returns[entry["best_constant"]]["mean"], rel=1e-12)
    else:
        assert entry["scale"] == 1.0
    assert "Does feedback matter?" in markdown_text and "policy - two-level step" in markdown_text
    # Does feedback matter, per row: each run's policy minus its own mean kT(t) replayed open-loop,
    # the replay against a single environment stepped here; the row's the per-seed mean over runs.
    from lylatherm_env.learning.feedback import mean_schedule

    feedback, differences = ppo["feedback"], []
    for run, test in zip(runs, feedback["per_run"]):
        cached = json.loads((run / "verdict_episodes.json").read_text())
        schedule = mean_schedule([np.nan if v is None else v for v in cached["k_t"]["mean"]])
        replay = [hand_replay(read_meta(run)["env_kwargs"], seed, schedule) for seed in [10_000, 10_001, 10_002]]
        assert test["open_loop_return"] == pytest.approx(np.mean(replay), rel=1e-12)
        differences.append(np.subtract(cached["policy"]["return"], replay))
    assert feedback["policy_minus_open_loop"]["mean"] == pytest.approx(np.mean(differences), rel=1e-9, abs=1e-12)
    assert feedback["runs_better"] + feedback["runs_worse"] + feedback["runs_tied"] == 2
    # Each run's score is its mean held-out return against the best constant's, on the scale.
    env_kwargs = read_meta(runs[0])["env_kwargs"]
    constant = tuned_baselines(env_kwargs, [20_000], 3).controllers[0]
    r_constant = float(np.mean(run_episodes(constant, env_kwargs, [10_000, 10_001, 10_002]).metrics["return"]))
    for run, score, mean in zip(runs, ppo["run_scores"], ppo["run_returns"]):
        cached = json.loads((run / "verdict_episodes.json").read_text())
        assert cached["key"]["seeds"] == [10_000, 10_001, 10_002]
        assert mean == pytest.approx(np.mean(cached["policy"]["return"]))
        assert score == pytest.approx((mean - r_constant) / entry["scale"], rel=1e-12, abs=1e-15)
    assert ppo["iqm"]["low"] <= ppo["iqm"]["mean"] <= ppo["iqm"]["high"]
    assert 0.0 <= ppo["probability_of_improvement"]["best constant"]["mean"] <= 1.0
    profile = ppo["profile"]
    assert profile["fraction"][0] >= profile["fraction"][-1]
    # The profile is the fraction of runs whose score exceeds tau, inside its bootstrap band.
    expected = [np.mean(np.asarray(ppo["run_scores"]) > tau) for tau in profile["tau"]]
    assert profile["fraction"] == pytest.approx(expected)
    assert all(lo - 1e-12 <= f <= hi + 1e-12 for lo, f, hi in zip(profile["low"], profile["fraction"], profile["high"]))
    # The replay with the weight noise off gives the same applied kT trajectory, without noise.
    from lylatherm_env.learning.controllers import Policy, Recorded, Replay
    from lylatherm_env.learning.training import load

    model, normalize, meta = load(runs[0])
    recorded = Recorded(Policy("p", model, normalize))
    # The verdict's seeds (a batch of the same size: torch's batched inference is exact per shape).
    held_out = [10_000, 10_001, 10_002]
    on = run_episodes(recorded, meta["env_kwargs"], held_out)
    off = run_episodes(Replay("off", recorded, {"weight_noise": False}), meta["env_kwargs"], held_out)
    assert np.array_equal(np.asarray(on.trace_k_t), np.asarray(off.trace_k_t))
    assert not np.array_equal(np.asarray(on.trace_e), np.asarray(off.trace_e))
    cached = json.loads((runs[0] / "verdict_episodes.json").read_text())
    assert cached["noise off"]["return"] == off.metrics["return"]
    # What the run applies: its kT per interval, the mean over the held-out seeds, in the cache
    # and the report, beside the baselines' on the same intervals; and the figure of them.
    k_t = np.asarray(on.trace_k_t)
    assert cached["k_t"]["mean"] == pytest.approx(k_t.mean(axis=0).tolist(), rel=1e-15, abs=0)
    assert cached["k_t"]["t"] == on.trace_t == entry["k_t_time"] and ppo["k_t"][0] == cached["k_t"]["mean"]
    assert ppo["run_mean_k_t"][0] == pytest.approx(k_t.mean()) and 0 <= k_t.min()
    from lylatherm_env.envs.vector import LyLAThermVectorEnv

    assert k_t.max() <= LyLAThermVectorEnv(1, **meta["env_kwargs"]).task.k_t_max
    assert list(entry["baseline_k_t"]) == [entry["best_constant"], entry["best_baseline"]]
    traces = [*entry["baseline_k_t"].values(), *ppo["k_t"], *gain["k_t"]]
    assert all(len(trace) == len(entry["k_t_time"]) for trace in traces)  # on the task's intervals
    assert "The kT each row applies" in markdown_text and (out / "k_t.png").stat().st_size > 10_000
    # A cache from before the kT trajectories is recomputed, to the same metrics.
    (runs[0] / "verdict_episodes.json").write_text(json.dumps({k: v for k, v in cached.items() if k != "k_t"}))
    from lylatherm_env.learning.verdict import policy_episodes

    again = policy_episodes(runs[0], held_out)
    written = (runs[0] / "verdict_episodes.json").stat().st_mtime_ns
    assert json.dumps(policy_episodes(runs[0], held_out)) == json.dumps(again)  # now read from the cache
    assert (runs[0] / "verdict_episodes.json").stat().st_mtime_ns == written
    assert again["k_t"] == cached["k_t"]
    for metric, values in again["policy"].items():  # JSON keeps NaN as null
        assert np.array_equal(values, np.array(cached["policy"][metric], float), equal_nan=True)
    noise = ppo["noise_minus_no_noise"]["return"]
    assert noise["n"] == 3 and np.isfinite(noise["mean"])


def test_verdict_intervals_come_from_its_own_seed_and_leave_the_global_stream_alone():
    pytest.importorskip("rliable")
    from lylatherm_env.learning.verdict import _interval_estimates, _rliable

    library, metrics = _rliable()
    scores = {"s": np.random.RandomState(5).rand(5, 1)}
    iqm = lambda s: np.array([metrics.aggregate_iqm(s)])  # noqa: E731
    intervals = []
    for global_seed in (1, 2):
        np.random.seed(global_seed)
        before = np.random.get_state()[1].copy()
        _, interval = _interval_estimates(library, scores, iqm, reps=200, random_state=np.random.RandomState(0))
        assert np.array_equal(np.random.get_state()[1], before)  # the caller's global stream as it was
        intervals.append(interval["s"])
    # rliable draws from the global generator: the same random_state gives the same interval
    # whatever the global seed, and another random_state another interval.
    assert np.array_equal(intervals[0], intervals[1])
    _, other = _interval_estimates(library, scores, iqm, reps=200, random_state=np.random.RandomState(1))
    assert not np.array_equal(other["s"], intervals[0])


def test_train_seeds_on_ray_gives_the_local_runs(tmp_path):
    pytest.importorskip("ray")
    import ray

    from lylatherm_env.learning.training import load, train_seeds

    settings = dict(algo="ppo", total_timesteps=64, num_envs=2, env_kwargs={"t_f": 0.2, "control_interval": 0.05},
                    hyperparameters={"n_steps": 16, "batch_size": 32}, checkpoint_every=32, progress=False, threads=1)
    with pytest.raises(L.OutOfRangeError, match="repeats a seed"):
        train_seeds(tmp_path / "bad", [1, 1], settings)
    local = train_seeds(tmp_path / "local", [0, 1], settings)
    try:
        remote = train_seeds(tmp_path / "ray", [0, 1], settings, backend="ray")
    finally:
        ray.shutdown()
    obs = np.linspace(-1, 1, 19, dtype=np.float32)[None]
    for a, b in zip(local, remote):
        (ma, na, meta_a), (mb, nb, meta_b) = load(a), load(b)
        assert meta_a["seed"] == meta_b["seed"] and meta_b["status"] == "finished"
        assert np.array_equal(ma.predict(na.normalize_obs(obs), deterministic=True)[0],
                              mb.predict(nb.normalize_obs(obs), deterministic=True)[0])


def test_train_seeds_extends_finished_runs_to_a_larger_budget(tmp_path):
    from lylatherm_env.learning.training import read_meta, train_seeds

    settings = dict(algo="ppo", total_timesteps=32, num_envs=2, env_kwargs={"t_f": 0.2, "control_interval": 0.05},
                    hyperparameters={"n_steps": 16, "batch_size": 32}, checkpoint_every=32, progress=False)
    (run,) = train_seeds(tmp_path, [2], settings)
    assert read_meta(run)["total_timesteps"] == 32
    train_seeds(tmp_path, [2], {**settings, "total_timesteps": 64})
    meta = read_meta(run)
    assert meta["status"] == "finished" and meta["total_timesteps"] == 64 and meta["resumed_from"] == 32


def _counts(statistics):
    with np.load(statistics) as data:
        return float(data["obs_count"]), float(data["ret_count"])


def test_a_finished_run_without_checkpoints_is_extended_from_its_final_model(tmp_path, capsys):
    # A committed run (runs/) keeps model.zip and vecnormalize.npz but not its checkpoints: a
    # larger budget continues the final model (88176ee-a85372d started the run over instead).
    import shutil

    from lylatherm_env.cli import main
    from lylatherm_env.learning.training import RunFolderError, read_meta, train, train_seeds

    settings = dict(algo="ppo", total_timesteps=64, num_envs=2, env_kwargs={"t_f": 0.2, "control_interval": 0.05},
                    hyperparameters={"n_steps": 16, "batch_size": 32}, checkpoint_every=32, progress=False)
    (run,) = train_seeds(tmp_path / "ppo", [0], settings)
    shutil.rmtree(run / "checkpoints")
    before, counts = (run / "monitor.csv").read_bytes(), _counts(run / "vecnormalize.npz")
    assert read_meta(run)["total_timesteps"] == 64 and counts[0] == pytest.approx(66, abs=1e-3)  # 2 resets + 64
    capsys.readouterr()
    train_seeds(tmp_path / "ppo", [0], {**settings, "total_timesteps": 128}, dry_run=True)
    assert "would resume at 64 of 128 steps" in capsys.readouterr().err
    train_seeds(tmp_path / "ppo", [0], {**settings, "total_timesteps": 128})
    meta = read_meta(run)
    assert meta["status"] == "finished" and meta["resumed_from"] == 64 and meta["total_timesteps"] == 128
    # The statistics continue the final ones (one reset of the 2 envs and 64 steps more; a run
    # started over would count 130), and the monitor keeps the first run's episodes byte for byte.
    assert _counts(run / "vecnormalize.npz") == pytest.approx((counts[0] + 66, counts[1] + 64), abs=1e-9)
    after = (run / "monitor.csv").read_bytes()
    assert after.startswith(before) and len(after) > len(before)
    # SAC continues too, without the replay buffer a finished run does not keep, and says so.
    sac = tmp_path / "sac"
    train(sac, algo="sac", total_timesteps=64, num_envs=2, checkpoint_every=1000, progress=False,
          env_kwargs={"t_f": 0.3, "control_interval": 0.05})
    assert not (sac / "checkpoints").exists()
    capsys.readouterr()
    assert main(["train", "--resume", str(sac), "--timesteps", "96", "--no-progress"]) == 0
    assert "final model.zip, which has no replay buffer beside it" in capsys.readouterr().err
    assert read_meta(sac)["resumed_from"] == 64 and read_meta(sac)["total_timesteps"] == 96
    # Without its statistics there is nothing correct to continue from: refused, naming the
    # folder and the file, and nothing is changed.
    (sac / "vecnormalize.npz").unlink()
    recorded, model = (sac / "training.json").read_bytes(), (sac / "model.zip").read_bytes()
    with pytest.raises(SystemExit) as exited:
        main(["train", "--resume", str(sac), "--timesteps", "128", "--no-progress"])
    assert exited.value.code == 2
    said = capsys.readouterr().err
    assert f"{sac} cannot be resumed: it has no checkpoint in {sac / 'checkpoints'} and no vecnormalize.npz" in said
    assert (sac / "training.json").read_bytes() == recorded and (sac / "model.zip").read_bytes() == model
    (sac / "model.zip").unlink()
    with pytest.raises(RunFolderError, match="no model.zip and vecnormalize.npz to continue from"):
        train(sac, total_timesteps=128, resume=True, progress=False)


def test_keep_checkpoints_keeps_the_newest_and_the_run_still_resumes(tmp_path, capsys):
    from lylatherm_env.cli import main
    from lylatherm_env.learning.training import checkpoints, read_meta

    run = tmp_path / "run"
    assert main(["train", "--timesteps", "160", "--num-envs", "2", "--out", str(run), "--no-progress",
                 "--n-steps", "16", "--batch-size", "32", "--checkpoint-every", "32", "--keep-checkpoints", "2",
                 *ENV]) == 0
    assert [steps for *_, steps in checkpoints(run)] == [160, 128]
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == [
        "ppo_128_steps.npz", "ppo_128_steps.zip", "ppo_160_steps.npz", "ppo_160_steps.zip"]
    assert main(["train", "--resume", str(run), "--timesteps", "224", "--no-progress"]) == 0
    assert read_meta(run)["keep_checkpoints"] == 2  # the run's own setting, kept on resume
    assert [steps for *_, steps in checkpoints(run)] == [224, 192]
    capsys.readouterr()
    with pytest.raises(SystemExit) as exited:
        main(["train", "--timesteps", "32", "--out", str(tmp_path / "bad"), "--keep-checkpoints", "0", *ENV])
    assert exited.value.code == 2
    assert "keep_checkpoints = 0 is out of range: allowed [1, inf)" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_configuration_fields_on_the_command_line(tmp_path, capsys):
    from lylatherm_env.cli import main
    from lylatherm_env.learning.training import read_meta

    assert main(["train", "--timesteps", "32", "--num-envs", "2", "--out", str(tmp_path / "run"), "--no-progress",
                 "--n-steps", "16", "--batch-size", "32", "--set", "weight_noise=false", "u_max=300", *ENV]) == 0
    kwargs = read_meta(tmp_path / "run")["env_kwargs"]
    assert kwargs["weight_noise"] is False and kwargs["u_max"] == 300
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--out", str(tmp_path / "bad"), "--set", "no_such_field=1"])
    assert exit_info.value.code == 2 and "unknown configuration field 'no_such_field'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["train", "--out", str(tmp_path / "bad"), "--set", "u_max=-1"])
    assert "u_max" in capsys.readouterr().err and not (tmp_path / "bad").exists()


def test_learning_curves_say_whether_the_runs_have_flattened(tmp_path):
    """The flatness check on monitors whose answer is known: returns still rising over the last
    two fifths of the budget, flat there, or falling."""
    from lylatherm_env.learning.curves import learning_curves

    def monitors(name: str, shape) -> list:  # 3 runs of 100 episodes of 10 steps (budget 1,000)
        runs = []
        for k in range(3):
            run = tmp_path / name / f"seed-{k}"
            run.mkdir(parents=True)
            rows = [f"{shape(i) + 0.001 * k:.6f},10,{i}.0" for i in range(100)]
            (run / "monitor.csv").write_text('#{"t_start": 0}\nr,l,t\n' + "\n".join(rows) + "\n")
            runs.append(run)
        return runs

    rising = learning_curves(monitors("rising", lambda i: -1.0 + 0.01 * i), 1000, scale=0.5)
    flat = learning_curves(monitors("flat", lambda i: -1.0 + 0.01 * min(i, 40) + 0.001 * (i % 2)), 1000)
    falling = learning_curves(monitors("falling", lambda i: -1.0 - 0.01 * i), 1000)
    assert (rising["says"], flat["says"], falling["says"]) == ("still improving", "flat", "falling")
    # Episodes 80-99 against 60-79: +0.2 in return, +0.4 in score units at a scale of 0.5.
    assert rising["last_fifth_minus_previous"]["mean"] == pytest.approx(0.2)
    assert rising["last_fifth_minus_previous_score"]["mean"] == pytest.approx(0.4)
    assert rising["complete_runs"] == 3 and len(rising["mean"]) == 20
    assert rising["mean"][0] == pytest.approx(np.mean([-1.0 + 0.01 * i for i in range(5)]) + 0.001)
