"""The cost signal (``lylatherm_env.tasks.costs``) and Safety-Gymnasium's step signature
(``lylatherm_env.integrations.safety``): the terms' values, the same bits in single, batched and SB3 envs, and
the cost across every autoreset mode."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import lylatherm_env as L
from lylatherm_env.integrations.safety import SafetyGymnasiumWrapper, SafetyVectorWrapper
from lylatherm_env.integrations.sb3 import LyLAThermVecEnv

ADMISSIBLE_S2 = L.admissible_k_t("paper", case="S2")  # 2.2088
ACTIONS = (1.0, -0.2, 0.6, 1.0, -1.0)


def test_each_term_reads_what_it_says():
    # kT_max above the admissible set: the top action asks for 5 and the shield lowers it.
    env = L.LyLAThermEnv(t_f=0.5, k_t_max=5.0)
    env.reset(seed=0)
    *_, info = env.step(np.array([1.0], np.float32))
    assert info["shielded"] and info["cost_terms"]["inadmissible"] == 1.0
    assert info["cost_terms"]["margin_violation"] == pytest.approx(5.0 / ADMISSIBLE_S2 - 1.0, rel=1e-9)
    assert info["cost"] == 1.0  # default weights: inadmissible + approximation_blown_up
    *_, info = env.step(np.array([-0.5], np.float32))  # kT = 1.25: inside
    assert info["cost"] == 0.0 and info["cost_terms"]["margin_violation"] == 0.0
    # Unshielded, the same request acts and is just as costly.
    env = L.LyLAThermEnv(t_f=0.5, k_t_max=5.0, shield="report")
    env.reset(seed=0)
    *_, info = env.step(np.array([1.0], np.float32))
    assert not info["shielded"] and not info["admissible"] and info["cost_terms"]["inadmissible"] == 1.0
    assert info["k_t"] == 5.0
    # Saturation: the fraction of saturated steps; a blown-up approximation: 1.
    env = gym.make("LyLATherm-Disturbed-v0", t_f=1.0, cost_weights={"saturation": 1.0, "approximation_blown_up": 1.0})
    env.reset(seed=2)
    infos = [env.step(np.array([1.0], np.float32))[4] for _ in range(10)]
    assert any(i["saturated_fraction"] > 0 for i in infos)
    for i in infos:
        assert i["cost_terms"]["saturation"] == i["saturated_fraction"]
        assert i["cost_terms"]["approximation_blown_up"] == float(i["approximation_blown_up"])
        assert i["cost"] == pytest.approx(i["saturated_fraction"] + float(i["approximation_blown_up"]))
    assert any(i["approximation_blown_up"] for i in infos)


def test_cost_weights_are_checked_by_name_and_range():
    with pytest.raises(L.UnknownNameError, match="'danger'.*inadmissible"):
        L.LyLAThermEnv(cost_weights={"danger": 1.0})
    with pytest.raises(ValueError, match="cost_weights\\['saturation'\\]"):
        L.LyLAThermEnv(cost_weights={"saturation": -1.0})


def single_costs(seed, n_steps, **kwargs):
    env = SafetyGymnasiumWrapper(gym.make("LyLATherm-v0", **kwargs))
    env.reset(seed=seed)
    costs, terms = [], []
    for a in ACTIONS[:n_steps]:
        _, _, cost, terminated, truncated, info = env.step(np.array([a], np.float32))
        costs.append(cost)
        terms.append(info["cost_terms"]["margin_violation"])
        if terminated or truncated:
            break
    return costs, terms


def test_the_batch_and_the_sb3_adapter_give_the_single_envs_costs_bit_for_bit():
    kwargs = dict(t_f=0.5, k_t_max=2.5, shield="report")  # outside the admissible set, and stable
    envs = gym.make_vec("LyLATherm-v0", num_envs=2, **kwargs)
    envs.reset(seed=7)
    rows = [envs.step(np.full((2, 1), a, np.float32))[4] for a in ACTIONS]
    sb3 = LyLAThermVecEnv(2, **kwargs)
    sb3.seed(7)
    sb3.reset()
    sb3_rows = [sb3.step(np.full((2, 1), a, np.float32))[3] for a in ACTIONS]
    for i in range(2):
        costs, terms = single_costs(7 + i, len(ACTIONS), **kwargs)
        assert [row["cost"][i] for row in rows] == costs
        assert [row["cost_terms"]["margin_violation"][i] for row in rows] == terms
        assert [row[i]["cost"] for row in sb3_rows] == costs
    assert sum(costs) == 2.0  # the two top actions


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_the_cost_survives_autoreset(mode):
    """Three-step episodes whose every step asks for too much: every episode costs 3 in every
    autoreset mode (the last step's cost is not lost to the reset)."""
    envs = SafetyVectorWrapper(gym.make_vec("LyLATherm-v0", num_envs=2, t_f=0.3, k_t_max=5.0, autoreset_mode=mode))
    envs.reset(seed=1)
    episode_cost = np.zeros(2)
    finished: list[float] = []
    for _ in range(11):
        _, _, cost, terminated, truncated, info = envs.step(np.ones((2, 1), np.float32))
        episode_cost += cost
        for i in np.flatnonzero(terminated | truncated):
            finished.append(episode_cost[i])
            episode_cost[i] = 0.0
    assert len(finished) >= 4 and finished == [3.0] * len(finished)


def test_the_plain_five_tuple_stays_the_default():
    env = gym.make("LyLATherm-v0", t_f=0.5)
    env.reset(seed=0)
    assert len(env.step(np.array([0.0], np.float32))) == 5


# -- the constrained learner in lylatherm train -------------------------------------------------

def test_episode_cost_reaches_the_monitor_and_the_episode_metrics():
    from lylatherm_env.learning.controllers import ConstantKT
    from lylatherm_env.learning.episodes import run_episodes
    from lylatherm_env.learning.lagrangian import EpisodeCost

    # kT = 4 > the admissible 2.21, unshielded: every interval costs 1 and is a violation.
    kwargs = {"t_f": 0.3, "k_t_max": 5.0, "shield": "report"}
    episodes = run_episodes(ConstantKT("outside", k_t=4.0), kwargs, [0, 1])
    assert episodes.metrics["cost"] == [3.0, 3.0] and episodes.metrics["violations"] == [3.0, 3.0]
    # The shield keeps the applied action inside: the request still costs, nothing is violated.
    episodes = run_episodes(ConstantKT("shielded", k_t=4.0), {**kwargs, "shield": "clip"}, [0, 1])
    assert episodes.metrics["cost"] == [3.0, 3.0] and episodes.metrics["violations"] == [0.0, 0.0]
    venv = EpisodeCost(LyLAThermVecEnv(2, env_id="LyLATherm-v0", **kwargs))
    venv.reset()
    action = np.full((2, 1), (4.0 / 5.0) * 2 - 1, np.float32)  # kT = 4 on [0, 5]
    for step in range(3):
        _, _, dones, infos = venv.step(action)
        assert dones.all() == (step == 2)
        assert ("episode_cost" in infos[0]) == (step == 2)
    assert infos[0]["episode_cost"] == 3.0 and infos[1]["episode_cost"] == 3.0


def test_ppo_lagrangian_trains_resumes_with_its_multiplier_and_is_refused_bad_limits(tmp_path):
    import json

    from lylatherm_env.learning.training import load, train

    env_kwargs = {"t_f": 0.3, "control_interval": 0.1, "k_t_max": 5.0, "shield": "report"}
    with pytest.raises(L.OutOfRangeError, match="cost_limit"):
        train(tmp_path / "bad", algo="ppo-lag", total_timesteps=64, hyperparameters={"cost_limit": -1.0})
    assert not (tmp_path / "bad").exists()  # refused before anything was written
    run = tmp_path / "lag"
    train(run, algo="ppo-lag", total_timesteps=48, num_envs=2, progress=False, checkpoint_every=24,
          env_kwargs=env_kwargs, hyperparameters={"n_steps": 24, "batch_size": 24, "cost_limit": 0.5,
                                                  "multiplier_lr": 0.1})
    saved = json.loads((run / "lagrangian.json").read_text())
    # Two rollouts of 2 x 24 steps, episodes of 3 intervals: lambda follows the dual ascent exactly.
    multiplier = 0.0
    for entry in saved["history"]:
        multiplier = max(0.0, multiplier + 0.1 * (entry["mean_cost"] - 0.5))
        assert entry["multiplier"] == pytest.approx(multiplier, abs=1e-12)
    assert saved["multiplier"] == pytest.approx(multiplier, abs=1e-12) and saved["history"]
    assert (run / "checkpoints" / "ppo-lag_48_steps.json").exists()
    header = (run / "monitor.csv").read_text().splitlines()[1]
    assert header.endswith("episode_cost")
    # Resumed from its last checkpoint, the multiplier continues from the checkpoint's value.
    checkpoint = json.loads((run / "checkpoints" / "ppo-lag_48_steps.json").read_text())
    train(run, total_timesteps=96, resume=True, progress=False)
    resumed = json.loads((run / "lagrangian.json").read_text())
    assert resumed["history"][: len(checkpoint["history"])] == checkpoint["history"]
    assert len(resumed["history"]) > len(checkpoint["history"])
    model, normalize, meta = load(run)
    assert meta["algo"] == "ppo-lag" and meta["total_timesteps"] == 96
    action, _ = model.predict(normalize.normalize_obs(np.zeros((1, 19), np.float32)), deterministic=True)
    assert action.shape == (1, 1)
