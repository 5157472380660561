"""The README's Python law, as the README writes it: copied out of README.md, made
executable and swapped into a running realtime stack with the README's command line.

Run from the repository root after ``cargo test --workspace`` (or ``cargo build
--workspace``), with the venv's python first on PATH (the law's ``#!/usr/bin/env
python3`` must find ``edrm``)."""

import os
import subprocess
import tempfile
import time
import unittest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
BIN = os.environ.get("EDRM_BIN_DIR", os.path.join(ROOT, "target", "debug"))
SUPERVISOR = os.path.join(BIN, "supervisor")


def readme_python_block() -> str:
    """The README's first ```python block."""
    with open(os.path.join(ROOT, "README.md")) as f:
        text = f.read()
    return text.split("```python\n", 1)[1].split("```", 1)[0]


class Readme(unittest.TestCase):
    def test_the_readmes_python_law_swaps_into_a_running_stack_as_written(self):
        d = tempfile.mkdtemp(prefix="edrm-py-readme-")
        law = os.path.join(d, "p.py")
        with open(law, "w") as f:
            f.write(readme_python_block())
        os.chmod(law, 0o755)
        run_id = f"py{os.getpid() % 100000}readme"
        run = subprocess.Popen(
            [SUPERVISOR, "run", "--run-id", run_id, "--duration", "8", "--out", os.path.join(d, "run"), "--quiet"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            # The stack answers `status` once its loop runs (exit 2 while it starts).
            deadline = time.monotonic() + 30
            while subprocess.run([SUPERVISOR, "status", "--run-id", run_id], capture_output=True).returncode != 0:
                self.assertLess(time.monotonic(), deadline, "the stack did not come up")
                time.sleep(0.1)
            # The README's command: `$S swap --run-id demo --joint 1 --exec ./p.py --gains kp=250`.
            swap = subprocess.run(
                [SUPERVISOR, "swap", "--run-id", run_id, "--joint", "1", "--exec", law, "--gains", "kp=250"],
                capture_output=True,
                text=True,
                timeout=60,
            )
            self.assertEqual(swap.returncode, 0, swap.stderr)
            self.assertIn("(p-bias) in charge", swap.stdout)
        finally:
            out, err = run.communicate(timeout=60)
        self.assertEqual(run.returncode, 0, err[-2000:])

    def test_the_readmes_python_law_runs_from_the_start_with_only_its_executable_set(self):
        # `joints[0].exec` alone: the joint's law comes from the executable's --describe.
        d = tempfile.mkdtemp(prefix="edrm-py-readme-exec-")
        law = os.path.join(d, "p.py")
        with open(law, "w") as f:
            f.write(readme_python_block())
        os.chmod(law, 0o755)
        run = subprocess.run(
            [SUPERVISOR, "run", "--mode", "lockstep", "--duration", "1", "--rms-from", "0",
             "--out", os.path.join(d, "run"), "--set", f'joints[0].exec="{law}"'],
            capture_output=True,
            text=True,
            timeout=120,
        )
        self.assertEqual(run.returncode, 0, run.stderr[-2000:])
        self.assertIn('joints[0].law = "p-bias", the law joints[0].exec runs', run.stdout)
        self.assertIn("completed: p-bias+pbvc1 tracking", run.stdout)


if __name__ == "__main__":
    unittest.main()
