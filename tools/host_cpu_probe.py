#!/usr/bin/env python3
"""How much CPU time the same small piece of work is charged on this machine, per core.

Usage: tools/host_cpu_probe.py [SECONDS] [OUT.json]   (root, for SCHED_FIFO; default 40 s)

On each core at once, a process at SCHED_FIFO 49 does a Python law's answer's worth of
work (five SipHash-2-4 tags of a 96-byte command, ``edrm.auth``) every 4 ms and reads its
own CPU time (``CLOCK_THREAD_CPUTIME_ID``) around it. The work is the same every period,
so its CPU time should be too; where it is many times the median, the vCPU ran slowly or
was taken away by the host without the guest counting it as steal (the guest then
charges the time to the task that was running). Prints, per core, the median, tails and
the longest run of periods above 3 × the median, and the machine's steal ticks
(``/proc/stat``) over the probe; writes the same as JSON. Why it exists: the Python
SDK's runaway bound (``edrm.controller.RUNAWAY_RT_US``) is set from what it measures.
"""

import json
import os
import subprocess
import sys
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
PERIOD_NS = 4_000_000


def probe(core: int, seconds: float) -> dict:
    """The probe's loop on ``core``, in this process."""
    sys.path.insert(0, os.path.join(ROOT, "sdk", "python"))
    from edrm.auth import siphash24

    os.sched_setaffinity(0, {core})
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(49))
        fifo = True
    except OSError:
        fifo = False
    key, data = bytes(range(16)), bytes(96)
    cpu = []
    t = time.monotonic_ns()
    end = t + int(seconds * 1e9)
    while t < end:
        c0 = time.thread_time_ns()
        for _ in range(5):
            siphash24(key, data)
        cpu.append(time.thread_time_ns() - c0)
        t += PERIOD_NS
        wait = t - time.monotonic_ns()
        if wait > 0:
            time.sleep(wait / 1e9)
    s = sorted(cpu)
    med = s[len(s) // 2]
    run = longest = 0
    for x in cpu:
        run = run + 1 if x > 3 * med else 0
        longest = max(longest, run)
    q = lambda f: s[min(int(f * len(s)), len(s) - 1)] / 1e3  # noqa: E731
    return {
        "core": core,
        "sched_fifo": fifo,
        "periods": len(cpu),
        "median_us": med / 1e3,
        "p99_us": q(0.99),
        "p999_us": q(0.999),
        "max_us": s[-1] / 1e3,
        "periods_over_3x_median": sum(x > 3 * med for x in cpu),
        "longest_run_over_3x": longest,
    }


def steal_ticks() -> list[int]:
    with open("/proc/stat") as f:
        return [int(line.split()[8]) for line in f if line.startswith("cpu") and line[3].isdigit()]


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--core":
        print(json.dumps(probe(int(sys.argv[2]), float(sys.argv[3]))))
        return
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 40.0
    out = sys.argv[2] if len(sys.argv) > 2 else "host_cpu_probe.json"
    before = steal_ticks()
    procs = [
        subprocess.Popen([sys.executable, __file__, "--core", str(c), str(seconds)], stdout=subprocess.PIPE, text=True)
        for c in range(os.cpu_count() or 1)
    ]
    rows = [json.loads(p.communicate()[0]) for p in procs]
    steal = [a - b for a, b in zip(steal_ticks(), before)]
    print(f"{'core':>4} {'fifo':>5} {'median':>8} {'p99':>8} {'p99.9':>8} {'max':>8} {'>3x':>5} {'run':>4}  [µs of CPU per period]")
    for r in rows:
        print(
            f"{r['core']:>4} {str(r['sched_fifo']):>5} {r['median_us']:>8.0f} {r['p99_us']:>8.0f} {r['p999_us']:>8.0f} "
            f"{r['max_us']:>8.0f} {r['periods_over_3x_median']:>5} {r['longest_run_over_3x']:>4}"
        )
    print(f"steal over the probe, per core [ticks of {1000 // os.sysconf('SC_CLK_TCK')} ms]: {steal}")
    with open(out, "w") as f:
        json.dump({"seconds": seconds, "period_ns": PERIOD_NS, "cores": rows, "steal_ticks": steal}, f, indent=1)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
