//! `dynamics URDF`: the Rust side of the URDF arm's check against Pinocchio
//! (`sdk/python/tests/test_urdf_dynamics.py`, issue 42). It prints the arm read from
//! URDF as a JSON line (its revolute joints, those locked), then, for each JSON line
//! `{"q": [...], "qd": [...]}` on stdin, one line with M(q), C(q, q̇) q̇ and G(q)
//! (gravity (0, 0, −9.81) m/s² in the base frame, Pinocchio's default). With
//! `--free SECONDS`, each line's state is instead the start of a free motion (no
//! torque), integrated by the plant (RK4 at 1 kHz) for that long: the line printed is the final
//! `{"q": [...], "qd": [...]}`. Not a stack process.

use edrm_config::config::Disturbance;
use model::arm::{Dynamics as _, JVec};
use serde_json::json;
use std::io::BufRead as _;

fn main() -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (path, free_s) = match &args[..] {
        [p] => (p, None),
        [p, flag, s] if flag == "--free" => match s.parse::<f64>() {
            Ok(t) if t.is_finite() && t >= 0.0 => (p, Some(t)),
            _ => {
                eprintln!("dynamics: --free {s}: a duration [s], finite and not negative");
                return std::process::ExitCode::from(2);
            }
        },
        _ => {
            eprintln!("usage: dynamics URDF [--free SECONDS] (states as JSON lines on stdin)");
            return std::process::ExitCode::from(2);
        }
    };
    let arm = match model::urdf::load(path.as_ref(), model::robot::urdf_gravity_m_s2()) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("dynamics: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    let n = arm.arm.joints();
    let names: Vec<&str> = arm.joints.iter().map(|j| j.name.as_str()).collect();
    println!(
        "{}",
        json!({"robot": arm.robot, "joints": names, "locked": arm.locked})
    );
    for line in std::io::stdin().lock().lines() {
        let Ok(line) = line else { break };
        let v: serde_json::Value = match serde_json::from_str(&line) {
            Ok(v) => v,
            Err(e) => {
                eprintln!("dynamics: a state line is not JSON: {e}");
                return std::process::ExitCode::from(2);
            }
        };
        let vec = |key: &str| {
            let mut x = JVec::zeros();
            for (j, e) in v[key].as_array().into_iter().flatten().take(n).enumerate() {
                x[j] = e.as_f64().unwrap_or(f64::NAN);
            }
            x
        };
        let (q, qd) = (vec("q"), vec("qd"));
        if let Some(t) = free_s {
            let (q, qd) = free_motion(&arm.arm, q, qd, t);
            println!(
                "{}",
                json!({"q": q.as_slice()[..n], "qd": qd.as_slice()[..n]})
            );
            continue;
        }
        let m = arm.arm.mass_matrix(&q);
        let rows: Vec<Vec<f64>> = (0..n)
            .map(|i| (0..n).map(|k| m[(i, k)]).collect())
            .collect();
        let c = arm.arm.coriolis(&q, &qd);
        let g = arm.arm.gravity(&q);
        println!(
            "{}",
            json!({"M": rows, "cqd": c.as_slice()[..n], "g": g.as_slice()[..n]})
        );
    }
    std::process::ExitCode::SUCCESS
}

/// `seconds` of free motion from (q, q̇): the plant's own integration (torque input,
/// none applied, no disturbance: M(q) q̈ = −C(q, q̇) q̇ − G(q)), one classical RK4 step
/// per 1-kHz period.
fn free_motion(arm: &model::spatial::SpatialArm, q: JVec, qd: JVec, seconds: f64) -> (JVec, JVec) {
    let plant = plant::Plant::new(
        *arm,
        &[],
        plant::InputKind::Torque,
        Disturbance::None,
        seconds,
    );
    let mut x = plant::PlantState {
        q,
        qd,
        ia: JVec::zeros(),
    };
    let (h, zero) = (1e-3, JVec::zeros());
    for k in 0..(seconds / h).round() as u64 {
        plant.step(&mut x, k as f64 * h, h, 1, &zero);
    }
    (x.q, x.qd)
}
