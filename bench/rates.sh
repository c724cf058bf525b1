#!/usr/bin/env bash
# Real sensor rates and hour-long passes, measured in one run on this machine.
#
#   bench/rates.sh [speed]     paper-7dof at 1 kHz with paper noise (seed 1), for each of
#                              $DURATIONS seconds (default "600 3600"): wall time of
#                              `grapple identify FILE --json` (default preset: both methods,
#                              the default lanes) against a bare `mcap::MessageStream`
#                              iteration of the same file (bench/bare_read.rs, best of 3),
#                              peak RSS of identify per duration and the longest against the
#                              shortest, then the Table 6 errors of every lane on the longest
#                              file.
#   bench/rates.sh accuracy    100 s of paper-7dof and paper-3dof with paper noise at sample
#                              periods $PERIODS (default 0.01 0.005 0.001 0.0002: 100 Hz,
#                              200 Hz, 1 kHz, 5 kHz; max_step = min(period, 0.0025)), seeds
#                              $SEEDS (default 101 102 103; the tests use other seeds):
#                              the contact method's errors per rate (mass %, centroid |error|
#                              mm, worst principal inertia %) for its default lanes (LS, RLS).
#                              Identify runs the grapple preset with methods = ["contact"]
#                              only (the lanes are independent; this halves the time).
#
# Scenarios are TOML files that change only sample_period, max_step and duration of the
# paper-7dof (or paper-3dof) preset; recordings go to a temporary directory that is removed
# at exit. KEEP=DIR keeps them in DIR and reuses a recording whose scenario is unchanged.
# Quick check: DURATIONS="60 120" bench/rates.sh ; SEEDS=101 PERIODS="0.005 0.001" bench/rates.sh accuracy
# The hour file takes ~2 GB of disk and several minutes to simulate and identify.
set -euo pipefail
cd "$(dirname "$0")/.."

mode=${1:-speed}
case $mode in
  speed | accuracy) ;;
  *) echo "usage: bench/rates.sh [speed|accuracy]" >&2; exit 2 ;;
esac

cargo build --release -p grapple -p grapple-bench --bin grapple --bin bare_read

if [[ -n ${KEEP:-} ]]; then
  dir=$KEEP
  mkdir -p "$dir"
else
  dir=$(mktemp -d)
  trap 'rm -rf "$dir"' EXIT
fi
# Private copies: the target directory is shared, and a rebuild during the run must not
# change the binaries being measured.
cp "${CARGO_TARGET_DIR:-target}"/release/grapple "$dir/grapple"
cp "${CARGO_TARGET_DIR:-target}"/release/bare_read "$dir/bare_read"
bin=$dir/grapple
bare=$dir/bare_read

now() { date +%s.%N; }
elapsed() { python3 -c "import sys; print(f'{float(sys.argv[2]) - float(sys.argv[1]):.3f}')" "$1" "$2"; }

# Peak RSS: GNU time if it works, else Python's getrusage of the child, else none.
if /usr/bin/time -v true >/dev/null 2>&1; then
  rss_tool=gnu-time
elif command -v python3 >/dev/null 2>&1; then
  rss_tool=python
else
  rss_tool=none
fi

# run_measured PREFIX CMD...: runs CMD with stdout to PREFIX.out, stderr to PREFIX.err;
# writes "wall_s maxrss_kB" (maxrss "nan" when unknown) to PREFIX.m.
run_measured() {
  local p=$1 s e rss=nan rc=0
  shift
  s=$(now)
  case $rss_tool in
    gnu-time)
      /usr/bin/time -v -o "$p.tv" "$@" >"$p.out" 2>"$p.err" || rc=$?
      rss=$(sed -n 's/^\s*Maximum resident set size (kbytes): //p' "$p.tv")
      ;;
    python)
      python3 - "$p" "$@" <<'PY' || rc=$?
import resource, subprocess, sys
p, cmd = sys.argv[1], sys.argv[2:]
with open(p + ".out", "wb") as out, open(p + ".err", "wb") as err:
    rc = subprocess.run(cmd, stdout=out, stderr=err).returncode
with open(p + ".rss", "w") as f:
    f.write(str(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss))
sys.exit(rc)
PY
      rss=$(cat "$p.rss")
      ;;
    none) "$@" >"$p.out" 2>"$p.err" || rc=$? ;;
  esac
  e=$(now)
  echo "$(elapsed "$s" "$e") ${rss:-nan}" >"$p.m"
  if ((rc != 0)); then
    echo "  failed (exit $rc): $*" >&2
    tail -n 5 "$p.err" >&2
  fi
  return 0
}

