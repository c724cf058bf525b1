"""Reads an .rrd with the Rerun Python SDK (rerun-sdk 0.36.3, independent of grapple's
writer) and prints, as JSON, what the recording holds per entity path and what views the
blueprint defines. Used by tests/rerun_sink.rs.

Usage: python rerun_check.py FILE.rrd
"""

import json
import sys

from rerun.experimental import RrdReader


def recording_summary(reader):
    entities = {}
    for store in reader.recordings():
        for chunk in reader.stream(store=store):
            e = entities.setdefault(
                chunk.entity_path,
                {"rows": 0, "static_rows": 0, "components": {}, "timelines": [], "widths": [], "t_min": None, "t_max": None},
            )
            if chunk.is_static:
                e["static_rows"] += chunk.num_rows
            else:
                e["rows"] += chunk.num_rows
            batch = chunk.to_record_batch()
            for field in batch.schema:
                meta = {k.decode(): v.decode() for k, v in (field.metadata or {}).items()}
                kind = meta.get("rerun:kind")
                if kind == "data":
                    e["components"][meta.get("rerun:component", field.name)] = meta.get("rerun:component_type", "")
                    if field.name == "Scalars:scalars":
                        widths = {len(v) for v in batch.column(field.name).to_pylist() if v is not None}
                        e["widths"] = sorted(set(e["widths"]) | widths)
                elif kind == "index":
                    if field.name not in e["timelines"]:
                        e["timelines"].append(field.name)
                    if field.name == "time":
                        ts = [t.total_seconds() for t in batch.column(field.name).to_pylist() if t is not None]
                        if ts:
                            e["t_min"] = min(ts) if e["t_min"] is None else min(e["t_min"], min(ts))
                            e["t_max"] = max(ts) if e["t_max"] is None else max(e["t_max"], max(ts))
    return entities


def blueprint_views(reader):
    views = {}
    for store in reader.blueprints():
        for chunk in reader.stream(store=store):
            if not chunk.entity_path.startswith("/view/"):
                continue
            batch = chunk.to_record_batch()
            v = views.setdefault(chunk.entity_path, {})
            for key, name in (("class", "ViewBlueprint:class_identifier"), ("name", "ViewBlueprint:display_name"), ("origin", "ViewBlueprint:space_origin")):
                if name in batch.schema.names:
                    vals = [x for x in batch.column(name).to_pylist() if x]
                    if vals:
                        v[key] = vals[-1][0]
    return [v for v in views.values() if "class" in v]


def main():
    reader = RrdReader(sys.argv[1])
    out = {
        "recordings": len(reader.recordings()),
        "blueprints": len(reader.blueprints()),
        "entities": recording_summary(reader),
        "views": blueprint_views(reader),
    }
    json.dump(out, sys.stdout, indent=1, sort_keys=True)


if __name__ == "__main__":
    main()
