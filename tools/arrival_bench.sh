#!/usr/bin/env bash
# Realtime against emulation: ROUNDS rounds of the paper's tracking run with the chirp
# (1 kHz, 2 joints, 15 s), each round a realtime run with `--actuation arrival` (each
# command acts from its receipt by the plant), a realtime run with the default
# `--actuation tick`, alternated (A B, B A, …), and the lockstep emulation of the
# arrival run's own recorded latency (`--latency-profile` its periods.csv: tick → the
# plant's receipt, late commands dropped as the realtime plant does). Prints a table
# (RMS e of each joint, misses, and the arrival run against its emulation) and writes
# OUT/arrival.json.
#   tools/arrival_bench.sh OUT [ROUNDS]   (needs `cargo build --release`)
set -euo pipefail
out=$1 rounds=${2:-3}
here=$(cd "$(dirname "$0")/.." && pwd)
sup="$here/target/release/supervisor"
rm -rf "$out"
mkdir -p "$out"
common=(--scenario tracking --disturbance chirp)
for r in $(seq 1 "$rounds"); do
  if [ $((r % 2)) -eq 1 ]; then order="arrival tick"; else order="tick arrival"; fi
  for a in $order; do
    # A run that completed with faults (a host stall past the watchdog) still counts:
    # its files are whole, and the table says so.
    "$sup" -q run "${common[@]}" --actuation "$a" --out "$out/$r-$a" > "$out/$r-$a.log" 2>&1 \
      || echo "round $r, $a: exit status $? ($(tail -n 1 "$out/$r-$a.log"))" >> "$out/faulted.txt"
  done
  "$sup" -q run --mode lockstep "${common[@]}" --latency-profile "$out/$r-arrival" \
    --out "$out/$r-emulated" > "$out/$r-emulated.log" 2>&1
done
python3 - "$out" "$rounds" <<'EOF'
import json, sys
out, rounds = sys.argv[1], int(sys.argv[2])
def m(d):
    x = json.load(open(f"{out}/{d}/metrics.json"))
    misses = json.load(open(f"{out}/{d}/counters.json"))["deadline_misses"]
    return x["rms_error_rad"], misses
rows = []
print(f"{'round':<6}{'run':<10}{'RMS e joint 0':>15}{'joint 1':>12}{'misses':>8}{'arrival vs its emulation':>28}")
for r in range(1, rounds + 1):
    got = {k: m(f"{r}-{k}") for k in ("arrival", "tick", "emulated")}
    for k, (rms, misses) in got.items():
        rel = ""
        if k == "arrival":
            e = got["emulated"][0]
            rel = " / ".join(f"{100 * (a - b) / b:+.3f} %" for a, b in zip(rms, e))
        print(f"{r:<6}{k:<10}{rms[0]:>15.5e}{rms[1]:>12.5e}{misses:>8}{rel:>28}")
        rows.append({"round": r, "run": k, "rms_error_rad": rms, "deadline_misses": misses})
worst = max(abs(a["rms_error_rad"][j] - e["rms_error_rad"][j]) / e["rms_error_rad"][j]
            for a in rows if a["run"] == "arrival"
            for e in rows if e["run"] == "emulated" and e["round"] == a["round"]
            for j in range(2))
print(f"worst |arrival − emulation| / emulation: {100 * worst:.3f} %")
json.dump({"rounds": rows, "worst_relative_difference": worst}, open(f"{out}/arrival.json", "w"), indent=1)
import os
if os.path.exists(f"{out}/faulted.txt"):
    print("runs that ended with faults (their numbers are in the table all the same):")
    print(open(f"{out}/faulted.txt").read().rstrip())
print(f"wrote {out}/arrival.json")
EOF
