"""The README's Python law, as the README writes it: copied out of README.md, made
executable and swapped into a running realtime stack with the README's command line.

Run from the repository root after ``cargo test --workspace`` (or ``cargo build
--workspace``), with the venv's python first on PATH (the law's ``#!/usr/bin/env
python3`` must find ``edrm``)."""

import os
import tempfile
import unittest

from stackrun import PYTHON_LAW_RUN_HZ, ROOT, assert_completed_clean, start_realtime, supervisor


def readme_python_block() -> str:
    """The README's first ```python block."""
    with open(os.path.join(ROOT, "README.md")) as f:
        text = f.read()
    return text.split("```python\n", 1)[1].split("```", 1)[0]


def readme_law(d: str) -> str:
    """The README's Python law written into ``d`` as an executable ``p.py``."""
    law = os.path.join(d, "p.py")
    with open(law, "w") as f:
        f.write(readme_python_block())
    os.chmod(law, 0o755)
    return law


class Readme(unittest.TestCase):
    def test_the_readmes_python_law_swaps_into_a_running_stack_as_written(self):
        d = tempfile.mkdtemp(prefix="edrm-py-readme-")
        law = readme_law(d)
        run_id = f"py{os.getpid() % 100000}readme"
        # At PYTHON_LAW_RUN_HZ (the README's run is the default 1 kHz): the law and the
        # command are what is tested (stackrun says why not faster).
        run = start_realtime(run_id, os.path.join(d, "run"), 8, "--rate-hz", str(PYTHON_LAW_RUN_HZ))
        try:
            # The README's command: `$S swap --run-id demo --joint 1 --exec ./p.py --gains kp=250`.
            swap = supervisor("swap", "--run-id", run_id, "--joint", "1", "--exec", law, "--gains", "kp=250")
            self.assertEqual(swap.returncode, 0, swap.stderr)
            self.assertIn("(p-bias) in charge", swap.stdout)
        finally:
            out, err = run.communicate(timeout=60)
        assert_completed_clean(self, run, err, os.path.join(d, "run"))

    def test_the_readmes_python_law_runs_from_the_start_with_only_its_executable_set(self):
        # `joints[0].exec` alone: the joint's law comes from the executable's --describe.
        d = tempfile.mkdtemp(prefix="edrm-py-readme-exec-")
        law = readme_law(d)
        run = supervisor(
            "run", "--mode", "lockstep", "--duration", "1", "--rms-from", "0",
            "--out", os.path.join(d, "run"), "--set", f'joints[0].exec="{law}"',
            timeout=120,
        )
        self.assertEqual(run.returncode, 0, run.stderr[-2000:])
        self.assertIn('joints[0].law = "p-bias", the law joints[0].exec runs', run.stdout)
        self.assertIn("healthy: p-bias+pbvc1 tracking", run.stdout)


if __name__ == "__main__":
    unittest.main()