# simulate MODEL PERIOD DURATION SEED -> path of the recording (reused under KEEP when its
# scenario file is unchanged).
simulate() {
  local model=$1 period=$2 duration=$3 seed=$4
  local name="$model-p$period-d$duration-s$seed"
  local step
  step=$(python3 -c "import sys; print(min(float(sys.argv[1]), 0.0025))" "$period")
  local toml=$dir/$name.toml f=$dir/$name.mcap
  local text
  text=$(printf 'name = "%s"\nmodel = "%s"\nsample_period = %s\nmax_step = %s\nduration = %s\n' \
    "$model" "$model" "$period" "$step" "$duration")
  if [[ -f $f && -f $toml && "$(cat "$toml")" == "$text" ]]; then
    echo "reusing $f" >&2
  else
    printf '%s\n' "$text" >"$toml"
    local s
    s=$(now)
    "$bin" simulate --scenario "$toml" --noise paper --seed "$seed" -o "$f" --quiet >&2
    echo "  simulated in $(elapsed "$s" "$(now)") s" >&2
  fi
  echo "$f"
}

if [[ $mode == speed ]]; then
  read -r -a durations <<<"${DURATIONS:-600 3600}"
  echo "rss tool: $rss_tool; recordings in $dir; $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)" >&2
  results=()
  for d in "${durations[@]}"; do
    f=$(simulate paper-7dof 0.001 "$d" 1)
    best=1e9
    for _ in 1 2 3; do
      run_measured "$dir/bare-$d" "$bare" "$f"
      best=$(python3 -c "import sys; print(min(float(sys.argv[1]), float(sys.argv[2])))" "$best" "$(cut -d' ' -f1 "$dir/bare-$d.m")")
    done
    echo "$best" >"$dir/bare-$d.best"
    echo "  bare read: $(cat "$dir/bare-$d.out")" >&2
    echo "  identify $f ..." >&2
    run_measured "$dir/identify-$d" "$bin" identify "$f" --json
    results+=("$d")
  done
  echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
  python3 - "$dir" "${results[@]}" <<'PY'
import json, math, os, sys
d, durations = sys.argv[1], sys.argv[2:]
rows = []
for dur in durations:
    bare = float(open(f"{d}/bare-{dur}.best").read())
    bare_out = open(f"{d}/bare-{dur}.out").read().split()
    msgs = int(bare_out[1])
    wall, rss = open(f"{d}/identify-{dur}.m").read().split()
    f = f"{d}/paper-7dof-p0.001-d{dur}-s1.mcap"
    rows.append((dur, msgs, os.path.getsize(f) / 1e6, bare, float(wall), float(rss) / 1024))
print("\npaper-7dof at 1 kHz, paper noise, seed 1; release build; identify = default preset, --json")
print(f"{'duration':>9} {'messages':>10} {'file MB':>8} {'bare s':>8} {'identify s':>11} {'ratio':>7} {'peak RSS MB':>12}")
for dur, msgs, mb, bare, wall, rss in rows:
    print(f"{dur + ' s':>9} {msgs:>10} {mb:>8.1f} {bare:>8.2f} {wall:>11.2f} {wall / bare:>6.1f}x {rss:>12.1f}")
print("target: identify at most 2x the bare iteration")
if len(rows) > 1:
    (d0, *_, r0), (d1, *_, r1) = rows[0], rows[-1]
    if math.isnan(r0) or math.isnan(r1):
        print("peak RSS: not measured (neither GNU time nor python3)")
    else:
        print(f"peak RSS {d1} s / {d0} s: {r1:.1f} / {r0:.1f} MB = {r1 / r0:.3f} "
              "(target: equal within 10 %, under 100 MB)")
dur = durations[-1]
try:
    data = json.load(open(f"{d}/identify-{dur}.out"))
except (OSError, ValueError) as e:
    print(f"identify {dur} s: no JSON ({e}); stderr:\n" + open(f"{d}/identify-{dur}.err").read())
    sys.exit(1)
print(f"\nTable 6 on the {dur} s file (mean over the summary span, 10 s by default; centroid: |error vector|):")
lanes = []
for r in data["summary"]:
    key = (r["method"], r["estimator"])
    if key not in lanes:
        lanes.append(key)
