#!/usr/bin/env bash
# Runs each fuzz target for a given number of executions (libFuzzer -runs) on its seed
# corpus (fuzz/seed.py), one target after another, and prints executions, wall time and
# crashes per target. Crashes land in fuzz/artifacts/<target>/ (turn each into a test).
# Needs a nightly toolchain and cargo-fuzz (`cargo install cargo-fuzz --locked`).
# Usage: fuzz/run.sh [RUNS] [TARGET...]    (default 1000000 runs, every target)
# Built without sanitizer (-s none) and with debug assertions (-a): panics, overflow and
# aborts are crashes; the C decoders (zstd, lz4) are not checked by ASan.
set -euo pipefail
cd "$(dirname "$0")"
runs=${1:-1000000}
shift || true
targets=("$@")
if [[ ${#targets[@]} -eq 0 ]]; then
  targets=(mcap_indexed mcap_linear mcap_truncated cdr ros1 protobuf json tf model_toml urdf
    mapping config)
fi
py=${GRAPPLE_PYTHON:-../.venv/bin/python}
# The grapple binary that writes the seed recordings: GRAPPLE_BIN, else a release build.
bin=${GRAPPLE_BIN:-}
if [[ ! -d corpus ]]; then
  if [[ -z $bin ]]; then
    (cd .. && cargo build --release --quiet --bin grapple)
    bin=$(cd .. && realpath "${CARGO_TARGET_DIR:-target}/release/grapple")
  fi
  (cd .. && "$py" fuzz/seed.py "$bin")
fi
cargo +nightly fuzz build -s none -a
for t in "${targets[@]}"; do
  max_len=4096
  case $t in mcap_*) max_len=65536 ;; esac
  mkdir -p "corpus/$t" "artifacts/$t"
  start=$(date +%s)
  set +e
  cargo +nightly fuzz run -s none -a "$t" "corpus/$t" -- -runs="$runs" -max_len="$max_len" \
    -rss_limit_mb=2048 -timeout=20 -print_final_stats=1 >"artifacts/$t/log.txt" 2>&1
  rc=$?
  set -e
  secs=$(( $(date +%s) - start ))
  log="artifacts/$t/log.txt"
  stat() { grep -o "stat::$1: *[0-9]*" "$log" | grep -o '[0-9]*$' || echo "?"; }
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | grep -o '[0-9]*' || echo "?")
  crashes=$(find "artifacts/$t" -name 'crash-*' -o -name 'oom-*' -o -name 'timeout-*' | wc -l)
  echo "$t: $(stat number_of_executed_units) executions in $secs s ($(stat average_exec_per_sec) exec/s), cov $cov, exit $rc, $crashes crash/oom/timeout files"
done
