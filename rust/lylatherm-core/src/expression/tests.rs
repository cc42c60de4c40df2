//! The expression language against independent oracles: the tape against the same formulas
//! written in Rust, the derivative against central differences, the interval bounds against
//! sampled values, and every bad input of issue 47 item 5.

use super::*;
use crate::error::EngineError;

fn parameter(name: &str, default: f64, low: f64, high: f64) -> Parameter {
    Parameter { name: name.into(), default, low, high }
}

fn strings(items: &[&str]) -> Vec<String> {
    items.iter().map(|s| s.to_string()).collect()
}

/// The paper's plant (`plant/paper.rs`) written as expressions, in the same order of
/// operations as the compiled one.
fn paper() -> Declaration {
    Declaration {
        states: strings(&["x1", "x2", "x3", "x4", "x5"]),
        parameters: vec![
            parameter("a1", 5.0, -1e6, 1e6),
            parameter("b1", 50.0, -1e6, 1e6),
            parameter("a2", 2.0, -1e6, 1e6),
            parameter("b2", 20.0, -1e6, 1e6),
            parameter("a3", 10.0, -1e6, 1e6),
            parameter("b3", 25.0, 0.0, 1e6),
            parameter("c3", 0.1, -1e6, 1e6),
        ],
        drift: strings(&[
            "a1 * tanh(b1 * x1) * x5 * x5 + cos(x4)",
            "cos(b2 * x3) + a2 * sin(x1 * x2) * sin(x4 * x5)",
            "a3 * exp(-b3 * x4 * x4) * x3 - c3 * x3 * x3 * x3",
            "2 * sin(15 * (x1 * x5 - x2 * x3))",
            "-x1 * x5 + 5 * tanh(20 * (x2 - x4))",
        ]),
        reference: strings(&["sin(2*t)", "-cos(t)", "sin(3*t) + cos(-2*t)", "sin(t) - cos(-0.5*t)", "sin(-t)"]),
        x0: vec![0.0, -1.0, 3.0, -3.0, 3.0],
    }
}

/// The same drift in Rust.
fn paper_in_rust(m: MathLibrary, x: &[f64]) -> [f64; 5] {
    let [x1, x2, x3, x4, x5] = [x[0], x[1], x[2], x[3], x[4]];
    [
        5.0 * m.tanh(50.0 * x1) * x5 * x5 + m.cos(x4),
        m.cos(20.0 * x3) + 2.0 * m.sin(x1 * x2) * m.sin(x4 * x5),
        10.0 * m.exp(-25.0 * x4 * x4) * x3 - 0.1 * x3 * x3 * x3,
        2.0 * m.sin(15.0 * (x1 * x5 - x2 * x3)),
        -x1 * x5 + 5.0 * m.tanh(20.0 * (x2 - x4)),
    ]
}

/// A plant using every function of the language (n = 3).
fn every_function() -> Declaration {
    Declaration {
        states: strings(&["p", "q", "r"]),
        parameters: vec![parameter("k", 0.7, 0.0, 10.0), parameter("w", 1.3, -5.0, 5.0)],
        drift: strings(&[
            "sqrt(p^2 + 1) - exp(-q*q) * log(1 + r^2) + tan(0.3 * tanh(p)) / (2 + cos(q))",
            "abs(p - q) * min(q, r) - max(p, k) + (1 + abs(r))^1.5 - 1/(2 + p^2) + q**3 / (1 + q^4)",
            "k * sin(w * p) * cos(q) - (r - 1)^2 + 3^(0.5 * tanh(r)) - (q/(1+q^2))^2",
        ]),
        reference: strings(&[
            "k * sin(w * t) + sqrt(t^2 + 1) + log(2 + cos(t))",
            "exp(-0.1*t) * tanh(t - 1) + tan(0.2 * sin(t)) + (1 + t^2)^-1 + abs(sin(t) + 3)",
            "min(cos(t), 2) + max(sin(t), -3) + (2 + sin(w*t))^1.5 + t^2 / (1 + t^2)",
        ]),
        x0: vec![0.5, -0.5, 1.0],
    }
}

