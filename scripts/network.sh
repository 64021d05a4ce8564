#!/usr/bin/env bash
# scripts/network.sh [BIN] [RUNS] [SPECS...]: the README's networked-swarm figures. Each SPEC is
# COUNT@RATE (processes at ticks per second) and is flown RUNS times (default 1) as
# `echelon swarm FILE --rate RATE`, one run after another, the file being scenarios/swarm-50.toml
# resized to COUNT members with COUNT/10 random crashes (a 28 x 28 box beyond 50), each run on
# seed 3 + its index, so that the runs differ in spawn and in who is killed when. A line per
# run: its result and network.json's figures (kills: the faults made real before the end; held:
# the ticks the clock held for a quorum, and for how long in all; ended: the iterations at
# which the members' own missions ended; apart: the sayings that were not what the observer's
# replica of their member held, distributed coordination; otherwise: the members whose own
# re-formations were not the observer's). BIN defaults to
# target/release/echelon, the SPECS to 20@20 50@20 50@10 100@10. Needs a build with the `net` feature. With KEEP=DIR set,
# each run's directory is kept as DIR/COUNT@RATE-SEED; with COORDINATION=distributed the swarm
# flies distributed coordination (up to 64 members); SWARM_FLAGS are passed to `echelon swarm`
# (for example SWARM_FLAGS=--own-clocks, with COORDINATION=distributed).
set -euo pipefail
BIN=${1:-target/release/echelon}; RUNS=${2:-1}; shift $(( $# > 2 ? 2 : $# ))
SPECS=("$@"); [ ${#SPECS[@]} -gt 0 ] || SPECS=(20@20 50@20 50@10 100@10)
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT

# swarm COUNT SEED: scenarios/swarm-50.toml with COUNT members, COUNT/10 random kills, seed SEED.
swarm() {
  local n=$1 seed=$2 side=20.0
  [ "$n" -gt 50 ] && side=28.0
  sed -e "s/^count = 50/count = $n/" -e "s/^seed = 3/seed = $seed/" \
    -e "s/max = \[20.0, 20.0, 3.0\]/max = [$side, $side, 3.0]/" \
    -e "s/random = { count = 5,/random = { count = $((n / 10)),/" \
    -e "s/\"swarm-50\"/\"swarm-$n\"/" \
    -e "s/^\[params\]$/[params]\ncoordination = \"${COORDINATION:-centralised}\"/" \
    scenarios/swarm-50.toml >"$dir/swarm-$n-$seed.toml"
  # A changed swarm-50.toml would otherwise fly unresized, and the line would be of another swarm.
  grep -q "^count = $n$" "$dir/swarm-$n-$seed.toml" &&
    grep -q "^seed = $seed$" "$dir/swarm-$n-$seed.toml" &&
    grep -q "random = { count = $((n / 10))," "$dir/swarm-$n-$seed.toml" &&
    grep -q "^coordination = \"${COORDINATION:-centralised}\"$" "$dir/swarm-$n-$seed.toml" ||
    { echo "scripts/network.sh: scenarios/swarm-50.toml no longer resizes to $n members" >&2; exit 1; }
  echo "$dir/swarm-$n-$seed.toml"
}

printf '%-9s %4s %8s %6s %5s %11s %7s %9s %9s %10s %8s %8s %7s %10s %13s %9s %5s %s\n' spec \
  seed arrived ticks kills held/s ready_s age_p50 age_p99 received/s heard/s cpu/mem dropped \
  collisions max_flight_E% ended apart otherwise
for spec in "${SPECS[@]}"; do
  n=${spec%@*}; rate=${spec#*@}
  for k in $(seq 0 $((RUNS - 1))); do
    seed=$((3 + k)); out="$dir/run"
    rm -rf "$out"
    file=$(swarm "$n" "$seed")
    "$BIN" swarm "$file" --rate "$rate" ${SWARM_FLAGS:-} -q --out "$out" >/dev/null 2>&1 || true
    python3 - "$out" "$spec" "$seed" <<'EOF'
import json, sys
out, spec, seed = sys.argv[1:]
try:
    net = json.load(open(f"{out}/network.json"))
    m = json.load(open(f"{out}/metrics.json"))
except (OSError, ValueError) as e:
    print(f"{spec:<9} {seed:>4}  no files: {e}")
    sys.exit()
dropped = sum(v for k, v in net.get("rejected", {}).items() if isinstance(v, int))
held = f"{net['held_ticks']}/{net['held_s']:.2f}"
# The iterations at which the members' own missions ended (one figure if all at once).
e = net.get("members_ended") or ["-", "-"]
ended = str(e[0]) if e[0] == e[1] else f"{e[0]}-{e[1]}"
# A swarm that never flew (it failed in gathering) has no flight E.
flight = m["formation_error"]["max_flight_pct"]
flight = "-" if flight is None else f"{flight:.3f}"
print(f"{spec:<9} {seed:>4} {str(m['success']):>8} {net['ticks']:>6} {len(net['faults']):>5} "
      f"{held:>11} {net['mesh_s']:>7.1f} "
      f"{net['age_p50_ms']:>9.1f} {net['age_p99_ms']:>9.1f} {net['received_per_s']:>10.0f} "
      f"{net['heard_per_s']:>8.0f} "
      f"{net['cpu_pct_mean']:>7.1f}% {dropped:>7} {m['collisions']:>10} "
      f"{flight:>13} {ended:>9} {net.get('observer_replica_apart', 0):>5} "
      f"{len(net.get('formed_otherwise', []))}")
EOF
    if [ -n "${KEEP:-}" ]; then
      mkdir -p "$KEEP" && rm -rf "${KEEP:?}/$spec-$seed" && mv "$out" "$KEEP/$spec-$seed"
    fi
  done
done
