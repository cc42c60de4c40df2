//! The second plant and the interval report: the Lorenz system through runs, batches and
//! snapshots; the effort and chatter sums against a recording; the shield decided in the core.

use lylatherm_core::fields::Value;
use lylatherm_core::run::Recording;
use std::sync::atomic::AtomicBool;

use lylatherm_core::certificate::Certifier;
use lylatherm_core::{run, run_batch, Case, Config, InitialWeights, RunSpec, Shield, Simulation, SimulationBatch};

fn lorenz(t_f: f64) -> Config {
    let mut config = {
        let mut changed = Config::paper();
        changed.numerics.t_f = t_f;
        changed
    };
    config.set("plant", Value::Name("lorenz".into())).unwrap();
    config.validate().unwrap();
    config
}

#[test]
fn lorenz_runs_are_deterministic_and_batches_equal_sequential_runs() {
    let specs: Vec<RunSpec> = (0..4)
        .map(|seed| {
            let mut config = lorenz(0.2);
            config.set_action(&Case::S2.action(0.03));
            RunSpec::new(config, seed)
        })
        .collect();
    let sequential: Vec<_> = specs.iter().map(|s| run(s).unwrap()).collect();
    for result in &sequential {
        assert!(result.metrics.divergence.is_none(), "{:?}", result.metrics);
        assert_eq!(result.final_weights.len(), 953);
    }
    assert_ne!(sequential[0].metrics.rms_e, sequential[1].metrics.rms_e);
    for threads in [1, 2] {
        for (one, other) in sequential.iter().zip(run_batch(&specs, threads)) {
            assert_eq!(one, &other.unwrap());
        }
    }
}

#[test]
fn a_lorenz_snapshot_continues_bit_identically_and_carries_the_plant() {
    let mut config = lorenz(0.1);
    config.set("lorenz_rho", Value::Real(30.0)).unwrap();
    let mut original = Simulation::new(config, 3, InitialWeights::Kaiming).unwrap();
    original.advance(200, &Case::S4.action(0.02), None, &mut ()).unwrap();
    let mut restored = Simulation::from_snapshot(&original.to_snapshot()).unwrap();
    assert_eq!(restored.config().get("lorenz_rho"), Some(Value::Real(30.0)));
    for s in [&mut original, &mut restored] {
        s.advance(300, &Case::S2.action(0.05), None, &mut ()).unwrap();
    }
    assert_eq!(original.weights(), restored.weights());
    assert_eq!(original.state(), restored.state());
    assert_eq!(original.totals(), restored.totals());
}

/// `sum |u|^2` and `sum |u_k - u_(k-1)|^2` over intervals, against the recorded `u` of the same
/// run: the chatter of an interval includes the step across its start.
#[test]
fn effort_and_chatter_sums_equal_the_recorded_control_input() {
    for config in [
        {
            let mut changed = Config::paper();
            changed.numerics.t_f = 0.05;
            changed
        },
        lorenz(0.05),
    ] {
        let action = Case::S2.action(0.1);
        let n = config.dimension();
        let mut recording = Recording::with_capacity(1, n, config.steps());
        let mut recorded = Simulation::new(config.clone(), 9, InitialWeights::Kaiming).unwrap();
        recorded.advance(config.steps(), &action, None, &mut recording).unwrap();
        let mut stepped = Simulation::new(config.clone(), 9, InitialWeights::Kaiming).unwrap();
        let u: Vec<&[f64]> = recording.u.chunks_exact(n).collect();
        let squared = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>();
        let mut start = 0;
        while !stepped.is_finished() {
            let interval = stepped.advance(120, &action, None, &mut ()).unwrap();
            let end = start + interval.totals.steps;
            let effort: f64 = u[start..end].iter().map(|v| squared(v)).sum();
            let chatter: f64 = (start.max(1)..end)
                .map(|k| squared(&u[k].iter().zip(u[k - 1]).map(|(a, b)| a - b).collect::<Vec<_>>()))
                .sum();
            assert!((interval.totals.sum_u_sq - effort).abs() <= 1e-12 * effort, "{start}");
            assert!((interval.totals.sum_du_sq - chatter).abs() <= 1e-9 * chatter.max(1e-300), "{start}");
            start = end;
        }
        assert!(stepped.totals().sum_du_sq > 0.0);
    }
}

#[test]
fn the_shield_is_decided_in_the_core() {
    let config = {
        let mut changed = Config::paper();
        changed.numerics.t_f = 0.05;
        changed
    };
    let limit = lylatherm_core::certificate::admissible_k_t(&config, &Case::S2.action(0.0).law);
    let too_much = lylatherm_core::Action { k_t: 10.0 * limit, ..Case::S2.action(0.0) };
    let certifier = Certifier::of(&config);
    let mut clipped = Simulation::new(config.clone(), 1, InitialWeights::Kaiming).unwrap();
    let report = Shield::Clip.advance(&mut clipped, &certifier, 10, &too_much, None, &AtomicBool::new(false)).unwrap();
    assert!(report.shielded && report.action.k_t < limit && report.action.k_t > 0.999_999 * limit);
    assert!(report.margins.admissible && report.margins.step_margin > 0.0);
    assert_eq!(report.k_t_requested, too_much.k_t);
    let mut reported = Simulation::new(config.clone(), 1, InitialWeights::Kaiming).unwrap();
    let report =
        Shield::Report.advance(&mut reported, &certifier, 10, &too_much, None, &AtomicBool::new(false)).unwrap();
    assert!(!report.shielded && report.action.k_t == too_much.k_t && !report.margins.admissible);
    // The batch applies the same shield to each slot.
    let mut batch = SimulationBatch::new(2, 2).unwrap();
    for i in 0..2 {
        batch.set(i, Simulation::new(config.clone(), 1, InitialWeights::Kaiming).unwrap()).unwrap();
    }
    let reports =
        batch.advance_shielded(10, &[Some(too_much), None], Shield::Clip, &certifier, &AtomicBool::new(false)).unwrap();
    let first = reports[0].unwrap();
    assert!(first.shielded && reports[1].is_none());
    assert_eq!(batch.get(0).unwrap().unwrap().weights(), clipped.weights());
}
