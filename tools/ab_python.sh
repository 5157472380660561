#!/usr/bin/env bash
# Alternated realtime runs (1 kHz, default experiment) with joint 0 on the Rust law (24)
# and on the Python one (examples/python/pbvc1.py), A B A B…: misses, the loop and the
# joint-0 hops, per run and as medians. Prints a table, writes OUT/ab_python.json.
#   tools/ab_python.sh OUT ROUNDS SECONDS    (needs `cargo build --release` and the venv
#   of the README: .venv with ./sdk/python installed)
set -euo pipefail
out=$1 rounds=$2 dur=$3
here=$(cd "$(dirname "$0")/.." && pwd)
sup="$here/target/release/supervisor"
export PATH="${EDRM_VENV:-$here/.venv}/bin:$PATH"   # EDRM_VENV: another venv (an SDK to compare)
mkdir -p "$out"
for r in $(seq 1 "$rounds"); do
  for label in rust python; do
    extra=()
    if [ "$label" = python ]; then
      extra=(--set "joints[0].exec=\"$here/examples/python/pbvc1.py\"")
    fi
    "$sup" run --duration "$dur" --rms-from 0 --out "$out/$label-$r" "${extra[@]}" > "$out/$label-$r.log" 2>&1 || true
  done
done
python3 - "$out" "$rounds" <<'PY'
import json, statistics, sys
out, rounds = sys.argv[1], int(sys.argv[2])
hops = ["state_to_controller[0]", "controller_compute[0]", "controller_to_supervisor[0]", "loop"]
rows = []
for r in range(1, rounds + 1):
    for label in ["rust", "python"]:
        d = f"{out}/{label}-{r}"
        c = json.load(open(f"{d}/counters.json"))
        lat = {h["hop"]: h for h in json.load(open(f"{d}/latency.json"))}
        row = {"label": label, "round": r, "miss_pct": 100 * c["deadline_miss_fraction"]}
        for h in hops:
            for q in ["p50_us", "p99_us", "max_us"]:
                row[f"{h} {q}"] = lat[h][q]
        rows.append(row)
cols = ["miss_pct"] + [f"{h} {q}" for h in hops for q in ["p50_us", "p99_us"]]
print("label  round " + " ".join(f"{c:>32}" for c in cols))
for row in rows:
    print(f"{row['label']:<6} {row['round']:>5} " + " ".join(f"{row[c]:>32.1f}" if c != "miss_pct" else f"{row[c]:>32.3f}" for c in cols))
med = {}
for label in ["rust", "python"]:
    sel = [r for r in rows if r["label"] == label]
    med[label] = {c: statistics.median(r[c] for r in sel) for c in cols}
    print(f"median {label:<6} " + " ".join(f"{med[label][c]:>32.3f}" for c in cols))
json.dump({"runs": rows, "medians": med, "seconds": None}, open(f"{out}/ab_python.json", "w"), indent=1)
PY
