#!/usr/bin/env bash
# scripts/instructions.sh [BIN]: instructions per agent-step of the bench swarm (callgrind, one
# thread, setup subtracted: two work sizes, the difference over the extra agent-steps) and per
# run of the 50-run fault sweep. BIN defaults to target/release/echelon.
set -euo pipefail
BIN=${1:-target/release/echelon}
count() { RAYON_NUM_THREADS=1 valgrind --tool=callgrind --callgrind-out-file=/dev/null "$@" 2>&1 >/dev/null | sed -n 's/.*Collected : //p'; }
per_step() { local n=$1 a=$2 b=$3
  local x y; x=$(count "$BIN" bench-one --agents "$n" --iterations "$a" --subswarm 16)
  y=$(count "$BIN" bench-one --agents "$n" --iterations "$b" --subswarm 16)
  python3 -c "print('N=$n:', round(($y-$x)/(($b-$a)*$n)), 'instructions/agent-step')"; }
per_step 10 1000 2000
per_step 100 200 400
per_step 1000 20 40
out=$(mktemp -d)
s=$(count "$BIN" -q sweep field-6uav-3down --runs 50 --vary faults --threads 1 --out "$out")
rm -rf "$out"
python3 -c "print('fault sweep:', round($s/50/1e6, 2), 'M instructions/run')"
