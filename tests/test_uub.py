"""``lylatherm uub`` (``docs/model.md``, section 8.5): UUB-p as the theorem states it.

The Clopper-Pearson intervals against the beta quantiles; the suprema against a run stepped one
inner step at a time (``|z|`` for concrete ``theta*`` in the ball lies inside the bracket);
diverged runs counted as violations; levels fixed before the runs; the lower bound with every
term against the paper's formula and the certificate's own probability; and, at the certified
configuration, no measured probability below its bound, with a check that can fail."""

import dataclasses
import json
import math

import numpy as np
import pytest
from scipy import stats

import lylatherm_env as L
from lylatherm_env import _core, uub
from lylatherm_env.cli import main
from lylatherm_env.uub import bound, measure
from lylatherm_env.uub.settings import CONFIGURATIONS, LAMBDA_FRACTIONS, LEVEL_GRID

TOY = dict(CONFIGURATIONS["certified-toy"]["overrides"])


@pytest.mark.parametrize("k, n", [(0, 8), (3, 8), (8, 8), (0, 200), (17, 200), (100, 200), (199, 200), (200, 200)])
def test_clopper_pearson_is_the_beta_quantiles(k, n):
    low, high = uub.clopper_pearson(k, n)
    expected_low = 0.0 if k == 0 else stats.beta.ppf(0.025, k, n - k + 1)
    expected_high = 1.0 if k == n else stats.beta.ppf(0.975, k + 1, n - k)
    assert low == pytest.approx(expected_low, abs=1e-10) and high == pytest.approx(expected_high, abs=1e-10)


@pytest.fixture(scope="module")
def toy():
    """The certified configuration: 40 runs at 3 kT, sup over [0.5, 1.5] s."""
    return uub.study(
        [], runs=40, points=3, t0=0.5, t_f=1.5, threads=2, progress=False, configurations=["certified-toy"]
    )


def step_by_step(config, k_t, law, seed, t0):
    """|e(t)| and theta_hat(t) at every inner step after t0, one advance per step."""
    run = _core.Simulation(config, seed)
    start = round(t0 / config.dt)
    run.advance(start, k_t, law, "clip")
    e, theta = [], []
    for _ in range(config.steps - start):
        run.advance(1, k_t, law, "clip")
        e.append(np.linalg.norm(np.asarray(run.state) - np.asarray(run.desired_state)))
        theta.append(np.asarray(run.weights).copy())
    return np.array(e), np.array(theta)


def test_the_suprema_bracket_abs_z_for_every_theta_star_in_the_ball():
    target = uub.resolve("certified-toy", 0.3)
    law, t0, k_t = target.law, 0.1, 0.5
    sup = uub.suprema(target, k_t, 3, t0, 1, 7)
    rng = np.random.default_rng(3)
    theta_bar = target.config.theta_bar
    for i in range(3):
        e, theta = step_by_step(target.config, k_t, law, 7 + i, t0)
        assert sup["e"][i] == pytest.approx(e.max(), rel=1e-12)
        assert sup["theta"][i] == pytest.approx(np.linalg.norm(theta, axis=1).max(), rel=1e-12)
        stars = [np.zeros(theta.shape[1])] + [
            v / np.linalg.norm(v) * theta_bar * rng.uniform() for v in rng.normal(size=(20, theta.shape[1]))
        ]
        stars.append(theta[-1] / np.linalg.norm(theta[-1]) * theta_bar)  # close to theta_hat: |z| small
        for star in stars:
            z = np.sqrt(e**2 + np.sum((star - theta) ** 2, axis=1)).max()
            assert sup["z_lower"][i] <= z * (1 + 1e-12) and z <= sup["z_upper"][i] * (1 + 1e-12)


