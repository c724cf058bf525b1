#!/usr/bin/env bash
# What each stage of the default job costs, measured in one run on this machine: wall and
# CPU (user + sys) time of `grapple identify FILE --json` with the default preset, then with
# the spike filter off, the bias compensation's copies off, both off, and both off with one
# lane (the contact method's LS, the work bench/python_pipeline.py does), each against a bare
# `mcap::MessageStream` iteration of the same file (bench/bare_read.rs).
#
#   bench/stages.sh [FILE...]      (default recordings/paper-7dof.mcap; the 1 kHz files of
#                                  `KEEP=DIR bench/rates.sh` are the ones issue 25 names)
#
# Per configuration: the best wall time of $REPEAT runs (default 3) and the CPU time of that
# run. The filter's and the copies' CPU are the default's minus the run without them. On C
# cores a job of CPU time T takes at least T / C of wall time, so the last line says how much
# CPU time a given ratio to the bare read leaves on this machine ($RATIO, default 2).
set -euo pipefail
cd "$(dirname "$0")/.."
repeat=${REPEAT:-3}
ratio=${RATIO:-2}
files=("$@")
[[ ${#files[@]} -gt 0 ]] || files=(recordings/paper-7dof.mcap)

cargo build --release -p grapple -p grapple-bench --bin grapple --bin bare_read
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
target=${CARGO_TARGET_DIR:-target}/release
cp "$target/grapple" "$target/bare_read" "$tmp/" # the target directory is shared: measure fixed copies

printf 'hampel = false\n' >"$tmp/no-filter.toml"
printf 'bias_compensation = false\n' >"$tmp/no-copies.toml"
printf 'hampel = false\nbias_compensation = false\n' >"$tmp/neither.toml"
printf 'hampel = false\nbias_compensation = false\nmethods = ["contact"]\nestimators = ["ls"]\n' >"$tmp/contact-ls.toml"

# measure NAME CMD...: "NAME WALL CPU" of the run with the best wall time of $repeat
measure() {
  local name=$1 best="" line
  shift
  for _ in $(seq "$repeat"); do
    if ! /usr/bin/time -f '%e %U %S' -o "$tmp/time" "$@" >/dev/null 2>"$tmp/err"; then
      echo "failed: $*" >&2
      tail -n 20 "$tmp/err" >&2
      exit 1
    fi
    line=$(awk '{ printf "%.2f %.2f", $1, $2 + $3 }' "$tmp/time")
    if [[ -z $best ]] || awk -v a="${line%% *}" -v b="${best%% *}" 'BEGIN { exit !(a < b) }'; then
      best=$line
    fi
  done
  echo "$name $best"
}

cores=$(nproc)
echo "$cores cores, load average $(cut -d' ' -f1-3 /proc/loadavg); best of $repeat"
for f in "${files[@]}"; do
  {
    measure bare "$tmp/bare_read" "$f"
    measure default "$tmp/grapple" identify "$f" --json
    for c in no-filter no-copies neither contact-ls; do
      measure "$c" "$tmp/grapple" identify "$f" --json --config "$tmp/$c.toml"
    done
  } >"$tmp/rows"
  echo
  echo "$f"
  awk -v cores="$cores" -v ratio="$ratio" '
    { name[NR] = $1; wall[$1] = $2; cpu[$1] = $3; n = NR }
    END {
      printf "%-28s %8s %8s %10s %10s\n", "job", "wall s", "CPU s", "wall/bare", "CPU/bare"
      for (i = 1; i <= n; i++) {
        k = name[i]
        printf "%-28s %8.2f %8.2f %9.2fx %9.2fx\n", k, wall[k], cpu[k], wall[k] / wall["bare"], cpu[k] / cpu["bare"]
      }
      printf "spike filter (default - no-filter) %8.2f CPU s, %.2fx the bare read\n", cpu["default"] - cpu["no-filter"], (cpu["default"] - cpu["no-filter"]) / cpu["bare"]
      printf "copies (default - no-copies)       %8.2f CPU s, %.2fx the bare read\n", cpu["default"] - cpu["no-copies"], (cpu["default"] - cpu["no-copies"]) / cpu["bare"]
      printf "%sx the bare read on %d cores leaves at most %.2f CPU s; the default job takes %.2f\n", ratio, cores, ratio * wall["bare"] * cores, cpu["default"]
    }' "$tmp/rows"
done
