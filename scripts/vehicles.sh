#!/usr/bin/env bash
# scripts/vehicles.sh [BIN]: the vehicle models measured.
# 1. The paper built-ins and leader-loss, 50 seeds each, VLT, LT and flocking, under every model.
# 2. VLT, LT and flocking under a 2 m/s wind and each turbulence intensity (Crazyflie), a 1,000-run
#    --vary faults sweep each.
# BIN defaults to target/release/echelon; ALGORITHMS (default "vlt lt flocking") picks the
# algorithms flown, e.g. ALGORITHMS=flocking for the flocking baseline's rows and sweeps alone.
set -euo pipefail
BIN=${1:-target/release/echelon}
ALGORITHMS=${ALGORITHMS:-vlt lt flocking}
for s in field-3uav-lt field-6uav-3down field-6uav-2down paper-5uav leader-loss; do
  for m in point double_integrator quadrotor quadrotor:x500; do
    for a in $ALGORITHMS; do
      echo "== $s $a --vehicle $m"
      "$BIN" -q --vehicle "$m" seeds "$s" --algorithm "$a" --count 50
    done
  done
done
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
for t in light moderate severe; do
  f="$dir/wind-$t.toml"
  sed "s/^name = .*/name = \"field-6uav-3down-wind-$t\"/" scenarios/field-6uav-3down.toml > "$f"
  printf '\n[vehicle]\nmodel = "quadrotor"\n\n[environment]\nwind = [2.0, 0.0, 0.0]\nturbulence = "%s"\n' "$t" >> "$f"
  echo "== wind 2 m/s, turbulence $t: sweep of 1,000 runs --vary faults"
  "$BIN" -q sweep "$f" --runs 1000 --vary faults --algorithm "$(echo $ALGORITHMS | tr ' ' ',')" --out "$dir/sweep-$t"
done
