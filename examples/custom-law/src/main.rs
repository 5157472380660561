//! `custom-law`: a controller of the edrm stack for a law that is not in its tree — a
//! PID in voltage form with back-EMF feed-forward:
//!
//!   u = kp·e + kd·ė + (K_b/r)·q̇_d + b,   ḃ = ki·e,   e = q_d − q
//!
//! (`K_b/r` the joint's back-EMF constant from the run's motor). The integrator `b` is
//! additive in `u`, so a hand-over from any other law is bumpless: the stack's shadow
//! following moves `b` by (applied − own output) every period (`shift_estimate`).

use controller::sdk::{self, Description, Gain, Setup};
use controller::{JointInput, JointLaw, LawError, LawState};
use laws::trajectory::reference;
use std::process::ExitCode;

/// Counts the heap allocations of the loop (`loop_allocations` in the run's
/// `controller.ID.json`: 0 for a loop that allocates nothing).
#[global_allocator]
static ALLOC: sdk::CountingAlloc = sdk::CountingAlloc;

/// The law's name: its identity in the stack's roster, status, `top` and recordings.
const NAME: &str = "pid-bemf";

struct PidBemf {
    kp: f64,
    kd: f64,
    ki: f64,
    back_emf_v_s_per_rad: f64,
    scenario: controller::config::Scenario,
    dt_s: f64,
    bias_v: f64,
}

impl JointLaw for PidBemf {
    fn name(&self) -> &str {
        NAME
    }

    fn step(&mut self, x: &JointInput) -> f64 {
        let r = reference(self.scenario, x.t_s);
        let e = r.q_rad - x.q_rad;
        let u = self.kp * e
            + self.kd * (r.qd_rad_s - x.qd_rad_s)
            + self.back_emf_v_s_per_rad * r.qd_rad_s
            + self.bias_v;
        self.bias_v += self.ki * e * self.dt_s;
        u
    }

    fn export_state(&self) -> LawState {
        sdk::state_of(self, [self.bias_v, 0.0, 0.0, 0.0])
    }

    fn import_state(&mut self, state: &LawState) -> Result<(), LawError> {
        self.bias_v = state.values[0];
        Ok(())
    }

    fn shift_estimate(&mut self, dv_v: f64) {
        self.bias_v += dv_v;
    }
}

fn main() -> ExitCode {
    let about = Description::new(NAME, "u = kp e + kd ė + (K_b/r) q̇_d + b, ḃ = ki e")
        .gain(Gain::new("kp", "V/rad", 200.0).range(0.0, 1e4))
        .gain(Gain::new("kd", "V·s/rad", 5.0).range(0.0, 1e3))
        .gain(Gain::new("ki", "V/(rad·s)", 500.0).range(0.0, 1e5));
    sdk::run(about, |s: &Setup| {
        Ok(Box::new(PidBemf {
            kp: s.gain("kp"),
            kd: s.gain("kd"),
            ki: s.gain("ki"),
            back_emf_v_s_per_rad: s.joint_config().motor.joint_back_emf_v_s_per_rad(),
            scenario: s.cfg.scenario,
            dt_s: s.period_s(),
            bias_v: 0.0,
        }))
    })
}