print(f"{'lane':18} {'mass %':>9} {'centroid mm':>12} {'Ixx %':>9} {'Iyy %':>9} {'Izz %':>9} {'products %':>11} {'physical':>9}")
for method, est in lanes:
    row = {r["parameter"]: r for r in data["summary"] if r["method"] == method and r["estimator"] == est}
    def pct(p):
        v = row[p]["error_percent"]
        return float("nan") if v is None else v
    com = [row[c]["error_abs"] for c in ("ax", "ay", "az")]
    com_mm = float("nan") if None in com else 1e3 * math.sqrt(sum(x * x for x in com))
    prod = max(abs(pct(p)) for p in ("Ixy", "Ixz", "Iyz"))
    print(f"{method + ' ' + est:18} {pct('m'):>+9.3f} {com_mm:>12.2f} {pct('Ixx'):>+9.3f} {pct('Iyy'):>+9.3f} "
          f"{pct('Izz'):>+9.3f} {prod:>11.3f} {row['m']['physical']:>9}")
print(f"windows {data.get('windows')}, rejected samples {sum((data.get('rejected') or {}).values()) if isinstance(data.get('rejected'), dict) else data.get('rejected')}")
PY
  exit 0
fi

# accuracy
read -r -a periods <<<"${PERIODS:-0.01 0.005 0.001 0.0002}"
read -r -a seeds <<<"${SEEDS:-101 102 103}"
read -r -a models <<<"${MODELS:-paper-7dof paper-3dof}"
printf 'methods = ["contact"]\n' >"$dir/contact.toml"
for model in "${models[@]}"; do
  for p in "${periods[@]}"; do
    for seed in "${seeds[@]}"; do
      f=$(simulate "$model" "$p" 100 "$seed")
      echo "  identify $f ..." >&2
      run_measured "$dir/acc-$model-$p-$seed" "$bin" identify "$f" --config "$dir/contact.toml" --json
    done
  done
done
python3 - "$dir" "${models[*]}" "${periods[*]}" "${seeds[*]}" <<'PY'
import json, math, sys
d, models, periods, seeds = sys.argv[1], *(s.split() for s in sys.argv[2:])
print("\ncontact method, grapple preset, paper noise, 100 s; errors of the mean of the last 10 s")
print("(centroid: |error vector| mm; inertia: worst |error| of Ixx, Iyy, Izz in %)")
print(f"{'model':11} {'rate':>8} {'seed':>5} | {'LS mass %':>10} {'LS a mm':>8} {'LS I %':>8} | "
      f"{'RLS mass %':>10} {'RLS a mm':>8} {'RLS I %':>8} | {'identify s':>10}")
for model in models:
    for p in periods:
        worst = {}
        for seed in seeds:
            pre = f"{d}/acc-{model}-{p}-{seed}"
            wall = float(open(pre + ".m").read().split()[0])
            try:
                data = json.load(open(pre + ".out"))
            except (OSError, ValueError):
                err = open(pre + ".err").read().strip().splitlines()
                print(f"{model:11} {1 / float(p):>6.0f}Hz {seed:>5} | identify failed: {err[-1] if err else '?'}")
                continue
            cells = []
            for est in ("ls", "rls"):
                row = {r["parameter"]: r for r in data["summary"] if r["method"] == "contact" and r["estimator"] == est}
                if not row:
                    cells.append((math.nan,) * 3)
                    continue
                m = row["m"]["error_percent"]
                com = 1e3 * math.sqrt(sum(row[c]["error_abs"] ** 2 for c in ("ax", "ay", "az")))
                ip = max(abs(row[c]["error_percent"]) for c in ("Ixx", "Iyy", "Izz"))
                cells.append((m, com, ip))
                w = worst.setdefault(est, [0.0, 0.0, 0.0])
                for k, v in enumerate((abs(m), com, ip)):
                    w[k] = max(w[k], v)
            (lm, la, li), (rm, ra, ri) = cells
            print(f"{model:11} {1 / float(p):>6.0f}Hz {seed:>5} | {lm:>+10.3f} {la:>8.2f} {li:>8.3f} | "
                  f"{rm:>+10.3f} {ra:>8.2f} {ri:>8.3f} | {wall:>10.2f}")
        if worst:
            ls, rls = worst.get("ls", [math.nan] * 3), worst.get("rls", [math.nan] * 3)
            print(f"{model:11} {1 / float(p):>6.0f}Hz {'worst':>5} | {ls[0]:>10.3f} {ls[1]:>8.2f} {ls[2]:>8.3f} | "
                  f"{rls[0]:>10.3f} {rls[1]:>8.2f} {rls[2]:>8.3f} |")
PY
