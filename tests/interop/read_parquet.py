"""Reads grapple's Parquet tables with pyarrow and DuckDB and checks them against a manifest.

usage: read_parquet.py MANIFEST.json

The manifest (written by tests/batch.rs) names a single-run directory with the expected row
count of every table, and a batch output directory with its recordings. Checks: row counts,
column types, units metadata, file key-value metadata, and one DuckDB query across the
batch's Hive-partitioned dataset. Exits non-zero with a message on the first failure.
"""
import json
import sys
import tomllib

import duckdb
import pyarrow as pa
import pyarrow.parquet as pq


CON = duckdb.connect()


def sql(q):
    return CON.execute(q)


def fail(msg):
    print(f"FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def check(cond, msg):
    if not cond:
        fail(msg)


EXPECTED_TYPES = {
    "telemetry": {"t": pa.float64(), "time_ns": pa.int64(), "segment": pa.int32(),
                  "base_wx": pa.float64(), "joint_position": pa.list_(pa.float64()),
                  "contact_fz": pa.float64()},
    "estimates": {"t": pa.float64(), "window": pa.int64(), "method": pa.string(),
                  "estimator": pa.string(), "m": pa.float64(), "Izz": pa.float64(),
                  "physical": pa.string(), "physical_reason": pa.string()},
    "residuals": {"step": pa.int32(), "residual": pa.float64()},
    "events": {"t": pa.float64(), "from_solver": pa.string(), "update_index": pa.int64()},
    "identifiability": {"condition": pa.float64(), "ill_conditioned": pa.bool_()},
    "summary": {"parameter": pa.string(), "mean": pa.float64(), "truth": pa.float64(),
                "error_percent": pa.float64(), "ci95": pa.float64(), "ci95_covers": pa.string(),
                "physical": pa.string(), "physical_reason": pa.string(),
                "nearest_physical": pa.float64()},
    "rejections": {"channel": pa.string(), "topic": pa.string(), "field": pa.string(),
                   "time_ns": pa.int64(), "score": pa.float64()},
    "ill_conditioned": {"from": pa.float64(), "worst_condition": pa.float64()},
}
UNITS = {
    "telemetry": {"t": "s", "time_ns": "ns", "base_px": "m", "base_vx": "m/s", "base_wx": "rad/s",
                  "joint_position": "rad", "wrist_fx": "N", "contact_nx": "N m"},
    "estimates": {"m": "kg", "ax": "m", "Ixx": "kg m^2", "residual_step1": "m/s"},
    "summary": {"error_percent": "%"},
}


DICTIONARY = {"PLAIN_DICTIONARY", "RLE_DICTIONARY"}


def check_encodings(f, name):
    """Strings (lane names, verdicts) are dictionary-encoded; floats and 64-bit times,
    which hardly repeat, are not (a dictionary would only hash and store them twice)."""
    if f.metadata.num_row_groups == 0:
        return
    group = f.metadata.row_group(0)
    arrow = f.schema_arrow
    for i in range(group.num_columns):
        col = group.column(i)
        top = col.path_in_schema.split(".")[0]
        ty = arrow.field(top).type
        dictionary = bool(DICTIONARY & set(col.encodings))
        if ty == pa.string():
            check(dictionary, f"{name}.{top}: encodings {col.encodings}, expected a dictionary")
        elif ty in (pa.float64(), pa.int64(), pa.list_(pa.float64())):
            check(not dictionary, f"{name}.{top}: encodings {col.encodings}, expected no dictionary")


def check_table(path, name, rows, recording):
    f = pq.ParquetFile(path)
    check(f.metadata.num_rows == rows, f"{name}: {f.metadata.num_rows} rows, expected {rows}")
    kv = {k.decode(): v.decode() for k, v in (f.metadata.metadata or {}).items()}
    check(kv.get("grapple.recording") == recording, f"{name}: recording metadata {kv.get('grapple.recording')}")
    check(kv.get("grapple.table") == name, f"{name}: table metadata")
    json.loads(kv["grapple.scenario"])
    # The effective configuration travels as TOML that any TOML reader takes.
    check(isinstance(tomllib.loads(kv["grapple.config_toml"]), dict), f"{name}: config_toml")
    schema = f.schema_arrow
    for col, ty in EXPECTED_TYPES[name].items():
        check(schema.field(col).type == ty, f"{name}.{col}: type {schema.field(col).type}, expected {ty}")
    for col, unit in UNITS.get(name, {}).items():
        md = schema.field(col).metadata or {}
        check(md.get(b"unit", b"").decode() == unit, f"{name}.{col}: unit {md.get(b'unit')}, expected {unit}")
    if name == "telemetry":
        md = schema.field("base_wx").metadata
        check(md.get(b"frame") == b"base", "telemetry.base_wx: frame")
    check_encodings(f, name)
    table = f.read()
    check(table.num_rows == rows, f"{name}: read {table.num_rows} rows")
    if name == "rejections" and rows:
        first = table.to_pylist()[0]
        want = {"channel": "base.angular_velocity", "topic": "/sc/odom",
                "field": "twist.twist.angular", "time_ns": 1_700_000_030_000_000_000}
        got = {k: first[k] for k in want}
        check(got == want, f"rejections first row {got}, expected {want}")
    if name == "summary" and rows:
        # one verdict per lane, from the closed set, with a reason exactly when not "yes"
        lanes = sql(f"""
            SELECT method, estimator, count(DISTINCT physical), min(physical),
                   bool_and((physical = 'yes') = (physical_reason IS NULL))
            FROM read_parquet('{path}') GROUP BY ALL
        """).fetchall()
        check(all(l[2] == 1 and l[3] in ("yes", "marginal", "no") and l[4] for l in lanes),
              f"summary.physical per lane {lanes}")
        # every interval says what it covers, and only an interval does
        covers = sql(f"""
            SELECT count(*) FILTER (WHERE ci95 IS NOT NULL),
                   bool_and((ci95 IS NULL) = (ci95_covers IS NULL)),
                   bool_and(ci95_covers IS NULL OR ci95_covers = 'random error only')
            FROM read_parquet('{path}')
        """).fetchone()
        check(covers[1] and covers[2], f"summary.ci95_covers {covers}")
    n = sql(f"SELECT count(*) FROM read_parquet('{path}')").fetchone()[0]
    check(n == rows, f"{name}: DuckDB counts {n}, expected {rows}")
    return f.metadata.num_row_groups


def main():
    manifest = json.load(open(sys.argv[1]))
    run = manifest["run"]
    for name, rows in run["tables"].items():
        groups = check_table(f"{run['dir']}/{name}.parquet", name, rows, run["recording"])
        print(f"run {name}: {rows} rows, {groups} row groups: ok")

    b = manifest["batch"]
    out = b["out"]
    ok = b["ok"]
    q = f"""
        SELECT recording, method, estimator, count(*) AS n, avg(m) AS mean_mass
        FROM read_parquet('{out}/estimates/*/*.parquet', hive_partitioning=true)
        GROUP BY ALL ORDER BY ALL
    """
    res = sql(q).fetchall()
    recs = sorted({r[0] for r in res})
    check(recs == sorted(ok), f"DuckDB partitions {recs}, expected {sorted(ok)}")
    check(all(r[3] == b["estimates_per_lane"] for r in res), f"rows per lane: {[r[3] for r in res]}")
    print(f"batch estimates: {len(res)} recording x lane groups over {len(recs)} recordings: ok")
    s = sql(f"""
        SELECT count(DISTINCT recording), count(*) FROM read_parquet('{out}/summary/*/*.parquet', hive_partitioning=true)
    """).fetchone()
    check(s == (len(ok), len(ok) * b["summary_rows"]), f"summary dataset {s}")
    ds = pq.ParquetDataset(f"{out}/estimates", partitioning="hive")
    check(ds.read().num_rows == len(ok) * b["estimates_rows"], "pyarrow dataset rows")
    status = pq.read_table(f"{out}/status.parquet").to_pylist()
    failed = sorted(r["recording"] for r in status if not r["ok"])
    check(failed == sorted(b["failed"]), f"failed {failed}")
    check(all(r["error"] for r in status if not r["ok"]), "failed rows carry their error")
    camp = pq.read_table(f"{out}/campaign_summary.parquet")
    check(camp.num_rows == b["summary_rows"], f"campaign rows {camp.num_rows}")
    check(camp.schema.field("mean_error_percent").metadata[b"unit"] == b"%", "campaign units")
    rows = camp.to_pylist()
    check(all(r["physical"] + r["marginal"] <= r["recordings"] for r in rows)
          and camp.schema.field("physical").type == pa.int64(), "campaign physical counts")
    print(f"batch status ({len(status)} recordings, {len(failed)} failed) and campaign ({camp.num_rows} rows): ok")


if __name__ == "__main__":
    main()
