//! The external disturbance φ(t) of Assumption 2, injected at every motor input (or at
//! every joint torque in torque mode). Fig. 4 of the paper, a chirp, is missing from the
//! text, so its amplitude and frequencies are parameters.

use edrm_config::config::Disturbance;
use std::f64::consts::PI;

/// φ(t) for a run of length `duration_s` [V] (or [N·m] in torque mode).
///
/// The chirp is linear in frequency: φ(t) = A sin(2π (f0 t + (f1 − f0) t² / (2 T))),
/// whose instantaneous frequency f0 + (f1 − f0) t / T sweeps from f0 at t = 0 to f1 at
/// t = T.
pub fn phi(d: &Disturbance, t_s: f64, duration_s: f64) -> f64 {
    match *d {
        Disturbance::None => 0.0,
        Disturbance::Chirp {
            amplitude,
            f0_hz,
            f1_hz,
        } => {
            let phase = f0_hz * t_s + (f1_hz - f0_hz) * t_s * t_s / (2.0 * duration_s);
            amplitude * (2.0 * PI * phase).sin()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chirp_sweeps_from_f0_to_f1() {
        let d = Disturbance::Chirp {
            amplitude: 2.0,
            f0_hz: 1.0,
            f1_hz: 5.0,
        };
        let t_end = 10.0;
        // Count zero crossings in the first and the last second: 2 f per second.
        let crossings = |from: f64| {
            let mut n = 0;
            let mut prev = phi(&d, from, t_end);
            for k in 1..=100_000 {
                let x = phi(&d, from + k as f64 * 1e-5, t_end);
                if (x > 0.0) != (prev > 0.0) {
                    n += 1;
                }
                prev = x;
            }
            n
        };
        // Mean frequency over [0, 1] is 1.2 Hz, over [9, 10] 4.8 Hz.
        assert!((crossings(0.0) - 2i32).abs() <= 1, "{}", crossings(0.0));
        assert!((crossings(9.0) - 10i32).abs() <= 1, "{}", crossings(9.0));
        let peak = (0..100_000)
            .map(|k| phi(&d, k as f64 * 1e-4, t_end).abs())
            .fold(0.0, f64::max);
        assert!((peak - 2.0).abs() < 1e-3 && peak <= 2.0);
        assert_eq!(phi(&Disturbance::None, 3.0, t_end), 0.0);
    }
}
