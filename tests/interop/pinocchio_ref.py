"""Pinocchio as the referee for grapple's general chain (issue: vendor URDFs).

Subcommands (JSON on stdout):

  compose ARM OUT.urdf
      The vendor description of ARM from example-robot-data, byte for byte, with a
      spacecraft link mounted under its root by a rotated fixed joint and a grasped object
      fixed to its hand: the committed recordings/models/ARM-spacecraft.urdf files.
  reference URDF STATES.json
      For each state (base pose and twist, joint angles and rates by joint name), from
      pinocchio.buildModelFromUrdf(URDF, JointModelFreeFlyer()): the world pose of every
      link frame asked for, the total momentum (linear; angular about the world origin)
      and the base twist (base frame) that makes the total momentum zero. Joints the
      state does not name (off-chain fingers) stay at 0 with rate 0.
  sim-momentum URDF MCAP
      Pinocchio's total momentum at every noise-free sample of a grapple recording
      (odometry and joint states read with the official mcap readers), relative to the
      arm's own momentum (the same joint rates with the base held still).
"""

import json
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pinocchio as pin

# The arm's vendor file (inside example-robot-data), the link the object is fixed to,
# and the spacecraft mount. Masses in kg, lengths in m, angles in rad.
ARMS = {
    "panda": ("panda_description/urdf/panda.urdf", "panda_hand"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0"),
    "kinova": ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector"),
    "z1": ("z1_description/urdf/z1.urdf", "gripperStator"),
}

SPACECRAFT = """
  <!-- grapple: a 300 kg spacecraft carrying the arm on a rotated mount, and a 12 kg
       object grasped by the hand (both added to the vendor's description above). -->
  <link name="spacecraft">
    <inertial>
      <origin xyz="0.05 -0.03 0.1" rpy="0 0 0"/>
      <mass value="300"/>
      <inertia ixx="60" ixy="1.5" ixz="-0.8" iyy="75" iyz="0.6" izz="55"/>
    </inertial>
  </link>
  <joint name="spacecraft_mount" type="fixed">
    <parent link="spacecraft"/>
    <child link="{root}"/>
    <origin xyz="0.6 0.1 0.5" rpy="0.3 -0.4 0.7"/>
  </joint>
  <link name="object">
    <inertial>
      <origin xyz="0.05 -0.02 0.18" rpy="0 0 0"/>
      <mass value="12"/>
      <inertia ixx="0.30" ixy="0.01" ixz="-0.02" iyy="0.22" iyz="0.015" izz="0.16"/>
    </inertial>
  </link>
  <joint name="object_grasp" type="fixed">
    <parent link="{hand}"/>
    <child link="object"/>
    <origin xyz="0 0 0.08" rpy="0.2 -0.1 0.4"/>
  </joint>
"""


def robots_dir():
    return Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"


def root_link(text):
    import xml.etree.ElementTree as ET

    r = ET.fromstring(text)
    children = {j.find("child").get("link") for j in r.findall("joint")}
    roots = [l.get("name") for l in r.findall("link") if l.get("name") not in children]
    assert len(roots) == 1, roots
    return roots[0]


def compose(arm, out):
    rel, hand = ARMS[arm]
    text = (robots_dir() / rel).read_text()
    block = SPACECRAFT.format(root=root_link(text), hand=hand)
    end = text.rindex("</robot>")
    header = (
        f"<!-- {arm} from example-robot-data 6.0.0 ({rel}), unchanged, with a spacecraft "
        "and an object added at the end by tests/interop/pinocchio_ref.py compose. -->\n"
    )
    # The header goes after the XML declaration, if any.
    if text.startswith("<?xml"):
        decl_end = text.index("?>") + 2
        text = text[:decl_end] + "\n" + header + text[decl_end:].lstrip("\n")
        end = text.rindex("</robot>")
    else:
        text = header + text
        end = text.rindex("</robot>")
    Path(out).write_text(text[:end] + block.lstrip("\n") + text[end:])
    print(json.dumps({"urdf": str(out), "object_link": "object"}))


def load(urdf):
    model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    return model, model.createData()


def configuration(model, state):
    """q and v of a state: free-flyer pose and base-frame twist, joints by name."""
    q = pin.neutral(model)
    v = np.zeros(model.nv)
    b = state["base"]
    q[0:3] = b["position"]
    q[3:7] = b["quaternion_xyzw"]
    v[0:3] = b["linear"]
    v[3:6] = b["angular"]
    for name, angle in state["q"].items():
        j = model.joints[model.getJointId(name)]
        if j.nq == 2:  # continuous joint: (cos, sin)
            q[j.idx_q] = np.cos(angle)
            q[j.idx_q + 1] = np.sin(angle)
        else:
            q[j.idx_q] = angle
        v[j.idx_v] = state["qdot"][name]
    return q, v


def momentum(model, data, q, v):
    """Total linear momentum and angular momentum about the world origin."""
    pin.computeCentroidalMomentum(model, data, q, v)
    lin = np.array(data.hg.linear)
    ang = np.array(data.hg.angular) + np.cross(data.com[0], lin)
    return lin, ang


def zero_momentum_twist(model, data, q, v):
    """Base twist (base frame: linear of the free-flyer origin, angular) with zero momentum."""
    m = pin.crba(model, data, q)
    m = np.triu(m) + np.triu(m, 1).T
    x = -np.linalg.solve(m[:6, :6], m[:6, 6:] @ v[6:])
    return x[:3], x[3:]


def reference(urdf, states_path):
    model, data = load(urdf)
    spec = json.loads(Path(states_path).read_text())
    out = []
    for state in spec["states"]:
        q, v = configuration(model, state)
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacements(model, data)
        poses = {}
        for name in spec["links"]:
            f = data.oMf[model.getFrameId(name, pin.FrameType.BODY)]
            poses[name] = {
                "rotation": np.array(f.rotation).tolist(),
                "translation": np.array(f.translation).tolist(),
            }
        lin, ang = momentum(model, data, q, v)
        zl, za = zero_momentum_twist(model, data, q, v)
        out.append(
            {
                "poses": poses,
                "linear": lin.tolist(),
                "angular": ang.tolist(),
                "zero_twist_linear": zl.tolist(),
                "zero_twist_angular": za.tolist(),
                "mass": float(data.mass[0]),
            }
        )
    print(json.dumps({"pinocchio": pin.__version__, "states": out}))


def sim_momentum(urdf, mcap_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    model, data = load(urdf)
    odom, joints = {}, {}
    with open(mcap_path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, ros in reader.iter_decoded_messages(
            topics=["/spacecraft/odom", "/joint_states"]
        ):
            stamp = ros.header.stamp.sec * 1_000_000_000 + ros.header.stamp.nanosec
            if channel.topic == "/spacecraft/odom":
                p, o = ros.pose.pose.position, ros.pose.pose.orientation
                t = ros.twist.twist
                odom[stamp] = {
                    "position": [p.x, p.y, p.z],
                    "quaternion_xyzw": [o.x, o.y, o.z, o.w],
                    "linear": [t.linear.x, t.linear.y, t.linear.z],
                    "angular": [t.angular.x, t.angular.y, t.angular.z],
                }
            else:
                joints[stamp] = (list(ros.name), list(ros.position), list(ros.velocity))
    worst, count, arm_scale = 0.0, 0, 0.0
    for stamp in sorted(set(odom) & set(joints)):
        names, pos, vel = joints[stamp]
        state = {
            "base": odom[stamp],
            "q": dict(zip(names, pos)),
            "qdot": dict(zip(names, vel)),
        }
        q, v = configuration(model, state)
        lin, ang = momentum(model, data, q, v)
        pin.computeCentroidalMomentum(model, data, q, v)
        total = np.linalg.norm(np.array(data.hg))
        v_arm = v.copy()
        v_arm[:6] = 0.0
        pin.computeCentroidalMomentum(model, data, q, v_arm)
        arm = np.linalg.norm(np.array(data.hg))
        arm_scale = max(arm_scale, arm)
        if arm > 1e-3:
            worst = max(worst, total / arm)
        count += 1
    print(json.dumps({"samples": count, "worst_ratio": worst, "largest_arm_momentum": arm_scale}))


def main():
    cmd = sys.argv[1]
    if cmd == "compose":
        compose(sys.argv[2], sys.argv[3])
    elif cmd == "reference":
        reference(sys.argv[2], sys.argv[3])
    elif cmd == "sim-momentum":
        sim_momentum(sys.argv[2], sys.argv[3])
    else:
        sys.exit(f"unknown command {cmd}")


if __name__ == "__main__":
    main()
