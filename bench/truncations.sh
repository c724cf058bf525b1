#!/usr/bin/env bash
# CUTS truncations (default 1000) of each of paper-3dof, paper-7dof and panda-spacecraft,
# read by `grapple inspect --json` and by the official Python mcap reader; see
# bench/truncation_campaign.py for the checks.
# Usage: bench/truncations.sh [CUTS] [JOBS]   (needs .venv with tests/interop/requirements.txt)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet --bin grapple
bin=${CARGO_TARGET_DIR:-target}/release/grapple
py=${GRAPPLE_PYTHON:-.venv/bin/python}
"$py" bench/truncation_campaign.py --bin "$bin" --cuts "${1:-1000}" \
  --jobs "${2:-2}" recordings/paper-3dof.mcap recordings/paper-7dof.mcap \
  recordings/panda-spacecraft.mcap
