"""A Python law's warm spares prepared into a running realtime stack
(`supervisor swap --exec EXE --prepare`, issue 38), and a swap that takes one.

Such a spare is started while the loop runs, from the supervisor's starter thread in the idle
class. In charge, it used to stay there and, beside the next spare's interpreter start, missed
20 periods and was declared failed; then, at nice 0 on the core it happened to start on,
most of its periods were held to the forward deadline and 1 run in 2 had both laws declared
failed. The Python SDK now sets its own class, as the Rust one does (root only: an
unprivileged process cannot leave the idle class): nice 0 once started, the idle class while
it shadows, and once the roster names it in charge the run's class — SCHED_FIFO one priority
below the chain's where the run has one (an interpreter's 250-µs answers must not hold the
supervisor or the plant) — on a core of its own per joint, the odd joint's on the chain's.

Run from the repository root after ``cargo test --workspace``, with the venv's python first
on PATH."""

import json
import os
import tempfile
import time
import unittest

from stackrun import PYTHON_LAW_RUN_HZ, ROOT, assert_completed_clean, start_realtime, supervisor

PBVC1_PY = os.path.join(ROOT, "examples", "python", "pbvc1.py")


class Prepare(unittest.TestCase):
    def test_prepared_python_spares_carry_swaps_and_take_the_runs_class_on_cores_of_their_own(self):
        d = tempfile.mkdtemp(prefix="edrm-py-prepare-")
        out_dir = os.path.join(d, "run")
        run_id = f"py{os.getpid() % 100000}prep"
        # At PYTHON_LAW_RUN_HZ: what is tested here (the prepare, the swaps from warm
        # spares, the class and core in charge) does not depend on the rate (stackrun
        # says why not faster).
        run = start_realtime(run_id, out_dir, 8, "--rate-hz", str(PYTHON_LAW_RUN_HZ))
        try:
            built_in = self.in_charge(run_id)
            prep = supervisor("swap", "--run-id", run_id, "--exec", PBVC1_PY, "--prepare", "2")
            self.assertEqual(prep.returncode, 0, prep.stderr)
            self.assertIn(f"2 warm spares of {PBVC1_PY} (law pbvc1) ready", prep.stdout)
            for joint in ("0", "1"):
                swap = supervisor("swap", "--run-id", run_id, "--joint", joint, "--exec", PBVC1_PY)
                self.assertEqual(swap.returncode, 0, swap.stderr)
                self.assertIn("(a warm spare", swap.stdout)
            for c in self.controllers(run_id):
                self.assertRegex(c["name"], r"\.r\d+$", "the swapped-in spares are in charge")
            with open(os.path.join(out_dir, "config.json")) as f:
                rt = json.load(f)["rt"]
            in_charge = self.settled(run_id, rt)
        finally:
            out, err = run.communicate(timeout=60)
        # No controller death, no fallback: the run completed clean (or its one fault is
        # the host's misses).
        assert_completed_clean(self, run, err, out_dir)
        with open(os.path.join(out_dir, "events.log")) as f:
            events = f.read()
        # Joint 1's law beside the plant, on the chain's core, where the built-in
        # controllers of this one-core run all ran; joint 0's on another core.
        self.assertEqual(built_in[0][3], built_in[1][3], "the built-in controllers share one core")
        self.assertEqual(in_charge[1][3], built_in[1][3], "joint 1's Python law on the chain's core")
        if (os.cpu_count() or 1) > 1:
            self.assertNotEqual(in_charge[0][3], in_charge[1][3], "the Python laws on cores of their own")
        if os.geteuid() == 0:
            for joint, (policy, rtprio, nice, _) in in_charge.items():
                self.assertTrue(self.as_expected(rt, policy, rtprio, nice), f"joint {joint}: {in_charge}: {events}")

    @staticmethod
    def as_expected(rt: dict, policy: int, rtprio: int, nice: int) -> bool:
        """Whether a Python law in charge has the class the SDK takes in a run whose
        ``rt`` section is ``rt``: SCHED_FIFO (1) one below the run's priority, or the
        normal class (0) at the run's nice (or 0, where that is refused)."""
        prio = rt.get("fifo_priority")
        if prio is not None:
            return (policy, rtprio) == (1, prio - 1)
        return policy == 0 and nice in (rt.get("nice", 0), 0)

    def settled(self, run_id: str, rt: dict) -> dict[int, tuple[int, int, int, str]]:
        """``in_charge`` once every law shows the expected class, or after 2 s (a law
        lifted to nice 0 by the supervisor at its takeover takes its class at its next
        answer, a period later): the caller's assertions then say what it was."""
        deadline = time.monotonic() + 2.0
        while True:
            found = self.in_charge(run_id)
            done = os.geteuid() != 0 or all(self.as_expected(rt, p, r, n) for p, r, n, _ in found.values())
            if done or time.monotonic() > deadline:
                return found
            time.sleep(0.05)

    def in_charge(self, run_id: str) -> dict[int, tuple[int, int, int, str]]:
        """Each joint's controller in charge: its (scheduling policy, realtime priority,
        nice, allowed cores), read from /proc while the run lasts."""
        found = {}
        for c in self.controllers(run_id):
            with open(f"/proc/{c['pid']}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            with open(f"/proc/{c['pid']}/status") as f:
                cpus = next(line.split()[1] for line in f if line.startswith("Cpus_allowed_list:"))
            # proc_pid_stat(5): nice is field 19, rt_priority 40, policy 41 (counted
            # from 1; 2 fields precede the split).
            found[int(c["joint"])] = (int(fields[38]), int(fields[37]), int(fields[16]), cpus)
        return found

    def controllers(self, run_id: str) -> list[dict]:
        """The controllers in charge, as ``status --json`` lists them."""
        st = supervisor("status", "--run-id", run_id, "--json")
        self.assertEqual(st.returncode, 0, st.stderr)
        return [c for c in json.loads(st.stdout)["controllers"] if c["role"] == "active"]

if __name__ == "__main__":
    unittest.main()
