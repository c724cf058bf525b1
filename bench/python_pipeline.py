#!/usr/bin/env python3
"""The Python pipeline a user would write instead of grapple.

Reads a grapple recording with the official readers (`mcap` + `mcap-ros2-support`,
`mcap_ros2.reader.read_ros2_messages`), decodes the four sensor topics, computes the world-
frame two-step contact method of docs/design.md sections 2-3 and solves it by numpy least
squares over disjoint 0.1 s windows:

  step 1, theta1 = [1/m_U, ^U a_U]:  [ int f_U dt , -delta([w_U]x R_U) ] theta1 = delta pdot_U
  step 2, theta2 = ^U I_U#:          delta(R_U #(R_U^T w_U)) theta2 =
        int(n_n - a_n x f_n - b_n x f_U) dt - G a - delta(I_n^w w_n),  G = -int [f_U]x R_U dt

Forward kinematics use the robot model the recording carries (attachment `model.toml`):
base pose and twist (REP 105, twist in the base frame) from /spacecraft/odom, joint angles
and rates from /joint_states (remapped by name to the model's chain order), wrist wrench in
link n's frame (torque about p_n) from /wrist/wrench, contact force in the object frame from
/object/contact_wrench, all rotated to world with the measured attitude chain. Integrals use
the raw samples of each window (Simpson's rule, or the trapezoid rule with --rule
trapezoid); every stream is put on the odometry's header stamps (np.interp; exact when the
stamps coincide, as in grapple's recordings). Single-sample spikes (the paper's impulses)
are removed before any differencing with a robust second-difference test (--no-despike to
keep them): without that, plain LS of the contact method is off by tens of percent.

No smoothing, no RLS/APSA, no momentum method, no uncertainty: one batch LS of the contact
method. Prints the estimate, its errors against /truth/object_inertia when the recording has
it, and the wall time of reading+decoding and of the computation.

Usage: python_pipeline.py FILE.mcap [--truth] [--rule simpson|trapezoid] [--dt 0.1]
       [--no-despike] [--json]
"""

import argparse
import json
import sys
import time
import tomllib
import warnings

T_START = time.perf_counter()

import numpy as np  # noqa: E402

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    from mcap.reader import make_reader  # noqa: E402
    from mcap_ros2.decoder import DecoderFactory  # noqa: E402
    from mcap_ros2.reader import read_ros2_messages  # noqa: E402

TOPICS = {
    "base": "/spacecraft/odom",
    "joints": "/joint_states",
    "wrist": "/wrist/wrench",
    "contact": "/object/contact_wrench",
}
TRUTH_INERTIA = "/truth/object_inertia"


