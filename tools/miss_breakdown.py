#!/usr/bin/env python3
"""Explain every deadline miss of a realtime run with a scheduler trace of it.

Usage:
    perf sched record -k CLOCK_MONOTONIC -o RUN.perf -- \\
        ./target/release/supervisor run --out RUN
    tools/miss_breakdown.py RUN RUN.perf [--json OUT.json]

The run writes RUN/misses.csv (one row per missed period: the stamps of the period's
chain in CLOCK_MONOTONIC ns and the hop that made it late, see runtime/src/misses.rs)
and RUN/processes.json (the pids). With the trace recorded on the same clock, each miss
is put into one of these classes, for the process the hop waited on:

  runnable, not running   it was woken in time but another task ran on its CPU
                          (the tasks that ran instead are listed)
  woken late, CPU busy    its wake-up (timer or event) came late while other tasks ran
  woken late, CPU idle    its wake-up came late and its CPU ran nothing meanwhile: the
                          vCPU was halted or not scheduled by the host (steal)
  no trace events         nothing at all was recorded on its CPU in the window: the
                          vCPU was not running (host)

Prints a table and, with --json, writes the same as JSON. Needs `perf` (linux-perf).
"""

import argparse
import bisect
import collections
import csv
import json
import re
import subprocess
import sys

SWITCH = re.compile(
    r"prev_comm=(?P<pc>.+?) prev_pid=(?P<pp>\d+) .*?==> next_comm=(?P<nc>.+?) next_pid=(?P<np>\d+)"
)
WAKEUP = re.compile(r"comm=(?P<c>.+?) pid=(?P<p>\d+) .*?target_cpu=(?P<cpu>\d+)")


