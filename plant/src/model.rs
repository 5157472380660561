//! The arm coupled with its DC motors, and its integration over one control period.
//!
//! Voltage mode (the PBVC laws). Per joint, with θ_m = q / r (9) and K_m = K_b (8),
//! the motor mechanics (6) become, after dividing by r,
//! `(M(q) + J_m/r²) q̈ = (K_m/r) I_a − (B_m/r²) q̇ − C(q, q̇) q̇ − G(q)`,
//! i.e. the coupled model of `NOTES.md` written with a symmetric positive-definite matrix;
//! the electrics (7) with the corrected back-EMF term are
//! `L İ_a = V + φ(t) − R I_a − (K_b/r) q̇`.
//!
//! Torque mode (law (45), ideal actuators): `M(q) q̈ = τ + φ(t) − C q̇ − G`; the current
//! stays zero.
//!
//! The input is held constant over the period (zero-order hold), as a sampled loop does;
//! the disturbance, being physical, is evaluated at every RK4 stage.

use crate::disturbance;
use ::model::{ArmModel, Dynamics as _, JVec};
use edrm_config::config::{Disturbance, RunConfig};
use edrm_config::params::MotorParams;
use edrm_config::MAX_JOINTS;

/// What the plant's input drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// Motor voltages [V].
    Voltage,
    /// Joint torques [N·m], ideal actuators.
    Torque,
}

/// The plant's state; entries beyond the joint count stay zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState {
    /// Joint positions q [rad]
    pub q: JVec,
    /// Joint velocities q̇ [rad/s]
    pub qd: JVec,
    /// Armature currents I_a [A]
    pub ia: JVec,
}

/// Beyond this joint speed a plant state has diverged [rad/s] (≈ 95 000 rpm at the joint).
pub const DIVERGED_QD_RAD_S: f64 = 1e4;
/// Beyond this armature current a plant state has diverged [A].
pub const DIVERGED_IA_A: f64 = 1e5;

/// A plant state that left the physical range: what, where, how much.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Divergence {
    /// The joint
    pub joint: usize,
    /// `q [rad]`, `q̇ [rad/s]` or `I_a [A]`
    pub quantity: &'static str,
    /// Its value
    pub value: f64,
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "joint {} {} = {:.4e} (the plant's state must be finite, |q̇| ≤ {DIVERGED_QD_RAD_S:e} rad/s and |I_a| ≤ {DIVERGED_IA_A:e} A)",
            self.joint, self.quantity, self.value
        )
    }
}

/// The first entry of joints `0..n` of a state (positions, velocities, currents) that
/// is not finite or beyond [`DIVERGED_QD_RAD_S`] / [`DIVERGED_IA_A`], if any: the
/// integration or the loop went unstable, and nothing computed from here on means
/// anything. Allocation-free; the plant and the supervisor both ask it.
pub fn divergence(q: &[f64], qd: &[f64], ia: &[f64], n: usize) -> Option<Divergence> {
    for j in 0..n {
        let checks = [
            ("q [rad]", q[j], f64::INFINITY),
            ("q̇ [rad/s]", qd[j], DIVERGED_QD_RAD_S),
            ("I_a [A]", ia[j], DIVERGED_IA_A),
        ];
        for (quantity, value, bound) in checks {
            if !(value.is_finite() && value.abs() <= bound) {
                return Some(Divergence {
                    joint: j,
                    quantity,
                    value,
                });
            }
        }
    }
    None
}

/// The plant model and its integrator settings.
#[derive(Debug, Clone, Copy)]
pub struct Plant {
    // Configuration
    arm: ArmModel,
    /// Joint j's motor
    motors: [MotorParams; MAX_JOINTS],
    /// Joint j's motor as the coupled model of voltage mode uses it ([`Reflected`])
    reflected: [Reflected; MAX_JOINTS],
    input: InputKind,
    disturbance: Disturbance,
    duration_s: f64,
}

/// A motor's constants as the joint sees them through its gear ratio r, computed once
/// (the same expressions, so the same values, as computed at every evaluation before):
/// J_m / r², B_m / r² and K_b / r.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Reflected {
    /// J_m / r² [kg·m²]
    inertia_kgm2: f64,
    /// B_m / r² [N·m·s/rad]
    damping_nms: f64,
    /// K_b / r: the torque per ampere at the joint and the back-EMF per rad/s [V·s/rad]
    emf_vs: f64,
}

