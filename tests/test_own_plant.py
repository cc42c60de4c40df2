"""A plant of your own from Python (issue 47): ``lylatherm_env.Plant`` everywhere a compiled plant goes.

Oracles: the compiled paper plant (the declared one must match it within rtol 1e-12 over 2,000
inner steps, S1 and S2), ``simulate`` against ``simulate_many``, single envs against their
snapshots, and NumPy formulas of the drift for the certificate's interval bound.
"""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

import lylatherm_env as L
from lylatherm_env import Plant

WIDE = 1e6
PAPER = {
    "name": "paper, declared",
    "states": ["x1", "x2", "x3", "x4", "x5"],
    "drift": [
        "a1 * tanh(b1 * x1) * x5 * x5 + cos(x4)",
        "cos(b2 * x3) + a2 * sin(x1 * x2) * sin(x4 * x5)",
        "a3 * exp(-b3 * x4 * x4) * x3 - c3 * x3 * x3 * x3",
        "a4 * sin(b4 * (x1 * x5 - x2 * x3))",
        "-x1 * x5 + a5 * tanh(b5 * (x2 - x4))",
    ],
    "reference": ["sin(2*t)", "-cos(t)", "sin(3*t) + cos(-2*t)", "sin(t) - cos(-0.5*t)", "sin(-t)"],
    "x0": [0.0, -1.0, 3.0, -3.0, 3.0],
    "parameters": {"a1": (5.0, -WIDE, WIDE), "b1": (50.0, -WIDE, WIDE), "a2": (2.0, -WIDE, WIDE),
                   "b2": (20.0, -WIDE, WIDE), "a3": (10.0, -WIDE, WIDE), "b3": (25.0, 0.0, WIDE),
                   "c3": (0.1, -WIDE, WIDE), "a4": (2.0, -WIDE, WIDE), "b4": (15.0, -WIDE, WIDE),
                   "a5": (5.0, -WIDE, WIDE), "b5": (20.0, -WIDE, WIDE)},
}


def paper() -> Plant:
    return Plant(**PAPER)


def pendulum(**more: object) -> Plant:
    return Plant("pendulum", states=["theta", "omega"],
                 drift={"theta": "omega", "omega": "-(g / l) * sin(theta) - c * omega"},
                 reference=["A * sin(t)", "A * cos(t)"], x0=[0.2, 0.0],
                 parameters={"g": (9.81, 0, 100), "l": (1.0, 0.1, 10), "c": (0.5, 0, 5), "A": (1.0, 0, 3)},
                 **more)  # type: ignore[arg-type]


def pendulum_drift(x: np.ndarray, g: float = 9.81, length: float = 1.0, c: float = 0.5) -> np.ndarray:
    """The NumPy oracle of the pendulum's drift, rows of states."""
    return np.stack([x[:, 1], -(g / length) * np.sin(x[:, 0]) - c * x[:, 1]], axis=1)


def paper_drift(x: np.ndarray) -> np.ndarray:
    """The NumPy oracle of the paper plant's drift (docs/model.md section 1)."""
    x1, x2, x3, x4, x5 = x.T
    return np.stack([
        5 * np.tanh(50 * x1) * x5**2 + np.cos(x4),
        np.cos(20 * x3) + 2 * np.sin(x1 * x2) * np.sin(x4 * x5),
        10 * np.exp(-25 * x4**2) * x3 - 0.1 * x3**3,
        2 * np.sin(15 * (x1 * x5 - x2 * x3)),
        -x1 * x5 + 5 * np.tanh(20 * (x2 - x4)),
    ], axis=1)


# -- the declaration ---------------------------------------------------------------------


def test_a_plant_holds_its_declaration_and_compiles_at_a_registered_size() -> None:
    p = pendulum()
    assert (p.name, p.states, p.dimension, p.kind) == ("pendulum", ["theta", "omega"], 2, "declared-2")
    assert p.drift == ["omega", "-(g / l) * sin(theta) - c * omega"]
    assert p.fields == ["g", "l", "c", "A"]
    assert p.parameters["c"] == (0.5, 0.0, 5.0)
    x = np.array([[0.3, -1.2]])
    assert p.drift_at([0.3, -1.2]) == pytest.approx(pendulum_drift(x)[0], rel=1e-15)
    assert p.drift_at([0.3, -1.2], {"c": 2.0}) == pytest.approx(pendulum_drift(x, c=2.0)[0], rel=1e-15)
    position, velocity = p.reference_at(0.7)
    assert position == pytest.approx([np.sin(0.7), np.cos(0.7)], rel=1e-15)
    assert velocity == pytest.approx([np.cos(0.7), -np.sin(0.7)], rel=1e-15)  # derived by the engine


