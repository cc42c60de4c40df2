"""The admissible set (docs/model.md, section 3) in the environments: kT_max, and the three shields."""

import math

import numpy as np
import pytest

import lylatherm_env as L
from lylatherm_env.envs.vector import LyLAThermVectorEnv

FAST = dict(t_f=0.3, control_interval=0.05)
# A law whose admissible kT is far below the action range: S3's coefficients.
S3_ACTION = np.array([1.0, -0.1, -0.8, -1.0, -1.0], np.float32)  # kT max, c0 = 9, cx = 0.01


def test_k_t_max_defaults_to_the_largest_admissible_value():
    env = L.LyLAThermEnv(**FAST)
    assert env.k_t_max == L.admissible_k_t("paper", case="S2", t_f=0.3)
    assert env.k_t_max == L.certify("paper", case="S2")["k_t_max"]
    # The zero law bounds nothing: the range falls back to a finite cap.
    assert math.isinf(L.admissible_k_t("paper", case="S1"))
    assert L.LyLAThermEnv(case="S1", **FAST).k_t_max == 10.0
    # S4's gain condition bounds kT * ctheta.
    # (ke/2 - b2) / (1/2 gamma (2 ctheta r) (p+1) (theta_bar + r)), r = sqrt(11000): 2.336e-4; the
    # paper's 2 theta_bar in place of theta_bar + r gave 2.393e-4.
    r = math.sqrt(11000.0)
    k_t_max = L.LyLAThermEnv(case="S4", **FAST).k_t_max
    assert k_t_max == pytest.approx((50 - 2.5e-4) / (0.01 * r * 996 * (100 + r)), rel=1e-12)
    assert k_t_max == pytest.approx(2.336e-4, rel=1e-3)


def test_the_gain_condition_scales_with_the_mu_gradient_factor_above_one():
    """``mu_gradient_scale`` (c) scales the ``(dmu/dtheta)^T e`` term of the drift that ``LV`` only
    bounds: its coefficient in ``b0`` is ``c`` times the paper's. Above 1 the admissible ``kT`` shrinks
    by ``1/c``; at or below 1 (the published code's 1/2) the paper's bound is kept (conservative)."""
    paper = L.certify("paper", case="S4")["k_t_max_gain"]
    assert L.certify("paper", case="S4", mu_gradient_scale=0.5)["k_t_max_gain"] == paper
    assert L.certify("paper", case="S4", mu_gradient_scale=1.0)["k_t_max_gain"] == paper
    assert L.certify("paper", case="S4", mu_gradient_scale=2.0)["k_t_max_gain"] == pytest.approx(paper / 2, rel=1e-12)
    assert L.certify("paper", case="S4", mu_gradient_scale=4.0)["k_t_max_gain"] == pytest.approx(paper / 4, rel=1e-12)


def test_clip_maps_actions_into_the_admissible_set_and_says_so():
    env = L.LyLAThermEnv(action_mode="k_t+law", **FAST)
    env.reset(seed=0)
    _, _, _, _, info = env.step(S3_ACTION)
    law = info["law"]
    limit = L.admissible_k_t("paper", law=law)
    assert info["shielded"] and info["k_t_requested"] == env.k_t_max
    assert info["k_t"] <= limit and info["k_t"] == pytest.approx(limit, rel=1e-8)
    assert info["admissible"] and info["gain_margin"] > 0 and info["step_margin"] > 0
    cert = L.certify("paper", k_t=info["k_t"], law=law)
    assert cert["admissible"] and cert["step_margin"] == info["step_margin"]


def test_info_names_the_level_and_the_shield_promises_only_the_necessary_part():
    env = L.LyLAThermEnv(**FAST)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1.0], np.float32))
    assert info["admissible"] and L.certificate.LEVELS[int(info["certificate_level"])] == "necessary-only"
    env = L.LyLAThermEnv(case="S4", shield="report", k_t_max=0.03, **FAST)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1.0], np.float32))
    assert not info["admissible"] and info["certificate_level"] == 0


@pytest.mark.parametrize("shield", ["report", "off"])
def test_report_and_off_let_the_action_through(shield):
    env = L.LyLAThermEnv(action_mode="k_t+law", shield=shield, **FAST)
    env.reset(seed=0)
    _, _, _, _, info = env.step(S3_ACTION)
    assert not info["shielded"] and info["k_t"] == info["k_t_requested"] == env.k_t_max
    assert not info["admissible"] and info["step_margin"] < 0


def test_random_actions_under_clip_are_always_admissible():
    env = L.LyLAThermEnv(action_mode="k_t+law", **FAST)
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(12):
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, 5).astype(np.float32))
        assert info["admissible"], info
        if term or trunc:
            env.reset()


def test_vector_env_shields_like_the_single_env():
    actions = [np.tile(S3_ACTION, (2, 1)) * np.float32(s) for s in (1.0, 0.5, -0.2)]
    envs = LyLAThermVectorEnv(2, action_mode="k_t+law", **FAST)
    envs.reset(seed=4)
    single = L.LyLAThermEnv(action_mode="k_t+law", **FAST)
    single.reset(seed=5)
    for a in actions:
        obs, r, _, _, info = envs.step(a)
        o, r1, _, _, i1 = single.step(a[1])
        assert np.array_equal(obs[1], o) and r[1] == r1
        assert info["k_t"][1] == i1["k_t"] and info["shielded"][1] == i1["shielded"]


def test_bad_shield_settings_are_refused():
    with pytest.raises(L.UnknownNameError, match="shield"):
        L.LyLAThermEnv(shield="maybe")
    # dt * ke = 2: nothing is admissible, so clipping cannot work.
    with pytest.raises(L.OutOfRangeError, match="no kT is admissible"):
        L.LyLAThermEnv(dt=0.02, t_f=1.0)
    L.LyLAThermEnv(dt=0.02, t_f=1.0, shield="report", k_t_max=0.1)
