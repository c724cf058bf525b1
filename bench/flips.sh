#!/usr/bin/env bash
# 1000 single-bit flips over the committed recordings, each through `grapple identify
# --json` (release build); see bench/flip_campaign.py for the checks.
# Usage: bench/flips.sh [FLIPS] [JOBS]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
py=${GRAPPLE_PYTHON:-.venv/bin/python}
"$py" bench/flip_campaign.py --bin target/release/grapple --flips "${1:-1000}" \
  --jobs "${2:-2}" --out target/flips.jsonl recordings/*.mcap
