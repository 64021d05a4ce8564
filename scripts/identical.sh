#!/usr/bin/env bash
# scripts/identical.sh OLD NEW: whether two builds write the same files. Every built-in but the
# large ones, under vlt, lt and flocking, seeds 7 and 3 (trajectory.csv, events.csv and
# metrics.json without its timings), the same for distributed coordination on the built-ins it
# flies well (six of them, and the 3-down mission over a lossy delayed radio and over bursts),
# and a 600-run sweep of both algorithms varying faults and obstacles (runs.csv). Prints each
# file that differs, then IDENTICAL or DIFFERENT.
set -u
OLD=$1; NEW=$2; D=$(mktemp -d)
trap 'rm -rf "$D"' EXIT
strip() { sed -E 's/"(wall_time_s|planning_time_s)": [0-9.e+-]+/"\1": 0/g' "$1" 2>/dev/null; }
bad=0
# The built-ins both builds have (a new one has nothing to be compared with).
old_names=$("$OLD" scenarios | awk '{print $1}')
names=$("$NEW" scenarios | awk '$1 != "swarm-10k" {print $1}')
for b in $names; do
  echo "$old_names" | grep -qx "$b" || continue
  for a in vlt lt flocking; do for s in 7 3; do
    for w in old new; do B=$OLD; [ $w = new ] && B=$NEW; rm -rf "$D/$w"; "$B" -q run "$b" --algorithm $a --seed $s --out "$D/$w" >/dev/null 2>&1; done
    for f in trajectory.csv events.csv; do cmp -s "$D/old/$f" "$D/new/$f" || { echo "DIFF $b $a $s $f"; bad=1; }; done
    diff <(strip "$D/old/metrics.json") <(strip "$D/new/metrics.json") >/dev/null || { echo "DIFF $b $a $s metrics.json"; bad=1; }
  done; done
done
# distributed FILE NAME [EXTRA]: FILE with coordination = "distributed" (and EXTRA) as $D/NAME.toml.
distributed() {
  local f=$D/$2.toml
  if grep -q '^\[params\]$' "$1"; then
    sed -e 's/^\[params\]$/[params]\ncoordination = "distributed"/' "$1" >"$f"
  else
    { cat "$1"; printf '\n[params]\ncoordination = "distributed"\n'; } >"$f"
  fi
  printf '%b' "${3:-}" >>"$f"
  echo "$f"
}
files=()
for b in paper-5uav field-6uav-2down field-6uav-3down field-3uav-lt swarm-50 narrow-gap; do
  [ -f "scenarios/$b.toml" ] && files+=("$(distributed "scenarios/$b.toml" "$b-d")")
done
files+=("$(distributed scenarios/field-6uav-3down.toml lossy-d '\n[comm]\nloss = 0.3\ndelay = 3\n')")
files+=("$(distributed scenarios/field-6uav-3down.toml burst-d '\n[comm]\nburst_p = 0.05\nburst_r = 0.3\nburst_loss = 0.9\n')")
for f in "${files[@]}"; do for s in 7 3; do
  for w in old new; do B=$OLD; [ $w = new ] && B=$NEW; rm -rf "$D/$w"; "$B" -q run "$f" --seed $s --out "$D/$w" >/dev/null 2>&1; done
  grep -q '"agreement"' "$D/new/metrics.json" 2>/dev/null || { echo "NOT DISTRIBUTED $f $s"; bad=1; }
  for x in trajectory.csv events.csv; do cmp -s "$D/old/$x" "$D/new/$x" || { echo "DIFF $(basename "$f") $s $x"; bad=1; }; done
  diff <(strip "$D/old/metrics.json") <(strip "$D/new/metrics.json") >/dev/null || { echo "DIFF $(basename "$f") $s metrics.json"; bad=1; }
done; done
for w in old new; do B=$OLD; [ $w = new ] && B=$NEW; "$B" -q sweep field-6uav-3down --runs 600 --vary faults,obstacles --algorithm both --out "$D/sw-$w" >/dev/null 2>&1; done
cmp -s "$D/sw-old/runs.csv" "$D/sw-new/runs.csv" || { echo "DIFF sweep runs.csv"; bad=1; }
[ $bad = 0 ] && echo IDENTICAL || echo DIFFERENT
