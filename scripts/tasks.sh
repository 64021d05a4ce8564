#!/usr/bin/env bash
# scripts/tasks.sh [BIN]: the task built-ins measured, 50 seeds each under VLT, LT and flocking
# (echelon seeds): waypoint-tour, patrol-route, pursue-target, geofenced-city, timed-plan, and scan-field
# with its loss and with its [[faults]] removed. scripts/pursuit.sh sweeps the target's speed.
set -euo pipefail
BIN=${1:-target/release/echelon}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
sed '/^\[\[faults\]\]/,$d' scenarios/scan-field.toml > "$dir/scan-field-without-the-loss.toml"
for s in waypoint-tour patrol-route pursue-target geofenced-city timed-plan scan-field "$dir/scan-field-without-the-loss.toml"; do
  for a in vlt lt flocking; do
    echo "== $(basename "$s" .toml) $a"
    "$BIN" -q seeds "$s" --algorithm "$a" --count 50
  done
done
