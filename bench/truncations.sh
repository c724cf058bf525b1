#!/usr/bin/env bash
# 1000 truncations of each committed recording, read by `grapple inspect --json` and by the
# official Python mcap reader; see bench/truncation_campaign.py for the checks.
# Usage: bench/truncations.sh [CUTS] [JOBS]   (needs .venv with tests/interop/requirements.txt)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
py=${GRAPPLE_PYTHON:-.venv/bin/python}
"$py" bench/truncation_campaign.py --bin target/release/grapple --cuts "${1:-1000}" \
  --jobs "${2:-2}" recordings/*.mcap