impl Reflected {
    fn of(mp: &MotorParams) -> Self {
        let r = mp.gear_ratio;
        Reflected {
            inertia_kgm2: mp.rotor_inertia / (r * r),
            damping_nms: mp.rotor_damping / (r * r),
            emf_vs: mp.back_emf_vs / r,
        }
    }
}

#[derive(Clone, Copy)]
struct Deriv {
    q: JVec,
    qd: JVec,
    ia: JVec,
}

impl Plant {
    /// The plant of a run: its arm, motors and disturbance; voltage input for the PBVC
    /// laws, torque input for law (45). The arm is the planar one of the joints' links
    /// or the stack file's URDF ([`ArmModel::of`], whose error this returns).
    pub fn from_config(cfg: &RunConfig) -> Result<Self, ::model::urdf::UrdfError> {
        let input = if cfg.voltage_input() {
            InputKind::Voltage
        } else {
            InputKind::Torque
        };
        let motors: Vec<MotorParams> = cfg.joints.iter().map(|jc| jc.motor).collect();
        Ok(Plant::new(
            ArmModel::of(cfg)?,
            &motors,
            input,
            cfg.disturbance,
            cfg.duration_s,
        ))
    }

    /// A plant from its parts (`motors[j]` drives joint j); `duration_s` is the
    /// chirp's sweep time T.
    pub fn new(
        arm: impl Into<ArmModel>,
        motors: &[MotorParams],
        input: InputKind,
        disturbance: Disturbance,
        duration_s: f64,
    ) -> Self {
        let mut m = [motors
            .first()
            .copied()
            .unwrap_or(edrm_config::presets::MOTOR); MAX_JOINTS];
        m[..motors.len().min(MAX_JOINTS)].copy_from_slice(&motors[..motors.len().min(MAX_JOINTS)]);
        Plant {
            arm: arm.into(),
            motors: m,
            reflected: m.map(|mp| Reflected::of(&mp)),
            input,
            disturbance,
            duration_s,
        }
    }

    /// The arm's rigid-body model.
    pub fn arm(&self) -> &ArmModel {
        &self.arm
    }

    /// What the input drives.
    pub fn input_kind(&self) -> InputKind {
        self.input
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.arm.joints()
    }

    /// The state at rest at `q0_rad` on every joint.
    pub fn initial_state(&self, q0_rad: f64) -> PlantState {
        let mut q = JVec::zeros();
        for j in 0..self.joints() {
            q[j] = q0_rad;
        }
        PlantState {
            q,
            qd: JVec::zeros(),
            ia: JVec::zeros(),
        }
    }

    /// φ(t) [V] or [N·m], the same on every joint.
    pub fn disturbance_at(&self, t_s: f64) -> f64 {
        disturbance::phi(&self.disturbance, t_s, self.duration_s)
    }

    fn derivative(&self, t_s: f64, x: &PlantState, u: &JVec) -> Deriv {
        let n = self.joints();
        let phi = self.disturbance_at(t_s);
        let (mut m, bias) = self.arm.mass_and_bias(&x.q, &x.qd);
        let mut rhs = -bias;
        let mut dia = JVec::zeros();
        match self.input {
            InputKind::Voltage => {
                for j in 0..n {
                    let (mp, rf) = (&self.motors[j], &self.reflected[j]);
                    m[(j, j)] += rf.inertia_kgm2;
                    rhs[j] += rf.emf_vs * x.ia[j] - rf.damping_nms * x.qd[j];
                    // (7) with the back-EMF K_b θ̇_m = (K_b / r) q̇.
                    dia[j] = (u[j] + phi - mp.resistance_ohm * x.ia[j] - rf.emf_vs * x.qd[j])
                        / mp.inductance_h;
                }
            }
            InputKind::Torque => {
                for j in 0..n {
                    rhs[j] += u[j] + phi;
                }
            }
        }
        // M is symmetric positive definite (padded with the identity) for every finite
        // q, so Cholesky succeeds; it runs on the stack. A state that is no longer
        // finite makes it fail: the accelerations are then NaN, and the step's caller
        // sees a diverged state ([`divergence`]) instead of a panic.
        let qdd = self
            .arm
            .solve_inertia(&m, &rhs)
            .unwrap_or(JVec::repeat(f64::NAN));
        Deriv {
            q: x.qd,
            qd: qdd,
            ia: dia,
        }
    }

