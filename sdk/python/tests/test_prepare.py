"""A Python law's warm spares prepared into a running realtime stack
(`supervisor swap --exec EXE --prepare`, issue 38), and a swap that takes one.

Such a spare is started while the loop runs, from the supervisor's starter thread in the idle
class. In charge, it used to stay there and, beside the next spare's interpreter start, missed
20 periods and was declared failed. The Python SDK now sets its own class, as the Rust one
does (root only: an unprivileged process cannot leave the idle class): back to nice 0 once
started, the idle class while it shadows, nice 0 again once the roster names it in charge —
so the supervisor's own lift (an event "ran quieter than nice 0 in charge") never has to.

Run from the repository root after ``cargo test --workspace``, with the venv's python first
on PATH."""

import json
import os
import tempfile
import unittest

from stackrun import ROOT, assert_completed_clean, start_realtime, supervisor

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
            in_charge = self.in_charge_classes(run_id)
        finally:
            out, err = run.communicate(timeout=60)
        # No controller death, no fallback: the run completed clean (or its one fault is
        # the host's misses).
        assert_completed_clean(self, run, err, out_dir)
        with open(os.path.join(out_dir, "events.log")) as f:
            events = f.read()
        self.assertNotIn("ran quieter than nice 0 in charge", events)
        if os.geteuid() == 0:
            # (policy, nice) of each joint's controller in charge, the new spares: the
            # normal class (0) at nice 0, set by the SDK itself.
            self.assertEqual(in_charge, {0: (0, 0), 1: (0, 0)}, events)

    def in_charge_classes(self, run_id: str) -> dict[int, tuple[int, int]]:
        """Each joint's controller in charge: its (scheduling policy, nice), read from
        /proc while the run lasts."""
        st = supervisor("status", "--run-id", run_id, "--json")
        self.assertEqual(st.returncode, 0, st.stderr)
        found = {}
        for c in json.loads(st.stdout)["controllers"]:
            if c["role"] == "active":
                self.assertRegex(c["name"], r"\.r\d+$", "the swapped-in spare is in charge")
                with open(f"/proc/{c['pid']}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
                # stat(5): nice is field 19, policy field 41 (counted from 1; 2 fields
                # precede the split).
                found[int(c["joint"])] = (int(fields[38]), int(fields[16]))
        return found


if __name__ == "__main__":
    unittest.main()
