"""Builds the seed corpora of the fuzz targets (fuzz/corpus/<target>/, not committed) from
the committed recordings, model files and schema examples.

* mcap_indexed, mcap_linear: short recordings written by `grapple simulate` (the same
  writer as the committed ones; complete files with a summary) and the first 48 KiB of
  each committed recording (header, attachment, metadata, the start of the first chunk).
* mcap_truncated: the short recordings, each behind two bytes that cut it at a quarter,
  half and three quarters.
* cdr: the first messages of every topic of paper-3dof.mcap, and of the PoseStamped,
  TwistStamped, TFMessage and Imu topics the official ROS 2 writer puts in
  tests/interop/write_frames.py's files, each prefixed by the byte that picks its type.
* ros1, protobuf: the first messages of write_frames.py's ros1.mcap and protobuf.mcap;
  the protobuf schemas (descriptor sets) go to fuzz/protobuf_schemas.bin, which the
  protobuf target embeds (committed; rewritten here).
* json: JSON documents of the four JSON types (schema fields).
* tf: byte strings the target reads as edges and lookups.
* model_toml, urdf: recordings/models/*.{toml,urdf}.
* mapping: mapping files as in schemas/README.md.
* config: the presets' full TOML (`grapple identify` writes them into reports), and small
  files.
Usage: seed.py GRAPPLE_BIN   (run from the repository root; needs the mcap package)
"""

import json
import os
import subprocess
import sys
import tempfile

from mcap.reader import make_reader

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# MsgKind::ALL's order (crates/io/src/decode/mod.rs): the pick byte of cdr and ros1.
KINDS = ["Odometry", "JointState", "WrenchStamped", "Inertia", "PoseStamped",
         "TwistStamped", "TFMessage", "Imu"]
# The pick byte of json (fuzz_targets/json.rs).
JSON_KINDS = ["Odometry", "JointState", "WrenchStamped", "Inertia"]


def kind(schema_name):
    """The index in KINDS of a ROS type name (`pkg/msg/Type` or `pkg/Type`), else 0."""
    t = schema_name.rsplit("/", 1)[-1]
    return KINDS.index(t) if t in KINDS else 0


def first_messages(path, per_topic=2):
    """(topic, schema name, schema data, message data) of the first messages per topic."""
    seen = {}
    with open(path, "rb") as f:
        for schema, channel, msg in make_reader(f).iter_messages():
            k = seen.get(channel.topic, 0)
            if k >= per_topic:
                continue
            seen[channel.topic] = k + 1
            yield f"{channel.topic.strip('/').replace('/', '_')}-{k}", schema.name, schema.data, msg.data


def interop_seeds(source, tmp):
    """The cdr, ros1 and protobuf seeds from write_frames.py's files of `source`, and the
    protobuf schemas file."""
    frames = os.path.join(tmp, "frames")
    subprocess.run([sys.executable, os.path.join(ROOT, "tests", "interop", "write_frames.py"),
                    source, frames], check=True, capture_output=True)
    for f in ["pose_twist", "tf_imu"]:
        for name, schema, _, data in first_messages(os.path.join(frames, f + ".mcap")):
            out("cdr", f"{f}-{name}", bytes([kind(schema)]) + data)
    for name, schema, _, data in first_messages(os.path.join(frames, "ros1.mcap")):
        out("ros1", name, bytes([kind(schema)]) + data)
    schemas = {}
    proto = list(first_messages(os.path.join(frames, "protobuf.mcap")))
    for _, schema, sdata, _ in proto:
        schemas.setdefault(schema, sdata)
    names = sorted(schemas)
    with open(os.path.join(ROOT, "fuzz", "protobuf_schemas.bin"), "wb") as f:
        for n in names:
            f.write(bytes([len(n)]) + n.encode() + len(schemas[n]).to_bytes(4, "little")
                    + schemas[n])
    for name, schema, _, data in proto:
        out("protobuf", name, bytes([names.index(schema)]) + data)
    for i, n in enumerate(names):
        out("protobuf", f"schema-{i}", bytes([0x80 | i]) + schemas[n])


def out(target, name, data):
    d = os.path.join(ROOT, "fuzz", "corpus", target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())


