"""The stack's URDF arm (``model::urdf``, ``model::spatial``) against Pinocchio on the
same URDFs, the UR5 and the Franka Panda of example-robot-data and the stack's own
``examples/robots/ur5.urdf`` and ``panda.urdf`` (issue 42).

At 1 000 random states of each (q uniform in ±π, q̇ uniform in ±2 rad/s): M(q),
C(q, q̇) q̇ and G(q) agree to 1e-9 relative (the largest difference over a quantity's
entries against its largest entry); from 5 random states, 2 s of free motion (no torque,
RK4 at 1 kHz in both) end within 1e-9 rad — or, where the motion is so sensitive that
Pinocchio's own two forward dynamics (ABA, and CRBA with a linear solve) end further apart
than that, within 10 × their spread (measured: the Panda's spread reaches 3e-6 rad from
some starts; the UR5 stays within 1e-9). The Panda's fingers (prismatic) are locked at
0 in both: the stack's reader merges them into the hand, Pinocchio's reduced model does
the same. The Rust side is ``target/debug/dynamics`` (built by ``cargo test
--workspace``)."""

import json
import os
import subprocess
import unittest

import numpy as np
import pinocchio as pin

from stackrun import BIN

ROBOTS = os.path.abspath(
    os.path.join(os.path.dirname(pin.__file__), "..", "..", "..", "..", "share", "example-robot-data", "robots")
)
URDFS = {
    "ur5": os.path.join(ROBOTS, "ur_description", "urdf", "ur5_robot.urdf"),
    "panda": os.path.join(ROBOTS, "panda_description", "urdf", "panda.urdf"),
    # The stack's own example arm (examples/ur5-pbvc1.toml), written for this repository.
    "ur5-example": os.path.join(os.path.dirname(__file__), "..", "..", "..", "examples", "robots", "ur5.urdf"),
    "panda-example": os.path.join(os.path.dirname(__file__), "..", "..", "..", "examples", "robots", "panda.urdf"),
}
STATES = 1000
REL = 1e-9


def rust(urdf: str, lines: list[dict[str, list[float]]], *flags: str) -> tuple[dict, list[dict]]:
    """The dynamics binary's header and its answer to each state."""
    out = subprocess.run(
        [os.path.join(BIN, "dynamics"), urdf, *flags],
        input="".join(json.dumps(x) + "\n" for x in lines),
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    ).stdout.splitlines()
    return json.loads(out[0]), [json.loads(x) for x in out[1:]]


def pinocchio_model(urdf: str, locked: list[str]) -> pin.Model:
    full = pin.buildModelFromUrdf(urdf)
    ids = [full.getJointId(n) for n in locked]
    return pin.buildReducedModel(full, ids, pin.neutral(full)) if ids else full


def rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def free_motion(model: pin.Model, q: np.ndarray, v: np.ndarray, seconds: float, by_aba: bool = True) -> np.ndarray:
    """``seconds`` of free motion, RK4 at 1 kHz, q̈ by ABA or by CRBA and a solve."""
    data = model.createData()
    tau = np.zeros(model.nv)
    h = 1e-3

    def acc(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        if by_aba:
            return pin.aba(model, data, q, v, tau)
        m = pin.crba(model, data, q)
        m = np.triu(m) + np.triu(m, 1).T
        return np.linalg.solve(m, -pin.nonLinearEffects(model, data, q, v))

    for _ in range(round(seconds / h)):
        k1q, k1v = v, acc(q, v)
        k2q, k2v = v + k1v * h / 2, acc(q + k1q * h / 2, v + k1v * h / 2)
        k3q, k3v = v + k2v * h / 2, acc(q + k2q * h / 2, v + k2v * h / 2)
        k4q, k4v = v + k3v * h, acc(q + k3q * h, v + k3v * h)
        q = q + (k1q + 2 * k2q + 2 * k3q + k4q) * h / 6
        v = v + (k1v + 2 * k2v + 2 * k3v + k4v) * h / 6
    return q


class UrdfDynamics(unittest.TestCase):
    def check(self, name: str, joints: int) -> None:
        urdf = URDFS[name]
        rng = np.random.default_rng(42)
        states = [
            {"q": list(rng.uniform(-np.pi, np.pi, joints)), "qd": list(rng.uniform(-2, 2, joints))}
            for _ in range(STATES)
        ]
        head, answers = rust(urdf, states)
        self.assertEqual(len(head["joints"]), joints, head)
        model = pinocchio_model(urdf, head["locked"])
        self.assertEqual([model.names[i] for i in range(1, model.njoints)], head["joints"])
        data = model.createData()
        worst = {"M": 0.0, "cqd": 0.0, "g": 0.0}
        for s, a in zip(states, answers, strict=True):
            q, v = np.array(s["q"]), np.array(s["qd"])
            m = pin.crba(model, data, q)
            m = np.triu(m) + np.triu(m, 1).T
            g = pin.computeGeneralizedGravity(model, data, q).copy()
            cqd = pin.rnea(model, data, q, v, np.zeros(joints)) - g
            for key, ref in (("M", m), ("cqd", cqd), ("g", g)):
                worst[key] = max(worst[key], rel(np.array(a[key]), ref))
        for key, err in worst.items():
            self.assertLessEqual(err, REL, f"{name}: {key} differs by {err:.2e} relative at worst")
        starts = [{"q": list(rng.uniform(-1, 1, joints)), "qd": list(rng.uniform(-0.5, 0.5, joints))} for _ in range(5)]
        _, ends = rust(urdf, starts, "--free", "2")
        for s, e in zip(starts, ends, strict=True):
            q0, v0 = np.array(s["q"]), np.array(s["qd"])
            ref = free_motion(model, q0, v0, 2.0)
            spread = float(np.max(np.abs(free_motion(model, q0, v0, 2.0, by_aba=False) - ref)))
            diff = float(np.max(np.abs(np.array(e["q"]) - ref)))
            bound = max(1e-9, 10 * spread)
            self.assertLessEqual(
                diff, bound, f"{name}: free motion ends {diff:.2e} rad apart (Pinocchio's own spread {spread:.2e})"
            )

    def test_the_ur5_agrees_with_pinocchio(self) -> None:
        self.check("ur5", 6)

    def test_the_examples_ur5_agrees_with_pinocchio(self) -> None:
        self.check("ur5-example", 6)

    def test_the_examples_panda_agrees_with_pinocchio(self) -> None:
        self.check("panda-example", 7)

    def test_the_panda_agrees_with_pinocchio(self) -> None:
        self.check("panda", 7)


if __name__ == "__main__":
    unittest.main()
