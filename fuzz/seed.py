"""Builds the seed corpora of the fuzz targets (fuzz/corpus/<target>/, not committed) from
the committed recordings, model files and schema examples.

* mcap_indexed, mcap_linear: short recordings written by `grapple simulate` (the same
  writer as the committed ones; complete files with a summary) and the first 48 KiB of
  each committed recording (header, attachment, metadata, the start of the first chunk).
* cdr: the first messages of every topic of paper-3dof.mcap, each prefixed by the byte
  that picks its schema in the target.
* json: the same messages as JSON documents (schema fields).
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
KNOWN = [
    "nav_msgs/msg/Odometry",
    "sensor_msgs/msg/JointState",
    "geometry_msgs/msg/WrenchStamped",
    "grapple_msgs/msg/InertialParameters",
]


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
    for name in sorted(os.listdir(rec)):
        if name.endswith(".mcap"):
            head = open(os.path.join(rec, name), "rb").read(48 << 10)
            for t in ["mcap_indexed", "mcap_linear"]:
                out(t, f"{name}-head", head)
    with open(os.path.join(rec, "paper-3dof.mcap"), "rb") as f:
        seen = {}
        for schema, channel, msg in make_reader(f).iter_messages():
            k = seen.get(channel.topic, 0)
            if k >= 2:
                continue
            seen[channel.topic] = k + 1
            pick = KNOWN.index(schema.name) if schema.name in KNOWN else 0
            out("cdr", f"{channel.topic.strip('/').replace('/', '_')}-{k}",
                bytes([pick]) + msg.data)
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
    for i, doc in enumerate([odom, joints, wrench, inertia]):
        out("json", f"{i}", bytes([i]) + json.dumps(doc).encode())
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
