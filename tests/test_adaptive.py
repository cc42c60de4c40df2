"""The adaptive step from Python: it works wherever a configuration field does (``simulate``,
the env, the vector env), it rescues the Kaiming draws the fixed step loses, it leaves runs that
never split bit-identical, and the batch still equals single envs with it on. (The Rust tests
check a split step against a fixed run at the fine step along the same Brownian bridge.)"""

import gymnasium as gym
import numpy as np
import pytest

import lylatherm_env as L

#: Seeds 0..199 of S1 over 10 ms at dt = 1e-4: these diverge with the fixed step.
LOST = [66, 114, 125, 140, 144, 151, 158, 195]


def test_the_draws_the_fixed_step_loses_survive_and_the_others_keep_their_bits():
    runs = [{"case": "S1", "seed": s, "t_f": 0.01} for s in range(200)]
    fixed = L.simulate_many(runs)
    adaptive = L.simulate_many([{**r, "adaptive_substeps": 12} for r in runs])
    assert [s for s, r in enumerate(fixed) if r.diverged] == LOST
    assert not any(r.diverged for r in adaptive)
    for f, a in zip(fixed, adaptive):
        assert f.split_steps == 0 and f.substeps == 0
        if a.split_steps == 0:
            assert np.array_equal(f.final_weights, a.final_weights) and f.rms_e == a.rms_e
        else:
            assert a.substeps >= 2 * a.split_steps
    assert all(adaptive[s].split_steps > 0 for s in LOST)


def test_a_rescued_draw_agrees_with_a_fine_fixed_step():
    fine = L.simulate("paper", "S1", seed=66, t_f=0.01, dt=1e-4 / 256)
    adaptive = L.simulate("paper", "S1", seed=66, t_f=0.01, adaptive_substeps=12)
    error = np.linalg.norm(adaptive.final_weights - fine.final_weights) / np.linalg.norm(fine.final_weights)
    assert error < 0.05
    assert abs(adaptive.final_e - fine.final_e) < 0.1 * fine.final_e


def first_lost_env_seed(kwargs):
    """The first env reset seed whose run the fixed step loses in its first interval."""
    env = gym.make("LyLATherm-v0", **{**kwargs, "adaptive_substeps": 0})
    for seed in range(400):
        env.reset(seed=seed)
        _, _, terminated, _, info = env.step(np.zeros(1, np.float32))
        if terminated:
            assert info["divergence"]["reason"] == "state_out_of_bound"
            return seed
    raise AssertionError("no lost draw among 400 seeds")


@pytest.mark.parametrize("threads", [1, 2])
def test_the_env_and_the_batch_step_with_it_and_agree(threads):
    kwargs = {"adaptive_substeps": 12, "t_f": 0.05, "control_interval": 0.01, "case": "S1"}
    lost = first_lost_env_seed(kwargs)
    seed = max(lost - 2, 0)  # the lost draw is one of the batch's three sub-envs
    single = [gym.make("LyLATherm-v0", **kwargs) for _ in range(3)]
    batch = gym.make_vec("LyLATherm-v0", num_envs=3, vectorization_mode="vector_entry_point",
                         threads=threads, **kwargs)
    obs, _ = batch.reset(seed=seed)
    singles = [env.reset(seed=seed + i)[0] for i, env in enumerate(single)]
    assert np.array_equal(obs, np.stack(singles))
    for _ in range(5):
        action = np.zeros((3, 1), np.float32)
        obs, reward, terminated, _, _ = batch.step(action)
        for i, env in enumerate(single):
            o, r, t, _, _ = env.step(action[i])
            assert np.array_equal(obs[i], o) and reward[i] == r and terminated[i] == t
        assert not terminated.any()


def test_bad_values_are_refused_naming_the_field():
    with pytest.raises(L.OutOfRangeError, match="adaptive_substeps"):
        L.simulate("paper", "S1", adaptive_substeps=21)
    with pytest.raises(L.OutOfRangeError, match="fixed step"):
        L.simulate("published-code", "S1", adaptive_substeps=4)
