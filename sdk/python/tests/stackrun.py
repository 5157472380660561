"""What the tests that drive the stack's binaries share: where the binaries are, a
realtime run started and waited for until it answers, and a `supervisor` call.

Run from the repository root after ``cargo test --workspace`` (``EDRM_BIN_DIR`` names
another directory of the stack's binaries), with the venv's python first on PATH."""

import os
import subprocess
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
BIN = os.environ.get("EDRM_BIN_DIR", os.path.join(ROOT, "target", "debug"))
SUPERVISOR = os.path.join(BIN, "supervisor")


def supervisor(*args: str, timeout: float = 60) -> "subprocess.CompletedProcess[str]":
    """``supervisor ARGS``, its output captured as text."""
    return subprocess.run([SUPERVISOR, *args], capture_output=True, text=True, timeout=timeout)


def start_realtime(run_id: str, out_dir: str, seconds: float) -> "subprocess.Popen[str]":
    """A quiet realtime run of ``seconds``, returned once it answers ``status`` (exit 2
    while it starts; at most 30 s)."""
    run = subprocess.Popen(
        [SUPERVISOR, "run", "--run-id", run_id, "--duration", str(seconds), "--out", out_dir, "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 30
    while subprocess.run([SUPERVISOR, "status", "--run-id", run_id], capture_output=True).returncode != 0:
        if time.monotonic() > deadline or run.poll() is not None:
            run.kill()
            _, err = run.communicate(timeout=60)
            raise AssertionError(f"the stack did not come up: {err[-2000:]}")
        time.sleep(0.1)
    return run
