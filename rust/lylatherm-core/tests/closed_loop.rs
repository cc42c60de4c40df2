//! The closed loop against the paper's Table 1, its own refinement in dt, the projection's
//! promise, determinism, and divergence.

mod common;

use lylatherm_core::randomness::noise_stream;
use lylatherm_core::report::StepRecord;
use lylatherm_core::{run, run_batch, Case, Config, EngineError, RunSpec};
use lylatherm_core::{DivergenceReason, InitialWeights, Simulation};
use rand_distr::{Distribution, StandardNormal};
use std::sync::Arc;

fn spec(config: Config, case: Case, seed: u64, weights: Option<Vec<f64>>) -> RunSpec {
    let mut config = config;
    config.set_action(&case.action(0.03));
    let mut spec = RunSpec::new(config, seed);
    if let Some(w) = weights {
        spec.initial_weights = InitialWeights::Explicit(w);
    }
    spec
}

fn round4(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

/// Table 1 row S1 (0.0734, 7.2575, 5.7432) from the published-code preset and the shipped
/// initial weights, to the printed digits. S1 has no noise, so no increments are needed.
#[test]
fn published_code_reproduces_table_1_row_s1() {
    let result = run(&spec(Config::published_code(), Case::S1, 0, Some(common::published_weights()))).unwrap();
    let m = result.metrics;
    assert_eq!(m.steps, 5999);
    assert_eq!((round4(m.final_e), round4(m.final_f), round4(m.off_rms)), (0.0734, 7.2575, 5.7432), "{m:?}");
    assert!(m.divergence.is_none());
}

/// Halving dt from the default 1e-4 moves S1's metrics by less than 1% (fixed initial weights:
/// the published ones). The numbers at 5e-3, 1e-3, 1e-4 and 5e-5 are in README.md.
#[test]
fn paper_preset_s1_is_converged_in_dt() {
    let weights = common::published_weights();
    let at = |dt: f64| {
        run(&spec(
            {
                let mut changed = Config::paper();
                changed.numerics.dt = dt;
                changed
            },
            Case::S1,
            0,
            Some(weights.clone()),
        ))
        .unwrap()
        .metrics
    };
    let (coarse, fine) = (at(1e-4), at(5e-5));
    for (name, a, b) in [
        ("rms_e", coarse.rms_e, fine.rms_e),
        ("rms_f", coarse.rms_f, fine.rms_f),
        ("off_rms", coarse.off_rms, fine.off_rms),
    ] {
        let change = (a - b).abs() / b;
        assert!(change < 0.01, "{name}: {a} at dt = 1e-4, {b} at 5e-5 ({:.3}%)", 100.0 * change);
    }
    // The coarse step of 5e-3 is visibly off (so the comparison above can fail).
    let rough = at(5e-3);
    assert!((rough.rms_e - fine.rms_e).abs() / fine.rms_e > 0.02, "{rough:?}");
}

/// Over a long, very noisy run with a small ball, theta never leaves `sqrt(theta_bar^2 + eps)`,
/// and the projection and clamp are actually exercised.
#[test]
fn projection_keeps_theta_in_the_ball_under_heavy_noise() {
    let weights = common::published_weights(); // |theta| = 14.15
                                               // The Ito compensation off, so that the loop survives a kT far above the paper's.
    let config = {
        let mut changed = Config::paper();
        changed.law.theta_bar = 15.0;
        changed.numerics.t_f = 5.0;
        changed.law.ito_compensation = false;
        changed
    };
    let radius = config.weight_radius();
    let mut simulation = Simulation::new(config.clone(), 3, InitialWeights::Explicit(weights)).unwrap();
    let action = lylatherm_core::Action { k_t: 1.0, ..Case::S2.action(0.03) };
    let mut worst: f64 = 0.0;
    let interval = simulation
        .advance(config.steps(), &action, None, &mut |r: &StepRecord<'_>| worst = worst.max(r.theta_norm))
        .unwrap();
    worst = worst.max(simulation.weight_norm());
    assert!(interval.divergence.is_none(), "{interval:?}");
    assert!(worst <= radius * (1.0 + 1e-12), "max |theta| {worst} > {radius}");
    assert!(worst > config.law.theta_bar, "the noise never reached the boundary layer: {worst}");
    assert!(interval.totals.projected_steps > 0 && interval.totals.clamps > 0, "{:?}", interval.totals);
}

fn bits(m: &lylatherm_core::RunMetrics) -> [u64; 5] {
    [m.rms_e.to_bits(), m.rms_f.to_bits(), m.final_e.to_bits(), m.final_f.to_bits(), m.off_rms.to_bits()]
}

fn short(case: Case, seed: u64) -> RunSpec {
    spec(
        {
            let mut changed = Config::paper();
            changed.numerics.t_f = 0.2;
            changed
        },
        case,
        seed,
        None,
    )
}

#[test]
fn same_seed_same_bits_different_seeds_differ() {
    let a = run(&short(Case::S2, 11)).unwrap();
    let b = run(&short(Case::S2, 11)).unwrap();
    let c = run(&short(Case::S2, 12)).unwrap();
    assert_eq!(bits(&a.metrics), bits(&b.metrics));
    assert_eq!(a.final_weights, b.final_weights);
    assert_ne!(bits(&a.metrics), bits(&c.metrics));
    // S1 and S2 under one seed share their initial weights (paired comparisons).
    let s1 = run(&short(Case::S1, 11)).unwrap();
    assert_eq!(s1.initial_weights, a.initial_weights);
    assert_ne!(s1.final_weights, a.final_weights);
}

#[test]
fn batch_equals_sequential_on_one_and_two_threads() {
    let specs: Vec<RunSpec> = (0..6).flat_map(|seed| Case::ALL.map(|case| short(case, seed))).collect();
    let sequential: Vec<_> = specs.iter().map(|s| run(s).unwrap()).collect();
    for threads in [1, 2] {
        let batch = run_batch(&specs, threads);
        for (one, other) in sequential.iter().zip(batch) {
            let other = other.unwrap();
            assert_eq!(bits(&one.metrics), bits(&other.metrics), "threads = {threads}");
            assert_eq!(one.final_weights, other.final_weights);
        }
    }
}

/// Explicit increments equal to the generator's own draws give the same bits; the stepper in
/// chunks gives the same bits as one whole run.
#[test]
fn explicit_increments_and_chunked_stepping_reproduce_the_generator_run() {
    let base = short(Case::S4, 5);
    let reference = run(&base).unwrap();
    let (steps, p, dt) = (base.config.steps(), 995, base.config.numerics.dt);
    let mut rng = noise_stream(5);
    let increments: Vec<f64> = (0..steps * p)
        .map(|_| {
            let z: f64 = StandardNormal.sample(&mut rng);
            dt.sqrt() * z
        })
        .collect();
    let explicit = run(&RunSpec { increments: Some(Arc::from(increments)), ..base.clone() }).unwrap();
    assert_eq!(bits(&reference.metrics), bits(&explicit.metrics));
    assert_eq!(reference.final_weights, explicit.final_weights);

    let mut simulation = Simulation::new(base.config.clone(), 5, InitialWeights::Kaiming).unwrap();
    while !simulation.is_finished() {
        simulation.advance(333, &base.config.action(), None, &mut ()).unwrap();
    }
    assert_eq!(simulation.weights(), &reference.final_weights[..]);
}

#[test]
fn huge_gain_diverges_and_is_reported_with_its_step() {
    let mut config = {
        let mut changed = Config::paper();
        changed.numerics.t_f = 1.0;
        changed
    };
    config.set_action(&lylatherm_core::Action { k_t: 50.0, ..Case::S2.action(0.03) });
    let m = run(&RunSpec::new(config, 1)).unwrap().metrics;
    let d = m.divergence.expect("kT = 50 must diverge");
    assert!(d.step > 0, "{d:?}");
    assert_eq!(m.steps, d.step);
    assert!(d.step < 10_000);
    assert!(m.rms_e.is_finite() && m.rms_f.is_finite() && m.off_rms.is_finite(), "{m:?}");
}

#[test]
fn huge_initial_weights_diverge_without_nan() {
    let weights: Vec<f64> = common::published_weights().iter().map(|w| w * 1e4).collect();
    let config = {
        let mut changed = Config::paper();
        changed.law.theta_bar = 1e6;
        changed.numerics.t_f = 1.0;
        changed
    };
    let mut spec = spec(config, Case::S1, 0, Some(weights));
    spec.record_stride = Some(1);
    let result = run(&spec).unwrap();
    let d = result.metrics.divergence.expect("weights of norm 1.4e5 must diverge");
    assert!(matches!(
        d.reason,
        DivergenceReason::StateOutOfBound | DivergenceReason::StateNotFinite | DivergenceReason::OutputNotFinite
    ));
    let recording = result.recording.unwrap();
    assert_eq!(recording.len(), d.step);
    assert!(recording.x.iter().chain(&recording.e).chain(&recording.u).all(|v| v.is_finite()));
    assert!(result.final_weights.iter().all(|v| v.is_finite()));
}

#[test]
fn a_diverged_or_finished_run_refuses_to_advance_and_bad_input_changes_nothing() {
    let mut simulation = Simulation::new(
        {
            let mut changed = Config::paper();
            changed.numerics.t_f = 1e-3;
            changed
        },
        0,
        InitialWeights::Kaiming,
    )
    .unwrap();
    let action = Case::S2.action(0.03);
    let bad = lylatherm_core::Action { k_t: -1.0, ..action };
    let before = simulation.clone();
    let err = simulation.advance(5, &bad, None, &mut ()).unwrap_err();
    assert!(err.to_string().contains("k_t"), "{err}");
    let err = simulation.advance(5, &action, Some(&[0.0; 7]), &mut ()).unwrap_err();
    assert!(matches!(err, EngineError::WrongLength { field: "increments", .. }));
    assert_eq!(simulation.weights(), before.weights());
    assert_eq!(simulation.step_index(), 0);
    simulation.advance(100, &action, None, &mut ()).unwrap();
    assert!(simulation.is_finished());
    assert!(matches!(simulation.advance(1, &action, None, &mut ()), Err(EngineError::RunFinished { .. })));
}

#[test]
fn initial_weights_are_checked() {
    let config = Config::paper();
    let short = Simulation::new(config.clone(), 0, InitialWeights::Explicit(vec![0.0; 994])).unwrap_err();
    assert_eq!(short, EngineError::WrongLength { field: "initial_weights", expected: 995, got: 994 });
    let mut nan = vec![0.0; 995];
    nan[3] = f64::NAN;
    assert!(matches!(
        Simulation::new(config.clone(), 0, InitialWeights::Explicit(nan)),
        Err(EngineError::NotFinite { index: 3, .. })
    ));
    let outside = vec![10.0; 995]; // |theta| = 315 > 104.9
    assert!(matches!(
        Simulation::new(config, 0, InitialWeights::Explicit(outside)),
        Err(EngineError::WeightsOutsideBall { .. })
    ));
}

#[test]
fn an_interrupt_stops_a_run_within_a_few_thousand_steps() {
    use std::sync::atomic::AtomicBool;
    let interrupt = AtomicBool::new(true);
    let mut simulation = Simulation::new(
        {
            let mut changed = Config::paper();
            changed.numerics.t_f = 10.0;
            changed
        },
        0,
        InitialWeights::Kaiming,
    )
    .unwrap();
    let err = simulation.advance_interruptible(100_000, &Case::S2.action(0.03), None, &mut (), &interrupt).unwrap_err();
    assert_eq!(err, EngineError::Interrupted);
    assert!(simulation.step_index() < 5000 && simulation.totals().steps == simulation.step_index());
    let specs = vec![
        RunSpec::new(
            {
                let mut changed = Config::paper();
                changed.numerics.t_f = 1.0;
                changed
            },
            1
        );
        3
    ];
    for r in lylatherm_core::run::run_batch_interruptible(&specs, 2, &interrupt) {
        assert_eq!(r.unwrap_err(), EngineError::Interrupted);
    }
}

#[test]
fn an_empty_run_has_nan_metrics_and_its_divergence() {
    let mut config = {
        let mut changed = Config::paper();
        changed.numerics.t_f = 0.01;
        changed
    };
    config.set_action(&lylatherm_core::Action { k_t: 1e12, ..Case::S2.action(0.03) });
    let m = run(&RunSpec::new(config, 1)).unwrap().metrics;
    assert_eq!(m.steps, 0);
    assert!(m.divergence.is_some() && m.rms_e.is_nan() && m.rms_f.is_nan() && m.final_e.is_nan());
}

#[test]
fn huge_requests_are_refused_up_front() {
    let mut spec = RunSpec::new(
        {
            let mut changed = Config::paper();
            changed.numerics.t_f = 1e7;
            changed.numerics.dt = 1e-4;
            changed
        },
        0,
    );
    spec.record_stride = Some(1);
    let err = lylatherm_core::run::validate(&spec).unwrap_err().to_string();
    assert!(err.contains("needs") && err.contains("TiB") && err.contains("limit of 4.0 GiB"), "{err}");
    let mut points = RunSpec::new(
        {
            let mut changed = Config::paper();
            changed.numerics.t_f = 0.01;
            changed
        },
        0,
    );
    points.off_trajectory_points = Some(Arc::from(vec![1e155; 15]));
    let err = lylatherm_core::run::validate(&points).unwrap_err().to_string();
    assert!(err.starts_with("off_trajectory_points = 2.236") && err.contains("e155"), "{err}");
}
