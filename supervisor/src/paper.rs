//! `simulate --paper`: the four cases of Tables 4 and 6, side by side with the paper's
//! figures, and the comparison with the torque law (45) under a chirp disturbance
//! (Figs. 11–12).

use anyhow::Context;
use edrm_config::config::{Disturbance, LawKind, RunConfig, Scenario};
use edrm_config::presets::published;
use runtime::simulate::simulate;
use runtime::trace::{self, to_json};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// One case's figures beside the paper's.
#[derive(Debug, Clone, Serialize)]
pub struct CaseResult {
    /// Directory name of the case
    pub name: String,
    /// Scenario
    pub scenario: Scenario,
    /// Law
    pub law: LawKind,
    /// Disturbance
    pub disturbance: Disturbance,
    /// Ours: RMS e per joint [rad]
    pub rms_error_rad: Vec<f64>,
    /// Ours: RMS applied input per joint [V] or [N·m]
    pub rms_input: Vec<f64>,
    /// The paper's RMS e per joint, where it publishes one [rad]
    pub paper_rms_error_rad: Option<[f64; 2]>,
    /// The paper's RMS V per joint, where it publishes one [V]
    pub paper_rms_voltage_v: Option<[f64; 2]>,
    /// Samples clamped by the supervisor per joint
    pub clamped_samples: Vec<u64>,
}

fn published_for(s: Scenario, l: LawKind) -> (Option<[f64; 2]>, Option<[f64; 2]>) {
    let i = match l {
        LawKind::Pbvc1 => 0,
        LawKind::Pbvc2 => 1,
        // Tables 4 and 6 publish only laws (24) and (33).
        _ => return (None, None),
    };
    match s {
        Scenario::Regulation => (
            Some(published::REGULATION_RMS_E[i]),
            Some(published::REGULATION_RMS_V[i]),
        ),
        Scenario::Tracking => (
            Some(published::TRACKING_RMS_E[i]),
            Some(published::TRACKING_RMS_V[i]),
        ),
    }
}

/// Runs every case from `base` (its rate, sub-steps, limits), writes each case's files
/// under `out/<case>/` and `out/paper.json`, and returns the printed table.
pub fn run(
    base: &RunConfig,
    chirp: Disturbance,
    out: &Path,
) -> anyhow::Result<(String, Vec<CaseResult>)> {
    let mut cases = Vec::new();
    for scenario in [Scenario::Regulation, Scenario::Tracking] {
        for law in [LawKind::Pbvc1, LawKind::Pbvc2] {
            cases.push((scenario, law, Disturbance::None));
        }
    }
    for law in [LawKind::Pbvc1, LawKind::Pbvc2, LawKind::Torque] {
        cases.push((Scenario::Tracking, law, chirp));
    }
    let mut results = Vec::new();
    // Drawn on a terminal only (indicatif hides it otherwise).
    let bar = indicatif::ProgressBar::new(cases.len() as u64);
    for (scenario, law, disturbance) in cases {
        bar.inc(1);
        let mut cfg = base.clone();
        cfg.scenario = scenario;
        cfg.disturbance = disturbance;
        cfg.joints = edrm_config::config::paper_joints(scenario, law, cfg.joints());
        let cfg = flags::validate(cfg)?;
        let dist = if matches!(disturbance, Disturbance::None) {
            "none"
        } else {
            "chirp"
        };
        let name = format!("{}-{}-{}", scenario.name(), law.name(), dist);
        let o = simulate(&cfg)?;
        trace::write_run(&out.join(&name), &cfg, &o.trace, &o.metrics, &[])
            .with_context(|| format!("writing {}", out.join(&name).display()))?;
        let (pe, pv) = if dist == "none" {
            published_for(scenario, law)
        } else {
            (None, None)
        };
        results.push(CaseResult {
            name,
            scenario,
            law,
            disturbance,
            rms_error_rad: o.metrics.rms_error_rad.clone(),
            rms_input: o.metrics.rms_voltage_v.clone(),
            paper_rms_error_rad: pe,
            paper_rms_voltage_v: pv,
            clamped_samples: o.metrics.clamped_samples.clone(),
        });
    }
    bar.finish_and_clear();
    std::fs::write(out.join("paper.json"), to_json(&results))?;
    Ok((table(&results, &chirp), results))
}

fn rel(ours: f64, paper: f64) -> String {
    format!("{:+.1}%", 100.0 * (ours - paper) / paper)
}

/// The chirp cases' rows: RMS e and input per joint, and e against law (33)'s.
fn chirp_rows(s: &mut String, results: &[CaseResult]) {
    let _ = writeln!(
        s,
        "{:<24} {:>5} {:>11} {:>12} {:>16}",
        "case", "joint", "RMS e", "RMS input", "RMS e / law(33)"
    );
    let reference = results
        .iter()
        .find(|r| r.law == LawKind::Pbvc2 && r.paper_rms_error_rad.is_none());
    for r in results.iter().filter(|r| r.paper_rms_error_rad.is_none()) {
        for j in 0..r.rms_error_rad.len().min(2) {
            let ratio = reference
                .map(|p| r.rms_error_rad[j] / p.rms_error_rad[j])
                .unwrap_or(f64::NAN);
            let unit = if r.law == LawKind::Torque {
                "N·m"
            } else {
                "V"
            };
            let _ = writeln!(
                s,
                "{:<24} {:>5} {:>11.4e} {:>8.4} {:<3} {:>16.1}",
                r.name,
                j + 1,
                r.rms_error_rad[j],
                r.rms_input[j],
                unit,
                ratio
            );
        }
    }
}

/// The comparison table as printed.
pub fn table(results: &[CaseResult], chirp: &Disturbance) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Tables 4 and 6, no disturbance; RMS (44) over 5 s <= t <= 15 s"
    );
    let _ = writeln!(
        s,
        "{:<24} {:>5} {:>11} {:>11} {:>8} {:>9} {:>9} {:>8}",
        "case", "joint", "RMS e", "paper", "diff", "RMS V", "paper", "diff"
    );
    for r in results.iter().filter(|r| r.paper_rms_error_rad.is_some()) {
        let (pe, pv) = (
            r.paper_rms_error_rad.unwrap(),
            r.paper_rms_voltage_v.unwrap(),
        );
        for j in 0..r.rms_error_rad.len().min(2) {
            let _ = writeln!(
                s,
                "{:<24} {:>5} {:>11.4e} {:>11.4e} {:>8} {:>9.4} {:>9.4} {:>8}",
                r.name,
                j + 1,
                r.rms_error_rad[j],
                pe[j],
                rel(r.rms_error_rad[j], pe[j]),
                r.rms_input[j],
                pv[j],
                rel(r.rms_input[j], pv[j])
            );
        }
    }
    if let Disturbance::Chirp {
        amplitude,
        f0_hz,
        f1_hz,
    } = chirp
    {
        let _ = writeln!(
            s,
            "\nFigs. 11-12: tracking under a chirp, A = {amplitude} (V, or N·m for law (45)), {f0_hz} -> {f1_hz} Hz"
        );
        chirp_rows(&mut s, results);
    }
    s
}