    /// Integrates one control period [t0_s, t0_s + dt_s] with `substeps` classical RK4
    /// steps, the input `u` held constant. Allocation-free.
    pub fn step(&self, x: &mut PlantState, t0_s: f64, dt_s: f64, substeps: u32, u: &JVec) {
        let h = dt_s / substeps as f64;
        for s in 0..substeps {
            let t = t0_s + s as f64 * h;
            let add = |x: &PlantState, d: &Deriv, c: f64| PlantState {
                q: x.q + d.q * c,
                qd: x.qd + d.qd * c,
                ia: x.ia + d.ia * c,
            };
            let k1 = self.derivative(t, x, u);
            let k2 = self.derivative(t + 0.5 * h, &add(x, &k1, 0.5 * h), u);
            let k3 = self.derivative(t + 0.5 * h, &add(x, &k2, 0.5 * h), u);
            let k4 = self.derivative(t + h, &add(x, &k3, h), u);
            let w = h / 6.0;
            x.q += (k1.q + (k2.q + k3.q) * 2.0 + k4.q) * w;
            x.qd += (k1.qd + (k2.qd + k3.qd) * 2.0 + k4.qd) * w;
            x.ia += (k1.ia + (k2.ia + k3.ia) * 2.0 + k4.ia) * w;
        }
    }

    /// Integrates one control period [t0_s, t0_s + dt_s] whose input is piecewise
    /// constant ([`crate::actuation::Pieces`]: a command that acts from its arrival):
    /// each piece with `substeps` RK4 steps of its own length. One piece is exactly
    /// [`Self::step`]; a piece of zero length is skipped. Allocation-free.
    pub fn step_pieces(
        &self,
        x: &mut PlantState,
        t0_s: f64,
        dt_s: f64,
        substeps: u32,
        pieces: &crate::actuation::Pieces,
    ) {
        let n = pieces.len();
        for i in 0..n {
            let (from, u) = pieces.piece(i);
            let to = if i + 1 < n {
                pieces.piece(i + 1).0
            } else {
                dt_s
            };
            let (from, to) = (from.clamp(0.0, dt_s), to.clamp(0.0, dt_s));
            if to > from {
                if i == 0 && n == 1 {
                    self.step(x, t0_s, dt_s, substeps, u);
                } else {
                    self.step(x, t0_s + from, to - from, substeps, u);
                }
            }
        }
    }

    /// Whether state `x` has diverged ([`divergence`]).
    pub fn divergence(&self, x: &PlantState) -> Option<Divergence> {
        divergence(
            x.q.as_slice(),
            x.qd.as_slice(),
            x.ia.as_slice(),
            self.joints(),
        )
    }