def load_trace(perf_data):
    out = subprocess.run(
        ["perf", "script", "--ns", "-i", perf_data, "-F", "cpu,time,event,trace"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    switches = collections.defaultdict(list)  # cpu -> [(t_ns, prev_pid, next_pid, next_comm)]
    wakeups = collections.defaultdict(list)  # pid -> [(t_ns, cpu)]
    events = collections.defaultdict(list)  # cpu -> [t_ns]
    for line in out.splitlines():
        m = re.match(r"\s*\[(\d+)\]\s+(\d+)\.(\d+):\s+(\S+):\s*(.*)", line)
        if not m:
            continue
        cpu = int(m.group(1))
        t = int(m.group(2)) * 1_000_000_000 + int(m.group(3).ljust(9, "0")[:9])
        ev, rest = m.group(4), m.group(5)
        events[cpu].append(t)
        if ev.endswith("sched_switch"):
            s = SWITCH.search(rest)
            if s:
                switches[cpu].append((t, int(s["pp"]), int(s["np"]), s["nc"]))
        elif ev.endswith("sched_wakeup") or ev.endswith("sched_waking"):
            w = WAKEUP.search(rest)
            if w:
                wakeups[int(w["p"])].append((t, int(w["cpu"])))
    return switches, wakeups, events


def running_between(switches, cpu, t0, t1, exclude_pid=None):
    """{comm: ns} of what ran on `cpu` in [t0, t1], and the ns `exclude_pid` ran."""
    sw = switches.get(cpu, [])
    times = [s[0] for s in sw]
    i = max(bisect.bisect_right(times, t0) - 1, 0)
    ran = collections.Counter()
    own = 0
    cur = (sw[i][3], sw[i][2]) if sw and sw[i][0] <= t0 else None
    t = t0
    for k in range(i, len(sw)):
        ts, _, np_, nc = sw[k]
        if ts <= t0:
            cur = (nc, np_)
            continue
        if ts >= t1:
            break
        if cur is not None:
            if cur[1] == exclude_pid:
                own += ts - t
            else:
                ran[cur[0]] += ts - t
        t, cur = ts, (nc, np_)
    if cur is not None:
        if cur[1] == exclude_pid:
            own += t1 - t
        else:
            ran[cur[0]] += t1 - t
    return ran, own


def switched_in(switches, cpu, pid, after):
    for ts, _, np_, _ in switches.get(cpu, []):
        if ts >= after and np_ == pid:
            return ts
    return None


def classify(miss, who, switches, wakeups, events, period_ns):
    """(class, {comm: ns ran instead}) of the process `who` (pid) for window [t0, t1]."""
    pid, t0, t1 = who
    wl = wakeups.get(pid, [])
    times = [w[0] for w in wl]
    # The wake-up that ended the wait: the first one at or after the window's start.
    i = bisect.bisect_left(times, t0 - 50_000)
    if i >= len(wl):
        return "no trace events", {}
    tw, cpu = wl[i]
    tin = switched_in(switches, cpu, pid, tw) or t1
    ev = events.get(cpu, [])
    j0, j1 = bisect.bisect_left(ev, t0), bisect.bisect_right(ev, min(tw, t1))
    if tw - t0 > period_ns / 2:
        # Woken late. Was anything running on its CPU meanwhile?
        ran, own = running_between(switches, cpu, t0, tw, pid)
        busy = {c: n for c, n in ran.items() if not c.startswith("swapper")}
        if own > (tw - t0) / 2:
            return "catch-up: itself still in an earlier late period", busy
        if j1 - j0 == 0:
            return "no trace events", {}
        if sum(busy.values()) > (tw - t0) / 2:
            return "woken late, CPU busy", busy
        return "woken late, CPU idle", busy
    ran, _ = running_between(switches, cpu, tw, tin, pid)
    busy = {c: n for c, n in ran.items() if not c.startswith("swapper") and c != ""}
    if tin - tw > period_ns / 4 and busy:
        return "runnable, not running", busy
    if tin - tw > period_ns / 4:
        return "woken late, CPU idle", busy
    return "ran in time (late elsewhere)", busy


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run")
    ap.add_argument("perf_data")
    ap.add_argument("--json")
    a = ap.parse_args()
    cfg = json.load(open(f"{a.run}/config.json"))
    period_ns = 1_000_000_000 // cfg["rate_hz"]
    procs = json.load(open(f"{a.run}/processes.json"))
    pid = {c["name"]: c["pid"] for c in procs["children"]}
    pid["supervisor"] = procs["supervisor"]["pid"]
    ctrls = [p for n, p in pid.items() if n.startswith("controller")]
    misses = list(csv.DictReader(open(f"{a.run}/misses.csv")))
    switches, wakeups, events = load_trace(a.perf_data)
    table = collections.Counter()
    instead = collections.Counter()
    rows = []
    wake_of = {int(m["period"]): int(m["wake_ns"]) for m in misses}
    for m in misses:
        v = {k: int(m[k]) for k in m if k.endswith("_ns") or k in ("period", "held")}
        cause = m["cause"]
        d = v["deadline_ns"]
        prev_wake = wake_of.get(v["period"] - 1)
        if cause == "plant_wake" and prev_wake is not None and prev_wake > d:
            # The plant was still behind from the previous (missed) period when this
            # deadline came: part of that stall's backlog, not a stall of its own.
            table[(cause, "backlog of the previous late period")] += 1
            rows.append({"period": v["period"], "cause": cause,
                         "class": "backlog of the previous late period", "ran_instead_us": {}})
            continue
        if cause == "plant_wake":
            whos = [(pid["plant"], d, v["wake_ns"])]
        elif cause in ("state_to_controller", "held_at_forward_deadline", "controller"):
            end = v["ctrl_recv_ns"] or v["forward_ns"] or d + period_ns
            whos = [(p, v["publish_ns"], end) for p in ctrls]
        elif cause in ("controller_to_supervisor", "supervisor"):
            whos = [(pid["supervisor"], v["ctrl_publish_ns"], v["sup_recv_ns"] or d + period_ns)]
        else:  # supervisor_to_plant, unknown
            whos = [(pid["plant"], v["forward_ns"] or v["publish_ns"], d + period_ns)]
        # The process that was latest to run decides.
        best = None
        for w in whos:
            c, ran = classify(m, w, switches, wakeups, events, period_ns)
            if best is None or (best[0] == "ran in time (late elsewhere)" and c != best[0]):
                best = (c, ran, w)
        c, ran, w = best
        table[(cause, c)] += 1
        for comm, ns in ran.items():
            instead[comm] += ns
        rows.append({"period": v["period"], "cause": cause, "class": c,
                     "ran_instead_us": {k: n / 1000 for k, n in ran.items()}})
    total = len(misses)
    print(f"{a.run}: {total} missed periods")
    print(f"{'hop (from the stamps)':<28} {'scheduler trace says':<30} {'misses':>7} {'share':>7}")
    for (cause, c), n in sorted(table.items(), key=lambda kv: -kv[1]):
        print(f"{cause:<28} {c:<30} {n:>7} {100 * n / max(total, 1):>6.1f}%")
    if instead:
        print("ran instead of a late stack process [ms]: " + ", ".join(
            f"{k} {n / 1e6:.2f}" for k, n in instead.most_common(8)))
    if a.json:
        json.dump({"missed": total,
                   "breakdown": [{"hop": k[0], "class": k[1], "misses": n} for k, n in table.items()],
                   "ran_instead_ms": {k: n / 1e6 for k, n in instead.items()},
                   "misses": rows}, open(a.json, "w"), indent=2)


if __name__ == "__main__":
    sys.exit(main())
