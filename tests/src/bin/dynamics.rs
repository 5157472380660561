//! `dynamics URDF`: the Rust side of the URDF arm's check against Pinocchio
//! (`sdk/python/tests/test_urdf_dynamics.py`, issue 42). It prints the arm read from
//! URDF as a JSON line (its revolute joints, those locked), then, for each JSON line
//! `{"q": [...], "qd": [...]}` on stdin, one line with M(q), C(q, q̇) q̇ and G(q)
//! (gravity (0, 0, −9.81) m/s² in the base frame, Pinocchio's default). With
//! `--free SECONDS`, each line's state is instead the start of a free motion (no
//! torque), integrated by RK4 at 1 kHz for that long: the line printed is the final
//! `{"q": [...], "qd": [...]}`. Not a stack process.

use model::arm::{Dynamics as _, JVec};
use nalgebra::Vector3;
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
    let arm = match model::urdf::load(path.as_ref(), Vector3::new(0.0, 0.0, -9.81)) {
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

/// q̈ = M(q)⁻¹ (−C(q, q̇) q̇ − G(q)): the arm with no torque.
fn accel(arm: &model::spatial::SpatialArm, q: &JVec, qd: &JVec) -> JVec {
    let rhs = -(arm.coriolis(q, qd) + arm.gravity(q));
    arm.mass_matrix(q)
        .cholesky()
        .map_or(JVec::repeat(f64::NAN), |c| c.solve(&rhs))
}

/// `seconds` of free motion from (q, q̇), classical RK4 at 1 kHz.
fn free_motion(
    arm: &model::spatial::SpatialArm,
    mut q: JVec,
    mut qd: JVec,
    seconds: f64,
) -> (JVec, JVec) {
    let h = 1e-3;
    for _ in 0..(seconds / h).round() as u64 {
        let (k1q, k1v) = (qd, accel(arm, &q, &qd));
        let (q2, v2) = (q + k1q * (h / 2.0), qd + k1v * (h / 2.0));
        let (k2q, k2v) = (v2, accel(arm, &q2, &v2));
        let (q3, v3) = (q + k2q * (h / 2.0), qd + k2v * (h / 2.0));
        let (k3q, k3v) = (v3, accel(arm, &q3, &v3));
        let (q4, v4) = (q + k3q * h, qd + k3v * h);
        let (k4q, k4v) = (v4, accel(arm, &q4, &v4));
        q += (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
        qd += (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0);
    }
    (q, qd)
}
