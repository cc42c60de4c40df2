import numpy as np
import pytest

import lylatherm_env as L


def test_published_code_reproduces_table_1_row_s1():
    r = L.simulate("published-code", "S1", initial_weights=L.published_initial_weights())
    assert (round(r.final_e, 4), round(r.final_f, 4), round(r.off_rms, 4)) == (0.0734, 7.2575, 5.7432)
    assert r.steps == 5999 and not r.diverged


def test_weights_layouts_round_trip_and_off_points_match_numpy():
    torch_order = L.published_initial_weights("torch")
    canonical = L.published_initial_weights()
    # Column 0 of V1 is [W[0, :], b[0]]: torch order stores W (10 x 5) then b (10).
    np.testing.assert_array_equal(canonical[:5], torch_order[:5])
    assert canonical[5] == torch_order[50]
    np.testing.assert_array_equal(L._core.canonical_to_torch(canonical), torch_order)
    points = L._core.off_trajectory_points(L.resolve_config("published-code"))
    np.testing.assert_array_equal(points, (0.5 * np.random.RandomState(42).rand(5, 90)).T)
    np.testing.assert_array_equal(L._core.off_trajectory_points(L.resolve_config("paper")),
                                  np.random.RandomState(42).rand(5, 90).T - 0.5)


def test_trajectories_are_recorded_at_the_stride():
    r = L.simulate("paper", "S2", seed=3, t_f=0.05, record_stride=10)
    tr = r.trajectories
    assert tr.t.shape == (50,) and tr.x.shape == (50, 5) and tr.e.shape == (50, 5)
    np.testing.assert_allclose(tr.t, np.arange(50) * 10 * 1e-4)
    np.testing.assert_allclose(tr.e, tr.x - tr.x_d)
    assert np.sqrt(np.mean(tr.f_error**2)) > 0


def test_same_seed_same_bits_across_simulate_and_simulate_many():
    runs = [dict(case=c, seed=s, t_f=0.05) for s in (1, 2) for c in ("S1", "S2", "S4")]
    one_by_one = [L.simulate(**r) for r in runs]
    for threads in (1, 2):
        batch = L.simulate_many(runs, threads=threads)
        for a, b in zip(one_by_one, batch):
            assert (a.rms_e, a.rms_f, a.off_rms) == (b.rms_e, b.rms_f, b.off_rms)
            np.testing.assert_array_equal(a.final_weights, b.final_weights)
    assert one_by_one[1].rms_e != one_by_one[4].rms_e  # different seeds differ


def test_divergence_is_an_outcome():
    """Metrics cover the committed steps: finite after some, NaN after none (never a perfect 0)."""
    r = L.simulate("paper", "S2", k_t=10.0, seed=1, t_f=0.5)
    assert r.diverged and r.divergence["reason"] in {"state_out_of_bound", "state_not_finite",
                                                      "weights_not_finite", "output_not_finite"}
    assert r.steps == 3 and np.isfinite([r.rms_e, r.rms_f, r.off_rms]).all()
    r = L.simulate("paper", "S2", k_t=1e6, seed=1, t_f=0.5)
    assert r.diverged and r.steps == 0 and np.isnan([r.rms_e, r.rms_f]).all()


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(preset="nope"), "preset"),
        (dict(case="S9"), "case"),
        (dict(k_t=-1.0), "k_t"),
        (dict(k_t=float("nan")), "k_t"),
        (dict(dt=0.0), "dt"),
        (dict(k_e=-5.0), "k_e"),
        (dict(sigma=-1.0), "sigma"),
        (dict(width=0), "width"),
        (dict(bogus=1), "bogus"),
        (dict(initial_weights=np.zeros(994)), "initial_weights"),
        (dict(initial_weights=np.zeros((995, 1))), "initial_weights"),
        (dict(initial_weights=np.array(["a"] * 995)), "initial_weights"),
        (dict(initial_weights=np.full(995, np.nan)), "initial_weights"),
        (dict(increments=np.zeros((3, 995)), t_f=0.01), "increments"),
        (dict(law={"c9": 1.0}), "c9"),
        (dict(law={"cx": -1.0}), "law.cx"),
        (dict(seed=-1), "seed"),
        (dict(record_stride=0), "record_stride"),
        (dict(activation="relu"), "activation"),
    ],
)
def test_wrong_input_raises_a_value_error_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field) as info:
        L.simulate(**kwargs)
    assert isinstance(info.value, L.LyLAThermError)