def test_sympy_expressions_compile_to_the_same_plant_as_their_text() -> None:
    sympy = pytest.importorskip("sympy")
    theta, omega, g, length, c, a, t = sympy.symbols("theta omega g l c A t")
    p = Plant("pendulum", states=[theta, omega], drift=[omega, -(g / length) * sympy.sin(theta) - c * omega],
              reference=[a * sympy.sin(t), a * sympy.cos(t)], x0=[0.2, 0.0],
              parameters={"g": (9.81, 0, 100), "l": (1.0, 0.1, 10), "c": (0.5, 0, 5), "A": (1.0, 0, 3)})
    text = pendulum()
    for x in ([0.3, -1.2], [2.0, 0.5], [-1.0, 4.0]):
        assert p.drift_at(x) == pytest.approx(text.drift_at(x), rel=1e-14)
    # E, rationals, Abs and a real power as SymPy prints them.
    x = sympy.Symbol("x")
    q = Plant("q", states=[x], drift=[sympy.E * sympy.Abs(x) + sympy.Rational(1, 3) * x**sympy.Rational(3, 2)],
              reference=[sympy.Float(0.25) + t / 7], x0=[1.0])
    assert q.drift_at([2.0])[0] == pytest.approx(np.e * 2 + 2**1.5 / 3, rel=1e-14)
    assert q.reference_at(1.0) == (pytest.approx([0.25 + 1 / 7]), pytest.approx([1 / 7]))


def test_a_plant_pickles_as_its_expressions_and_a_toml_file_declares_one(tmp_path) -> None:
    p = pendulum(drift_bound=40.0)
    again = pickle.loads(pickle.dumps(p))
    assert type(again) is Plant and again == p and again.drift_bound == 40.0
    path = tmp_path / "pendulum.toml"
    path.write_text(p.to_toml())
    assert Plant.from_toml(path) == p
    path.write_text('name = "p"\nstates = ["x"]\nx0 = [0.0]\ndrift = ["-x"]\nreference = ["sin(t)"]\n'
                    '[parameters]\nk = [1.0, "-inf", "inf"]\n')
    assert Plant.from_toml(path).parameters == {"k": (1.0, -np.inf, np.inf)}
    path.write_text('name = "p"\nstates = ["x"]\nx0 = [0.0]\ndrift = ["-x"]\nreferences = ["t"]\n')
    with pytest.raises(L.UnknownNameError, match="pendulum.toml.*unknown key 'references'"):
        Plant.from_toml(path)


# -- everywhere a compiled plant goes -------------------------------------------------------


@pytest.mark.parametrize("case", ["S1", "S2"])
def test_the_declared_paper_plant_is_the_compiled_one_over_2000_steps(case: str) -> None:
    kwargs = {"case": case, "seed": 3, "t_f": 0.2, "record_stride": 1}
    compiled = L.simulate(**kwargs)
    declared = L.simulate(plant=paper(), **kwargs)
    assert compiled.steps == declared.steps == 2000
    assert declared.config["plant"] == "declared-5"
    for a, b in [(compiled.trajectories.x, declared.trajectories.x),
                 (compiled.trajectories.u, declared.trajectories.u),
                 (compiled.final_weights, declared.final_weights)]:
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12 * np.abs(a).max())
    assert np.abs(compiled.final_weights - compiled.initial_weights).max() > 1e-6  # the weights moved


def test_a_scenario_changes_a_declared_parameter_as_it_changes_the_compiled_one() -> None:
    change = {"change_rate": 20.0, "change_range": (0.0, 10.0), "t_f": 0.2, "seed": 1, "record_stride": 10}
    compiled = L.simulate(change_field="paper_a1", **change)
    declared = L.simulate(plant=paper(), change_field="a1", **change)
    unchanged = L.simulate(plant=paper(), **{k: v for k, v in change.items() if not k.startswith("change")})
    np.testing.assert_allclose(declared.trajectories.x, compiled.trajectories.x, rtol=1e-12, atol=1e-12)
    assert np.abs(declared.trajectories.x - unchanged.trajectories.x).max() > 1e-9
    with pytest.raises(L.UnknownNameError, match=r"change_field.*a1, b1"):
        L.simulate(plant=paper(), change_field="paper_a1", change_rate=1.0, t_f=0.01)


