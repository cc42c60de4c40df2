"""The cost signal (``lylatherm_env.tasks.costs``) and Safety-Gymnasium's step signature
(``lylatherm_env.safety``): the terms' values, the same bits in single, batched and SB3 envs, and
the cost across every autoreset mode."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import lylatherm_env as L
from lylatherm_env.safety import SafetyGymnasiumWrapper, SafetyVectorWrapper
from lylatherm_env.sb3 import LyLAThermVecEnv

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
