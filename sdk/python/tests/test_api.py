"""The public API of ``edrm``, function by function, without a stack: the references,
a law's defaults, descriptions and their gains, a law's set-up and ``run``'s refusals."""

import contextlib
import io
import json
import math
import re
import signal
import unittest

import edrm
from edrm.controller import PROTOCOL


def numeric_derivative(f, t, h=1e-6):
    return (f(t + h) - f(t - h)) / (2 * h)


ABOUT = edrm.Description(
    "p-test",
    "V = −kp e",
    [edrm.Gain("kp", "V/rad", 200.0, 0.0, 1e4), edrm.Gain("ki", "V/(rad·s)", 0.0)],
)


class References(unittest.TestCase):
    def test_regulation_is_1_minus_exp_and_its_derivatives_match(self):
        r = edrm.reference("regulation", 0.0)
        self.assertEqual((r.q_rad, r.qd_rad_s, r.qdd_rad_s2), (0.0, 2.0, -4.0))
        for t in (0.1, 0.7, 3.0):
            q = lambda s: edrm.reference("regulation", s).q_rad  # noqa: E731
            qd = lambda s: edrm.reference("regulation", s).qd_rad_s  # noqa: E731
            self.assertAlmostEqual(edrm.reference("regulation", t).q_rad, 1 - math.exp(-2 * t), places=15)
            self.assertAlmostEqual(numeric_derivative(q, t), edrm.reference("regulation", t).qd_rad_s, places=6)
            self.assertAlmostEqual(numeric_derivative(qd, t), edrm.reference("regulation", t).qdd_rad_s2, places=5)

    def test_tracking_is_1_minus_cos_and_its_derivatives_match(self):
        self.assertEqual(edrm.reference("tracking", 0.0).q_rad, 0.0)
        self.assertAlmostEqual(edrm.reference("tracking", 10.0).q_rad, 2.0, places=15)
        for t in (0.5, 4.0, 13.0):
            q = lambda s: edrm.reference("tracking", s).q_rad  # noqa: E731
            qd = lambda s: edrm.reference("tracking", s).qd_rad_s  # noqa: E731
            self.assertAlmostEqual(numeric_derivative(q, t), edrm.reference("tracking", t).qd_rad_s, places=6)
            self.assertAlmostEqual(numeric_derivative(qd, t), edrm.reference("tracking", t).qdd_rad_s2, places=5)

    def test_an_unknown_scenario_is_refused_by_name(self):
        with self.assertRaisesRegex(ValueError, "unknown scenario 'chirp'"):
            edrm.reference("chirp", 0.0)


class Laws(unittest.TestCase):
    def test_a_law_has_no_state_by_default_and_must_step(self):
        # A law without `step` cannot be made (Law is an ABC, `step` abstract).
        with self.assertRaises(TypeError):
            edrm.Law()  # type: ignore[abstract]

        class Zero(edrm.Law):
            def step(self, x: edrm.JointInput) -> float:
                return 0.0

        law = Zero()
        self.assertEqual(law.export_state(), [0.0, 0.0, 0.0, 0.0])
        self.assertIsNone(law.import_state([1.0, 2.0, 3.0, 4.0]))
        self.assertIsNone(law.shift_estimate(0.5))
        self.assertEqual(law.step(edrm.JointInput(0.0, 0.0, 0.0, 0.0)), 0.0)

    def test_a_joint_input_names_its_fields_with_their_units(self):
        x = edrm.JointInput(t_s=1.0, q_rad=0.5, qd_rad_s=-0.1, applied_v=3.0)
        self.assertEqual(x._fields, ("t_s", "q_rad", "qd_rad_s", "applied_v"))
        self.assertEqual(tuple(x), (1.0, 0.5, -0.1, 3.0))


class Descriptions(unittest.TestCase):
    def test_a_description_prints_what_the_supervisor_reads(self):
        d = json.loads(ABOUT.to_json())
        self.assertEqual(d["protocol"], PROTOCOL)
        self.assertEqual((d["name"], d["equation"], d["spares"]), ("p-test", "V = −kp e", True))
        self.assertEqual([g["name"] for g in d["gains"]], ["kp", "ki"])
        self.assertEqual(d["gains"][0], {"name": "kp", "unit": "V/rad", "default": 200.0, "min": 0.0, "max": 1e4})

    def test_gains_are_the_configured_ones_then_the_defaults_then_the_overrides(self):
        self.assertEqual(ABOUT.gains_with("", {}), {"kp": 200.0, "ki": 0.0})
        self.assertEqual(ABOUT.gains_with("", {"kp": 150}), {"kp": 150.0, "ki": 0.0})
        self.assertEqual(ABOUT.gains_with(" kp = 300 , ,ki=2", {"kp": 150}), {"kp": 300.0, "ki": 2.0})

    def test_a_bad_gain_is_refused_with_what_was_wrong(self):
        for spec, says in [
            ("kp", "expected NAME=VALUE"),
            ("kp=fast", "'fast' is not a number"),
            ("kp=nan", "must be a finite number"),
            ("kp=inf", "must be a finite number"),
            ("kd=1", "gain 'kd' does not exist for law p-test (its gains: kp, ki)"),
            ("kp=-1", "gain kp = -1 of law p-test is outside its range [0, 10000] V/rad"),
        ]:
            with self.subTest(spec=spec), self.assertRaisesRegex(ValueError, re.escape(says)):
                ABOUT.gains_with(spec, {})