def main():
    binary = sys.argv[1]
    rec = os.path.join(ROOT, "recordings")
    with tempfile.TemporaryDirectory() as tmp:
        for scen, dur in [("paper-3dof", "0.05"), ("paper-3dof", "0.2"), ("paper-7dof", "0.05")]:
            p = os.path.join(tmp, "s.mcap")
            subprocess.run([binary, "simulate", "--scenario", scen, "--duration", dur,
                            "--noise", "none", "-o", p, "--quiet"], check=True)
            data = open(p, "rb").read()
            for t in ["mcap_indexed", "mcap_linear"]:
                out(t, f"{scen}-{dur}.mcap", data)
            for q in [1, 2, 3]:
                out("mcap_truncated", f"{scen}-{dur}-{q}.mcap",
                    (q * 16384).to_bytes(2, "little") + data)
            if scen == "paper-3dof" and dur == "0.2":
                interop_seeds(p, tmp)
    for name in sorted(os.listdir(rec)):
        if name.endswith(".mcap"):
            head = open(os.path.join(rec, name), "rb").read(48 << 10)
            for t in ["mcap_indexed", "mcap_linear"]:
                out(t, f"{name}-head", head)
    for name, schema, _, data in first_messages(os.path.join(rec, "paper-3dof.mcap")):
        out("cdr", name, bytes([kind(schema)]) + data)
    wrench = {"header": {"stamp": {"sec": 2, "nanosec": 5}, "frame_id": "w"},
              "wrench": {"force": {"x": 1, "y": 2, "z": 3}, "torque": {"x": 0, "y": 0, "z": 0.5}}}
    odom = {"header": {"stamp": {"sec": 1, "nanosec": 0}, "frame_id": "world"},
            "child_frame_id": "base_link",
            "pose": {"pose": {"position": {"x": 0, "y": 0, "z": 0},
                              "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}},
            "twist": {"twist": {"linear": {"x": 0.1, "y": 0, "z": 0},
                                "angular": {"x": 0, "y": 0, "z": 0.01}}}}
    joints = {"header": {"stamp": {"sec": 1, "nanosec": 0}},
              "name": ["j1", "j2", "j3"], "position": [0.1, 0.2, 0.3],
              "velocity": [0, 0, 0], "effort": []}
    inertia = {"m": 10, "com": {"x": 0.1, "y": 0, "z": 0}, "ixx": 1, "ixy": 0, "ixz": 0,
               "iyy": 1, "iyz": 0, "izz": 1}
    for doc, k in [(odom, "Odometry"), (joints, "JointState"), (wrench, "WrenchStamped"),
                   (inertia, "Inertia")]:
        out("json", k, bytes([JSON_KINDS.index(k)]) + json.dumps(doc).encode())
    # tf: op bytes (0 static, 1 dynamic, 2 lookup, 3 prune) with their fields.
    out("tf", "chain", bytes([0, 0, 0, 0, 0, 0, 0, 0, 0]) * 3 + bytes([2, 0, 3, 1, 2, 3]))
    out("tf", "ops", bytes(range(256)))
    models = os.path.join(rec, "models")
    for name in sorted(os.listdir(models)):
        t = "urdf" if name.endswith(".urdf") else "model_toml"
        out(t, name, open(os.path.join(models, name), "rb").read())
    out("mapping", "full", '''timestamps = "header"
[base]
topic = "/spacecraft/odom"
frame = "world"
child_frame = "base_link"
[joints]
topic = "/joint_states"
names = ["j1", "j2", "j3"]
[wrist]
topic = "/wrist/wrench"
clock_offset_s = 0.003
[contact]
topic = "/object/contact_wrench"
''')
    out("mapping", "truth", 'truth = true\n')
    for preset in ["grapple", "paper"]:
        p = subprocess.run([binary, "identify", os.path.join(rec, "paper-3dof-clean.mcap"),
                            "--preset", preset, "--to", "1", "--report",
                            os.path.join(ROOT, "target", f"seed-{preset}")],
                           capture_output=True, text=True)
        md = open(os.path.join(ROOT, "target", f"seed-{preset}", "summary.md")).read()
        toml = md.split("```toml\n", 1)[1].split("```", 1)[0]
        out("config", preset, toml)
    out("config", "small", 'preset = "paper"\nsummary_span = 10.0\n')


if __name__ == "__main__":
    main()