def test_certificate_flags_paper_s4_outside_the_gain_condition():
    s4 = L.certify("paper", case="S4")
    s2 = L.certify("paper", case="S2")
    assert s4["gain_margin"] < 0 < s2["gain_margin"]
    assert s2["k_t_max_gain"] == float("inf")


@pytest.mark.skipif(not L.torch_available(), reason="torch is not importable")
def test_published_increments_are_the_torch_stream():
    import torch

    torch.manual_seed(0)
    first = (torch.randn(995) * np.sqrt(0.005)).numpy()
    dw = L.published_increments(steps=2, layout="torch")
    assert dw.shape == (2, 995) and dw.dtype == np.float64
    np.testing.assert_array_equal(dw[0], first.astype(np.float64))
    canonical = L.published_increments(steps=2)
    np.testing.assert_array_equal(canonical[1], L._core.torch_to_canonical(dw[1]))


TABLE_1 = {
    "S1": (0.0734, 7.2575, 5.7432),
    "S2": (0.0586, 5.7656, 5.0960),
    "S3": (0.0587, 5.7743, 5.0937),
    "S4": (0.0582, 5.7412, 5.3619),
}


@pytest.mark.skipif(not L.torch_available(), reason="torch is not importable")
def test_published_code_with_published_increments_reproduces_all_of_table_1():
    """All twelve values within one unit of the last printed digit (docs/model.md, section 2)."""
    weights = L.published_initial_weights()
    increments = L.published_increments()
    for case, printed in TABLE_1.items():
        r = L.simulate("published-code", case, initial_weights=weights, increments=increments)
        got = (r.final_e, r.final_f, r.off_rms)
        for value, want in zip(got, printed):
            assert abs(round(value, 4) - want) <= 1.0001e-4, (case, got, printed)


def test_simulate_many_with_a_progress_bar_gives_the_same_results(capsys):
    runs = [{"case": c, "seed": s, "t_f": 0.01} for s in range(3) for c in ("S1", "S4")]
    plain = L.simulate_many(runs)
    shown = L.simulate_many(runs, threads=2, progress="runs")
    assert [r.rms_e for r in plain] == [r.rms_e for r in shown]
    assert "runs" in capsys.readouterr().err


def test_the_published_code_preset_defaults_to_the_published_weights():
    """Table 1's S1 row with no further argument: 0.0734 / 7.2575 / 5.7432."""
    r = L.simulate("published-code", "S1")
    assert (round(r.final_e, 4), round(r.final_f, 4), round(r.off_rms, 4)) == (0.0734, 7.2575, 5.7432)
    explicit = L.simulate("published-code", "S1", initial_weights=L.published_initial_weights())
    assert (r.final_e, r.final_f, r.off_rms) == (explicit.final_e, explicit.final_f, explicit.off_rms)
    assert L.simulate("published-code", "S1", width=8).steps > 0  # another network: a Kaiming draw


def test_weight_noise_off_is_the_loop_with_the_equivalent_feedback_gain():
    """S2 without its weight noise keeps the Ito compensation -1/2 (p+1) gamma kT c0 e, an extra
    proportional gain: S1 with k_e + 1/2 (p+1) gamma kT c0 is the same loop (the same numbers up
    to rounding in u)."""
    config = L.resolve_config("paper")
    for k_t in (0.03, 1.0):
        quiet = L.simulate("paper", "S2", k_t=k_t, seed=3, t_f=2.0, weight_noise=False)
        gain = config.k_e + 0.5 * (config.parameter_count + 1) * config.gamma * k_t * 9.0
        matched = L.simulate("paper", "S1", seed=3, t_f=2.0, k_e=gain)
        for m in ("rms_e", "rms_f", "off_rms"):
            assert getattr(quiet, m) == pytest.approx(getattr(matched, m), rel=1e-9)
        noisy = L.simulate("paper", "S2", k_t=k_t, seed=3, t_f=2.0)
        assert noisy.rms_e != quiet.rms_e  # the noise is what the switch removes
