#!/usr/bin/env bash
# Python laws swapped in from prepared warm spares on both joints of a realtime run
# (1 kHz, the default experiment): `swap --exec examples/python/pbvc1.py --prepare 2`,
# then a swap of each joint, then the loop while both Python laws are in charge (t from
# 3 s to the end), per run: loop p50 / p99, misses, periods held at the forward deadline
# (late answers), controller deaths, and each law's scheduling class and cores. Prints a
# table, writes OUT/py_spares.json.
#   tools/py_spares_bench.sh OUT ROUNDS    (needs `cargo build --release` and the venv
#   of the README: .venv with ./sdk/python installed)
set -euo pipefail
out=$1 rounds=$2
here=$(cd "$(dirname "$0")/.." && pwd)
sup="$here/target/release/supervisor"
py="$here/examples/python/pbvc1.py"
export PATH="${EDRM_VENV:-$here/.venv}/bin:$PATH"   # EDRM_VENV: another venv (an SDK to compare)
mkdir -p "$out"
for r in $(seq 1 "$rounds"); do
  rid="pyspares$$r$r" d="$out/run-$r"
  rm -rf "$d"
  "$sup" run --run-id "$rid" --duration 9 --out "$d" --quiet > "$out/run-$r.log" 2>&1 &
  pid=$!
  for _ in $(seq 1 300); do "$sup" status --run-id "$rid" > /dev/null 2>&1 && break; sleep 0.1; done
  "$sup" swap --run-id "$rid" --exec "$py" --prepare 2 >> "$out/run-$r.log" 2>&1 || true
  "$sup" swap --run-id "$rid" --joint 0 --exec "$py" >> "$out/run-$r.log" 2>&1 || true
  "$sup" swap --run-id "$rid" --joint 1 --exec "$py" >> "$out/run-$r.log" 2>&1 || true
  # Each law in charge: policy (stat field 41), rt priority (40), allowed cores.
  "$sup" status --run-id "$rid" --json 2> /dev/null | python3 -c '
import json, sys
for c in json.load(sys.stdin)["controllers"]:
    if c["role"] == "active":
        pid = c["pid"]
        f = open("/proc/%d/stat" % pid).read().rsplit(")", 1)[1].split()
        cpus = [l.split()[1] for l in open("/proc/%d/status" % pid) if l.startswith("Cpus_allowed_list:")][0]
        print(json.dumps({"joint": c["joint"], "name": c["name"], "policy": int(f[38]), "rtprio": int(f[37]), "cpus": cpus}))
' > "$d.classes" || true
  wait "$pid" || true
done
python3 - "$out" "$rounds" <<'PY'
import csv, json, sys
out, rounds = sys.argv[1], int(sys.argv[2])
rows = []
for r in range(1, rounds + 1):
    d = f"{out}/run-{r}"
    c = json.load(open(f"{d}/counters.json"))
    loop = sorted(float(p["loop_us"]) for p in csv.DictReader(open(f"{d}/periods.csv")) if p["loop_us"] and float(p["t_s"]) >= 3)
    classes = [json.loads(l) for l in open(f"{d}.classes") if l.strip()]
    rows.append({
        "run": r,
        "misses_pct": 100 * c["deadline_miss_fraction"],
        "loop_p50_us": loop[len(loop) // 2],
        "loop_p99_us": loop[int(0.99 * (len(loop) - 1))],
        "held_late": c["gate"]["held_late"],
        "deaths": sum(c["roles"]["controller_deaths"]),
        "in_charge": classes,
    })
print("| run | misses | loop p50 / p99 [µs] (t ≥ 3 s) | held late (j0, j1) | deaths | in charge (joint: policy/prio @ cores) |")
print("|---|---|---|---|---|---|")
for x in rows:
    cls = ", ".join(f"{k['joint']}: {k['policy']}/{k['rtprio']} @ {k['cpus']}" for k in x["in_charge"])
    print(f"| {x['run']} | {x['misses_pct']:.3f} % | {x['loop_p50_us']:.0f} / {x['loop_p99_us']:.0f} | {x['held_late'][0]}, {x['held_late'][1]} | {x['deaths']} | {cls} |")
json.dump(rows, open(f"{out}/py_spares.json", "w"), indent=1)
PY