def test_declared_parameters_are_configuration_fields() -> None:
    config = L.resolve_config(plant=pendulum(), c=0.8)
    assert config["c"] == 0.8 and "c" in config and "c" in config.keys()
    assert len(config) == len(list(config)) == len(L.resolve_config()) + 4
    assert config.declared_plant == pendulum() and L.resolve_config().declared_plant is None
    assert config.replace(**{k: config[k] for k in ("plant", "x0", "c")}) == config
    assert pickle.loads(pickle.dumps(config)) == config
    a = L.simulate(plant=pendulum(), c=0.8, t_f=0.05, seed=2)
    b = L.simulate(plant=pendulum(), t_f=0.05, seed=2)
    assert not np.array_equal(a.final_weights, b.final_weights)
    runs = [{"plant": pendulum(), "t_f": 0.05, "seed": s, "c": 0.8} for s in (2, 3)]
    many = L.simulate_many(runs, threads=2)
    np.testing.assert_array_equal(many[0].final_weights, a.final_weights)
    np.testing.assert_array_equal(many[1].final_weights, L.simulate(**runs[1]).final_weights)


def test_gym_make_make_vec_and_snapshots_run_a_declared_plant() -> None:
    env = gym.make("LyLATherm-v0", plant=pendulum(), c=0.8)
    obs, _ = env.reset(seed=4)
    assert env.unwrapped.task.config["c"] == 0.8 and env.unwrapped.task.config.dimension == 2
    state = env.unwrapped.get_state()
    action = env.action_space.sample()
    first = env.step(action)[0]
    env.unwrapped.set_state(pickle.loads(pickle.dumps(state)))
    np.testing.assert_array_equal(env.step(action)[0], first)
    obs, _ = env.reset(seed=4, options={"config": {"c": 1.5}})
    assert env.unwrapped.task.config["c"] == 1.5
    with pytest.raises(L.OutOfRangeError, match='paper_a1 applies to plant "paper".*plant is "declared"'):
        env.reset(options={"config": {"paper_a1": 1.0}})
    vec = gym.make_vec("LyLATherm-v0", num_envs=2, vectorization_mode="vector_entry_point", plant=pendulum(),
                       c=0.8)
    vobs, _ = vec.reset(seed=4)
    np.testing.assert_array_equal(vobs[0], env.reset(seed=4)[0])
    vec.step(np.stack([action, action]))
    vec.close()
    env.close()


def test_the_sb3_adapter_and_rllib_get_the_plant_through_pickle() -> None:
    pytest.importorskip("stable_baselines3")
    import cloudpickle

    from lylatherm_env.integrations.rllib import make_rllib_env
    from lylatherm_env.integrations.sb3 import LyLAThermVecEnv

    p = pendulum()
    factory = cloudpickle.loads(cloudpickle.dumps(lambda: LyLAThermVecEnv(num_envs=2, seed=0, plant=p)))
    vec = factory()
    obs = vec.reset()
    assert obs.shape[0] == 2 and vec.vector_env.task.config.declared_plant == p
    vec.step(np.stack([vec.action_space.sample()] * 2))
    vec.close()
    env = make_rllib_env("LyLATherm-v0", pickle.loads(pickle.dumps({"plant": p, "c": 0.7})))
    env.reset(seed=0)
    assert env.unwrapped.task.config["c"] == 0.7
    env.close()


# -- the certificate ------------------------------------------------------------------------


