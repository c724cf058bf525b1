#!/usr/bin/env python3
"""Re-writes a noise-free grapple recording five ways with the official writers, for
tests/integration/frames_interop.rs.

Usage: write_frames.py SOURCE.mcap OUT_DIR

Reads SOURCE.mcap (grapple simulate --noise none) with the official reader
(mcap + mcap-ros2-support) and writes, on the same sample times and log times:

* odom.mcap        mcap-ros2-support: nav_msgs/Odometry, JointState, WrenchStamped (as is)
* pose_twist.mcap  mcap-ros2-support: geometry_msgs/PoseStamped (world) + TwistStamped
                   in the body frame (REP 105), named `base` (not base_link)
* pose_only.mcap   mcap-ros2-support: geometry_msgs/PoseStamped alone (no child frame
                   anywhere; both velocities differentiated)
* tf_imu.mcap      mcap-ros2-support: /tf odom->base_link, /tf_static map->odom,
                   base_link->imu_link, wrist_link->ft_sensor; sensor_msgs/Imu in imu_link
                   (orientation_covariance[0] = -1, REP 145); the wrist wrench in ft_sensor
* protobuf.mcap    mcap-protobuf-support: foxglove.PoseInFrame, foxglove.JointStates,
                   foxglove.FrameTransforms on /tf_static, user-defined
                   grapple_user.TwistInFrame (frame `body`) and grapple_user.WrenchInFrame
                   (foxglove.Vector3 fields); the wrist wrench in ft_sensor
* ros1.mcap        mcap-ros1-support: the ROS 1 nav_msgs/Odometry, JointState, WrenchStamped

each also as LAYOUT_zero.mcap (header stamps from 0, as simulation time) and
LAYOUT_boot.mcap (from a device's boot, about 1e4 s), log times unchanged; and the error
cases: tf_missing.mcap (tf_imu without map->odom), frame_never.mcap (tf_imu without
wrist_link->ft_sensor), proto_missing.mcap (the wrench schema without `torque`),
wrist_clock.mcap (odom with the wrist wrench's header clock from 0, the rest on the
epoch), contact_short.mcap (odom with contact wrenches for the first 0.1 s only); and
pose_twist_world.mcap (the twist in the pose's world frame), tf_imu_attitude.mcap (the
Imu reporting its orientation, for attitude = "imu").
Every file carries the source's attachments and metadata (model, scenario, truth).
"""
import math
import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer as Ros2Writer
from mcap_ros1.writer import Writer as Ros1Writer
from mcap_ros1._vendor.genpy.dynamic import generate_dynamic
from mcap_ros1._vendor import genpy
from mcap_protobuf.writer import Writer as ProtoWriter
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, timestamp_pb2
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3 as PVector3
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion as PQuaternion
from foxglove_schemas_protobuf.Pose_pb2 import Pose as PPose
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.JointState_pb2 import JointState as PJointState
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates

ODOM, JOINTS, WRIST, CONTACT = "/spacecraft/odom", "/joint_states", "/wrist/wrench", "/object/contact_wrench"

# Fixed frames (translation, quaternion x y z w) of the TF files.
MAP_ODOM = ((0.3, -0.2, 0.1), (0.0, 0.0, math.sin(0.2), math.cos(0.2)))
BASE_IMU = ((0.1, 0.0, 0.05), (math.sin(0.15), 0.0, 0.0, math.cos(0.15)))
WRIST_FT = ((0.02, -0.01, 0.05), (math.sin(0.3) / math.sqrt(3), math.sin(0.3) / math.sqrt(3), math.sin(0.3) / math.sqrt(3), math.cos(0.3)))


# --- small quaternion helpers (x, y, z, w) ---
def qmul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def qconj(q):
    return (-q[0], -q[1], -q[2], q[3])


def rot(q, v):
    x, y, z, _ = qmul(qmul(q, (v[0], v[1], v[2], 0.0)), qconj(q))
    return (x, y, z)