fn every_function_in_rust(m: MathLibrary, x: &[f64]) -> [f64; 3] {
    let (p, q, r, k, w) = (x[0], x[1], x[2], 0.7, 1.3);
    [
        (p * p + 1.0).sqrt() - m.exp(-q * q) * m.ln(1.0 + r * r) + m.tan(0.3 * m.tanh(p)) / (2.0 + m.cos(q)),
        (p - q).abs() * q.min(r) - p.max(k) + m.pow(1.0 + r.abs(), 1.5) - 1.0 / (2.0 + p * p)
            + q * q * q / (1.0 + q * q * q * q),
        k * m.sin(w * p) * m.cos(q) - (r - 1.0) * (r - 1.0) + m.pow(3.0, 0.5 * m.tanh(r))
            - (q / (1.0 + q * q)) * (q / (1.0 + q * q)),
    ]
}

fn every_reference_in_rust(m: MathLibrary, t: f64) -> [f64; 3] {
    let (k, w) = (0.7, 1.3);
    [
        k * m.sin(w * t) + (t * t + 1.0).sqrt() + m.ln(2.0 + m.cos(t)),
        m.exp(-0.1 * t) * m.tanh(t - 1.0) + m.tan(0.2 * m.sin(t)) + 1.0 / (1.0 + t * t) + (m.sin(t) + 3.0).abs(),
        m.cos(t).min(2.0) + m.sin(t).max(-3.0) + m.pow(2.0 + m.sin(w * t), 1.5) + t * t / (1.0 + t * t),
    ]
}

/// A small generator for the tests (xorshift), uniform in `[0, 1)`.
struct Uniform(u64);

