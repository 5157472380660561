"""What the tests that drive the stack's binaries share: where the binaries are, a
realtime run started and waited for until it answers, and a `supervisor` call.

Run from the repository root after ``cargo test --workspace`` (``EDRM_BIN_DIR`` names
another directory of the stack's binaries), with the venv's python first on PATH."""

import json
import os
import subprocess
import sys
import time

#: The rate of the realtime runs in which a Python law is in charge [Hz]. What those
#: tests check (a swap, the commands, the protocol, the law's class and cores) does not
#: depend on the rate; how a Python law holds 1 kHz is the benchmarks'
#: (tools/ab_python.sh, tools/py_spares_bench.sh). The supervisor's liveness bound and
#: the plant's watchdog are 20 periods: 200 ms here. Why not faster: this 2-vCPU VM's
#: host takes a vCPU away for tens of milliseconds and charges a Python law, 300 times
#: a Rust law's work per answer, for it (tools/host_cpu_probe.py: up to 19 ms of one
#: 0.7-ms answer, slow runs of 52 ms). At 1 kHz that got a law declared failed in 1 suite
#: run of 7; at 250 Hz a CI run saw a law go 14-20 periods (56-80 ms) without an answer
#: and the plant's watchdog apply 0 V, in both of these tests at once.
PYTHON_LAW_RUN_HZ = 100

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
BIN = os.environ.get("EDRM_BIN_DIR", os.path.join(ROOT, "target", "debug"))
SUPERVISOR = os.path.join(BIN, "supervisor")


def supervisor(*args: str, timeout: float = 60) -> "subprocess.CompletedProcess[str]":
    """``supervisor ARGS``, its output captured as text."""
    return subprocess.run([SUPERVISOR, *args], capture_output=True, text=True, timeout=timeout)


def start_realtime(run_id: str, out_dir: str, seconds: float, *extra: str) -> "subprocess.Popen[str]":
    """A quiet realtime run of ``seconds`` (``extra``: more of `supervisor run`'s
    arguments), returned once it answers ``status`` (exit 2 while it starts; at most
    30 s)."""
    run = subprocess.Popen(
        [SUPERVISOR, "run", "--run-id", run_id, "--duration", str(seconds), "--out", out_dir, "--quiet", *extra],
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


def run_logs(out_dir: str, tail: int = 40) -> str:
    """The run's events and the last lines of each non-empty process log in ``out_dir``:
    what a failed assertion shows, so that a fault seen once (in CI) says what happened."""
    parts = []
    for name in ["events.log"] + sorted(n for n in os.listdir(out_dir) if n.endswith(".log") and n != "events.log"):
        try:
            with open(os.path.join(out_dir, name), errors="replace") as f:
                lines = f.read().splitlines()
        except OSError:
            continue
        if lines:
            parts.append(f"--- {name} (last {min(tail, len(lines))} of {len(lines)} lines)\n" + "\n".join(lines[-tail:]))
    return "\n".join(parts)


def assert_completed_clean(test, run: "subprocess.Popen[str]", err: str, out_dir: str) -> None:
    """The realtime run ``run`` completed with no fault of the stack's: exit 0, or exit 3
    whose one fault is the deadline misses of a host busier than the run's bound (no
    controller death, liveness failure, failover, held or fallback period, watchdog
    period or lost state). How often a loaded 2-vCPU machine misses is the benchmarks'
    to say, not a test's (tests/tests/docs.rs accepts the same); the test says so on
    stderr when it accepts it."""
    if run.returncode == 0:
        return
    test.assertEqual(run.returncode, 3, err[-2000:])
    with open(os.path.join(out_dir, "counters.json")) as f:
        c = json.load(f)
    roles = c["roles"]
    ours = [k for k in ("controller_deaths", "liveness_failures", "failovers", "held_periods", "fallback_periods") if sum(roles[k]) > 0]
    ours += [k for k in ("watchdog_fault_states", "lost_states") if c[k] > 0]
    faults = c["verdict"]["faults"]
    test.assertEqual((ours, len(faults)), ([], 1), f"faults of the stack's own: {faults}\n{run_logs(out_dir)}")
    print(f"\n(accepted: the host missed {100 * c['deadline_miss_fraction']:.3f} % of the periods: {faults[0]})", file=sys.stderr)
