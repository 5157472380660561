"""The paper's references with analytic derivatives, as ``laws/src/trajectory.rs`` (same
arithmetic in the same order, so a Python law sees the same bits as a Rust one)."""

import math
from typing import NamedTuple


class Reference(NamedTuple):
    q_rad: float
    """q_d [rad]"""
    qd_rad_s: float
    """q̇_d [rad/s]"""
    qdd_rad_s2: float
    """q̈_d [rad/s²]"""


def reference(scenario: str, t_s: float) -> Reference:
    """Regulation q_d = 1 − e^(−2t); tracking q_d = 1 − cos(πt/10)."""
    if scenario == "regulation":
        e = math.exp(-2.0 * t_s)
        return Reference(1.0 - e, 2.0 * e, -4.0 * e)
    if scenario == "tracking":
        w = math.pi / 10.0
        s, c = math.sin(w * t_s), math.cos(w * t_s)
        return Reference(1.0 - c, w * s, w * w * c)
    raise ValueError(f"unknown scenario {scenario!r}")