def test_diverged_runs_are_violations_and_counted():
    """A law with ``ce`` at a kT where the step condition fails for the larger errors: some runs diverge."""
    config = _core.resolve_config("paper", {**TOY, "t_f": 0.2, "x0_spread": 0.5})
    target = dataclasses.replace(
        uub.resolve("certified-toy", 0.2), config=config, law=(9.0, 0.0, 0.0, 1.0), shield="off", k_t_max=50.0
    )
    task = uub.measure_target(target, 12, 2, 0.0, 2)
    row = task["rows"][1]
    diverged = [
        bool(
            _core.Simulation(config, uub.SEED_OFFSET + i)
            .advance(config.steps, 50.0, (9.0, 0.0, 0.0, 1.0), "off")
            .diverged
        )
        for i in range(12)
    ]
    assert 0 < sum(diverged) < 12 and row["diverged"] == sum(diverged)
    assert [math.isinf(v) for v in row["sup_e"]] == diverged
    assert [math.isinf(v) for v in row["sup_z_lower"]] == diverged
    for quantity in ("error", "z_upper", "z_lower"):
        for cell in row[quantity]:
            assert cell["inside"] <= 12 - sum(diverged)
    # The widest level holds every run that did not diverge, and none that did.
    assert row["z_upper"][-1]["inside"] == 12 - sum(diverged)
    assert task["rows"][0]["diverged"] == 0


def test_the_levels_are_fixed_before_the_runs(toy):
    """The same levels whatever the runs measure: from the certificate alone, equal across seeds."""
    config = uub.resolve("certified-toy", 1.5).config
    other = uub.study(
        [],
        runs=5,
        points=3,
        t0=0.5,
        t_f=1.5,
        threads=1,
        progress=False,
        configurations=["certified-toy"],
        seed_offset=123,
    )
    for row, again in zip(toy["tasks"][0]["rows"], other["tasks"][0]["rows"], strict=True):
        c = L.certify(
            "paper",
            k_t=min(row["k_t"], (1 - 1e-9) * toy["tasks"][0]["k_t_max"]),
            law={"c0": 9.0},
            **{**TOY, "eps_bar": config.eps_bar},
        )
        low, high = c.alpha2 * c.b1 / config.certificate_rate, c.lambda_max
        by_hand = [math.sqrt((low + f * (high - low)) / c.alpha1) for f in LAMBDA_FRACTIONS]
        assert row["levels"] == pytest.approx(by_hand, rel=1e-12) and row["levels_from"] == "certificate"
        assert again["levels"] == row["levels"]
        if row["k_t"] > 0:  # the runs differ (at kT = 0 the toy's runs are all alike: no noise, the weights decay)
            assert again["sup_theta"] != row["sup_theta"][:5]
    # Where nothing is certified: the grid, whatever the runs.
    assert measure.levels_for(L.certify("paper", case="S2"), L.resolve_config("paper")) == (list(LEVEL_GRID), "grid")


def test_the_lower_bound_has_every_term():
    config = L.resolve_config("paper", **TOY)
    c = L.certify("paper", case="S2", **TOY)
    assert c.level == "certified" and config.gamma == 1.0
    # V(0) is the certificate's a-priori |z(0)| (gamma = 1: V = |z|^2 / 2).
    assert bound.initial_energy(config, c) == pytest.approx(0.5 * c.initial_norm**2, rel=1e-12)
    # At lambda_max and t -> inf: the certificate's own probability (computed in Rust).
    top = bound.certified_lower_bound(c, config, math.sqrt(c.lambda_max / c.alpha1), math.inf)
    assert top["p_lower"] == pytest.approx(c.certified_probability, rel=1e-12)
    # The paper's formula by hand, at t0 = 0.01 s where the transient still counts.
    level, t0 = 9.0, 0.01
    lam, v0, b2 = c.alpha1 * level**2, 0.5 * c.initial_norm**2, config.certificate_rate
    theta = v0 / c.lambda_max + v0 * math.exp(-b2 * t0 / c.alpha2) / lam + c.alpha2 * c.b1 / (lam * b2)
    got = bound.certified_lower_bound(c, config, level, t0)
    assert got["p_lower"] == pytest.approx(1 - theta, rel=1e-12) and got["transient"] > 0.01
    # eps_bar enters b1: a larger eps_bar lowers the bound, by the computed amount.
    rough = L.resolve_config("paper", **TOY, eps_bar=1000.0)
    c_rough = L.certify("paper", case="S2", **TOY, eps_bar=1000.0)
    assert c_rough.b1 == pytest.approx(c.b1 + 1000.0**2 / (2 * config.k_e), rel=1e-12)
    assert bound.certified_lower_bound(c_rough, rough, level, t0)["p_lower"] < got["p_lower"]
    # Below the lambda range: none; above it: the bound at lambda_max.
    assert bound.certified_lower_bound(c, config, 0.1, t0)["p_lower"] is None
    assert bound.certified_lower_bound(c, config, 1e3, math.inf)["p_lower"] == top["p_lower"]
    # Not certified: none, never a number.
    paper = bound.certified_lower_bound(L.certify("paper", case="S2"), L.resolve_config("paper"), 1e4, 1.0)
    assert paper["p_lower"] is None and paper["reason"].startswith("not certified: necessary-only")
    disturbed = L.resolve_config("paper", u_max=100.0, anti_windup="augmented", certificate_scope="extended")
    c = L.certify("paper", case="S2", u_max=100.0, anti_windup="augmented", certificate_scope="extended")
    assert "not covered: saturation" in bound.certified_lower_bound(c, disturbed, 1e4, 1.0)["reason"]


