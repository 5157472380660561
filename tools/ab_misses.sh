#!/usr/bin/env bash
# Alternated A/B runs of the stack against the machine's timer floor (BENCHMARKS.md,
# "Before and after"). Usage:
#   tools/ab_misses.sh OUT ROUNDS SECONDS "label:/path/to/supervisor [flags]" ...
# Each round runs every labelled command for SECONDS (realtime, 1 kHz, default
# experiment) and then `supervisor bench-timer` for as long; prints one line per run
# and the medians at the end.
set -euo pipefail
out=$1 rounds=$2 dur=$3
shift 3
mkdir -p "$out"
here=$(cd "$(dirname "$0")/.." && pwd)
timer="$here/target/release/supervisor"
for r in $(seq 1 "$rounds"); do
  for spec in "$@"; do
    label=${spec%%:*}
    cmd=${spec#*:}
    # shellcheck disable=SC2086
    $cmd run --duration "$dur" --rms-from 0 --out "$out/$label-$r" > "$out/$label-$r.log" 2>&1 || true
    python3 - "$out/$label-$r" "$label" <<'PY' | tee -a "$out/summary.txt"
import json, sys
d, label = sys.argv[1], sys.argv[2]
c = json.load(open(f"{d}/counters.json"))
l = {h["hop"]: h for h in json.load(open(f"{d}/latency.json"))}
b = c.get("miss_bursts", {}).get("longest", "-")
print(f"{label} miss {100 * c['deadline_miss_fraction']:.3f} burst {b} "
      f"loop_p50 {l['loop']['p50_us']:.0f} loop_p99 {l['loop']['p99_us']:.0f}")
PY
  done
  echo "floor $("$timer" bench-timer --seconds "$dur" --threshold-us 900)" | tee -a "$out/summary.txt"
done
python3 - "$out/summary.txt" <<'PY'
import json, statistics, sys
runs = {}
for line in open(sys.argv[1]):
    label = line.split()[0]
    if label == "floor":
        runs.setdefault(label, []).append(100 * json.loads(line[line.index("{"):])["late_fraction"])
    else:
        runs.setdefault(label, []).append(float(line.split()[2]))
for label, v in runs.items():
    print(f"{label}: miss % median {statistics.median(v):.3f} [{min(v):.3f}..{max(v):.3f}] over {len(v)} rounds")
PY
