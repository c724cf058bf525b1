#!/usr/bin/env python3
"""Writes an analytic trajectory as MCAP with the official writers, for tests/align_interop.rs.

Usage: write_analytic.py OUT_DIR [DURATION_S]

Writes OUT_DIR/analytic_cdr.mcap (mcap_ros2.writer.Writer, ros2msg + cdr) and
OUT_DIR/analytic_json.mcap (mcap.writer.Writer, jsonschema + json) with the same content:

* /sc/odometry   nav_msgs/msg/Odometry          100 Hz
* /arm/joints    sensor_msgs/msg/JointState     500 Hz, 7 joints, names shuffled
* /ft/wrist      geometry_msgs/msg/WrenchStamped 1 kHz, header clock 3 ms ahead
* /ft/gripper    geometry_msgs/msg/WrenchStamped 250 Hz

Header stamps: nominal time + uniform jitter in [-0.2, 0.2] ms (integer ns); content is the
analytic function evaluated at the stamp's true time. Log time = true time + 1..3 ms latency.
The functions must match tests/align_interop.rs.
"""
import json
import math
import random
import sys

from mcap.writer import Writer as McapWriter
from mcap_ros2.writer import Writer as Ros2Writer

T0 = 1_700_000_000  # s, epoch of t = 0
WRIST_CLOCK_AHEAD_NS = 3_000_000
AXIS = (1 / math.sqrt(14), 2 / math.sqrt(14), 3 / math.sqrt(14))
JOINTS = [f"arm_j{i + 1}" for i in range(7)]
ORDER = [3, 0, 6, 1, 5, 2, 4]  # recording order of the joints in each message


def base(t):
    ang = 0.2 * math.sin(0.4 * t)
    s, c = math.sin(ang / 2), math.cos(ang / 2)
    return {
        "p": (0.1 * math.sin(0.5 * t), 0.05 * math.cos(0.3 * t), 0.02 * t),
        "q": (AXIS[0] * s, AXIS[1] * s, AXIS[2] * s, c),  # x y z w
        "v": (0.3 * math.cos(0.7 * t), -0.2 * math.sin(0.5 * t), 0.1),
        "w": (0.05 * math.sin(0.9 * t), 0.02 * math.cos(0.6 * t), 0.01 * math.sin(1.1 * t)),
    }


def joints(t):
    q = [0.3 * math.sin((0.5 + 0.1 * i) * t + 0.2 * i) for i in range(7)]
    qd = [0.3 * (0.5 + 0.1 * i) * math.cos((0.5 + 0.1 * i) * t + 0.2 * i) for i in range(7)]
    return q, qd


def wrist(t):
    return (2 * math.sin(1.3 * t), math.cos(0.8 * t), 0.5 * math.sin(2 * t)), (
        0.1 * math.cos(1.7 * t), 0.2 * math.sin(0.9 * t), -0.3 * math.cos(1.1 * t))


def contact(t):
    return (5 * math.sin(0.6 * t), -3 * math.cos(0.9 * t), 1.5 * math.sin(1.2 * t)), (
        0.0, 0.0, 0.0)


def vec(x):
    return {"x": x[0], "y": x[1], "z": x[2]}