class Setups(unittest.TestCase):
    def test_a_setup_gives_the_period_the_scenario_and_the_gains(self):
        s = edrm.Setup({"rate_hz": 1000, "scenario": "tracking"}, 1, {"kp": 250.0})
        self.assertEqual(s.period_s, 1.0 / 1000.0)
        self.assertEqual(s.scenario, "tracking")
        self.assertEqual(s.gain("kp"), 250.0)
        with self.assertRaises(KeyError):
            s.gain("kd")


class Run(unittest.TestCase):
    def tearDown(self):
        # `run` installs its SIGTERM/SIGINT handlers: give the test runner its own back.
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)

    def test_run_describes_the_law_and_builds_nothing(self):
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            code = edrm.run(ABOUT, lambda s: self.fail("built a law for --describe"), ["--describe"])
        self.assertEqual(code, 0)
        self.assertEqual(json.loads(out.getvalue()), json.loads(ABOUT.to_json()))

    def test_run_refuses_another_law_and_a_start_without_the_supervisors_config(self):
        for argv, says in [
            (["--config", "c.json", "--law", "pbvc1"], "started for law 'pbvc1', but this controller runs law 'p-test'"),
            (["--joint", "1"], "--config is needed (the supervisor starts controllers with it)"),
        ]:
            err = io.StringIO()
            with self.subTest(argv=argv), contextlib.redirect_stderr(err):
                code = edrm.run(ABOUT, lambda s: self.fail("built a law it refused"), argv)
            self.assertEqual(code, 2)
            self.assertIn(f"controller p-test (joint {argv[1] if argv[0] == '--joint' else 0}, instance 0): error: {says}", err.getvalue())


class Placement(unittest.TestCase):
    """Where a Python law in charge runs (``controller._controller_cpus``): a core of its
    own per joint, the odd joints' on the chain's (the machine's last) core."""

    def test_a_joint_takes_its_explicit_core_else_the_split_placements(self):
        from edrm.controller import _configured_cores, _controller_cpus

        chain = _configured_cores() - 1
        other = max(chain - 1, 0)
        base = {"mode": "realtime", "wake": "blocking", "rate_hz": 1000, "rt": {"placement": "auto"}}
        for placement in ("auto", "one-core", "split"):
            cfg = {**base, "rt": {"placement": placement}}
            with self.subTest(placement=placement):
                self.assertEqual([_controller_cpus(cfg, j) for j in range(4)], [{other}, {chain}, {other}, {chain}])
        explicit = {**base, "rt": {"placement": "one-core", "controller_cpus": [5, 3]}}
        self.assertEqual([_controller_cpus(explicit, j) for j in range(3)], [{5}, {3}, {5}])

    def test_a_run_that_leaves_its_controllers_to_the_scheduler_pins_no_law(self):
        from unittest import mock

        from edrm.controller import LAUNCH_CPUS_ENV, _controller_cpus

        for cfg in (
            {"mode": "lockstep", "wake": "blocking", "rate_hz": 1000, "rt": {"placement": "auto"}},
            {"mode": "realtime", "wake": "poll", "rate_hz": 1000, "rt": {"placement": "auto"}},
            {"mode": "realtime", "wake": "spin", "rate_hz": 1000, "rt": {"placement": "one-core"}},
            {"mode": "realtime", "wake": "blocking", "rate_hz": 1000, "rt": {"placement": "os"}},
        ):
            with self.subTest(cfg=cfg), mock.patch.dict("os.environ", {LAUNCH_CPUS_ENV: ""}):
                # The launch's cores (none given here), so no pinning.
                self.assertIsNone(_controller_cpus(cfg, 0))
            with self.subTest(cfg=cfg, launch="0"), mock.patch.dict("os.environ", {LAUNCH_CPUS_ENV: "0"}):
                self.assertEqual(_controller_cpus(cfg, 0), {0})


if __name__ == "__main__":
    unittest.main()
