//! The supervisor's command limits: every command is clamped to its joint's bound and
//! every clamped sample is counted, so no clamping is ever silent.

use edrm_config::MAX_JOINTS;

/// Symmetric per-joint limits with clamp counters.
#[derive(Debug, Clone)]
pub struct Limiter {
    // Configuration
    /// Bound per joint, in the plant input's unit [V] or [N·m]
    bound: [f64; MAX_JOINTS],
    // Internal state
    /// Samples clamped, per joint
    clamped: [u64; MAX_JOINTS],
}

impl Limiter {
    /// Limits `bound[j]` for each joint.
    pub fn new(bound: &[f64]) -> Self {
        let mut b = [f64::INFINITY; MAX_JOINTS];
        b[..bound.len()].copy_from_slice(bound);
        Limiter {
            bound: b,
            clamped: [0; MAX_JOINTS],
        }
    }

    /// The command that may reach the plant: `cmd` clamped to ±bound, the clamp counted.
    /// A NaN command is the validator's business, not the limiter's; here it maps to 0.
    pub fn apply(&mut self, joint: usize, cmd: f64) -> f64 {
        let b = self.bound[joint];
        let out = if cmd.is_nan() { 0.0 } else { cmd.clamp(-b, b) };
        if out != cmd {
            self.clamped[joint] += 1;
        }
        out
    }

    /// Samples clamped so far, for the first `joints` joints.
    pub fn clamped(&self, joints: usize) -> &[u64] {
        &self.clamped[..joints]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamps_voltage_above_limit_and_counts_it() {
        let mut l = Limiter::new(&[10.0, 5.0]);
        assert_eq!(l.apply(0, 12.0), 10.0);
        assert_eq!(l.apply(0, -10.5), -10.0);
        assert_eq!(l.apply(0, 9.99), 9.99);
        assert_eq!(l.apply(1, 5.0), 5.0);
        assert_eq!(l.apply(1, f64::INFINITY), 5.0);
        assert_eq!(l.clamped(2), &[2, 1]);
    }
}
