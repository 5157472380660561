#!/usr/bin/env bash
# Lockstep traces of two builds, byte for byte (issue 40's "behaviour unchanged"): the
# default run, every examples/*.toml, and a run with three scripted swaps and standbys.
# Usage (from the workspace root): tools/cmp_traces.sh OLD_SUPERVISOR NEW_SUPERVISOR [OUT]
set -u
old=$1 new=$2 out=${3:-/tmp/cmp-traces}
rm -rf "$out"; mkdir -p "$out"
swaps=(--swap 5s:0:pbvc2 --swap 9s:1:pbvc2 --swap 12s:0:pbvc1 --standby)
differ=0
for c in default swaps examples/*.toml; do
  name=$(basename "$c" .toml)
  args=(run --mode lockstep)
  case $c in default) ;; swaps) args+=("${swaps[@]}") ;; *) args+=(--config "$c") ;; esac
  for who in old new; do
    bin=$old; [ $who = new ] && bin=$new
    "$bin" "${args[@]}" --out "$out/$name-$who" --run-id "cmp-$name-$who-$$" > "$out/$name-$who.log" 2>&1
    echo $? > "$out/$name-$who.rc"
  done
  if cmp -s "$out/$name-old/trace.csv" "$out/$name-new/trace.csv"; then r=identical; else r=DIFFERENT; differ=1; fi
  echo "$name: exit old $(cat "$out/$name-old.rc") new $(cat "$out/$name-new.rc"), trace.csv $r"
done
exit $differ
