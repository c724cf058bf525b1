#!/usr/bin/env bash
# Object storage, measured in one run on this machine (release build) against a local S3
# server (moto, from the .venv that .ci/run makes, or $GRAPPLE_PYTHON):
#
#   1. Range reads: an hour of paper-7dof (its preset rate, paper noise, seed 1) in the
#      bucket; `identify --from 1500 --to 2100` (a 10-minute stretch) and a whole
#      `identify`, each with the bytes fetched against the object's size (identify's
#      stderr note), and the same stretch from the local file, for the wall times.
#   2. Scaling: $N recordings (default 20: 100 s of paper-3dof, seeds 1..N) in the bucket;
#      one `batch` process (all cores) against 4 `--shard I/4` processes at once plus
#      `batch merge`, wall time of each, and whether the two campaign summaries agree.
#
# Recordings go to a temporary directory removed at exit (KEEP=DIR keeps and reuses them).
set -euo pipefail
cd "$(dirname "$0")/.."
py=${GRAPPLE_PYTHON:-$PWD/.venv/bin/python}
n=${N:-20}
cargo build --release --bin grapple
if [[ -n ${KEEP:-} ]]; then dir=$KEEP; mkdir -p "$dir"; else dir=$(mktemp -d); trap 'rm -rf "$dir"; kill $moto 2>/dev/null' EXIT; fi
bin=$dir/grapple
cp "${CARGO_TARGET_DIR:-target}/release/grapple" "$bin"
s3=tests/interop/s3.py
port=$("$py" -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
"$py" "$s3" serve "$port" >"$dir/moto.log" 2>&1 &
moto=$!
export AWS_ENDPOINT_URL=http://127.0.0.1:$port AWS_ALLOW_HTTP=true AWS_ACCESS_KEY_ID=bench \
  AWS_SECRET_ACCESS_KEY=bench AWS_REGION=us-east-1
for _ in $(seq 100); do "$py" -c "import socket; socket.create_connection(('127.0.0.1', $port))" 2>/dev/null && break; sleep 0.2; done
now() { date +%s.%N; }
# wall OUT ERR CMD...: runs CMD with its stdout and stderr to OUT and ERR; prints its wall time, s.
wall() { local out=$1 err=$2 s e; shift 2; s=$(now); "$@" >"$out" 2>"$err" || true; e=$(now); python3 -c "print(f'{$e - $s:.1f}')"; }
fetched() { sed -n 's/.*: fetched \([0-9]*\) of \([0-9]*\) bytes.*/\1 \2/p' "$1"; }

echo "== range reads: an hour of paper-7dof in the bucket"
hour=$dir/hour.mcap
[[ -f $hour ]] || "$bin" simulate --scenario paper-7dof --noise paper --seed 1 --duration 3600 -o "$hour" --quiet
"$py" "$s3" put bench hour "$hour"
size=$(stat -c %s "$hour")
t=$(wall "$dir/stretch.json" "$dir/stretch.err" "$bin" identify s3://bench/hour/hour.mcap --from 1500 --to 2100 --json)
read -r got total < <(fetched "$dir/stretch.err")
echo "stretch 1500..2100 s from the bucket: fetched $got of $total bytes ($(python3 -c "print(f'{100*$got/$total:.1f}')") %), ${t} s"
t=$(wall "$dir/stretch-local.json" /dev/null "$bin" identify "$hour" --from 1500 --to 2100 --json)
echo "stretch 1500..2100 s from the local file: ${t} s; same Table 6: $(cmp -s <(grep -v '"recording"' "$dir/stretch.json") <(grep -v '"recording"' "$dir/stretch-local.json") && echo yes || echo NO)"
t=$(wall /dev/null "$dir/whole.err" "$bin" identify s3://bench/hour/hour.mcap --json)
read -r got total < <(fetched "$dir/whole.err")
echo "whole hour from the bucket: fetched $got of $total bytes ($(python3 -c "print(f'{100*$got/$total:.1f}')") %), ${t} s (object $size bytes)"

echo "== scaling: $n recordings of 100 s paper-3dof, 1 process against 4 shards"
mkdir -p "$dir/camp"
for s in $(seq "$n"); do
  f=$dir/camp/seed$(printf %03d "$s").mcap
  [[ -f $f ]] || "$bin" simulate --scenario paper-3dof --noise paper --seed "$s" -o "$f" --quiet
done
"$py" "$s3" put bench camp "$dir"/camp/*.mcap
t1=$(wall /dev/null /dev/null "$bin" batch s3://bench/camp/ --out s3://bench/one --quiet)
shards() {
  local pids=() i
  for i in 0 1 2 3; do "$bin" batch s3://bench/camp/ --out s3://bench/four --quiet --jobs 1 --shard "$i/4" >/dev/null 2>&1 & pids+=($!); done
  for i in "${pids[@]}"; do wait "$i" || true; done
  "$bin" batch merge s3://bench/four >/dev/null 2>&1
}
t4=$(wall /dev/null /dev/null shards)
same=$("$py" - <<PY
import json, subprocess
get = lambda k: json.loads(subprocess.check_output(["$py", "$s3", "parquet", "bench", k]))["data"]
print("yes" if get("one/campaign_summary.parquet") == get("four/campaign_summary.parquet") else "NO")
PY
)
echo "1 process (2 jobs): ${t1} s; 4 shards + merge: ${t4} s; ratio $(python3 -c "print(f'{$t4/$t1:.2f}')"); same campaign summary: $same"
