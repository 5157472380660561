#!/usr/bin/env bash
# Failover timings: a realtime run (1 kHz, 2 joints) with `--standby --restart`, the
# controller in charge of a joint killed with SIGKILL every INTERVAL seconds (joints in
# turn), KILLS times. Per kill, from counters.json (roles.failover_records): the standby
# in charge, the new standby from a warm spare or not, exit seen -> new standby's first
# answer; from misses.csv: the misses in the 50 periods after each exit was seen, against
# what the rest of the run's rate predicts.
# Prints a table and the medians, writes OUT/failover.json.
#   tools/failover_bench.sh OUT KILLS INTERVAL [EXTRA RUN FLAGS…]   (needs `cargo build --release`)
set -euo pipefail
out=$1 kills=$2 interval=$3
shift 3
here=$(cd "$(dirname "$0")/.." && pwd)
sup="$here/target/release/supervisor"
rm -rf "$out"
# Each kill takes the interval plus a status query (a few hundred ms on this machine).
dur=$(python3 -c "print(int(3 + $kills * ($interval + 1) + 3))")
half=$(python3 -c "print($interval / 2)")
id="fo-$$"
"$sup" -q run --run-id "$id" --duration "$dur" --standby --restart --out "$out" "$@" > "$out.log" 2>&1 &
run=$!
sleep 1.5
for k in $(seq 0 $((kills - 1))); do
  j=$((k % 2))
  # The status query itself costs the loop (a client process, a node): it is made half
  # an interval after the last kill and half before the next, outside both windows.
  sleep "$half"
  # The controller in charge of joint j, by its pid in the status answer.
  pid=$("$sup" status --run-id "$id" --json 2>/dev/null | python3 -c "
import json, sys
s = json.load(sys.stdin)
print(next(c['pid'] for c in s['controllers'] if c['joint'] == $j and c['role'] == 'active'))" || true)
  sleep "$half"
  [ -n "$pid" ] && kill -9 "$pid" || echo "kill $k: no controller in charge of joint $j found" >&2
done
# The run ends by itself (its duration); the last kill is well before.
wait "$run" || true
python3 - "$out" <<'PY'
import json, statistics, sys
out = sys.argv[1]
c = json.load(open(f"{out}/counters.json"))
recs = c["roles"]["failover_records"]
ready = [r["new_standby_ready_ms"] for r in recs if r["new_standby_ready_ms"] is not None]
print(f"{'joint':>5} {'at state':>9} {'died':<22} {'promoted':<22} {'spare':>5} {'standby ready ms':>17}")
for r in recs:
    ms = r["new_standby_ready_ms"]
    print(f"{r['joint']:>5} {r['at_seq']:>9} {r['died']:<22} {r['promoted']:<22} {str(r['new_standby_from_spare']):>5} {ms if ms is None else round(ms, 1)!s:>17}")
import csv
missed = [int(r["period"]) for r in csv.DictReader(open(f"{out}/misses.csv"))]
window = 50
near = sum(1 for m in missed if any(0 <= m - r["at_seq"] < window for r in recs))
periods = c["periods_recorded"]
rate_far = (len(missed) - near) / max(1, periods - window * len(recs))
b = c["bad_periods"]
summary = {
    "kills": len(recs),
    "from_spare": sum(r["new_standby_from_spare"] for r in recs),
    "new_standby_ready_ms_p50": statistics.median(ready) if ready else None,
    "new_standby_ready_ms_max": max(ready) if ready else None,
    "standby_substitutions": c["roles"]["standby_substitutions"],
    "held_periods": c["roles"]["held_periods"],
    "fallback_periods": c["roles"]["fallback_periods"],
    "deadline_misses": c["deadline_misses"],
    "misses_in_the_50_periods_after_each_exit": near,
    "misses_predicted_there_by_the_rest_of_the_run": round(rate_far * window * len(recs), 1),
    "miss_fraction": c["deadline_miss_fraction"],
    "bad_periods": b,
    "verdict": c["verdict"],
}
print(json.dumps(summary, indent=1))
json.dump({"summary": summary, "records": recs}, open(f"{out}/failover.json", "w"), indent=1)
PY
