"""Single-bit flips over recordings, each run through `grapple identify --json`.

For every flip: a copy of the recording with one bit flipped, identified with one thread.
Classified by exit status and output against the run on the intact file:
  * panic      exit 101 or 'panicked' on stderr (must be 0)
  * same       exit 0 and the JSON equal to the intact run's (the flip did not matter:
               message index, chunk-header time fields, summary read linearly after its
               CRC failed, ...)
  * silent     exit 0 and a different JSON: data changed without a word (must be 0)
  * lossy      exit 3 with `lost_chunks` or `truncated_at` in the JSON; checked:
               - the damaged chunk (the flip's record) is among `lost_chunks`;
               - windows >= intact windows x (1 - share), share = (time span of the lost
                 chunks' messages + a sample period at each end, the hole in the data, + 2
                 window lengths per lost chunk, for the windows straddling the hole's edges
                 and the conditioning restart after it) / recording span;
  * failed     exit 1 with one `grapple: ...` line (a damaged model attachment, ...)
Usage: flip_campaign.py --bin BIN --flips N [--jobs J] [--seed S] [--out FILE]
                        [--minutes M] REC...
With --minutes, flips not started within M minutes are left out (the figures say how many
ran). Each result is appended to --out as it completes.
"""

import argparse
import concurrent.futures as cf
import json
import os
import random
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from mcap_layout import records, region  # noqa: E402

WINDOW_S = 0.2  # the default preset's window length (identify --preset grapple)


def identify(binary, path):
    p = subprocess.run(
        [binary, "identify", path, "--json", "--threads", "1"],
        capture_output=True, text=True,
    )
    return p.returncode, p.stdout, p.stderr


def comparable(doc):
    doc = dict(doc)
    doc.pop("recording", None)
    return doc


def timing(binary, path):
    """The recording's span and its shortest median sample period, s (`inspect --json`)."""
    p = subprocess.run([binary, "inspect", path, "--json"], capture_output=True, text=True)
    chans = json.loads(p.stdout)["channels"]
    span = (max(c["last_ns"] for c in chans) - min(c["first_ns"] for c in chans)) * 1e-9
    period = min(c["median_period_s"] for c in chans if c["median_period_s"])
    return span, period