impl Uniform {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A point uniform in the ball `|x| <= radius` of dimension `n` (by rejection from the cube
    /// for small n, by scaling a direction otherwise).
    fn in_ball(&mut self, n: usize, radius: f64) -> Vec<f64> {
        loop {
            let x: Vec<f64> = (0..n).map(|_| radius * (2.0 * self.next() - 1.0)).collect();
            let norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm <= radius {
                return x;
            }
        }
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|a| a * a).sum::<f64>().sqrt()
}

#[test]
fn the_tape_gives_the_bits_of_the_same_formula_in_rust() {
    let paper = System::compile(paper()).unwrap();
    let every = System::compile(every_function()).unwrap();
    let mut rng = Uniform(0x1234_5678_9abc_def1);
    for math in [MathLibrary::System, MathLibrary::Portable] {
        let mut stack = vec![0.0; paper.stack_size().max(every.stack_size())];
        for _ in 0..20_000 {
            let x: Vec<f64> = (0..5).map(|_| 6.0 * (2.0 * rng.next() - 1.0)).collect();
            let mut out = [0.0; 5];
            paper.drift_into(math, &x, &paper.defaults(), &mut stack, &mut out);
            let rust = paper_in_rust(math, &x);
            for i in 0..5 {
                assert_eq!(out[i].to_bits(), rust[i].to_bits(), "{math:?} f{} at {x:?}", i + 1);
            }
            let y = &x[..3];
            let mut out = [0.0; 3];
            every.drift_into(math, y, &every.defaults(), &mut stack, &mut out);
            let rust = every_function_in_rust(math, y);
            for i in 0..3 {
                assert_eq!(out[i].to_bits(), rust[i].to_bits(), "{math:?} every-function drift {i} at {y:?}");
            }
            let t = 10.0 * rng.next();
            every.position_into(math, t, &every.defaults(), &mut stack, &mut out);
            let rust = every_reference_in_rust(math, t);
            for i in 0..3 {
                assert_eq!(out[i].to_bits(), rust[i].to_bits(), "{math:?} every-function reference {i} at t = {t}");
            }
        }
    }
}

#[test]
fn the_math_library_choice_reaches_the_transcendental_functions() {
    // Some argument where glibc and musl's libm differ in the last bit: the tape must follow.
    let system = System::compile(Declaration {
        states: strings(&["x"]),
        parameters: vec![],
        drift: strings(&["exp(x)"]),
        reference: strings(&["0"]),
        x0: vec![0.0],
    })
    .unwrap();
    let mut rng = Uniform(77);
    let mut differ = 0;
    let mut stack = vec![0.0; system.stack_size()];
    for _ in 0..20_000 {
        let x = 700.0 * (2.0 * rng.next() - 1.0);
        let (mut a, mut b) = ([0.0], [0.0]);
        system.drift_into(MathLibrary::System, &[x], &[], &mut stack, &mut a);
        system.drift_into(MathLibrary::Portable, &[x], &[], &mut stack, &mut b);
        assert_eq!(a[0].to_bits(), x.exp().to_bits());
        assert_eq!(b[0].to_bits(), libm::exp(x).to_bits());
        differ += (a[0] != b[0]) as usize;
    }
    assert!(differ > 0, "no argument told the two libraries apart: the test would not see a wrong one");
}

#[test]
fn the_derivative_of_the_reference_matches_central_differences() {
    for declaration in [paper(), every_function()] {
        let system = System::compile(declaration).unwrap();
        let n = system.dimension();
        let values = system.defaults();
        let mut stack = vec![0.0; system.stack_size()];
        let (mut up, mut down, mut rate) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for i in 0..4000 {
            let t = 0.013 + i as f64 * 0.00517;
            let h = 1e-5;
            system.position_into(MathLibrary::System, t + h, &values, &mut stack, &mut up);
            system.position_into(MathLibrary::System, t - h, &values, &mut stack, &mut down);
            system.velocity_into(MathLibrary::System, t, &values, &mut stack, &mut rate);
            for j in 0..n {
                let difference = (up[j] - down[j]) / (2.0 * h);
                assert!(
                    (difference - rate[j]).abs() < 1e-7 * (1.0 + rate[j].abs()),
                    "x_d{j}'({t}) = {} against {difference}",
                    rate[j]
                );
            }
        }
    }
}

#[test]
fn the_paper_references_derivative_is_the_hand_written_one() {
    let system = System::compile(paper()).unwrap();
    let mut stack = vec![0.0; system.stack_size()];
    let mut rate = [0.0; 5];
    for i in 0..1000 {
        let t = i as f64 * 0.0371;
        system.velocity_into(MathLibrary::System, t, &[], &mut stack, &mut rate);
        let hand = [
            2.0 * (2.0 * t).cos(),
            t.sin(),
            3.0 * (3.0 * t).cos() - 2.0 * (2.0 * t).sin(),
            t.cos() + 0.5 * (0.5 * t).sin(),
            -t.cos(),
        ];
        for j in 0..5 {
            assert!((rate[j] - hand[j]).abs() <= 4.0 * f64::EPSILON * (1.0 + hand[j].abs()), "x_d{j}'({t})");
        }
    }
}

#[test]
fn the_drift_bound_is_never_below_the_drift_on_100000_states_in_the_ball() {
    for (declaration, radius) in [(paper(), 4.0), (every_function(), 2.0)] {
        let system = System::compile(declaration).unwrap();
        let n = system.dimension();
        let values = system.defaults();
        let bound = system.drift_bound(&values, radius);
        assert!(bound.is_finite() && bound > 0.0);
        let mut rng = Uniform(0xdead_beef_cafe_f00d);
        let mut stack = vec![0.0; system.stack_size()];
        let mut out = vec![0.0; n];
        let mut largest: f64 = 0.0;
        for _ in 0..100_000 {
            let x = rng.in_ball(n, radius);
            for math in [MathLibrary::System, MathLibrary::Portable] {
                system.drift_into(math, &x, &values, &mut stack, &mut out);
                let size = norm(&out);
                assert!(size <= bound, "|f({x:?})| = {size} above the bound {bound}");
                largest = largest.max(size);
            }
        }
        // A bound that is sound and not absurd: within a factor of 10 of the largest sample.
        assert!(bound < 10.0 * largest, "bound {bound} against the largest sample {largest}");
    }
}

#[test]
fn the_reference_bounds_hold_on_sampled_times() {
    for declaration in [paper(), every_function()] {
        let system = System::compile(declaration).unwrap();
        let n = system.dimension();
        let values = system.defaults();
        let t_end = 12.0;
        let (position_bound, velocity_bound) = system.reference_bounds(&values, t_end).unwrap();
        let mut rng = Uniform(99);
        let mut stack = vec![0.0; system.stack_size()];
        let (mut x_d, mut rate) = (vec![0.0; n], vec![0.0; n]);
        let (mut largest, mut fastest): (f64, f64) = (0.0, 0.0);
        for k in 0..100_000 {
            let t = if k == 0 { t_end } else { t_end * rng.next() };
            for math in [MathLibrary::System, MathLibrary::Portable] {
                system.position_into(math, t, &values, &mut stack, &mut x_d);
                system.velocity_into(math, t, &values, &mut stack, &mut rate);
                assert!(norm(&x_d) <= position_bound, "|x_d({t})| = {} above {position_bound}", norm(&x_d));
                assert!(norm(&rate) <= velocity_bound, "|x_d'({t})| = {} above {velocity_bound}", norm(&rate));
                largest = largest.max(norm(&x_d));
                fastest = fastest.max(norm(&rate));
            }
        }
        assert!(position_bound < 1.5 * largest && velocity_bound < 1.5 * fastest, "loose bounds");
    }
    // The paper's reference: its hand-derived bounds (plant/paper.rs) are sqrt(11), sqrt(33.25).
    let (p, v) = System::compile(paper()).unwrap().reference_bounds(&[], 50.0).unwrap();
    assert!(p <= 11f64.sqrt() * 1.01, "{p}");
    assert!(v <= 33.25f64.sqrt() * 1.01, "{v}");
}

/// The error of compiling `declaration`, which must be a [`EngineError::BadExpression`] of
/// `expression` at `position` whose reason contains `reason`.
fn expect_bad(declaration: Declaration, expression: &str, position: Option<usize>, reason: &str) -> String {
    let error = System::compile(declaration).unwrap_err();
    let message = error.to_string();
    match &error {
        EngineError::BadExpression { expression: e, position: p, reason: r, .. } => {
            assert_eq!(e, expression, "{message}");
            assert_eq!(*p, position, "{message}");
            assert!(r.contains(reason), "{message}");
        }
        other => panic!("expected a bad expression, got {other:?}"),
    }
    message
}

fn with_drift(i: usize, text: &str) -> Declaration {
    let mut d = paper();
    d.drift[i] = text.into();
    d
}

fn with_reference(i: usize, text: &str) -> Declaration {
    let mut d = paper();
    d.reference[i] = text.into();
    d
}

#[test]
fn an_unknown_symbol_names_the_expression_and_the_character() {
    let message =
        expect_bad(with_drift(2, "a3 * exp(-b3 * x4^2) * x9"), "drift of x3", Some(23), "unknown symbol \"x9\"");
    assert!(message.contains("at character 24 (\"x9\")"), "{message}");
    assert!(message.contains("allowed x1, x2, x3, x4, x5, a1"), "{message}");
    expect_bad(with_drift(0, "sinh(x1)"), "drift of x1", Some(0), "unknown function \"sinh\"");
    expect_bad(with_drift(0, "t * x1"), "drift of x1", Some(0), "cannot depend on the time t");
    expect_bad(with_reference(1, "x1 + sin(t)"), "reference of x2", Some(0), "cannot depend on the state \"x1\"");
    expect_bad(with_drift(4, "x1 + * x2"), "drift of x5", Some(5), "expected a number");
    expect_bad(with_drift(4, "(x1 + x2"), "drift of x5", Some(8), "expected \")\"");
    expect_bad(with_drift(4, "min(x1)"), "drift of x5", Some(0), "min takes 2 arguments, given 1");
    expect_bad(with_drift(4, "x1 $ x2"), "drift of x5", Some(3), "unexpected character '$'");
    expect_bad(with_drift(4, "x1 x2"), "drift of x5", Some(3), "unexpected text");
    expect_bad(with_drift(4, ""), "drift of x5", Some(0), "ends where a value is expected");
}

#[test]
fn a_wrong_number_of_expressions_is_refused() {
    let mut d = paper();
    d.drift.pop();
    assert_eq!(System::compile(d).unwrap_err(), EngineError::WrongLength { field: "drift", expected: 5, got: 4 });
    let mut d = paper();
    d.reference.push("t".into());
    assert_eq!(System::compile(d).unwrap_err(), EngineError::WrongLength { field: "reference", expected: 5, got: 6 });
    let mut d = paper();
    d.x0.pop();
    assert_eq!(System::compile(d).unwrap_err(), EngineError::WrongLength { field: "x0", expected: 5, got: 4 });
    let mut d = paper();
    d.states.clear();
    assert!(matches!(System::compile(d).unwrap_err(), EngineError::CountOutOfRange { field: "states", .. }));
}

#[test]
fn bad_names_are_refused() {
    for (states, reason) in [(vec!["x1", "x1"], "already"), (vec!["t"], "any name but"), (vec!["2x"], "letters")] {
        let mut d = paper();
        d.states = strings(&states);
        d.drift.truncate(states.len());
        d.reference.truncate(states.len());
        d.x0.truncate(states.len());
        match System::compile(d).unwrap_err() {
            EngineError::UnknownName { field: "state name", allowed, .. } => {
                assert!(allowed.contains(reason), "{allowed}")
            }
            other => panic!("{other:?}"),
        }
    }
}

#[test]
fn non_finite_values_at_x0_or_t0_are_refused_where_they_arise() {
    // f3 at x0 = [0, -1, 3, -3, 3]: log(x1) = log(0) = -inf.
    let message = expect_bad(with_drift(2, "x3 + 2 * log(x1)"), "drift of x3", Some(9), "not finite at x0");
    assert!(message.contains("-inf"), "{message}");
    // A non-finite intermediate that becomes finite again is fine: exp(-1/0) = 0 ... but 1/x1 = inf
    // itself is refused where the output is infinite.
    System::compile(with_drift(0, "exp(-1/abs(x1))")).unwrap();
    expect_bad(with_drift(0, "x2 + 1/x1"), "drift of x1", Some(5), "not finite at x0");
    expect_bad(with_reference(3, "sin(t) + 1/t"), "reference of x4", Some(9), "not finite at t = 0");
    expect_bad(with_reference(3, "sqrt(-1 - t)"), "reference of x4", Some(0), "not finite at t = 0");
}

#[test]
fn a_reference_not_differentiable_where_evaluated_is_refused() {
    // sqrt(t) at t = 0: finite, but its slope 1 / (2 sqrt t) is infinite.
    expect_bad(with_reference(0, "sqrt(t)"), "derivative of the reference of x1", Some(0), "not differentiable");
    // abs and min/max at a kink (not at t = 0: the plant checks its whole run's times).
    let system = System::compile(with_reference(1, "1 + abs(t - 0.5)")).unwrap();
    system.check_reference_at(MathLibrary::System, &system.defaults(), 0.25).unwrap();
    match system.check_reference_at(MathLibrary::System, &system.defaults(), 0.5).unwrap_err() {
        EngineError::BadExpression { expression, position, reason, .. } => {
            assert_eq!(expression, "derivative of the reference of x2");
            assert_eq!(position, Some(4));
            assert!(reason.contains("at t = 0.5: x_d is not differentiable"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
    let system = System::compile(with_reference(1, "max(t, 1 - t)")).unwrap();
    assert!(system.check_reference_at(MathLibrary::System, &[], 0.5).is_err());
    assert!(system.check_reference_at(MathLibrary::System, &[], 0.6).is_ok());
    // A tie of equal slopes is differentiable: max(t, t) = t.
    let system = System::compile(with_reference(1, "max(t, t)")).unwrap();
    assert!(system.check_reference_at(MathLibrary::System, &[], 0.5).is_ok());
}

#[test]
fn a_parameter_outside_its_range_is_refused() {
    let mut d = paper();
    d.parameters[5].default = -1.0;
    let error = System::compile(d).unwrap_err();
    assert_eq!(error.to_string(), "parameter b3 = -1 is out of range: allowed [0, 1e6]");
    let system = System::compile(paper()).unwrap();
    let mut values = system.defaults();
    values[0] = f64::NAN;
    assert!(
        matches!(system.check_parameters(&values), Err(EngineError::ParameterOutOfRange { parameter, .. }) if parameter == "a1")
    );
    values[0] = 2e6;
    assert!(system.check_parameters(&values).is_err());
    values[0] = 1e6;
    system.check_parameters(&values).unwrap();
    assert!(matches!(system.check_parameters(&values[1..]), Err(EngineError::WrongLength { field: "parameters", .. })));
    let mut d = paper();
    d.parameters[0].low = 2.0;
    d.parameters[0].high = 1.0;
    assert!(matches!(System::compile(d), Err(EngineError::ParameterOutOfRange { .. })));
}

#[test]
fn an_expression_too_large_for_the_engine_is_refused_not_crashed_on() {
    // A tree too deep (a sum of more terms than the engine recurses through).
    let long = vec!["x1"; parse::MAX_DEPTH + 10].join("+");
    expect_bad(with_drift(0, &long), "drift of x1", Some(0), "deeper than the engine's limit of 1000");
    // Too deep a stack: x1 + (x1 + (x1 + ...)) 80 levels deep.
    let deep = format!("{}x1{}", "x1 + (".repeat(80), ")".repeat(80));
    expect_bad(with_drift(1, &deep), "drift of x2", Some(0), "stack 81 values deep");
    // Nested too deeply for the parser (which would otherwise overflow its own stack).
    let nested = format!("{}x1{}", "(".repeat(1000), ")".repeat(1000));
    expect_bad(with_drift(2, &nested), "drift of x3", Some(parse::MAX_NESTING), "nested more than");
    let minus = format!("{}x1", "-".repeat(5000));
    expect_bad(with_drift(2, &minus), "drift of x3", Some(parse::MAX_NESTING), "nested more than");
    let text = "x1".repeat(parse::MAX_TEXT);
    expect_bad(with_drift(3, &text), "drift of x4", None, "too large");
    // The reference's derivative grows (product rule: k factors, k^2 nodes) and is held to the
    // same limits: 40 factors compile, 400 give more instructions than a tape may hold.
    let product = vec!["sin(t)"; 40].join(" * ");
    System::compile(with_reference(0, &product)).unwrap();
    let product = vec!["sin(t)"; 400].join("*");
    let message = expect_bad(with_reference(0, &product), "derivative of the reference of x1", None, "instructions");
    assert!(message.contains("above the engine's limit of 65536"), "{message}");
}

#[test]
fn the_grammar_reads_as_documented() {
    let one = |text: &str| -> f64 {
        let system = System::compile(Declaration {
            states: strings(&["x"]),
            parameters: vec![parameter("a", 3.0, 0.0, 10.0)],
            drift: vec![text.into()],
            reference: strings(&["0"]),
            x0: vec![2.0],
        })
        .unwrap();
        let mut out = [0.0];
        system.drift_into(MathLibrary::System, &[2.0], &[3.0], &mut vec![0.0; system.stack_size()], &mut out);
        out[0]
    };
    assert_eq!(one("-x^2"), -4.0);
    assert_eq!(one("2^3^2"), 512.0);
    assert_eq!(one("x**3"), 8.0);
    assert_eq!(one("x^-1"), 0.5);
    assert_eq!(one("x^0.5"), 2f64.powf(0.5));
    assert_eq!(one("x^(1/2)"), 2f64.powf(0.5));
    assert_eq!(one("a - x - 1"), 0.0);
    assert_eq!(one("a / x / 3"), 0.5);
    assert_eq!(one("1.5e1 + .5 + 2E-1"), 15.0 + 0.5 + 0.2);
    assert_eq!(one("+x * -a"), -6.0);
    assert_eq!(one("Abs(-x) + Min(x, a) + Max(x, a) + ln(1)"), 7.0);
    assert_eq!(one("pi"), std::f64::consts::PI);
    assert_eq!(one("x^20"), 2f64.powi(20));
    // min and max carry a NaN through (f64::min would drop it, and hide a bad value).
    let nan = f64::NAN;
    assert!(Function::Min.apply(MathLibrary::System, &[2.0, nan]).is_nan());
    assert!(Function::Max.apply(MathLibrary::System, &[nan, 2.0]).is_nan());
    assert_eq!(Function::Min.apply(MathLibrary::System, &[2.0, 3.0]), 2.0);
}

/// The stepper's programs of `system` against its tapes, bit for bit, at `count` random
/// states (in `[-6, 6]^n`) and times (in `[0, 20]`), with both math libraries.
/// The stepper's programs against the tapes (the oracle), bit for bit, at `count` random points.
pub(crate) fn programs_match_tapes(system: &System, count: usize) {
    let n = system.dimension();
    let values = system.defaults();
    let mut rng = Uniform(0x0bad_cafe_f00d_1234);
    let mut stack = vec![0.0; system.stack_size()];
    let (mut a, mut b, mut c, mut d) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let same = |u: &[f64], v: &[f64]| u.iter().zip(v).all(|(p, q)| p.to_bits() == q.to_bits());
    for math in [MathLibrary::System, MathLibrary::Portable] {
        for _ in 0..count {
            let x: Vec<f64> = (0..n).map(|_| 6.0 * (2.0 * rng.next() - 1.0)).collect();
            system.drift(math, &x, &values, &mut a);
            system.drift_into(math, &x, &values, &mut stack, &mut b);
            assert!(same(&a, &b), "{math:?} drift at {x:?}: program {a:?}, tape {b:?}");
            let t = 20.0 * rng.next();
            system.reference(math, t, &values, &mut a, &mut c);
            system.position_into(math, t, &values, &mut stack, &mut b);
            system.velocity_into(math, t, &values, &mut stack, &mut d);
            assert!(same(&a, &b) && same(&c, &d), "{math:?} reference at t = {t}: {a:?} {c:?}, tapes {b:?} {d:?}");
            system.position(math, t, &values, &mut a);
            assert!(same(&a, &b), "{math:?} position at t = {t}");
        }
    }
}

#[test]
fn the_stepper_programs_give_the_tapes_bits() {
    // The example plants of `plant::expression` are checked the same way beside them (a layer up).
    for declaration in [paper(), every_function()] {
        let system = System::compile(declaration).unwrap();
        assert!(system.programs().iter().all(Option::is_some), "{:?}", system.declaration().drift);
        programs_match_tapes(&system, 3_000);
    }
    // Kinks of the reference (the slopes of abs, min and max) and literals the program folds.
    let kinks = Declaration {
        states: strings(&["x", "y"]),
        parameters: vec![parameter("k", 0.5, -1.0, 1.0)],
        drift: strings(&["2 * 3 * x + sqrt(4) * abs(-2) - min(1, 2) * max(-1, 3) + (2^3)^-1 * y", "-(-(x)) * x^0"]),
        reference: strings(&[
            "abs(sin(t) - 0.3) + min(t, 2 * k) * max(cos(t), t - 1)",
            "k^2 * t^3 - (1 + t)^-2 * 1e-3 + 1 / (3 + t)",
        ]),
        x0: vec![0.0, 1.0],
    };
    programs_match_tapes(&System::compile(kinks).unwrap(), 3_000);
}

#[test]
fn the_programs_share_subexpressions_and_fold_literals() {
    use program::Program;
    let compiled = |texts: &[&str]| {
        let names = Names { states: strings(&["x", "y"]), parameters: strings(&["k"]) };
        let nodes: Vec<parse::Node> =
            texts.iter().map(|text| parse::parse("e", text, &names, Role::Drift).unwrap()).collect();
        Program::compile(&nodes.iter().collect::<Vec<_>>(), 2).unwrap()
    };
    // sin(k * x) once for both outputs; (2 * 3 + 1), 2^3 and sqrt(16) folded into literals.
    assert_eq!(compiled(&["sin(k * x) + y", "sin(k * x) * y"]).len(), 4);
    // (7 x + 8) - 4: the product fused into the sum.
    assert_eq!(compiled(&["(2 * 3 + 1) * x + 2^3 - sqrt(16)"]).len(), 2);
    // A product read once is fused into its reader; one read twice is not.
    for text in ["x * y + k", "k + x * y", "x * y - k", "k - x * y", "x * y * k"] {
        assert_eq!(compiled(&[text]).len(), 1, "{text}");
    }
    assert_eq!(compiled(&["x * y + k", "x * y"]).len(), 2);
    assert!(compiled(&["x"]).is_empty());
    // The paper's reference and its derivative: 7 of the 14 transcendental calls shared or
    // written once (sin(t), cos(t), ...), fewer instructions than the two tapes' operations.
    let system = System::compile(paper()).unwrap();
    let both = system.programs()[2].unwrap();
    let [_, position, velocity] = system.tapes();
    assert!(both.len() < (position.len() + velocity.len()) / 2, "{} instructions", both.len());
}

#[test]
fn a_program_too_large_for_its_registers_leaves_the_tape_to_run() {
    // 300 different literals need more registers than a program has: the tape runs instead,
    // with the same values.
    let sum: Vec<String> = (1..=300).map(|i| format!("{}.5 * x", i)).collect();
    let system = System::compile(Declaration {
        states: strings(&["x"]),
        parameters: vec![],
        drift: vec![sum.join(" + ")],
        reference: strings(&["sin(t)"]),
        x0: vec![0.1],
    })
    .unwrap();
    assert!(system.programs()[0].is_none() && system.programs()[2].is_some());
    programs_match_tapes(&system, 100);
    let mut out = [0.0];
    system.drift(MathLibrary::System, &[2.0], &[], &mut out);
    let expected: f64 = (1..=300).map(|i| (i as f64 + 0.5) * 2.0).fold(0.0, |s, v| s + v);
    assert!((out[0] - expected).abs() <= 1e-12 * expected, "{} against {expected}", out[0]);
}
