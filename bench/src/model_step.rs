//! The model's step in process (issue 42): one control period of the plant — the arm
//! and its motors, RK4 with the paper's 10 sub-steps at 1 kHz, so 40 evaluations of
//! M(q) and C(q, q̇) q̇ + G(q) and a Cholesky solve — for the paper's planar arm and
//! the example UR5 and Panda (their URDFs built in).

use edrm_config::config::Disturbance;
use edrm_config::config::RunConfig;
use edrm_config::presets::MOTOR;
use model::{Arm, ArmModel};
use plant::{InputKind, JVec, Plant};
use serde::Serialize;
use std::time::Instant;

/// The example UR5 and Panda (`examples/robots/`), built into the binary.
const UR5_URDF: &str = include_str!("../../examples/robots/ur5.urdf");
const PANDA_URDF: &str = include_str!("../../examples/robots/panda.urdf");

/// Sub-steps of a 1-kHz period (the paper's).
const SUBSTEPS: u32 = 10;

/// One arm's step.
#[derive(Debug, Clone, Serialize)]
pub struct ModelStep {
    /// Which arm
    pub arm: String,
    /// Its joints
    pub joints: usize,
    /// RK4 sub-steps per period
    pub substeps: u32,
    /// One 1-kHz period, median over batches [µs]
    pub step_us: f64,
}

/// The plant of `arm` with the paper's motor on every joint.
fn with_paper_motors(arm: ArmModel) -> Plant {
    let n = model::Dynamics::joints(&arm);
    Plant::new(
        arm,
        &vec![MOTOR; n],
        InputKind::Voltage,
        Disturbance::None,
        15.0,
    )
}

/// The median time of one period over `batches` batches of `steps` periods [µs].
fn time_step(plant: Plant, steps: u32, batches: usize) -> f64 {
    let mut x = plant.initial_state(0.2);
    let u = JVec::repeat(5.0);
    let mut per_step = Vec::with_capacity(batches);
    let mut t = 0.0;
    for b in 0..=batches {
        let start = Instant::now();
        for _ in 0..steps {
            plant.step(&mut x, t, 1e-3, SUBSTEPS, &u);
            t += 1e-3;
        }
        // The first batch warms the caches and is not counted.
        if b > 0 {
            per_step.push(start.elapsed().as_secs_f64() * 1e6 / steps as f64);
        }
    }
    std::hint::black_box(&x);
    per_step.sort_by(f64::total_cmp);
    per_step[per_step.len() / 2]
}

/// The step of each arm, and of a stack file's (its path and configuration: its arm
/// and motors) where given.
pub fn measure(
    quick: bool,
    file: Option<(&std::path::Path, &RunConfig)>,
) -> anyhow::Result<Vec<ModelStep>> {
    let urdf = |text: &str, name: &str| {
        model::urdf::parse(text, name, model::robot::urdf_gravity_m_s2())
            .map(|a| ArmModel::from(a.arm))
            .map_err(anyhow::Error::msg)
    };
    let arms: [(&str, ArmModel); 3] = [
        (
            "planar (the paper's, Table 1)",
            Arm::new(
                &edrm_config::presets::links(2),
                edrm_config::presets::GRAVITY_M_S2,
            )
            .into(),
        ),
        (
            "URDF examples/robots/ur5.urdf",
            urdf(UR5_URDF, "examples/robots/ur5.urdf")?,
        ),
        (
            "URDF examples/robots/panda.urdf",
            urdf(PANDA_URDF, "examples/robots/panda.urdf")?,
        ),
    ];
    let (steps, batches) = if quick { (500, 5) } else { (2000, 9) };
    let mut plants: Vec<(String, Plant)> = arms
        .into_iter()
        .map(|(name, arm)| (name.to_string(), with_paper_motors(arm)))
        .collect();
    if let Some((origin, cfg)) = file {
        let plant = Plant::from_config(cfg).map_err(anyhow::Error::msg)?;
        plants.push((format!("{} (its arm and motors)", origin.display()), plant));
    }
    Ok(plants
        .into_iter()
        .map(|(arm, plant)| ModelStep {
            arm,
            joints: plant.joints(),
            substeps: SUBSTEPS,
            step_us: time_step(plant, steps, batches),
        })
        .collect())
}

/// The lines of the bench's report for `steps`.
pub fn lines(steps: &[ModelStep]) -> String {
    steps
        .iter()
        .map(|m| {
            format!(
                "Model step in process, {} ({} joints): {:.1} µs per 1-kHz period ({} RK4 sub-steps of {:.2} µs)\n",
                m.arm,
                m.joints,
                m.step_us,
                m.substeps,
                m.step_us / m.substeps as f64
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_built_in_arms_are_the_examples_six_and_seven_joints() {
        let g = model::robot::urdf_gravity_m_s2();
        let a = model::urdf::parse(UR5_URDF, "ur5", g).unwrap();
        assert_eq!(a.joints.len(), 6);
        assert_eq!(a.joints[0].name, "shoulder_pan_joint");
        let p = model::urdf::parse(PANDA_URDF, "panda", g).unwrap();
        assert_eq!(p.joints.len(), 7);
    }
}
