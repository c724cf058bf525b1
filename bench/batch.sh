#!/usr/bin/env bash
# Batch benchmark: 20 simulated recordings, one made unreadable on purpose,
# `grapple batch --jobs 2` against `--jobs 1` in the same run.
#
# usage: bench/batch.sh [N=20] [DURATION_S=20]
set -euo pipefail
cd "$(dirname "$0")/.."
N=${1:-20}
DUR=${2:-20}
cargo build --release --bin grapple >&2
G=${CARGO_TARGET_DIR:-target}/release/grapple
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
"$G" simulate --seeds "1..$N" --duration "$DUR" -o "$W/rec" --quiet
# make one recording unreadable: keep the file, destroy its magic and header
victim=$(ls "$W/rec"/*.mcap | sed -n "$(( (N + 1) / 2 ))p")
printf 'GARBAGE-NOT-MCAP' | dd of="$victim" bs=1 seek=0 conv=notrunc status=none
declare -A WALL
for jobs in 1 2; do
    start=$(date +%s.%N)
    "$G" batch "$W/rec" --out "$W/out-$jobs" --jobs "$jobs" || true
    end=$(date +%s.%N)
    WALL[$jobs]=$(echo "$end - $start" | bc -l)
    printf 'jobs %s: wall %.2f s\n' "$jobs" "${WALL[$jobs]}"
    grep -c '| ok |' "$W/out-$jobs/summary.md" | xargs printf '  ok recordings: %s\n'
    grep '| failed |' "$W/out-$jobs/summary.md" | sed 's/^/  /'
done
printf 'speed-up jobs 2 vs jobs 1: %.2fx on %s cores\n' "$(echo "${WALL[1]} / ${WALL[2]}" | bc -l)" "$(nproc)"
