#!/usr/bin/env bash
# Paper-noise campaign (both presets, seeds 1-3) through both configurations; prints the
# error table of the identifiers issue. Usage: bench/table6.sh [DIR]
set -e
B=${GRAPPLE_BIN:-target/debug/grapple}
d=${1:-out/table6}; mkdir -p $d
for sc in paper-3dof paper-7dof; do for seed in 1 2 3; do
  f=$d/$sc-$seed.mcap; [[ -f $f ]] || $B simulate --scenario $sc --noise paper --seed $seed -o $f --quiet >/dev/null
  for pr in paper grapple; do $B identify $f --preset $pr --json > $d/$sc-$seed-$pr.json; done
done; done
python3 "$(dirname "$0")/table6.py" "$d"