def one(args):
    binary, rec, data, offset, bit, ref, ref_windows, (span, period), layout, tmpdir, stop = args
    if time.time() > stop:
        return None
    kind, start = region(layout, offset)
    b = bytearray(data)
    b[offset] ^= 1 << bit
    path = os.path.join(tmpdir, f"flip-{offset}-{bit}.mcap")
    with open(path, "wb") as f:
        f.write(b)
    rc, out, err = identify(binary, path)
    os.remove(path)
    r = {"recording": os.path.basename(rec), "offset": offset, "bit": bit, "region": kind,
         "record_start": start, "rc": rc, "stderr": err.strip().splitlines()[-3:]}
    if rc == 101 or "panicked" in err:
        r["class"] = "panic"
        return r
    doc = None
    if out.strip():
        try:
            doc = json.loads(out)
        except json.JSONDecodeError:
            pass
    if rc == 0:
        r["class"] = "same" if doc is not None and comparable(doc) == ref else "silent"
        return r
    if rc == 3 and doc is not None:
        lost = doc.get("lost_chunks", [])
        r["class"] = "lossy"
        r["lost"] = [(l["offset"], l["messages"], l["start_ns"], l["end_ns"]) for l in lost]
        r["windows"] = doc["windows"]
        # The hole runs from the sample before the first lost one to the sample after the
        # last: the lost span plus a sample period at each end.
        lost_s = sum(
            (l["end_ns"] - l["start_ns"]) * 1e-9 + 2 * period + 2 * WINDOW_S for l in lost
        )
        share = min(1.0, lost_s / span)
        r["share"] = share
        r["window_drop"] = 1 - doc["windows"] / ref_windows
        r["within_share"] = doc["windows"] >= ref_windows * (1 - share) - 1e-9
        r["damaged_chunk_reported"] = (
            kind != "chunk" or any(l["offset"] == start for l in lost)
        )
        r["reported_on_stderr"] = all(
            f"{l['record']} at byte {l['offset']}" in err for l in lost
        )
        return r
    r["class"] = "failed" if rc == 1 and "grapple:" in err else "other"
    return r


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--flips", type=int, default=1000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=13)
    ap.add_argument("--out", default=None)
    ap.add_argument("--minutes", type=float, default=1e9)
    ap.add_argument("recordings", nargs="+")
    a = ap.parse_args()
    rng = random.Random(a.seed)
    t0 = time.time()
    stop = t0 + a.minutes * 60
    work = []
    tmpdir = tempfile.mkdtemp(prefix="grapple-flips-")
    sizes = [os.path.getsize(r) for r in a.recordings]
    for i, rec in enumerate(a.recordings):
        data = open(rec, "rb").read()
        rc, out, err = identify(a.bin, rec)
        assert rc == 0, f"{rec}: intact run failed: {err}"
        ref = comparable(json.loads(out))
        span = timing(a.bin, rec)
        layout = records(data)
        # Flips spread over the recordings in proportion to their size.
        n = round(a.flips * sizes[i] / sum(sizes)) if i < len(a.recordings) - 1 else \
            a.flips - sum(round(a.flips * s / sum(sizes)) for s in sizes[:-1])
        for _ in range(n):
            work.append((a.bin, rec, data, rng.randrange(len(data)), rng.randrange(8), ref,
                         ref["windows"], span, layout, tmpdir, stop))
    rng.shuffle(work)  # a run cut short by --minutes still covers every recording
    results = []
    sink = open(a.out, "w") if a.out else None
    with cf.ThreadPoolExecutor(a.jobs) as ex:
        for k, r in enumerate(ex.map(one, work)):
            if r is None:
                continue
            results.append(r)
            if sink:
                sink.write(json.dumps(r) + "\n")
                sink.flush()
            if (k + 1) % 50 == 0:
                print(f"  {k + 1}/{len(work)} flips, {time.time() - t0:.0f} s", file=sys.stderr)
    count = lambda c: sum(1 for r in results if r["class"] == c)  # noqa: E731
    lossy = [r for r in results if r["class"] == "lossy"]
    by_region = {}
    for r in results:
        by_region.setdefault(r["region"], {}).setdefault(r["class"], 0)
        by_region[r["region"]][r["class"]] += 1
    print(f"flips: {len(results)} of {len(work)} run, over {len(a.recordings)} recordings "
          f"in {time.time() - t0:.0f} s")
    for c in ["panic", "silent", "same", "lossy", "failed", "other"]:
        print(f"  {c}: {count(c)}")
    print(f"  lossy runs reporting the damaged chunk: "
          f"{sum(r['damaged_chunk_reported'] for r in lossy)} of {len(lossy)}")
    print(f"  lossy runs naming every lost chunk on stderr: "
          f"{sum(r['reported_on_stderr'] for r in lossy)} of {len(lossy)}")
    print(f"  lossy runs within the damaged chunks' share of windows: "
          f"{sum(r['within_share'] for r in lossy)} of {len(lossy)}")
    if lossy:
        print(f"  window drop: max {max(r['window_drop'] for r in lossy):.4f}, "
              f"share: max {max(r['share'] for r in lossy):.4f}")
    print("  by region: " + json.dumps(by_region, sort_keys=True))
    for r in results:
        if r["class"] in ("panic", "silent", "other") or (
            r["class"] == "lossy" and not (r["damaged_chunk_reported"] and r["within_share"])
        ):
            print("  CHECK " + json.dumps(r))
    bad = count("panic") + count("silent") + count("other") + sum(
        not (r["damaged_chunk_reported"] and r["within_share"]) for r in lossy)
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