def test_the_sound_eps_bar_bounds_f_and_the_network_on_omega():
    """``sup |f|`` (the paper's plant, written here) and ``sup |Phi|`` of a NumPy network on Omega."""
    config = L.resolve_config("paper", **TOY)
    c = L.certify("paper", case="S2", **TOY)
    radius = c.domain_radius + c.reference_bound
    eps_bar = bound.sound_eps_bar(config, 0.0, (9.0, 0.0, 0.0, 0.0))
    rng = np.random.default_rng(5)
    x = rng.normal(size=(20_000, 5))
    x *= (radius * rng.uniform(size=(20_000, 1)) ** 0.2) / np.linalg.norm(x, axis=1, keepdims=True)
    x1, x2, x3, x4, x5 = x.T
    f = np.stack(
        [
            5 * np.tanh(50 * x1) * x5**2 + np.cos(x4),
            np.cos(20 * x3) + 2 * np.sin(x1 * x2) * np.sin(x4 * x5),
            10 * np.exp(-25 * x4**2) * x3 - 0.1 * x3**3,
            2 * np.sin(15 * (x1 * x5 - x2 * x3)),
            -x1 * x5 + 5 * np.tanh(20 * (x2 - x4)),
        ],
        axis=1,
    )
    phi_bound = bound.network_bound(config, radius)
    worst_phi = 0.0
    for point in x[:2000]:
        v = rng.normal(size=(5 + 1) * 2 + (2 + 1) * 5)
        v *= config.theta_bar / np.linalg.norm(v)
        v1, v2 = v[:12].reshape(6, 2), v[12:].reshape(3, 5)
        hidden = v1.T @ np.append(point, 1.0)
        worst_phi = max(worst_phi, np.linalg.norm(v2.T @ np.append(hidden / (1 + np.exp(-hidden)), 1.0)))
    assert np.linalg.norm(f, axis=1).max() + worst_phi <= eps_bar
    assert worst_phi <= phi_bound and eps_bar > 0.5 * np.linalg.norm(f, axis=1).max()  # not vacuous
    # And the configuration stays certified under it.
    assert L.certify("paper", case="S2", **TOY, eps_bar=eps_bar).level == "certified"


def test_at_the_certified_configuration_no_measured_probability_lies_below_its_bound(toy):
    task = toy["tasks"][0]
    assert task["eps_bar"] > 1000  # the sound bound, not the default 0
    for row in task["rows"]:
        assert row["certificate_level"] == "certified" and row["engine_level"] == 2
        # The certificate is the acting action's: the shield's kT (the engine's SHIELD_INSIDE).
        acting = min(row["k_t"], measure.SHIELD_FACTOR * task["k_t_max"])
        assert row["k_t_acting"] == pytest.approx(acting, rel=1e-15)
        bounds = [c["p_lower"] for c in row["certified"]]
        assert all(b is not None for b in bounds) and max(bounds) > 0.3  # the bound says something
        assert bound.contradictions(row) == []
        assert row["horizon_time_constants"] == pytest.approx(1.0 / 0.005)