def sub(a, b):
    return tuple(x - y for x, y in zip(a, b))


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def inv(t):
    p, q = t
    qi = qconj(q)
    return (tuple(-x for x in rot(qi, p)), qi)


def compose(a, b):  # a * b
    return (tuple(x + y for x, y in zip(a[0], rot(a[1], b[0]))), qmul(a[1], b[1]))


def xyz(v):
    return (v.x, v.y, v.z)


def xyzw(q):
    return (q.x, q.y, q.z, q.w)


# --- reading the source ---
def read(src):
    topics = {ODOM: [], JOINTS: [], WRIST: [], CONTACT: []}
    schemas = {}
    with open(src, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        attachments = [(a.create_time, a.log_time, a.name, a.media_type, a.data)
                       for a in r.iter_attachments()]
        metadata = [(m.name, dict(m.metadata)) for m in r.iter_metadata()]
        for schema, channel, message, decoded in r.iter_decoded_messages(topics=list(topics)):
            schemas[channel.topic] = (schema.name, schema.data.decode())
            topics[channel.topic].append((message.log_time, message.publish_time, decoded))
    return topics, schemas, attachments, metadata


def stamp_ns(h):
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


# Header clock: every header stamp written (messages, TF and /tf_static transforms) is the
# source's stamp plus SHIFT ns; log times are never shifted. Set per file by `clock()`.
SHIFT = 0


def clock(data, name):
    """Sets SHIFT for the header clock `name`: `epoch` (the source's stamps, as they are),
    `zero` (the first stamp of the file is 0, as simulation time), `boot` (a device clock
    counting from boot, about 1e4 s into its day)."""
    global SHIFT
    t0 = min(stamp_ns(m.header) for msgs in data.values() for _, _, m in msgs)
    SHIFT = {"epoch": 0, "zero": -t0, "boot": -t0 + 10_034_567_891_234}[name]


def hs(ns):
    """A source stamp on the header clock, ns."""
    return ns + SHIFT


def ros2_stamp(ns):
    ns = hs(ns)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def ros2_header(ns, frame):
    return {"stamp": ros2_stamp(ns), "frame_id": frame}


def vec(v):
    return {"x": v[0], "y": v[1], "z": v[2]}


def quat(q):
    return {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}


def carry(w, attachments, metadata):
    for a in attachments:
        w.add_attachment(*a)
    for name, data in metadata:
        w.add_metadata(name, data)


# --- ROS 2 ---
POSE_STAMPED = """std_msgs/Header header
geometry_msgs/Pose pose
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Pose
Point position
Quaternion orientation
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1"""

TWIST_STAMPED = """std_msgs/Header header
geometry_msgs/Twist twist
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Twist
Vector3  linear
Vector3  angular
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z"""

TF_MESSAGE = """geometry_msgs/TransformStamped[] transforms
================================================================================
MSG: geometry_msgs/TransformStamped
std_msgs/Header header
string child_frame_id
Transform transform
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Transform
Vector3 translation
Quaternion rotation
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1"""

IMU = """std_msgs/Header header
geometry_msgs/Quaternion orientation
float64[9] orientation_covariance
geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z"""


def wrench_in_ft(w):
    """Wrist wrench (wrist_link, torque about its origin) as the ft_sensor reports it."""
    p, q = WRIST_FT
    f_w, n_w = xyz(w.force), xyz(w.torque)
    f_s = rot(qconj(q), f_w)
    n_s = rot(qconj(q), sub(n_w, cross(p, f_w)))
    return f_s, n_s


def write_ros2(path, data, schemas, att, meta, kind, omit=(), wrist_clock=None, contact_until=None,
               imu_orientation=False):
    """`kind`: odom, pose_twist, pose_twist_world (the twist in the pose's frame),
    pose_only or tf. `imu_orientation`: the Imu reports its orientation (REP 145). `omit`: static child frames left out.
    `wrist_clock`: the wrist wrench's header clock when it differs from the file's (the
    mixed-clock error case). `contact_until`: contact wrenches only this many ns from the
    start (the short-role error case)."""
    global SHIFT
    with open(path, "wb") as f:
        w = Ros2Writer(f)
        carry(w, att, meta)
        sch = {t: w.register_msgdef(*schemas[t]) for t in (JOINTS, WRIST, CONTACT, ODOM)}
        extra = {}
        if kind in ("pose_twist", "pose_twist_world", "pose_only"):
            extra["pose"] = w.register_msgdef("geometry_msgs/msg/PoseStamped", POSE_STAMPED)
            extra["twist"] = w.register_msgdef("geometry_msgs/msg/TwistStamped", TWIST_STAMPED)
        if kind == "tf":
            extra["tf"] = w.register_msgdef("tf2_msgs/msg/TFMessage", TF_MESSAGE)
            extra["imu"] = w.register_msgdef("sensor_msgs/msg/Imu", IMU)
            first = data[ODOM][0]
            t0 = stamp_ns(first[2].header)
            statics = []
            for parent, child, (p, q) in (("map", "odom", MAP_ODOM), ("base_link", "imu_link", BASE_IMU),
                                          ("wrist_link", "ft_sensor", WRIST_FT), ("map", "camera", MAP_ODOM)):
                if child in omit:
                    continue
                statics.append({"header": ros2_header(t0, parent), "child_frame_id": child,
                                "transform": {"translation": vec(p), "rotation": quat(q)}})
            w.write_message("/tf_static", extra["tf"], {"transforms": statics}, first[0], first[1])
        events = []
        for topic, msgs in data.items():
            for log, pub, m in msgs:
                events.append((log, topic, pub, m))
        events.sort(key=lambda e: (e[0], e[1]))
        for log, topic, pub, m in events:
            if topic == CONTACT and contact_until is not None and log - events[0][0] > contact_until:
                continue
            if topic == ODOM and kind == "pose_twist_world":
                ns = stamp_ns(m.header)
                q = xyzw(m.pose.pose.orientation)
                w.write_message("/spacecraft/pose", extra["pose"], {
                    "header": ros2_header(ns, "world"),
                    "pose": {"position": vec(xyz(m.pose.pose.position)), "orientation": quat(q)}}, log, pub)
                w.write_message("/spacecraft/twist", extra["twist"], {
                    "header": ros2_header(ns, "world"),
                    "twist": {"linear": vec(rot(q, xyz(m.twist.twist.linear))),
                              "angular": vec(rot(q, xyz(m.twist.twist.angular)))}}, log, pub)
            elif topic == ODOM and kind in ("pose_twist", "pose_only"):
                ns = stamp_ns(m.header)
                w.write_message("/spacecraft/pose", extra["pose"], {
                    "header": ros2_header(ns, "world"),
                    "pose": {"position": vec(xyz(m.pose.pose.position)), "orientation": quat(xyzw(m.pose.pose.orientation))}}, log, pub)
                if kind == "pose_only":
                    continue
                # The body frame by another name than base_link (the twist's frame_id).
                w.write_message("/spacecraft/twist", extra["twist"], {
                    "header": ros2_header(ns, "base"),
                    "twist": {"linear": vec(xyz(m.twist.twist.linear)), "angular": vec(xyz(m.twist.twist.angular))}}, log, pub)
            elif topic == ODOM and kind == "tf":
                ns = stamp_ns(m.header)
                t_mb = (xyz(m.pose.pose.position), xyzw(m.pose.pose.orientation))
                p, q = compose(inv(MAP_ODOM), t_mb)
                w.write_message("/tf", extra["tf"], {"transforms": [{
                    "header": ros2_header(ns, "odom"), "child_frame_id": "base_link",
                    "transform": {"translation": vec(p), "rotation": quat(q)}}]}, log, pub)
                w_imu = rot(qconj(BASE_IMU[1]), xyz(m.twist.twist.angular))
                # The Imu frame's orientation in the world (map): base attitude * base->imu.
                q_imu = qmul(xyzw(m.pose.pose.orientation), BASE_IMU[1]) if imu_orientation else (0.0, 0.0, 0.0, 1.0)
                w.write_message("/imu", extra["imu"], {
                    "header": ros2_header(ns, "imu_link"),
                    "orientation": quat(q_imu),
                    "orientation_covariance": [0.0 if imu_orientation else -1.0] + [0.0] * 8,
                    "angular_velocity": vec(w_imu),
                    "angular_velocity_covariance": [0.0] * 9,
                    "linear_acceleration": vec((0.0, 0.0, 0.0)),
                    "linear_acceleration_covariance": [-1.0] + [0.0] * 8}, log, pub)
            elif topic == ODOM:
                w.write_message(ODOM, sch[ODOM], {
                    "header": ros2_header(stamp_ns(m.header), m.header.frame_id),
                    "child_frame_id": m.child_frame_id,
                    "pose": {"pose": {"position": vec(xyz(m.pose.pose.position)),
                                      "orientation": quat(xyzw(m.pose.pose.orientation))},
                             "covariance": list(m.pose.covariance)},
                    "twist": {"twist": {"linear": vec(xyz(m.twist.twist.linear)),
                                        "angular": vec(xyz(m.twist.twist.angular))},
                              "covariance": list(m.twist.covariance)}}, log, pub)
            elif topic == JOINTS:
                w.write_message(JOINTS, sch[JOINTS], {
                    "header": ros2_header(stamp_ns(m.header), m.header.frame_id),
                    "name": list(m.name), "position": list(m.position),
                    "velocity": list(m.velocity), "effort": list(m.effort)}, log, pub)
            else:
                f_, n_ = xyz(m.wrench.force), xyz(m.wrench.torque)
                frame = m.header.frame_id
                if topic == WRIST and kind == "tf":
                    f_, n_ = wrench_in_ft(m.wrench)
                    frame = "ft_sensor"
                keep = SHIFT
                if topic == WRIST and wrist_clock is not None:
                    clock(data, wrist_clock)
                header = ros2_header(stamp_ns(m.header), frame)
                SHIFT = keep
                w.write_message(topic, sch[topic], {
                    "header": header,
                    "wrench": {"force": vec(f_), "torque": vec(n_)}}, log, pub)
        w.finish()


# --- protobuf ---
def user_types():
    """grapple_user.TwistInFrame, WrenchInFrame and WrenchNoTorque, as a Foxglove user
    would define them (foxglove.Vector3 fields), built at run time (no protoc)."""
    F = descriptor_pb2.FieldDescriptorProto
    fdp = descriptor_pb2.FileDescriptorProto(
        name="grapple_user/telemetry.proto", package="grapple_user", syntax="proto3",
        dependency=["google/protobuf/timestamp.proto", "foxglove/Vector3.proto"])

    def msg(name, vectors):
        m = fdp.message_type.add(name=name)
        m.field.add(name="timestamp", number=1, type=F.TYPE_MESSAGE, label=F.LABEL_OPTIONAL,
                    type_name=".google.protobuf.Timestamp")
        m.field.add(name="frame_id", number=2, type=F.TYPE_STRING, label=F.LABEL_OPTIONAL)
        for k, v in enumerate(vectors):
            m.field.add(name=v, number=3 + k, type=F.TYPE_MESSAGE, label=F.LABEL_OPTIONAL,
                        type_name=".foxglove.Vector3")

    msg("TwistInFrame", ["linear", "angular"])
    msg("WrenchInFrame", ["force", "torque"])
    msg("WrenchNoTorque", ["force"])
    pool = descriptor_pool.Default()
    pool.Add(fdp)
    get = lambda n: message_factory.GetMessageClass(pool.FindMessageTypeByName("grapple_user." + n))
    return get("TwistInFrame"), get("WrenchInFrame"), get("WrenchNoTorque")


def pts(ns):
    ns = hs(ns)
    return timestamp_pb2.Timestamp(seconds=ns // 1_000_000_000, nanos=ns % 1_000_000_000)


def pv(v):
    return PVector3(x=v[0], y=v[1], z=v[2])


def write_protobuf(path, data, att, meta, types, no_torque=False):
    Twist, Wrench, WrenchNoTorque = types
    with open(path, "wb") as f:
        w = ProtoWriter(f)
        carry(w, att, meta)
        first = data[ODOM][0]
        t0 = stamp_ns(first[2].header)
        p, q = WRIST_FT
        w.write_message("/tf_static", FrameTransforms(transforms=[FrameTransform(
            timestamp=pts(t0), parent_frame_id="wrist_link", child_frame_id="ft_sensor",
            translation=pv(p), rotation=PQuaternion(x=q[0], y=q[1], z=q[2], w=q[3]))]),
            first[0], first[1])
        events = sorted(((log, topic, pub, m) for topic, msgs in data.items() for log, pub, m in msgs),
                        key=lambda e: (e[0], e[1]))
        for log, topic, pub, m in events:
            ns = stamp_ns(m.header)
            if topic == ODOM:
                o = m.pose.pose.orientation
                w.write_message("/spacecraft/pose", PoseInFrame(
                    timestamp=pts(ns), frame_id="world",
                    pose=PPose(position=pv(xyz(m.pose.pose.position)),
                               orientation=PQuaternion(x=o.x, y=o.y, z=o.z, w=o.w))), log, pub)
                w.write_message("/spacecraft/twist", Twist(
                    timestamp=pts(ns), frame_id="body", linear=pv(xyz(m.twist.twist.linear)),
                    angular=pv(xyz(m.twist.twist.angular))), log, pub)
            elif topic == JOINTS:
                w.write_message(JOINTS, JointStates(timestamp=pts(ns), joints=[
                    PJointState(name=n, position=a, velocity=b)
                    for n, a, b in zip(m.name, m.position, m.velocity)]), log, pub)
            else:
                f_, n_ = xyz(m.wrench.force), xyz(m.wrench.torque)
                frame = m.header.frame_id
                if topic == WRIST:
                    f_, n_ = wrench_in_ft(m.wrench)
                    frame = "ft_sensor"
                if no_torque:
                    msg = WrenchNoTorque(timestamp=pts(ns), frame_id=frame, force=pv(f_))
                else:
                    msg = Wrench(timestamp=pts(ns), frame_id=frame, force=pv(f_), torque=pv(n_))
                w.write_message(topic, msg, log, pub)
        w.finish()


# --- ROS 1 ---
ROS1_HEADER = """================================================================================
MSG: std_msgs/Header
uint32 seq
time stamp
string frame_id"""
ROS1_VECTOR3 = """================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z"""
ROS1 = {
    "nav_msgs/Odometry": f"""Header header
string child_frame_id
geometry_msgs/PoseWithCovariance pose
geometry_msgs/TwistWithCovariance twist
{ROS1_HEADER}
================================================================================
MSG: geometry_msgs/PoseWithCovariance
Pose pose
float64[36] covariance
================================================================================
MSG: geometry_msgs/Pose
Point position
Quaternion orientation
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
================================================================================
MSG: geometry_msgs/TwistWithCovariance
Twist twist
float64[36] covariance
================================================================================
MSG: geometry_msgs/Twist
Vector3  linear
Vector3  angular
{ROS1_VECTOR3}""",
    "sensor_msgs/JointState": f"""Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
{ROS1_HEADER}""",
    "geometry_msgs/WrenchStamped": f"""Header header
Wrench wrench
{ROS1_HEADER}
================================================================================
MSG: geometry_msgs/Wrench
Vector3  force
Vector3  torque
{ROS1_VECTOR3}""",
}


def write_ros1(path, data, att, meta):
    cls = {t: generate_dynamic(t, text)[t] for t, text in ROS1.items()}
    mods = {t: generate_dynamic(t, text) for t, text in ROS1.items()}
    with open(path, "wb") as f:
        w = Ros1Writer(f)
        carry(w, att, meta)
        events = sorted(((log, topic, pub, m) for topic, msgs in data.items() for log, pub, m in msgs),
                        key=lambda e: (e[0], e[1]))
        seq = 0
        for log, topic, pub, m in events:
            seq += 1
            ns = stamp_ns(m.header)

            def header(t, frame):
                H = mods[t]["std_msgs/Header"]
                return H(seq=seq, stamp=genpy.Time(hs(ns) // 1_000_000_000, hs(ns) % 1_000_000_000), frame_id=frame)

            if topic == ODOM:
                t = "nav_msgs/Odometry"
                M = mods[t]
                o = m.pose.pose.orientation
                msg = cls[t](
                    header=header(t, m.header.frame_id), child_frame_id=m.child_frame_id,
                    pose=M["geometry_msgs/PoseWithCovariance"](
                        pose=M["geometry_msgs/Pose"](
                            position=M["geometry_msgs/Point"](*xyz(m.pose.pose.position)),
                            orientation=M["geometry_msgs/Quaternion"](o.x, o.y, o.z, o.w)),
                        covariance=list(m.pose.covariance)),
                    twist=M["geometry_msgs/TwistWithCovariance"](
                        twist=M["geometry_msgs/Twist"](
                            linear=M["geometry_msgs/Vector3"](*xyz(m.twist.twist.linear)),
                            angular=M["geometry_msgs/Vector3"](*xyz(m.twist.twist.angular))),
                        covariance=list(m.twist.covariance)))
            elif topic == JOINTS:
                t = "sensor_msgs/JointState"
                msg = cls[t](header=header(t, ""), name=list(m.name), position=list(m.position),
                             velocity=list(m.velocity), effort=[])
            else:
                t = "geometry_msgs/WrenchStamped"
                M = mods[t]
                msg = cls[t](header=header(t, m.header.frame_id), wrench=M["geometry_msgs/Wrench"](
                    force=M["geometry_msgs/Vector3"](*xyz(m.wrench.force)),
                    torque=M["geometry_msgs/Vector3"](*xyz(m.wrench.torque))))
            w.write_message(topic, msg, log, pub)
        w.finish()


LAYOUTS = ("odom", "pose_twist", "pose_only", "tf_imu", "protobuf", "ros1")
CLOCKS = ("epoch", "zero", "boot")


def write_layout(out, layout, data, schemas, att, meta, types):
    if layout == "tf_imu":
        write_ros2(out, data, schemas, att, meta, "tf")
    elif layout == "protobuf":
        write_protobuf(out, data, att, meta, types)
    elif layout == "ros1":
        write_ros1(out, data, att, meta)
    else:
        write_ros2(out, data, schemas, att, meta, layout)


def main():
    src, out = sys.argv[1], Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    data, schemas, att, meta = read(src)
    types = user_types()
    # Every layout under every header clock: LAYOUT.mcap (epoch, the source's stamps),
    # LAYOUT_zero.mcap, LAYOUT_boot.mcap.
    for c in CLOCKS:
        clock(data, c)
        suffix = "" if c == "epoch" else "_" + c
        for layout in LAYOUTS:
            write_layout(out / f"{layout}{suffix}.mcap", layout, data, schemas, att, meta, types)
    clock(data, "epoch")
    write_ros2(out / "tf_missing.mcap", data, schemas, att, meta, "tf", omit=("odom",))
    write_ros2(out / "frame_never.mcap", data, schemas, att, meta, "tf", omit=("ft_sensor",))
    write_protobuf(out / "proto_missing.mcap", data, att, meta, types, no_torque=True)
    # A role on another clock (the wrist from zero, the rest on the epoch) and a role that
    # stops before one window (contact wrenches for the first 0.1 s only).
    write_ros2(out / "wrist_clock.mcap", data, schemas, att, meta, "odom", wrist_clock="zero")
    write_ros2(out / "pose_twist_world.mcap", data, schemas, att, meta, "pose_twist_world")
    write_ros2(out / "tf_imu_attitude.mcap", data, schemas, att, meta, "tf", imu_orientation=True)
    write_ros2(out / "contact_short.mcap", data, schemas, att, meta, "odom", contact_until=100_000_000)


if __name__ == "__main__":
    main()
