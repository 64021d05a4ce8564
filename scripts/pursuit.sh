#!/usr/bin/env bash
# scripts/pursuit.sh [BIN]: pursue-target at target speeds from a fifth to nine tenths of the
# leader's λ = 0.1, 50 seeds each under VLT, without and with its crash: time to intercept and
# tracking error against the target's speed.
set -euo pipefail
BIN=${1:-target/release/echelon}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
for speed in 0.02 0.04 0.05 0.06 0.08 0.09; do
  for faults in with without; do
    f="$dir/pursue-$speed-$faults.toml"
    sed "s/^speed = .*/speed = $speed/" scenarios/pursue-target.toml > "$f"
    if [ "$faults" = without ]; then
      sed -i '/^\[\[faults\]\]/,$d' "$f"
    fi
    echo "== speed $speed, $faults the crash"
    "$BIN" -q seeds "$f" --count 50 | grep -E "^success|^pursuit|^max flight"
  done
done
