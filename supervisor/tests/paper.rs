//! The in-process run against the paper: Tables 4 and 6, the comparison with law (45),
//! determinism, integrator convergence and the voltage limit.

use edrm_config::config::{Disturbance, LawKind, RunConfig, Scenario};
use edrm_config::presets::published;
use runtime::simulate::simulate;

/// Validates `cfg` the way the supervisor does, then simulates it.
fn sim(cfg: &RunConfig) -> runtime::simulate::Outcome {
    simulate(&flags::validate(cfg.clone()).unwrap()).unwrap()
}

fn run(scenario: Scenario, law: LawKind) -> runtime::simulate::Outcome {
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
    }
}

#[test]
fn regulation_settles_the_arm_at_1_rad() {
    for law in [LawKind::Pbvc1, LawKind::Pbvc2] {
        let o = run(Scenario::Regulation, law);
        let last = o.trace.rows.last().unwrap();
        for j in 0..2 {
            // From q = 0.2 rad to q_d → 1 rad: at 15 s within 1e-4 rad of the reference
            // (which is 1 − e^(−30) there), on both joints.
            let e = (last.q_rad[j] - last.qd_rad[j]).abs();
            assert!(e < 1e-4, "{law:?} joint {j}: |e| = {e} at {} s", last.t_s);
            assert!(
                (last.q_rad[j] - 1.0).abs() < 1e-4,
                "{law:?} joint {j}: q = {}",
                last.q_rad[j]
            );
        }
    }
}

/// The code's own figures of the paper's six cases (this integrator, these gains, 1 kHz,
/// 10 sub-steps), by `supervisor simulate --scenario S --law L` at the commit that set
/// them: RMS e [rad] and RMS input [V or N·m] per joint over 5–15 s. The paper bands
/// above allow 10–15 %; these allow 1e-6 relative, so a change of a law's numbers
/// (a gain off by 2 % moves law (24)'s tracking error by 8e-5 relative) fails here and
/// must be made on purpose, with the figures updated.
const OWN_FIGURES: [(Scenario, LawKind, [f64; 2], [f64; 2]); 6] = [
    (
        Scenario::Regulation,
        LawKind::Pbvc1,
        [2.062616013105783e-05, 2.1876350620496502e-05],
        [0.5639380299537576, 0.25150229127163337],
    ),
    (
        Scenario::Regulation,
        LawKind::Pbvc2,
        [1.2045546550979514e-05, 1.3634754241365295e-05],
        [0.5640710626305794, 0.2514110819572253],
    ),
    (
        Scenario::Regulation,
        LawKind::Torque,
        [1.9411977405721958e-07, 3.7707047953821875e-06],
        [9.168557351654318, 4.082373070646702],
    ),
    (
        Scenario::Tracking,
        LawKind::Pbvc1,
        [0.0023884239851326657, 0.002335385823942434],
        [5.982205397590427, 5.953314406456197],
    ),
    (
        Scenario::Tracking,
        LawKind::Pbvc2,
        [0.003206299187988663, 0.0031447416533035904],
        [5.988929752993323, 5.959423810989414],
    ),
    (
        Scenario::Tracking,
        LawKind::Torque,
        [7.058178435639982e-05, 6.657017413266632e-05],
        [12.460389512603536, 8.128823478861856],
    ),
];

#[test]
fn the_codes_own_paper_figures_do_not_move() {
    for (scenario, law, e, v) in OWN_FIGURES {
        let m = run(scenario, law).metrics;
        for j in 0..2 {
            for (what, got, want) in [
                ("RMS e", m.rms_error_rad[j], e[j]),
                ("RMS input", m.rms_voltage_v[j], v[j]),
            ] {
                assert!(
                    rel(got, want) < 1e-6,
                    "{scenario:?} {law:?} joint {j}: {what} {got:e}, pinned {want:e} ({:.2e} relative)",
                    rel(got, want)
                );
            }
        }
    }
}

#[test]
fn a_gain_off_by_2_percent_is_caught_by_the_pinned_figures() {
    // The mutation the bands above exist for: K of law (24) 2 % high on joint 0.
    let mut cfg = RunConfig::paper(Scenario::Tracking, LawKind::Pbvc1);
    let k = cfg.joints[0].gains.get(LawKind::Pbvc1, "k").unwrap();
    cfg.joints[0]
        .gains
        .set(LawKind::Pbvc1, "k", k * 1.02)
        .unwrap();
    let m = sim(&cfg).metrics;
    let pinned = OWN_FIGURES[3].2[0];
    assert!(
        rel(m.rms_error_rad[0], pinned) > 1e-6,
        "{}",
        m.rms_error_rad[0]
    );
    // …which the paper band alone would pass.
    assert!(rel(m.rms_error_rad[0], published::TRACKING_RMS_E[0][0]) < 0.10);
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
