"""S3 side of the object-storage tests (tests/integration/object_store.rs), with the
official AWS SDK (boto3) and pyarrow's S3 filesystem against a local moto server.

The endpoint and credentials come from the standard variables (AWS_ENDPOINT_URL,
AWS_ACCESS_KEY_ID, AWS_SECRET_ACCESS_KEY, AWS_REGION), as grapple reads them.

  s3.py serve PORT                      run a moto server on 127.0.0.1:PORT
  s3.py put BUCKET PREFIX FILE...       create BUCKET if needed, upload FILEs under PREFIX
  s3.py list BUCKET PREFIX              JSON: [[key, size], ...] under PREFIX
  s3.py table BUCKET PREFIX             JSON: a Hive-partitioned dataset's rows and columns
  s3.py parquet BUCKET KEY              JSON: one Parquet object's rows and columns
  s3.py json BUCKET KEY                 the JSON object at KEY
  s3.py local FILE                      as parquet, for a local file
  s3.py local-table DIR                 as table, for a local folder
"""

import json
import os
import sys

import boto3


def client():
    return boto3.client("s3", endpoint_url=os.environ["AWS_ENDPOINT_URL"])


def put(bucket, prefix, files):
    s3 = client()
    existing = [b["Name"] for b in s3.list_buckets().get("Buckets", [])]
    if bucket not in existing:
        s3.create_bucket(Bucket=bucket)
    for f in files:
        s3.upload_file(f, bucket, prefix.rstrip("/") + "/" + os.path.basename(f))


def listing(bucket, prefix):
    s3 = client()
    out = []
    for page in s3.get_paginator("list_objects_v2").paginate(Bucket=bucket, Prefix=prefix):
        out += [[o["Key"], o["Size"]] for o in page.get("Contents", [])]
    return out


def filesystem():
    from pyarrow import fs

    endpoint = os.environ["AWS_ENDPOINT_URL"]
    scheme, host = endpoint.split("://", 1)
    return fs.S3FileSystem(
        endpoint_override=host,
        scheme=scheme,
        access_key=os.environ["AWS_ACCESS_KEY_ID"],
        secret_key=os.environ["AWS_SECRET_ACCESS_KEY"],
        region=os.environ.get("AWS_REGION", "us-east-1"),
    )


def describe(table):
    if "recording" in table.column_names:
        # A Hive dataset's files come in listing order: put its rows in recording order
        # (a stable sort keeps each file's own order).
        table = table.sort_by([("recording", "ascending")])
    return {
        "rows": table.num_rows,
        "columns": table.column_names,
        "data": table.to_pydict(),
    }


def hive_table(bucket, prefix):
    import pyarrow.dataset as ds

    d = ds.dataset(f"{bucket}/{prefix}", filesystem=filesystem(), format="parquet",
                   partitioning="hive")
    return describe(d.to_table())


def parquet(bucket, key):
    import pyarrow.parquet as pq

    return describe(pq.read_table(f"{bucket}/{key}", filesystem=filesystem()))


def main(argv):
    cmd = argv[1]
    if cmd == "serve":
        from moto.server import main as serve

        serve(["-H", "127.0.0.1", "-p", argv[2]])
    elif cmd == "put":
        put(argv[2], argv[3], argv[4:])
    elif cmd == "list":
        print(json.dumps(listing(argv[2], argv[3])))
    elif cmd == "table":
        print(json.dumps(hive_table(argv[2], argv[3]), default=str))
    elif cmd == "json":
        body = client().get_object(Bucket=argv[2], Key=argv[3])["Body"].read()
        print(json.dumps(json.loads(body)))
    elif cmd == "local":
        import pyarrow.parquet as pq

        print(json.dumps(describe(pq.read_table(argv[2])), default=str))
    elif cmd == "local-table":
        import pyarrow.dataset as ds

        d = ds.dataset(argv[2], format="parquet", partitioning="hive")
        print(json.dumps(describe(d.to_table()), default=str))
    elif cmd == "parquet":
        print(json.dumps(parquet(argv[2], argv[3]), default=str))
    else:
        sys.exit(f"unknown command {cmd}")


if __name__ == "__main__":
    main(sys.argv)
