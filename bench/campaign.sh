#!/usr/bin/env bash
# Accuracy and interval-coverage campaign: simulate N seeds per preset with paper noise
# (seeds from FIRST_SEED on; the tests use seeds below 100, so the default 10001.. is
# unseen by any test or tuning), run `grapple batch` on each preset's recordings, and
# print per method x estimator x parameter the worst and mean error and the 95 % interval
# coverage with its binomial (Wilson) uncertainty.
#
# usage: [PRESETS="paper-3dof paper-7dof"] [CONFIG=identify.toml] bench/campaign.sh [N=100] [FIRST_SEED=10001] [WORK_DIR=temporary]
# Needs .venv with pyarrow (`.ci/run` creates it). About 10 MB and ~2 s per recording.
set -euo pipefail
cd "$(dirname "$0")/.."
N=${1:-100}
FIRST=${2:-10001}
W=${3:-$(mktemp -d)}
LAST=$((FIRST + N - 1))
PY=${GRAPPLE_PYTHON:-.venv/bin/python}
cargo build --release --bin grapple >&2
G=${CARGO_TARGET_DIR:-target}/release/grapple
for preset in ${PRESETS:-paper-3dof paper-7dof}; do
    if [[ ! -d "$W/$preset" ]]; then
        "$G" simulate --scenario "$preset" --noise paper --seeds "$FIRST..$LAST" \
            -o "$W/$preset.tmp" --quiet >/dev/null
        mv "$W/$preset.tmp" "$W/$preset"
    fi
    rm -rf "$W/$preset-out"
    "$G" batch "$W/$preset" --out "$W/$preset-out" --quiet ${CONFIG:+--config "$CONFIG"} >&2
    echo "## $preset: $N seeds ($FIRST..$LAST), paper noise, ${CONFIG:-grapple preset}"
    "$PY" bench/campaign.py "$W/$preset-out"
    echo
done
echo "(recordings kept in $W)" >&2
