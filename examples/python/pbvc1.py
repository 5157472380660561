#!/usr/bin/env python3
"""Law (24)/(25) of the paper, the first-order PBVC, as a Python controller of the stack.

    V = q̇_d + δ̂₁ − K e,   dδ̂₁/dt = −Γ⁻¹ e,   e = q − q_d

The same arithmetic in the same order as ``laws/src/pbvc1.rs``, so a run with this law
on a joint gives the Rust law's trace, and it exports the same state (δ̂₁, the last
output): a swap between the two imports it, bit for bit. Its name is the built-in
``pbvc1``, so its gains are the run configuration's (``joints[j].gains.pbvc1``).

    supervisor swap --run-id RUN --joint 0 --exec examples/python/pbvc1.py
"""

import math
import sys

import edrm


class Pbvc1(edrm.Law):
    def __init__(self, k: float, gamma: float, scenario: str, dt_s: float):
        self.k, self.gamma, self.scenario, self.dt_s = k, gamma, scenario, dt_s
        self.delta_hat_v = 0.0  # δ̂₁ [V]
        self.last_v = math.nan  # the previous output [V]

    def step(self, x: edrm.JointInput) -> float:
        r = edrm.reference(self.scenario, x.t_s)
        e = x.q_rad - r.q_rad
        v = r.qd_rad_s + self.delta_hat_v - self.k * e  # (24)
        d = -self.dt_s * e / self.gamma  # (25), forward Euler
        # Anti-windup: no update that drives a clamped output further into the limit.
        blocked = (x.applied_v < self.last_v and d > 0.0) or (x.applied_v > self.last_v and d < 0.0)
        if not blocked:
            self.delta_hat_v += d
        self.last_v = v
        return v

    def export_state(self):
        return [self.delta_hat_v, self.last_v, 0.0, 0.0]

    def import_state(self, values):
        self.delta_hat_v, self.last_v = values[0], values[1]

    def shift_estimate(self, dv_v: float) -> None:
        self.delta_hat_v += dv_v
        self.last_v += dv_v


ABOUT = edrm.Description(
    "pbvc1",
    "(24) V = q̇_d + δ̂₁ − K e, (25) dδ̂₁/dt = −Γ⁻¹ e",
    [edrm.Gain("k", "V/rad", 150.0, 0.0, 1e6), edrm.Gain("gamma", "rad·s/V", 0.0013, 1e-12, 1e6)],
)

if __name__ == "__main__":
    sys.exit(edrm.run(ABOUT, lambda s: Pbvc1(s.gain("k"), s.gain("gamma"), s.scenario, s.period_s)))