def _ball(rng: np.random.Generator, count: int, n: int, radius: float) -> np.ndarray:
    """``count`` states uniform in the ball ``|x| <= radius``, a tenth of them on its sphere."""
    directions = rng.normal(size=(count, n))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    radii = radius * rng.uniform(size=count) ** (1 / n)
    radii[: count // 10] = radius
    return directions * radii[:, None]


@pytest.mark.parametrize(("make", "oracle", "radius"), [
    (pendulum, pendulum_drift, 1.0), (pendulum, pendulum_drift, 30.0), (paper, paper_drift, 1.0),
    (paper, paper_drift, 4.0)])
def test_the_interval_bound_is_never_below_the_drift_on_100000_states(make, oracle, radius) -> None:
    plant = make()
    bound = plant.bounds(radius, 1.0)["drift"]
    states = _ball(np.random.default_rng(47), 100_000, plant.dimension, radius)
    worst = np.linalg.norm(oracle(states), axis=1).max()
    assert np.isfinite(bound) and worst <= bound
    certificate = L.certify(plant=plant, x_bound=radius)
    assert certificate.drift_bound == bound and certificate.assumptions == []


def test_the_reference_bounds_cover_the_reference_and_a_supplied_bound_is_an_assumption() -> None:
    bounds = pendulum().bounds(10.0, 30.0)
    t = np.linspace(0, 30, 30_001)
    assert bounds["reference"] >= 1.0 and bounds["reference_velocity"] >= 1.0  # |(sin t, cos t)| = 1
    assert bounds["reference"] < 1.05
    declared = L.certify(plant=paper())
    compiled = L.certify()
    assert declared.reference_bound >= np.linalg.norm(
        np.stack([np.sin(2 * t), -np.cos(t), np.sin(3 * t) + np.cos(2 * t), np.sin(t) - np.cos(0.5 * t),
                  -np.sin(t)]), axis=0).max()
    assert declared.reference_bound <= 1.1 * compiled.reference_bound
    assumed = L.certify(plant=pendulum(drift_bound=12.5, reference_velocity_bound=1.0))
    assert assumed.drift_bound == 12.5
    assert len(assumed.assumptions) == 2 and "drift_bound" in assumed.assumptions[0]
    assert "reference_velocity_bound" in assumed.assumptions[1]


# -- bad input ------------------------------------------------------------------------------


def _declare(**changes: object) -> Plant:
    arguments: dict[str, object] = {"name": "p", "states": ["theta", "omega"], "drift": ["omega", "-sin(theta)"],
                                    "reference": ["sin(t)", "cos(t)"], "x0": [0.2, 0.0],
                                    "parameters": {"c": (0.5, 0.0, 5.0)}, **changes}
    return Plant(**arguments)  # type: ignore[arg-type]


def test_an_unknown_symbol_is_named_with_its_expression_and_character() -> None:
    with pytest.raises(L.ExpressionError, match=r'drift of omega = "-sin\(theta\) \+ zeta".*unknown symbol "zeta"'
                                                r".*allowed theta, omega, c, pi.*character 15"):
        _declare(drift=["omega", "-sin(theta) + zeta"])
    with pytest.raises(L.ExpressionError, match=r"reference of theta.*cannot depend on the state \"theta\""):
        _declare(reference=["theta * t", "cos(t)"])


def test_a_wrong_number_of_expressions_is_refused() -> None:
    with pytest.raises(L.ShapeError, match="drift has length 1, expected 2"):
        _declare(drift=["omega"])
    with pytest.raises(L.ShapeError, match="reference has length 3, expected 2"):
        _declare(reference=["t", "t", "t"])
    with pytest.raises(L.ShapeError, match="drift must have one expression per state.*missing omega"):
        _declare(drift={"theta": "omega"})
    with pytest.raises(L.OutOfRangeError, match="states = 7 is out of range.*1, 2, 3, 4, 5, 6, 10"):
        Plant("seven", [f"x{i}" for i in range(7)], ["0"] * 7, ["0"] * 7, [0.0] * 7)


def test_a_reference_not_differentiable_where_evaluated_is_refused() -> None:
    with pytest.raises(L.ExpressionError, match=r'derivative of the reference of theta = "abs\(t\)".*t = 0.*'
                                                r"not differentiable.*character 1"):
        _declare(reference=["abs(t)", "cos(t)"])


def test_values_not_finite_at_x0_or_at_t_0_are_refused() -> None:
    with pytest.raises(L.ExpressionError, match=r'drift of omega = "log\(omega\)": not finite at x0 \(-inf\)'):
        _declare(drift=["omega", "log(omega)"])
    with pytest.raises(L.ExpressionError, match=r'reference of omega = "1 / t": not finite at t = 0'):
        _declare(reference=["sin(t)", "1 / t"])
    with pytest.raises(L.ExpressionError, match="not finite at x0"):
        L.simulate(plant=_declare(drift=["omega", "1 / (theta - 1)"]), x0=[1.0, 0.0], t_f=0.01)


def test_a_parameter_outside_its_range_is_refused() -> None:
    with pytest.raises(L.OutOfRangeError, match=r"parameter c = 9 is out of range: allowed \[0, 5\]"):
        _declare(parameters={"c": (9.0, 0.0, 5.0)})
    with pytest.raises(L.OutOfRangeError, match=r"parameter c = -1 is out of range: allowed \[0, 5\]"):
        L.simulate(plant=_declare(), c=-1.0, t_f=0.01)
    with pytest.raises(L.OutOfRangeError, match=r"parameter c = 7 is out of range"):
        gym.make("LyLATherm-v0", plant=_declare(), c=7.0)
    with pytest.raises(L.UnknownNameError, match="parameter name.*dt.*not a configuration field"):
        L.resolve_config(plant=_declare(parameters={"dt": 1.0}))


def test_an_expression_too_large_for_the_engine_is_refused() -> None:
    with pytest.raises(L.ExpressionError, match="drift of omega.*too large"):
        _declare(drift=["omega", " + ".join(["theta"] * 5000)])
    with pytest.raises(L.ExpressionError, match="drift of omega.*too large"):
        _declare(drift=["omega", "(" * 300 + "theta" + ")" * 300])


@pytest.fixture
def forget_pendulum_task():
    """Removes the task IDs this test registers, so later tests see only the package's tasks."""
    from lylatherm_env.tasks.registry import TASKS

    yield
    for task_id in ("Pendulum-Tracking-v0", "Pendulum-Bad-v0"):
        TASKS.pop(task_id, None)
        gym.registry.pop(task_id, None)


def test_register_task_gives_a_user_s_plant_its_own_id(forget_pendulum_task: None) -> None:
    from lylatherm_env.integrations.sb3 import LyLAThermVecEnv

    spec = L.register_task("Pendulum-Tracking-v0", plant=pendulum(), c=0.8, t_f=2.0)
    assert L.register_task("Pendulum-Tracking-v0", plant=pendulum(), c=0.8, t_f=2.0) == spec
    env = gym.make("Pendulum-Tracking-v0")
    direct = gym.make("LyLATherm-v0", plant=pendulum(), c=0.8, t_f=2.0)
    np.testing.assert_array_equal(env.reset(seed=5)[0], direct.reset(seed=5)[0])
    action = env.action_space.sample()
    np.testing.assert_array_equal(env.step(action)[0], direct.step(action)[0])
    vec = LyLAThermVecEnv(num_envs=2, seed=5, env_id="Pendulum-Tracking-v0")
    np.testing.assert_array_equal(vec.reset()[0], direct.reset(seed=5)[0])
    with pytest.raises(L.UnknownNameError, match="already registered with other arguments"):
        L.register_task("Pendulum-Tracking-v0", plant=pendulum(), c=0.9)
    with pytest.raises(L.UnknownNameError, match="not a task ID"):
        L.register_task("pendulum", plant=pendulum())
    with pytest.raises(L.OutOfRangeError, match="parameter c = 9"):
        L.register_task("Pendulum-Bad-v0", plant=pendulum(), c=9.0)
    assert "Pendulum-Bad-v0" not in gym.registry


def test_lylatherm_train_takes_a_plant_file_and_its_run_folder_holds_the_plant_as_data(tmp_path) -> None:
    import json

    from lylatherm_env.cli import parser
    from lylatherm_env.commands.train import settings_from
    from lylatherm_env.learning.options import overrides_from, train_options
    from lylatherm_env.tasks import Task

    path = tmp_path / "pendulum.toml"
    path.write_text(pendulum().to_toml())
    args = parser().parse_args(["train", "--plant", str(path), "--set", "c=0.8", "--t-f", "2"])
    settings = settings_from(args)
    recorded = json.loads(json.dumps(settings.env_kwargs, allow_nan=False))  # as training.json holds it
    task = Task(**recorded)
    assert task.config.declared_plant == pendulum() and task.config["c"] == 0.8
    meta = {"algo": "ppo", "num_envs": 8, "env_kwargs": recorded, "task": "LyLATherm-v0"}
    words = train_options(meta)  # the command that trains the run again: the plant through --set
    pairs = words[words.index("--set") + 1:]
    again = overrides_from([w for w in pairs if "=" in w])  # the plant as data declares c
    assert Plant.from_dict(again["plant"]) == pendulum() and again["c"] == 0.8
    retrained = settings_from(parser().parse_args(words[1:]))  # the printed command parses and runs the plant
    assert Task(**retrained.env_kwargs).config.declared_plant == pendulum()
    assert Task(**retrained.env_kwargs).config["c"] == 0.8
    with pytest.raises(L.UnknownNameError, match="unknown configuration field 'c'"):
        overrides_from(["c=0.8"])  # without a plant, c is no field
