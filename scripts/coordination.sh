#!/usr/bin/env bash
# scripts/coordination.sh [BIN]: the README's centralised-against-distributed figures. Each
# scenario is flown as written (params.coordination = "centralised", the default) and with
# coordination = "distributed", on the same seeds: `echelon seeds` over 50 seeds of each paper
# built-in and of the 3-down mission over imperfect radios, the 50-UAV swarm at two
# communication ranges, and a 2,000-run `--vary faults` sweep. BIN defaults to
# target/release/echelon.
set -euo pipefail
BIN=${1:-target/release/echelon}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT

# variant NAME EXTRA_PARAMS EXTRA_TABLES: the built-in NAME with lines added to [params] (made
# if missing) and tables appended, once per coordination, as $dir/NAME-<coordination>.toml.
variant() {
  local name=$1 params=$2 tables=$3 file
  file=$(mktemp)
  cp "scenarios/$name.toml" "$file"
  for mode in centralised distributed; do
    local out="$dir/$name$4-$mode.toml" lines
    lines=$(printf 'coordination = "%s"\n%b' "$mode" "$params")
    if grep -q '^\[params\]' "$file"; then
      awk -v add="$lines" '{print} /^\[params\]/{print add}' "$file" >"$out"
    else
      { cat "$file"; printf '\n[params]\n%s\n' "$lines"; } >"$out"
    fi
    printf '%b' "$tables" >>"$out"
  done
  rm -f "$file"
}

seeds() {
  for mode in centralised distributed; do
    echo "== $1 $mode"
    "$BIN" -q seeds "$dir/$1-$mode.toml" --count "${2:-50}" | grep -v '^  seed'
  done
}

for name in field-3uav-lt paper-5uav field-6uav-2down field-6uav-3down; do
  variant "$name" "" "" ""
  seeds "$name"
done
variant field-6uav-3down "" "\n[comm]\nloss = 0.3\n" "-loss"
seeds field-6uav-3down-loss
variant field-6uav-3down "" "\n[comm]\nloss = 0.3\ndelay = 3\n" "-loss-delay"
seeds field-6uav-3down-loss-delay
variant field-6uav-3down "" "\n[comm]\nburst_p = 0.05\nburst_r = 0.3\nburst_loss = 0.9\n" "-bursts"
seeds field-6uav-3down-bursts
for range in 6 4; do
  variant swarm-50 "comm_range = $range" "" "-range$range"
  seeds "swarm-50-range$range" 5
done
for mode in centralised distributed; do
  echo "== sweep field-6uav-3down --runs 2000 --vary faults, $mode"
  "$BIN" -q sweep "$dir/field-6uav-3down-$mode.toml" --runs 2000 --vary faults \
    --out "$dir/sweep-$mode" | tail -3
done
