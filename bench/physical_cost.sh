#!/usr/bin/env bash
# The cost of the physically consistent lane (docs/design.md section 14), measured in one
# run: `identify --json --threads 1` of a recording with the preset's default lanes, and
# with the same lanes less `ls-physical` (the baseline), each the best of 5 runs taken in
# turn. Prints both wall times and their ratio.
# Usage: bench/physical_cost.sh [BIN] [RECORDING]   (defaults: target/release/grapple,
#        recordings/paper-3dof.mcap; build the binary first with `cargo build --release`)
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-target/release/grapple}
rec=${2:-recordings/paper-3dof.mcap}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
printf 'estimators = ["ls", "rls"]\n' >"$tmp/without.toml"
python3 - "$bin" "$rec" "$tmp/without.toml" <<'PY'
import subprocess, sys, time
binary, rec, without = sys.argv[1:]
runs = {"default lanes": [], "without ls-physical": []}
for _ in range(5):
    for name, extra in (("default lanes", []), ("without ls-physical", ["--config", without])):
        t = time.perf_counter()
        subprocess.run([binary, "identify", rec, "--json", "--threads", "1", *extra],
                       check=True, capture_output=True)
        runs[name].append(time.perf_counter() - t)
best = {k: min(v) for k, v in runs.items()}
for k, v in best.items():
    print(f"{k:22s} {v:.3f} s (best of 5)")
print(f"ratio                  {best['default lanes'] / best['without ls-physical']:.2f}x")
PY