def test_the_same_check_fails_on_a_perturbed_measurement_or_a_wrong_bound(toy):
    row = toy["tasks"][0]["rows"][0]
    # Every run pushed outside: measured 0 of 40, upper end 0.088, below the bound (0.15 to 0.35).
    outside = np.full(len(row["sup_z_lower"]), 1e6)
    perturbed = {**row, "z_lower": measure.probabilities(outside, row["levels"])}
    found = bound.contradictions(perturbed)
    assert [f["quantity"] for f in found] == ["z_lower"] * 4
    # Half the runs outside: 20 of 40, upper end 0.66, below a (wrong) bound of 0.9 only.
    half = np.where(np.arange(40) % 2 == 0, 0.0, 1e6)
    cells = measure.probabilities(half, row["levels"])
    assert not bound.contradictions({**row, "z_lower": cells})
    wrong = [{**c, "p_lower": 0.9} for c in row["certified"]]
    assert len(bound.contradictions({**row, "z_lower": cells, "certified": wrong})) == 4
    assert not bound.contradicts(20, 40, None)  # no bound, no contradiction


def test_a_registered_task_has_no_lower_bound_and_the_grid_levels():
    report = uub.study(["LyLATherm-v0"], runs=3, points=2, t0=0.05, t_f=0.15, threads=2, progress=False)
    task = report["tasks"][0]
    for row in task["rows"]:
        assert row["levels"] == list(LEVEL_GRID) and row["certificate_level"] == "necessary-only"
        assert all(c["p_lower"] is None and c["reason"].startswith("not certified") for c in row["certified"])
        assert row["time_constant"] == pytest.approx(2000.0)
        for cell in row["error"]:
            assert cell["inside"] == int(np.sum(np.asarray(row["sup_e"]) <= cell["level"]))
    assert "not certified" in uub.markdown(report) and ">=" not in uub.markdown(report).split("every term")[1]


def test_the_command_writes_its_files_and_refuses_bad_input(tmp_path, capsys):
    out = tmp_path / "uub"
    assert (
        main(
            [
                "uub",
                "--task",
                "LyLATherm-v0",
                "--configuration",
                "certified-toy",
                "--runs",
                "3",
                "--points",
                "2",
                "--t0",
                "0.05",
                "--t-f",
                "0.1",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    report = json.loads((out / "uub.json").read_text())
    assert report["runs"] == 3 and [t["task"] for t in report["tasks"]] == ["LyLATherm-v0", "certified-toy"]
    assert (out / "uub.png").stat().st_size > 10_000
    text = (out / "uub.md").read_text()
    assert "Clopper-Pearson" in text and "not certified" in text and "time constant" in text.lower()
    with pytest.raises(SystemExit) as exit_info:
        main(["uub", "--runs", "1", "--out", str(tmp_path / "x")])
    assert exit_info.value.code == 2 and "runs" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["uub", "--t0", "5", "--t-f", "1", "--out", str(tmp_path / "y")])
    assert "t0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["uub", "--configuration", "nothing", "--out", str(tmp_path / "z")])


def test_the_default_study_is_the_four_tasks_and_the_certified_configuration(monkeypatch, tmp_path):
    from lylatherm_env.commands import uub as command

    calls = []
    monkeypatch.setattr(command, "study", lambda *a, **k: calls.append((a, k)) or {"tasks": []})
    monkeypatch.setattr(command, "write", lambda *a: None)
    monkeypatch.setattr(command, "markdown", lambda r: "")
    assert main(["uub", "--out", str(tmp_path)]) == 0
    assert main(["uub", "--task", "LyLATherm-v0", "--out", str(tmp_path)]) == 0
    (default, default_kw), (tasks_only, tasks_only_kw) = calls
    assert default[0] == list(uub.DEFAULT_TASKS) and default_kw["configurations"] == ["certified-toy"]
    assert default[4] is None  # no --t-f: each kind's horizon
    assert tasks_only[0] == ["LyLATherm-v0"] and tasks_only_kw["configurations"] == []
