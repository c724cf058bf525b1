#!/usr/bin/env bash
# FLIPS single-bit flips (default 1000) on each of paper-3dof, paper-7dof and
# panda-spacecraft, each through `grapple identify --json` (release build); see
# bench/flip_campaign.py for the checks. Results: target/flips-NAME.jsonl.
# Usage: bench/flips.sh [FLIPS] [JOBS]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet --bin grapple
bin=${CARGO_TARGET_DIR:-target}/release/grapple
py=${GRAPPLE_PYTHON:-.venv/bin/python}
for rec in paper-3dof paper-7dof panda-spacecraft; do
  "$py" bench/flip_campaign.py --bin "$bin" --flips "${1:-1000}" --jobs "${2:-2}" \
    --out "target/flips-$rec.jsonl" "recordings/$rec.mcap"
done