    /// Energy stored in the plant [J]: link kinetic and potential energy, plus, in voltage
    /// mode, the rotors' kinetic energy ½ (J_m/r²) q̇² and the inductors' ½ L I_a².
    pub fn stored_energy(&self, x: &PlantState) -> f64 {
        let mut e = self.arm.kinetic_energy(&x.q, &x.qd) + self.arm.potential_energy(&x.q);
        if self.input == InputKind::Voltage {
            for j in 0..self.joints() {
                let mp = &self.motors[j];
                let r = mp.gear_ratio;
                e += 0.5 * mp.rotor_inertia / (r * r) * x.qd[j] * x.qd[j]
                    + 0.5 * mp.inductance_h * x.ia[j] * x.ia[j];
            }
        }
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ::model::Arm;
    use edrm_config::presets::{self, GRAVITY_M_S2, MOTOR};

    fn two_link(input: InputKind, motor: MotorParams) -> Plant {
        Plant::new(
            Arm::new(&presets::links(2), GRAVITY_M_S2),
            &[motor, motor],
            input,
            Disturbance::None,
            15.0,
        )
    }

    /// The largest |a − b| over positions, velocities and currents.
    fn gap(a: &PlantState, b: &PlantState) -> f64 {
        let d = [
            (a.q - b.q).amax(),
            (a.qd - b.qd).amax(),
            (a.ia - b.ia).amax(),
        ];
        d.into_iter().fold(0.0, f64::max)
    }

    #[test]
    fn a_command_acting_from_its_arrival_converges_to_a_fine_step_reference() {
        let plant = two_link(InputKind::Voltage, MOTOR);
        let dt = 1e-3;
        // A moving state: 0.2 rad, then 20 periods of 12 V / −8 V.
        let mut x0 = plant.initial_state(0.2);
        let (mut prev, mut new) = (JVec::zeros(), JVec::zeros());
        prev[0] = 12.0;
        prev[1] = -8.0;
        for k in 0..20 {
            plant.step(&mut x0, k as f64 * dt, dt, 10, &prev);
        }
        new[0] = -25.0;
        new[1] = 30.0;
        let t0 = 20.0 * dt;
        for at in [0.15, 0.5, 0.85].map(|f| f * dt) {
            // Reference: RK4 at 1 µs, the old input until the arrival, the new after.
            let mut reference = x0;
            let us = |s: f64| (s / 1e-6).round() as u32;
            plant.step(&mut reference, t0, at, us(at), &prev);
            plant.step(&mut reference, t0 + at, dt - at, us(dt - at), &new);
            let pieces = crate::actuation::Pieces::switched(&prev, &new, at);
            let err = |substeps: u32| {
                let mut x = x0;
                plant.step_pieces(&mut x, t0, dt, substeps, &pieces);
                gap(&x, &reference)
            };
            let (e5, e10, e20) = (err(5), err(10), err(20));
            // RK4: the error falls ~16× per halving of the step (measured 16–18×;
            // at least 8× asserted), and at the default 10 sub-steps it is small.
            assert!(
                e5 / e10 > 8.0 && e10 / e20 > 8.0,
                "{at}: {e5:e} {e10:e} {e20:e}"
            );
            // Measured 2.2e-5 (A, the currents' error) at the earliest arrival, where
            // the second piece's sub-steps are longest; 1e-9 at 0.85 of a period.
            assert!(e10 < 1e-4, "{at}: {e10:e}");
            // Holding the new input over the whole period (the tick) is far off.
            let mut tick = x0;
            plant.step(&mut tick, t0, dt, 10, &new);
            assert!(gap(&tick, &reference) > 1e4 * e10, "{at}");
        }
        // Arrival at the tick is the zero-order hold, bit for bit.
        let mut a = x0;
        let mut b = x0;
        plant.step(&mut a, t0, dt, 10, &new);
        plant.step_pieces(
            &mut b,
            t0,
            dt,
            10,
            &crate::actuation::Pieces::switched(&prev, &new, 0.0),
        );
        assert_eq!(a, b);
    }

    #[test]
    fn a_state_beyond_the_physical_range_or_not_finite_has_diverged() {
        let plant = two_link(InputKind::Voltage, MOTOR);
        let mut x = plant.initial_state(0.2);
        assert_eq!(plant.divergence(&x), None);
        x.ia[1] = 2e5;
        let d = plant.divergence(&x).unwrap();
        assert_eq!((d.joint, d.quantity), (1, "I_a [A]"));
        x.ia[1] = 0.0;
        x.qd[0] = -2e4;
        assert_eq!(plant.divergence(&x).unwrap().quantity, "q̇ [rad/s]");
        x.qd[0] = 0.0;
        x.q[1] = f64::NAN;
        assert_eq!(plant.divergence(&x).unwrap().quantity, "q [rad]");
        // A step from a non-finite state does not panic (Cholesky fails: NaN out).
        plant.step(&mut x, 0.0, 1e-3, 10, &JVec::zeros());
        assert!(plant.divergence(&x).is_some());
        // Beyond the joint count nothing is looked at.
        assert_eq!(divergence(&[0.0, f64::NAN], &[0.0; 2], &[0.0; 2], 1), None);
    }

    #[test]
    fn a_step_too_long_for_the_motor_diverges_and_the_configured_one_does_not() {
        // What the configuration check `integration_step` keeps out: at 10 Hz with 10
        // sub-steps (h = 10 ms, 7.4 × the motor's fastest mode) the current blows up.
        let plant = two_link(InputKind::Voltage, MOTOR);
        let mut u = JVec::zeros();
        u[0] = 10.0;
        let run = |dt: f64, substeps: u32| {
            let mut x = plant.initial_state(0.2);
            for k in 0..50 {
                plant.step(&mut x, k as f64 * dt, dt, substeps, &u);
                if plant.divergence(&x).is_some() {
                    return Some(k);
                }
            }
            None
        };
        assert!(run(0.1, 10).is_some());
        assert_eq!(run(1e-3, 10), None);
    }

    #[test]
    fn unforced_frictionless_arm_conserves_energy_over_10_s() {
        // Torque mode with τ = 0 is the bare arm (5): no friction, no input.
        let plant = two_link(InputKind::Torque, MOTOR);
        let mut x = plant.initial_state(0.2);
        x.qd[0] = 1.0;
        x.qd[1] = -2.0;
        let e0 = plant.stored_energy(&x);
        let mut worst: f64 = 0.0;
        for k in 0..10_000 {
            plant.step(&mut x, k as f64 * 1e-3, 1e-3, 10, &JVec::zeros());
            worst = worst.max((plant.stored_energy(&x) - e0).abs());
        }
        // The arm swings through ~±30 J of potential energy; RK4 at 100 µs keeps the
        // total to within 1e-6 J.
        assert!(worst < 1e-6, "energy drift {worst} J");
    }

    #[test]
    fn shorted_motors_with_damping_never_gain_energy() {
        // Voltage mode with V = 0: the rotor damping B_m and the armature resistance R
        // dissipate, so dE/dt = −(B_m/r²) q̇² − R I_a² ≤ 0.
        let plant = two_link(InputKind::Voltage, MOTOR);
        let mut x = plant.initial_state(0.2);
        let mut prev = plant.stored_energy(&x);
        let start = prev;
        for k in 0..10_000 {
            plant.step(&mut x, k as f64 * 1e-3, 1e-3, 10, &JVec::zeros());
            let e = plant.stored_energy(&x);
            assert!(
                e <= prev + 1e-9,
                "energy rose from {prev} to {e} at period {k}"
            );
            prev = e;
        }
        assert!(
            prev < start - 1.0,
            "the arm fell and dissipated: {start} -> {prev}"
        );
    }

    #[test]
    fn current_step_response_shows_electrical_time_constant() {
        // With links a million times heavier the rotor is effectively locked (no
        // back-EMF builds up), and the armature is a pure RL circuit:
        // I(t) = V/R (1 − e^(−tR/L)), τ_e = L/R = 0.625 ms. The arm points straight up
        // (φ = π/2) so gravity exerts no torque.
        let heavy: Vec<_> = presets::links(2)
            .into_iter()
            .map(|mut l| {
                l.mass_kg *= 1e6;
                l.inertia_kgm2 *= 1e6;
                l
            })
            .collect();
        let plant = Plant::new(
            Arm::new(&heavy, GRAVITY_M_S2),
            &[MOTOR, MOTOR],
            InputKind::Voltage,
            Disturbance::None,
            15.0,
        );
        let mut x = plant.initial_state(0.0);
        x.q[0] = std::f64::consts::FRAC_PI_2;
        let v = 10.0;
        let mut u = JVec::zeros();
        u[0] = v;
        let tau = MOTOR.inductance_h / MOTOR.resistance_ohm;
        let i_ss = v / MOTOR.resistance_ohm;
        let dt = tau / 100.0;
        let mut t = 0.0;
        for (periods, expected) in [(100, 1.0 - (-1.0f64).exp()), (200, 1.0 - (-3.0f64).exp())] {
            for _ in 0..periods {
                plant.step(&mut x, t, dt, 1, &u);
                t += dt;
            }
            let ratio = x.ia[0] / i_ss;
            assert!(
                (ratio - expected).abs() < 1e-4,
                "I/I_ss = {ratio} at t = {t}, expected {expected}"
            );
        }
        // Joint 2 has no voltage; only the (tiny) back-EMF of its coupled motion drives it.
        assert!(
            x.ia[1].abs() < 1e-4 * i_ss,
            "joint 2 had no voltage: {}",
            x.ia[1]
        );
    }
}
