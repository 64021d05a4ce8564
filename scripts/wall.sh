#!/usr/bin/env bash
# scripts/wall.sh [BIN] [REPEATS]: the README's wall-time figures, each repeated for the spread:
# `echelon bench` from 10 to 1,000,000 UAVs on 1 and 2 threads, and the 10,000-run fault sweep
# on 2 threads under /usr/bin/time. BIN defaults to target/release/echelon, REPEATS to 3.
set -euo pipefail
BIN=${1:-target/release/echelon}; K=${2:-3}
for th in 1 2; do for _ in $(seq "$K"); do
  "$BIN" bench --agents 10,100,1000,10000,100000,1000000 --threads "$th" 2>/dev/null | head -7
done; done
out=$(mktemp -d)
for _ in $(seq "$K"); do
  /usr/bin/time -f "%e s wall, %M KB peak" "$BIN" -q sweep field-6uav-3down --runs 10000 \
    --vary faults --threads 2 --out "$out" | tail -1
done
rm -rf "$out"
