#!/usr/bin/env bash
# What spares joining a running stack cost its loop (issue 38, "joining off the loop"):
# realtime runs of 9 s at RATE Hz, 2 joints, three variants alternated per round:
#   plain   nothing happens;
#   asks    `supervisor swap --exec EXE --prepare 1` every 500 ms from t = 2.4 s, 8 times
#           (the first starts one spare, the others only run the client);
#   spares  `--prepare k`, k = 1…8, every 500 ms: a spare starts and joins the run's
#           services each time (the run keeps 2 spares of its own and at most 8, so the
#           last two are refused).
# Per run: the misses, those in [2 s, 7 s), bad periods, the supervisor's loop and event
# allocations and the plant's and controllers' loop allocations.
#   tools/spares_bench.sh OUT ROUNDS [RATE] [EXE]   (needs `cargo build --release`, and
#   `cargo build --release -p custom-law` for the default EXE)
set -euo pipefail
out=$1 rounds=$2 rate=${3:-1000}
here=$(cd "$(dirname "$0")/.." && pwd)
exe=${4:-$here/target/release/custom-law}
sup="$here/target/release/supervisor"
mkdir -p "$out"
for i in $(seq 1 "$rounds"); do
  for v in plain asks spares; do
    id="sb$$-$i-$v" dir="$out/$v-$i"
    "$sup" -q run --run-id "$id" --duration 9 --rate-hz "$rate" --out "$dir" > "$dir.log" 2>&1 &
    run=$!
    sleep 2.4
    if [ "$v" != plain ]; then
      for k in 1 2 3 4 5 6 7 8; do
        n=1; [ "$v" = spares ] && n=$k
        t0=$(date +%s.%N)
        "$sup" swap --run-id "$id" --exec "$exe" --prepare "$n" > /dev/null 2>&1 || true
        python3 -c "import time; time.sleep(max(0.0, 0.5 - (time.time() - $t0)))"
      done
    fi
    wait "$run" || true
    python3 - "$dir" "$v" "$i" <<'PY'
import csv, glob, json, sys
d, v, i = sys.argv[1:]
c = json.load(open(f"{d}/counters.json"))
per_s = c["periods_recorded"] // 9
miss = [int(r["period"]) for r in csv.DictReader(open(f"{d}/misses.csv"))]
window = sum(1 for m in miss if 2 * per_s <= m < 7 * per_s)
others = [json.load(open(f)) for f in glob.glob(f"{d}/controller.*.json") + [f"{d}/plant.json"]]
print(f"{i} {v:7} misses {c['deadline_misses']:4}, in [2 s, 7 s) {window:4}; bad {c['bad_periods']['total']:4}; "
      f"supervisor loop allocations {c['supervisor_loop_allocations']}, event {c['supervisor_event_allocations']}; "
      f"plant + controllers loop allocations {sum(o.get('loop_allocations', 0) for o in others)}")
PY
  done
done
