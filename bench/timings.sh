#!/usr/bin/env bash
# Wall-time figures, measured in one run on this machine:
#   simulate 100 s of paper-7dof (200 Hz), identify it with no sink (baseline: a bare read
#   of the same file by `inspect`), and identify with --rerun save= (ratio against no sink).
# Usage: bench/timings.sh [profile]   (profile: dev (default) or release)
set -euo pipefail
cd "$(dirname "$0")/.."
profile=${1:-dev}
cargo build --quiet --profile "$profile"
dir=target/$([[ $profile == dev ]] && echo debug || echo "$profile")
bin=$dir/grapple
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
best() { # best of 3 wall times of a command, seconds
  local b=1e9
  for _ in 1 2 3; do
    local s e; s=$(date +%s.%N); "$@" >/dev/null 2>&1; e=$(date +%s.%N)
    b=$(python3 -c "print(min($b, $e - $s))")
  done
  echo "$b"
}
sim=$(best "$bin" simulate --scenario paper-7dof --noise paper --seed 1 -o "$tmp/p7.mcap" --quiet)
read_only=$(best "$bin" inspect "$tmp/p7.mcap")
ident=$(best "$bin" identify "$tmp/p7.mcap")
ident_rr=$(best "$bin" identify "$tmp/p7.mcap" --rerun "save=$tmp/p7.rrd")
rrd=$(stat -c %s "$tmp/p7.rrd")
python3 - "$sim" "$read_only" "$ident" "$ident_rr" "$rrd" <<'PY'
import sys
sim, read, ident, rr, rrd = map(float, sys.argv[1:])
print(f"simulate paper-7dof 100 s @200 Hz, paper noise: {sim:.3f} s")
print(f"inspect (bare read of the same file):          {read:.3f} s")
print(f"identify, no sink:                              {ident:.3f} s  ({ident/read:.2f}x the bare read)")
print(f"identify --rerun save=:                         {rr:.3f} s  ({rr/ident:.2f}x no sink), .rrd {rrd/1e6:.1f} MB")
PY
