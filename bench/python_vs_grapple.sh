#!/usr/bin/env bash
# grapple against the Python pipeline a user would write instead: wall times,
# best of $REPEAT (default 3), measured in one run on this machine.
#
#   python:  bench/python_pipeline.py FILE (official mcap + mcap-ros2-support readers, the
#            world-frame two-step contact method, numpy LS over disjoint 0.1 s windows);
#            whole process, interpreter start and imports included.
#   grapple: `grapple identify FILE` (release, default preset: both methods, LS and RLS
#            lanes, table to stdout), and the full default job with `--parquet DIR --report
#            DIR` into a temporary directory.
#
# Usage: bench/python_vs_grapple.sh [FILE]     (default recordings/paper-7dof.mcap)
# Python packages: .venv (as .ci/run makes it); bench/requirements.txt is installed into it
# when mcap, mcap_ros2 or numpy is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
file=${1:-recordings/paper-7dof.mcap}
repeat=${REPEAT:-3}

if [[ ! -x .venv/bin/python ]]; then
  python3 -m venv .venv
fi
if ! .venv/bin/python -c 'import mcap, mcap_ros2, numpy' 2>/dev/null; then
  .venv/bin/python -m pip install --quiet --disable-pip-version-check -r bench/requirements.txt
fi
py=.venv/bin/python

cargo build --release -p grapple -p grapple-bench --bin grapple --bin bare_read # as bench/rates.sh: one build of grapple
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cp "${CARGO_TARGET_DIR:-target}"/release/grapple "$tmp/grapple" # the target directory is shared: measure a fixed copy
bin=$tmp/grapple

now() { date +%s.%N; }
# best NAME CMD...: best wall time of REPEAT runs into $tmp/NAME.best, last stdout in $tmp/NAME.out
best() {
  local name=$1 b=1e9 s e
  shift
  for _ in $(seq "$repeat"); do
    rm -rf "$tmp/pq" "$tmp/report"
    s=$(now)
    if ! "$@" >"$tmp/$name.out" 2>"$tmp/$name.err"; then
      echo "failed: $*" >&2
      tail -n 20 "$tmp/$name.err" >&2
      exit 1
    fi
    e=$(now)
    b=$(python3 -c "import sys; print(min(float(sys.argv[1]), float(sys.argv[2]) - float(sys.argv[3])))" "$b" "$e" "$s")
  done
  echo "$b" >"$tmp/$name.best"
}

best python "$py" bench/python_pipeline.py "$file" --json
best identify "$bin" identify "$file"
best full "$bin" identify "$file" --parquet "$tmp/pq" --report "$tmp/report"
"$bin" identify "$file" --json >"$tmp/identify.json" || { echo "failed: grapple identify --json" >&2; exit 1; }

echo "$(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)"
python3 - "$tmp" "$file" "$repeat" <<'PY'
import json, math, sys
d, file, repeat = sys.argv[1], sys.argv[2], sys.argv[3]
t = {k: float(open(f"{d}/{k}.best").read()) for k in ("python", "identify", "full")}
py = json.load(open(f"{d}/python.out"))
g = json.load(open(f"{d}/identify.json"))
print(f"{file}, best of {repeat} wall times")
tm = py["timing"]
print(f"  python pipeline (contact, two-step LS, 0.1 s windows): {t['python']:8.3f} s  "
      f"(imports {tm['import_s']:.2f}, read+decode {tm['read_decode_s']:.2f}, compute {tm['compute_s']:.2f})")
print(f"  grapple identify (default preset, table):              {t['identify']:8.3f} s  "
      f"python / grapple = {t['python'] / t['identify']:.1f}x")
print(f"  grapple identify --parquet --report (full job):        {t['full']:8.3f} s  "
      f"python / grapple = {t['python'] / t['full']:.1f}x   (target: at least 10x)")
print("\nestimates against the truth (centroid: |error vector| mm; principal inertias in %):")
e = py["errors"]
if e:
    print(f"  python contact two-step LS:  mass {e['mass_pct']:+8.3f} %  centroid {e['com_mm']:8.2f} mm  "
          f"Ixx {e['Ixx_pct']:+8.3f}  Iyy {e['Iyy_pct']:+8.3f}  Izz {e['Izz_pct']:+8.3f}  "
          f"({py['info']['spikes_removed']} spikes removed)")
lanes = []
for r in g["summary"]:
    if (r["method"], r["estimator"]) not in lanes:
        lanes.append((r["method"], r["estimator"]))
for method, est in lanes:
    row = {r["parameter"]: r for r in g["summary"] if r["method"] == method and r["estimator"] == est}
    if row["m"]["error_percent"] is None:
        continue
    com = 1e3 * math.sqrt(sum(row[c]["error_abs"] ** 2 for c in ("ax", "ay", "az")))
    print(f"  grapple {method + ' ' + est:20} mass {row['m']['error_percent']:+8.3f} %  centroid {com:8.2f} mm  "
          + "  ".join(f"{p} {row[p]['error_percent']:+8.3f}" for p in ("Ixx", "Iyy", "Izz")))
PY