def header(stamp_ns, frame):
    return {"stamp": {"sec": stamp_ns // 1_000_000_000, "nanosec": stamp_ns % 1_000_000_000},
            "frame_id": frame}


def messages(duration):
    rng = random.Random(42)
    out = []
    for topic, hz in (("/sc/odometry", 100), ("/arm/joints", 500), ("/ft/wrist", 1000),
                      ("/ft/gripper", 250)):
        period = 1_000_000_000 // hz
        for k in range(int(duration * hz)):
            true_ns = T0 * 1_000_000_000 + k * period + rng.randint(-200_000, 200_000)
            t = (true_ns - T0 * 1_000_000_000) / 1e9
            stamp = true_ns + (WRIST_CLOCK_AHEAD_NS if topic == "/ft/wrist" else 0)
            log = true_ns + rng.randint(1_000_000, 3_000_000)
            if topic == "/sc/odometry":
                b = base(t)
                m = {"header": header(stamp, "world"), "child_frame_id": "base_link",
                     "pose": {"pose": {"position": vec(b["p"]),
                                       "orientation": dict(zip("xyzw", b["q"]))},
                              "covariance": [0.0] * 36},
                     "twist": {"twist": {"linear": vec(b["v"]), "angular": vec(b["w"])},
                               "covariance": [0.0] * 36}}
                schema = "nav_msgs/msg/Odometry"
            elif topic == "/arm/joints":
                q, qd = joints(t)
                m = {"header": header(stamp, ""), "name": [JOINTS[i] for i in ORDER],
                     "position": [q[i] for i in ORDER], "velocity": [qd[i] for i in ORDER],
                     "effort": []}
                schema = "sensor_msgs/msg/JointState"
            else:
                f, n = wrist(t) if topic == "/ft/wrist" else contact(t)
                m = {"header": header(stamp, "wrist_link" if topic == "/ft/wrist" else "object"),
                     "wrench": {"force": vec(f), "torque": vec(n)}}
                schema = "geometry_msgs/msg/WrenchStamped"
            out.append((log, topic, schema, m))
    out.sort(key=lambda x: x[0])
    return out


SEP = "=" * 80 + "\n"
HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
TIME = "int32 sec\nuint32 nanosec\n"
V3 = "float64 x\nfloat64 y\nfloat64 z\n"


def msgdef(*parts):
    text = parts[0]
    for name, body in parts[1:]:
        text += SEP + "MSG: " + name + "\n" + body
    return text


MSGDEFS = {
    "nav_msgs/msg/Odometry": msgdef(
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n"
        "geometry_msgs/TwistWithCovariance twist\n",
        ("std_msgs/Header", HEADER), ("builtin_interfaces/Time", TIME),
        ("geometry_msgs/PoseWithCovariance", "geometry_msgs/Pose pose\nfloat64[36] covariance\n"),
        ("geometry_msgs/Pose", "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"),
        ("geometry_msgs/Point", V3),
        ("geometry_msgs/Quaternion", V3 + "float64 w\n"),
        ("geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist twist\nfloat64[36] covariance\n"),
        ("geometry_msgs/Twist", "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n"),
        ("geometry_msgs/Vector3", V3)),
    "sensor_msgs/msg/JointState": msgdef(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
        "float64[] effort\n",
        ("std_msgs/Header", HEADER), ("builtin_interfaces/Time", TIME)),
    "geometry_msgs/msg/WrenchStamped": msgdef(
        "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n",
        ("std_msgs/Header", HEADER), ("builtin_interfaces/Time", TIME),
        ("geometry_msgs/Wrench", "geometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque\n"),
        ("geometry_msgs/Vector3", V3)),
}


def write_cdr(path, msgs):
    with open(path, "wb") as f:
        w = Ros2Writer(f)
        schemas = {name: w.register_msgdef(name, text) for name, text in MSGDEFS.items()}
        for seq, (log, topic, schema, m) in enumerate(msgs):
            w.write_message(topic, schemas[schema], m, log_time=log, publish_time=log, sequence=seq)
        w.finish()


def write_json(path, msgs):
    with open(path, "wb") as f:
        w = McapWriter(f)
        w.start(profile="", library="grapple-interop")
        channels = {}
        for name in MSGDEFS:
            sid = w.register_schema(name=name, encoding="jsonschema",
                                    data=json.dumps({"type": "object"}).encode())
            channels[name] = sid
        chan_ids = {}
        for seq, (log, topic, schema, m) in enumerate(msgs):
            if topic not in chan_ids:
                chan_ids[topic] = w.register_channel(topic=topic, message_encoding="json",
                                                     schema_id=channels[schema])
            w.add_message(channel_id=chan_ids[topic], log_time=log, publish_time=log,
                          sequence=seq, data=json.dumps(m).encode())
        w.finish()


def main():
    out = sys.argv[1]
    duration = float(sys.argv[2]) if len(sys.argv) > 2 else 10.0
    msgs = messages(duration)
    write_cdr(f"{out}/analytic_cdr.mcap", msgs)
    write_json(f"{out}/analytic_json.mcap", msgs)
    print(f"wrote {len(msgs)} messages per file to {out}")


if __name__ == "__main__":
    main()
