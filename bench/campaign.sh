#!/usr/bin/env bash
# Accuracy and interval-coverage campaign: simulate N seeds per preset with paper noise
# (seeds from FIRST_SEED on; the tests use seeds below 100, so the default 10001.. is
# unseen by any test or tuning), run `grapple batch` on each preset's recordings, and
# print per method x estimator x parameter the worst and mean error and the 95 % interval
# coverage with its binomial (Wilson) uncertainty.
#
# usage: [PRESETS="paper-3dof paper-7dof"] [CONFIG=identify.toml] [MODEL_ERRORS=drawn] [GRAPPLE_BIN=...]
#        bench/campaign.sh [N=100] [FIRST_SEED=10001] [WORK_DIR=temporary]
# CONFIG may name the preset as {preset}, one file per preset
# (CONFIG='bench/spacecraft_uncertainty/{preset}.toml'). MODEL_ERRORS=drawn gives each seed
# its own spacecraft-model errors, the paper's 5 % as one standard deviation (scenario key
# [model_errors] drawn); the default is the same +5 % errors on every seed.
# Needs .venv with pyarrow (`.ci/run` creates it). About 10 MB and ~2 s per recording.
set -euo pipefail
cd "$(dirname "$0")/.."
N=${1:-100}
FIRST=${2:-10001}
W=${3:-$(mktemp -d)}
LAST=$((FIRST + N - 1))
PY=${GRAPPLE_PYTHON:-.venv/bin/python}
# GRAPPLE_BIN: a grapple binary already built (a debug one does: ~4 s per recording).
if [[ -z ${GRAPPLE_BIN:-} ]]; then
    cargo build --release --bin grapple >&2
fi
G=${GRAPPLE_BIN:-${CARGO_TARGET_DIR:-target}/release/grapple}
for preset in ${PRESETS:-paper-3dof paper-7dof}; do
    scenario=$preset
    if [[ ${MODEL_ERRORS:-fixed} == drawn ]]; then
        scenario=$W/$preset-drawn.toml
        printf 'name = "%s"\nmodel = "%s"\n[model_errors]\ndrawn = true\n' "$preset" "$preset" >"$scenario"
    fi
    if [[ ! -d "$W/$preset" ]]; then
        "$G" simulate --scenario "$scenario" --noise paper --seeds "$FIRST..$LAST" \
            -o "$W/$preset.tmp" --quiet >/dev/null
        mv "$W/$preset.tmp" "$W/$preset"
    fi
    config=${CONFIG:+${CONFIG//\{preset\}/$preset}}
    rm -rf "$W/$preset-out"
    "$G" batch "$W/$preset" --out "$W/$preset-out" --quiet ${config:+--config "$config"} >&2
    echo "## $preset: $N seeds ($FIRST..$LAST), paper noise, model errors ${MODEL_ERRORS:-fixed}, ${config:-grapple preset}"
    "$PY" bench/campaign.py "$W/$preset-out"
    echo
done
echo "(recordings kept in $W)" >&2
