//! The in-process run against the paper: Tables 4 and 6, the comparison with law (45),
//! determinism, integrator convergence and the voltage limit.

use ipc_types::config::{Disturbance, LawKind, RunConfig, Scenario};
use ipc_types::presets::published;
use supervisor::simulate::simulate;

/// Validates `cfg` the way the supervisor does, then simulates it.
fn sim(cfg: &RunConfig) -> supervisor::simulate::Outcome {
    simulate(&supervisor::cli::validate(cfg.clone()).unwrap()).unwrap()
}

fn run(scenario: Scenario, law: LawKind) -> supervisor::simulate::Outcome {
    sim(&RunConfig::paper(scenario, law))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b
}

#[test]
fn tracking_rms_error_of_law_24_is_within_10_percent_of_table_6() {
    let m = run(Scenario::Tracking, LawKind::Pbvc1).metrics;
    for j in 0..2 {
        let paper = published::TRACKING_RMS_E[0][j];
        assert!(
            rel(m.rms_error_rad[j], paper) < 0.10,
            "joint {j}: {} vs {paper}",
            m.rms_error_rad[j]
        );
    }
}

#[test]
fn tracking_rms_error_of_law_33_is_within_15_percent_of_table_6() {
    let m = run(Scenario::Tracking, LawKind::Pbvc2).metrics;
    for j in 0..2 {
        let paper = published::TRACKING_RMS_E[1][j];
        assert!(
            rel(m.rms_error_rad[j], paper) < 0.15,
            "joint {j}: {} vs {paper}",
            m.rms_error_rad[j]
        );
    }
}

#[test]
fn regulation_rms_error_is_below_1e_4_rad_for_both_laws() {
    for law in [LawKind::Pbvc1, LawKind::Pbvc2] {
        let m = run(Scenario::Regulation, law).metrics;
        for j in 0..2 {
            assert!(
                m.rms_error_rad[j] < 1e-4,
                "{law:?} joint {j}: {}",
                m.rms_error_rad[j]
            );
        }
        // The arm ends at rest at 1 rad: the last error is far below the initial 0.2 rad.
        assert!(m.max_abs_error_rad[0] >= 0.2 - 1e-12);
    }
}

#[test]
fn torque_law_tracks_worse_than_both_pbvc_laws_under_a_chirp() {
    let chirp = Disturbance::Chirp {
        amplitude: 3.0,
        f0_hz: 0.1,
        f1_hz: 0.5,
    };
    let rms = |law| {
        let mut cfg = RunConfig::paper(Scenario::Tracking, law);
        cfg.disturbance = chirp;
        sim(&cfg).metrics.rms_error_rad
    };
    let torque = rms(LawKind::Torque);
    for law in [LawKind::Pbvc1, LawKind::Pbvc2] {
        let pbvc = rms(law);
        for j in 0..2 {
            // "Visibly worse": at least three times the error on every joint.
            assert!(
                torque[j] > 3.0 * pbvc[j],
                "joint {j}: torque {} vs {law:?} {}",
                torque[j],
                pbvc[j]
            );
        }
    }
}

#[test]
fn two_runs_with_the_same_arguments_give_byte_identical_traces() {
    for law in [LawKind::Pbvc1, LawKind::Pbvc2, LawKind::Torque] {
        let mut cfg = RunConfig::paper(Scenario::Tracking, law);
        cfg.disturbance = Disturbance::Chirp {
            amplitude: 2.0,
            f0_hz: 0.1,
            f1_hz: 1.0,
        };
        cfg.duration_s = 3.0;
        cfg.rms_window_s = [1.0, 3.0];
        let a = sim(&cfg).trace.to_csv();
        let b = sim(&cfg).trace.to_csv();
        assert_eq!(a.len(), b.len());
        assert!(a == b, "{law:?}: traces differ");
        assert_eq!(a.lines().count(), 3001, "header + one row per period");
    }
}

#[test]
fn doubling_the_substeps_changes_the_rms_figures_by_less_than_1e_6_relative() {
    for law in [LawKind::Pbvc1, LawKind::Pbvc2, LawKind::Torque] {
        let mut cfg = RunConfig::paper(Scenario::Tracking, law);
        let base = sim(&cfg).metrics;
        cfg.substeps *= 2;
        let fine = sim(&cfg).metrics;
        for j in 0..2 {
            let d = rel(base.rms_error_rad[j], fine.rms_error_rad[j]);
            assert!(d < 1e-6, "{law:?} joint {j}: RMS e moved by {d:e}");
            let d = rel(base.rms_voltage_v[j], fine.rms_voltage_v[j]);
            assert!(d < 1e-6, "{law:?} joint {j}: RMS input moved by {d:e}");
        }
    }
}

#[test]
fn v_max_bounds_every_applied_voltage_and_clamp_counts_match_the_trace() {
    let mut cfg = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    cfg.v_max_v = 10.0;
    cfg.duration_s = 5.0;
    cfg.rms_window_s = [0.0, 5.0];
    let o = sim(&cfg);
    let mut clamped = [0u64; 2];
    for r in &o.trace.rows {
        for j in 0..2 {
            assert!(
                r.applied[j].abs() <= 10.0,
                "t = {}: {}",
                r.t_s,
                r.applied[j]
            );
            if r.applied[j] != r.cmd[j] {
                clamped[j] += 1;
            }
        }
    }
    assert!(
        clamped[0] > 0,
        "the start-up transient asks for more than 10 V"
    );
    assert_eq!(o.metrics.clamped_samples, clamped.to_vec());
}
