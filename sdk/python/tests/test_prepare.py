"""A Python law's warm spares prepared into a running realtime stack
(`supervisor swap --exec EXE --prepare`, issue 38), and a swap that takes one.

Such a spare is started while the loop runs, from the supervisor's starter thread in the idle
class, and the Python SDK does not set its own scheduling class: in charge, it used to
stay there and, beside the next spare's interpreter start, missed 20 periods and was declared
failed. The supervisor now lifts it to nice 0 once in charge (root can; said in the events).

Run from the repository root after ``cargo test --workspace``, with the venv's python first
on PATH."""

import os
import tempfile
import unittest

from stackrun import ROOT, start_realtime, supervisor

PBVC1_PY = os.path.join(ROOT, "examples", "python", "pbvc1.py")


class Prepare(unittest.TestCase):
    def test_prepared_python_spares_carry_swaps_and_run_at_nice_0_in_charge(self):
        d = tempfile.mkdtemp(prefix="edrm-py-prepare-")
        out_dir = os.path.join(d, "run")
        run_id = f"py{os.getpid() % 100000}prep"
        run = start_realtime(run_id, out_dir, 8)
        try:
            prep = supervisor("swap", "--run-id", run_id, "--exec", PBVC1_PY, "--prepare", "2")
            self.assertEqual(prep.returncode, 0, prep.stderr)
            self.assertIn(f"2 warm spares of {PBVC1_PY} (law pbvc1) ready", prep.stdout)
            for joint in ("0", "1"):
                swap = supervisor("swap", "--run-id", run_id, "--joint", joint, "--exec", PBVC1_PY)
                self.assertEqual(swap.returncode, 0, swap.stderr)
                self.assertIn("(a warm spare", swap.stdout)
        finally:
            out, err = run.communicate(timeout=60)
        # No controller death, no fallback: the run completed clean (exit 0).
        self.assertEqual(run.returncode, 0, err[-2000:])
        with open(os.path.join(out_dir, "events.log")) as f:
            events = f.read()
        if os.geteuid() == 0:
            for joint in (0, 1):
                self.assertRegex(events, rf"joint {joint}: controller-{joint}\.r\d+ ran quieter than nice 0 in charge .*lifted to nice 0")


if __name__ == "__main__":
    unittest.main()
