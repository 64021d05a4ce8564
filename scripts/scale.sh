#!/usr/bin/env bash
# scripts/scale.sh [BIN] [SEEDS]: large swarms measured at scale (echelon seeds, SEEDS seeds,
# default 10): swarm-10k, and field-1000, 1,000 UAVs in subswarms through a field of 46 thin
# columns (about one per 100 square units) losing 50 members (5 %) at random; each as it is and
# with `formation.yield = true` (the rings open gaps for the columns). The field's
# columns are drawn here by a fixed generator (MINSTD), so every machine writes the same file:
# FIELD_ONLY=1 scripts/scale.sh prints it and stops.
set -euo pipefail
BIN=${1:-target/release/echelon}
SEEDS=${2:-10}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
field="$dir/field-1000.toml"
cat > "$field" <<'TOML'
# 1,000 UAVs gather over a 40 x 76 strip, take a 20-row front in subswarms of 16, fly 120 units
# east through 46 columns over x 45-105 (one per ~100 square units) and lose 50 members.
name = "field-1000"
seed = 0
algorithm = "vlt"

[swarm]
count = 1000
spawn = { kind = "random_box", min = [0.0, 0.0, 0.0], max = [40.0, 76.0, 3.0] }

[formation]
shape = "rows"
rows = 20

[tracking]
planner = "straight"

[target]
position = [150.0, 38.0, 5.0]
tolerance = 0.5

[[faults]]
random = { count = 50, kind = "crash", window = [150, 700] }
TOML
# 46 columns, radius 0.45-0.55, at least 4 apart, x in [45, 105], y in [0, 76].
awk 'BEGIN {
  s = 20261217; n = 0; tries = 0
  while (n < 46 && tries < 100000) {
    tries++
    s = (48271 * s) % 2147483647; x = 45 + 60 * s / 2147483647
    s = (48271 * s) % 2147483647; y = 76 * s / 2147483647
    s = (48271 * s) % 2147483647; r = 0.45 + 0.1 * s / 2147483647
    ok = 1
    for (k = 0; k < n; k++) if ((X[k] - x)^2 + (Y[k] - y)^2 < 16) ok = 0
    if (!ok) continue
    X[n] = x; Y[n] = y; n++
    printf "\n[[obstacles]]\nkind = \"cylinder\"\nbase = [%.2f, %.2f]\nradius = %.2f\nheight = 12.0\n", x, y, r
  }
}' >> "$field"
if [ "${FIELD_ONLY:-0}" = 1 ]; then cat "$field"; exit 0; fi
sed 's/^\[formation\]$/[formation]\nyield = true/' "$field" > "$dir/field-1000-yield.toml"
sed 's/^\[formation\]$/[formation]\nyield = true/' scenarios/swarm-10k.toml > "$dir/swarm-10k-yield.toml"
for s in swarm-10k "$dir/swarm-10k-yield.toml" "$field" "$dir/field-1000-yield.toml"; do
  echo "== $(basename "$s" .toml)"
  "$BIN" -q seeds "$s" --count "$SEEDS"
done
