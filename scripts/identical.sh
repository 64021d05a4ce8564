#!/usr/bin/env bash
# scripts/identical.sh OLD NEW: whether two builds write the same files. Every built-in but the
# large ones, under vlt, lt and flocking, seeds 7 and 3 (trajectory.csv, events.csv and
# metrics.json without its timings), and a 600-run sweep of both algorithms varying faults and
# obstacles (runs.csv). Prints each file that differs, then IDENTICAL or DIFFERENT.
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
for w in old new; do B=$OLD; [ $w = new ] && B=$NEW; "$B" -q sweep field-6uav-3down --runs 600 --vary faults,obstacles --algorithm both --out "$D/sw-$w" >/dev/null 2>&1; done
cmp -s "$D/sw-old/runs.csv" "$D/sw-new/runs.csv" || { echo "DIFF sweep runs.csv"; bad=1; }
[ $bad = 0 ] && echo IDENTICAL || echo DIFFERENT
