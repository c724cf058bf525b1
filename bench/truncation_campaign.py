"""Truncations of recordings: each prefix read by `grapple inspect --json` and by the
official Python `mcap` reader (mcap==1.6.0, its StreamReader, which stops at the cut).

For every cut: 0 panics, and grapple delivers at least the messages of every complete
chunk the official reader yields from the same prefix (grapple may deliver more: the
complete records at the start of the cut chunk), and no more than those plus the cut
chunk's messages. The official reader's per-chunk message count is taken from its own
decoding of the chunk (breakup_chunk), once per chunk.
Usage: truncation_campaign.py --bin BIN --cuts N [--jobs J] [--seed S] [--minutes M] REC...
With --minutes, each recording gets an equal share of M minutes; cuts not started within
it are left out (the figures say how many ran).
"""

import argparse
import concurrent.futures as cf
import io
import json
import os
import random
import subprocess
import sys
import tempfile
import time

from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from mcap_layout import records  # noqa: E402


def chunk_counts(data: bytes) -> list:
    """Messages of each chunk of the intact file, decoded by the official reader."""
    return [
        sum(isinstance(r, Message) for r in breakup_chunk(rec))
        for rec in StreamReader(io.BytesIO(data), skip_magic=False, emit_chunks=True).records
        if isinstance(rec, Chunk)
    ]


def official_count(prefix: bytes, counts: list) -> int:
    """Messages the official reader yields from `prefix`: it stops at the cut; each
    complete chunk it yields counts with its messages."""
    n, k = 0, 0
    try:
        for rec in StreamReader(io.BytesIO(prefix), skip_magic=False, emit_chunks=True).records:
            if isinstance(rec, Chunk):
                n += counts[k]
                k += 1
            elif isinstance(rec, Message):
                n += 1
    except Exception:  # the official reader's end-of-data errors at the cut
        pass
    return n


def grapple_count(binary, path):
    p = subprocess.run([binary, "inspect", path, "--json"], capture_output=True, text=True)
    panic = p.returncode == 101 or "panicked" in p.stderr
    try:
        doc = json.loads(p.stdout)
        return sum(c["count"] for c in doc["channels"]), p.returncode, panic
    except (json.JSONDecodeError, KeyError):
        return 0, p.returncode, panic


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--cuts", type=int, default=1000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=13)
    ap.add_argument("--minutes", type=float, default=1e9)
    ap.add_argument("recordings", nargs="+")
    a = ap.parse_args()
    rng = random.Random(a.seed)
    tmpdir = tempfile.mkdtemp(prefix="grapple-cuts-")
    failures = 0
    for rec in a.recordings:
        t0 = time.time()
        data = open(rec, "rb").read()
        layout = records(data)
        chunk_ends = [s + n for s, n, kind in layout if kind == "chunk"]
        chunk_starts = [s for s, n, kind in layout if kind == "chunk"]
        cuts = rng.sample(range(len(data)), a.cuts)
        stop = t0 + a.minutes * 60 / len(a.recordings)
        counts = chunk_counts(data)

        def one(cut):
            if time.time() > stop:
                return None
            path = os.path.join(tmpdir, f"cut-{os.getpid()}-{cut}.mcap")
            with open(path, "wb") as f:
                f.write(data[:cut])
            got, rc, panic = grapple_count(a.bin, path)
            os.remove(path)
            return cut, got, rc, panic

        with cf.ThreadPoolExecutor(a.jobs) as ex:
            runs = [r for r in ex.map(one, cuts) if r is not None]
        panics = short = over = extra_msgs = 0
        for cut, got, rc, panic in runs:
            want = official_count(data[:cut], counts)
            # Messages of the chunk the cut falls in (what grapple may salvage beyond).
            cut_chunk = next((k for k, (s, e) in enumerate(zip(chunk_starts, chunk_ends))
                              if s < cut < e), None)
            room = counts[cut_chunk] if cut_chunk is not None else 0
            panics += panic
            if got < want:
                short += 1
                print(f"  SHORT {rec} cut {cut}: grapple {got} < official {want} (rc {rc})")
            elif got > want + room:
                over += 1
                print(f"  OVER {rec} cut {cut}: grapple {got} > official {want} + {room}")
            extra_msgs += got - want
        failures += panics + short + over
        print(f"{os.path.basename(rec)}: {len(runs)} of {len(cuts)} cuts in {time.time() - t0:.0f} s: "
              f"{panics} panics, {short} with fewer messages than the official reader, "
              f"{over} with more than it could salvage; "
              f"{extra_msgs} messages salvaged from cut chunks in all")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