def stamp_ns(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def read_recording(path, truth):
    """Decodes the four sensor topics into numpy arrays; returns (model, streams, true)."""
    prefix = "/truth" if truth else ""
    topics = {role: prefix + t for role, t in TOPICS.items()}
    by_topic = {t: role for role, t in topics.items()}
    rows = {role: [] for role in topics}
    stamps = {role: [] for role in topics}
    true_inertia = None
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        model = None
        for att in reader.iter_attachments():
            if att.name == "model.toml":
                model = tomllib.loads(bytes(att.data).decode())
        if model is None:
            sys.exit(f"{path}: no model.toml attachment")
        names = [link["joint"] for link in model["links"]]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            msgs = read_ros2_messages(reader, topics=list(by_topic) + [TRUTH_INERTIA])
            for m in msgs:
                topic = m.channel.topic
                msg = m.ros_msg
                if topic == TRUTH_INERTIA:
                    true_inertia = msg
                    continue
                role = by_topic[topic]
                if role == "base":
                    p, q = msg.pose.pose.position, msg.pose.pose.orientation
                    v, w = msg.twist.twist.linear, msg.twist.twist.angular
                    rows[role].append(
                        (p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z, w.x, w.y, w.z)
                    )
                elif role == "joints":
                    index = {n: i for i, n in enumerate(msg.name)}
                    if any(n not in index for n in names):
                        continue
                    rows[role].append(
                        [msg.position[index[n]] for n in names]
                        + [msg.velocity[index[n]] for n in names]
                    )
                else:
                    fo, to = msg.wrench.force, msg.wrench.torque
                    rows[role].append((fo.x, fo.y, fo.z, to.x, to.y, to.z))
                stamps[role].append(stamp_ns(msg.header))
    streams = {}
    for role in topics:
        if not rows[role]:
            sys.exit(f"{path}: no messages on {topics[role]}")
        t = np.asarray(stamps[role], dtype=np.int64)
        order = np.argsort(t, kind="stable")
        streams[role] = (t[order], np.asarray(rows[role], dtype=float)[order])
    true = None
    if true_inertia is not None:
        ti = true_inertia
        true = {
            "mass": ti.m,
            "com": [ti.com.x, ti.com.y, ti.com.z],
            "inertia": [ti.ixx, ti.ixy, ti.ixz, ti.iyy, ti.iyz, ti.izz],
        }
    return model, streams, true


def despike(x, k=8.0):
    """Removes single-sample spikes column by column: a sample whose second difference is
    a local maximum above k robust standard deviations (MAD of the channel's second
    differences) is replaced by the mean of its neighbours. Returns (x, count)."""
    x = x.copy()
    r = np.zeros_like(x)
    r[1:-1] = x[1:-1] - 0.5 * (x[:-2] + x[2:])
    a = np.abs(r)
    med = np.median(r[1:-1], axis=0)
    scale = 1.4826 * np.median(np.abs(r[1:-1] - med), axis=0)
    scale = np.where(scale > 0, scale, np.inf)
    peak = np.zeros_like(a, dtype=bool)
    peak[1:-1] = (a[1:-1] >= a[:-2]) & (a[1:-1] >= a[2:])
    bad = peak & (a > k * scale)
    bad[0] = bad[-1] = False
    rows, cols = np.nonzero(bad)
    x[rows, cols] = 0.5 * (x[rows - 1, cols] + x[rows + 1, cols])
    return x, len(rows)


def quat_to_matrix(q):
    """(N,4) x,y,z,w -> (N,3,3)."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def axis_rotation(k, theta):
    """Rodrigues: unit axis k (3,), angles (N,) -> (N,3,3)."""
    kx = skew(k[None, :])[0]
    s, c = np.sin(theta)[:, None, None], np.cos(theta)[:, None, None]
    return np.eye(3) + s * kx + (1 - c) * (kx @ kx)


def rpy_matrix(rpy):
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def skew(v):
    """(N,3) -> (N,3,3) with skew(v) u = v x u."""
    z = np.zeros(v.shape[0])
    x, y, w = v[:, 0], v[:, 1], v[:, 2]
    return np.stack(
        [np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], axis=1
    )


def sharp(w):
    """#(w) of Eq 16: (N,3) -> (N,3,6) with I w = #(w) [Ixx Ixy Ixz Iyy Iyz Izz]."""
    z = np.zeros(w.shape[0])
    x, y, v = w[:, 0], w[:, 1], w[:, 2]
    return np.stack(
        [
            np.stack([x, y, v, z, z, z], -1),
            np.stack([z, x, z, y, v, z], -1),
            np.stack([z, z, x, z, y, v], -1),
        ],
        axis=1,
    )


def inertia_matrix(t):
    return np.array(
        [
            [t["ixx"], t.get("ixy", 0.0), t.get("ixz", 0.0)],
            [t.get("ixy", 0.0), t["iyy"], t.get("iyz", 0.0)],
            [t.get("ixz", 0.0), t.get("iyz", 0.0), t["izz"]],
        ]
    )


def mv(m, v):
    return np.einsum("nij,nj->ni", m, v)


def on_grid(t, t_src, x):
    """Stream (t_src, x) at the stamps t: itself when the stamps coincide, else np.interp."""
    if len(t_src) == len(t) and np.array_equal(t_src, t):
        return x
    tf, sf = (t - t[0]).astype(float), (t_src - t[0]).astype(float)
    return np.stack([np.interp(tf, sf, x[:, j]) for j in range(x.shape[1])], axis=1)


def window_integrals(t, f, bounds, idx, aligned, rule):
    """Integrals of the samples f (N, ...) over each window [bounds[k], bounds[k+1]]."""
    flat = f.reshape(len(t), -1)
    ts = (t - t[0]).astype(float) * 1e-9
    h = np.diff(ts)
    if rule == "simpson" and aligned:
        m = np.diff(idx)
        uniform = np.allclose(h, h[0], rtol=1e-9, atol=0.0)
        if uniform and np.all(m == m[0]) and m[0] % 2 == 0:
            # Composite Simpson per window from parity prefix sums (windows start on even
            # offsets from idx[0], so a window's odd interior samples are the globally odd ones).
            par = (np.arange(len(t)) - idx[0]) % 2 == 1
            odd = np.concatenate([np.zeros((1, flat.shape[1])), np.cumsum(flat * par[:, None], 0)])
            even = np.concatenate(
                [np.zeros((1, flat.shape[1])), np.cumsum(flat * (~par)[:, None], 0)]
            )
            a, b = idx[:-1], idx[1:]
            s_odd = odd[b] - odd[a + 1]  # samples a+1 .. b-1 that are odd
            s_even = even[b] - even[a + 1]  # even interior samples a+2 .. b-2
            out = (flat[a] + flat[b] + 4 * s_odd + 2 * s_even) * (h[0] / 3.0)
            return out.reshape((len(a),) + f.shape[1:]), "simpson"
    # Trapezoid over the samples; endpoints between samples by linear interpolation of the
    # running integral.
    c = np.concatenate([np.zeros((1, flat.shape[1])), np.cumsum(0.5 * (flat[1:] + flat[:-1]) * h[:, None], 0)])
    if aligned:
        cb = c[idx]
    else:
        bs = (bounds - t[0]).astype(float) * 1e-9
        cb = np.stack([np.interp(bs, ts, c[:, j]) for j in range(c.shape[1])], axis=1)
    out = np.diff(cb, axis=0)
    return out.reshape((len(bounds) - 1,) + f.shape[1:]), "trapezoid"


def at_bounds(t, x, bounds, idx, aligned):
    flat = x.reshape(len(t), -1)
    if aligned:
        out = flat[idx]
    else:
        tf, bs = (t - t[0]).astype(float), (bounds - t[0]).astype(float)
        out = np.stack([np.interp(bs, tf, flat[:, j]) for j in range(flat.shape[1])], axis=1)
    return out.reshape((len(bounds),) + x.shape[1:])


def identify(model, streams, dt, rule, despike_on):
    t, base = streams["base"]
    joints = on_grid(t, *streams["joints"])
    wrist = on_grid(t, *streams["wrist"])
    contact = on_grid(t, *streams["contact"])
    spikes = 0
    if despike_on:
        q = base[:, 3:7].copy()
        flip = np.cumsum(np.sum(q[1:] * q[:-1], axis=1) < 0) % 2 == 1  # sign continuity
        q[1:][flip] *= -1
        base = np.concatenate([base[:, :3], q, base[:, 7:]], axis=1)
        base, n0 = despike(base)
        wrist, n1 = despike(wrist)
        contact, n2 = despike(contact)
        spikes = n0 + n1 + n2
    n = len(model["links"])
    r0 = quat_to_matrix(base[:, 3:7])
    p = base[:, 0:3]
    pdot = mv(r0, base[:, 7:10])
    w = mv(r0, base[:, 10:13])
    theta, thetadot = joints[:, :n], joints[:, n:]
    bm = model["base"]
    offset = np.asarray(bm["a"], float) + np.asarray(bm["b"], float)
    rot = r0
    for i, link in enumerate(model["links"]):
        d = rot @ offset  # p_{i-1} -> p_i, world
        p = p + d
        pdot = pdot + np.cross(w, d)
        if "origin_rpy" in link:  # general chain: the joint's fixed origin rotation
            rot = rot @ rpy_matrix(link["origin_rpy"])
        k = np.asarray(link["axis"], float)
        k = k / np.linalg.norm(k)
        w = w + (rot @ k) * thetadot[:, i : i + 1]
        rot = rot @ axis_rotation(k, theta[:, i])
        offset = np.asarray(link["a"], float) + np.asarray(link["b"], float)
    last = model["links"][-1]
    rn, wn = rot, w
    an = rn @ np.asarray(last["a"], float)
    bn = rn @ np.asarray(last["b"], float)
    dU = rn @ offset
    pdot_u = pdot + np.cross(wn, dU)
    ru = rn @ rpy_matrix(model["object"].get("grasp_rpy", [0.0, 0.0, 0.0]))
    # Per-sample quantities.
    wxr = skew(wn) @ ru  # [w_U]x R_U
    a2 = ru @ sharp(np.einsum("nji,nj->ni", ru, wn))  # R_U #(R_U^T w_U)
    i_n = inertia_matrix(last["inertia"])
    l_n = mv(rn @ i_n @ np.transpose(rn, (0, 2, 1)), wn)  # I_n^w w_n
    f_u = mv(ru, contact[:, 0:3])
    f_n = mv(rn, wrist[:, 0:3])
    n_n = mv(rn, wrist[:, 3:6])
    g = n_n - np.cross(an, f_n) - np.cross(bn, f_u)
    gm = -skew(f_u) @ ru  # integrand of G
    # Disjoint windows of dt from the first stamp, on integer nanoseconds.
    dt_ns = int(round(dt * 1e9))
    count = int((t[-1] - t[0]) // dt_ns)
    bounds = t[0] + dt_ns * np.arange(count + 1, dtype=np.int64)
    idx = np.searchsorted(t, bounds)
    aligned = bool(np.all(idx < len(t)) and np.array_equal(t[np.minimum(idx, len(t) - 1)], bounds))
    integ = np.concatenate([f_u, g, gm.reshape(len(t), 9)], axis=1)
    ints, used_rule = window_integrals(t, integ, bounds, idx, aligned, rule)
    int_f, int_g, int_gm = ints[:, 0:3], ints[:, 3:6], ints[:, 6:15].reshape(-1, 3, 3)
    ends = at_bounds(
        t, np.concatenate([pdot_u, wxr.reshape(-1, 9), a2.reshape(-1, 18), l_n], axis=1),
        bounds, idx, aligned,
    )
    d = np.diff(ends, axis=0)
    d_pdot, d_wxr = d[:, 0:3], d[:, 3:12].reshape(-1, 3, 3)
    d_a2, d_ln = d[:, 12:30].reshape(-1, 3, 6), d[:, 30:33]
    # Step 1: theta1 = [1/m, a].
    a1 = np.concatenate([int_f[:, :, None], -d_wxr], axis=2).reshape(-1, 4)
    th1, *_ = np.linalg.lstsq(a1, d_pdot.reshape(-1), rcond=None)
    a = th1[1:4]
    # Step 2: theta2 = I# with the step-1 centroid.
    b2 = int_g - mv(int_gm, np.broadcast_to(a, int_g.shape)) - d_ln
    th2, *_ = np.linalg.lstsq(d_a2.reshape(-1, 6), b2.reshape(-1), rcond=None)
    info = {"windows": count, "rule": used_rule, "aligned": aligned, "spikes_removed": spikes,
            "samples": len(t)}
    return {"mass": 1.0 / th1[0], "com": a.tolist(), "inertia": th2.tolist()}, info


def errors(est, true):
    m = 100.0 * (est["mass"] - true["mass"]) / true["mass"]
    com = 1000.0 * float(np.linalg.norm(np.subtract(est["com"], true["com"])))
    ie, it = est["inertia"], true["inertia"]
    principal = {k: 100.0 * (ie[j] - it[j]) / it[j] for k, j in (("Ixx", 0), ("Iyy", 3), ("Izz", 5))}
    return {"mass_pct": m, "com_mm": com, **{f"{k}_pct": v for k, v in principal.items()}}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("file")
    ap.add_argument("--truth", action="store_true", help="use the noise-free /truth/ topics")
    ap.add_argument("--rule", choices=["simpson", "trapezoid"], default="simpson")
    ap.add_argument("--dt", type=float, default=0.1, help="window length, s")
    ap.add_argument("--no-despike", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    t0 = time.perf_counter()
    model, streams, true = read_recording(args.file, args.truth)
    t1 = time.perf_counter()
    est, info = identify(model, streams, args.dt, args.rule, not args.no_despike)
    t2 = time.perf_counter()
    timing = {"import_s": t0 - T_START, "read_decode_s": t1 - t0, "compute_s": t2 - t1,
              "total_s": t2 - T_START}
    err = errors(est, true) if true else None
    if args.json:
        print(json.dumps({"estimate": est, "errors": err, "info": info, "timing": timing}))
        return
    print(f"{args.file}: contact method, two-step LS, {info['windows']} disjoint {args.dt} s "
          f"windows, {info['rule']}, {info['samples']} samples, "
          f"{info['spikes_removed']} spikes removed{' (truth topics)' if args.truth else ''}")
    print(f"  mass {est['mass']:.4f} kg, a = [{', '.join(f'{x:.5f}' for x in est['com'])}] m")
    print(f"  I# = [{', '.join(f'{x:.4f}' for x in est['inertia'])}] kg m^2")
    if err:
        print(f"  errors: mass {err['mass_pct']:+.3f} %, centroid {err['com_mm']:.2f} mm, "
              f"Ixx {err['Ixx_pct']:+.3f} %, Iyy {err['Iyy_pct']:+.3f} %, Izz {err['Izz_pct']:+.3f} %")
    print(f"  wall: imports {timing['import_s']:.3f} s, read+decode {timing['read_decode_s']:.3f} s, "
          f"compute {timing['compute_s']:.3f} s, total {timing['total_s']:.3f} s")


if __name__ == "__main__":
    main()
