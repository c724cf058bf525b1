//! Unit tests of the CDR messages, conversions and schema texts.

use nalgebra::{DVector, Matrix3, UnitQuaternion, Vector3 as V3};

use super::*;
use grapple_physics::telemetry::{self, BaseState, Channel, InertialParameters};

fn sample(role: Role, truth: bool, payload: Payload) -> Sample {
    Sample {
        channel: Channel { role, truth },
        log_time_ns: 1_700_000_000_123_456_789,
        stamp_ns: 1_700_000_000_100_000_007,
        payload,
    }
}

/// One sample of every role, with values that are not exactly representable in decimal.
pub(crate) fn every_payload() -> Vec<Sample> {
    let base = BaseState {
        position: V3::new(0.1, -2.5e-3, 7.0 / 3.0),
        orientation: UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
        linear_velocity: V3::new(1e-9, -0.7, 0.2),
        angular_velocity: V3::new(0.01, 0.02, -0.03),
    };
    let joints = telemetry::JointState {
        names: vec!["shoulder".into(), "elbow".into(), "wrist_ü".into()],
        position: DVector::from_vec(vec![0.1, -1.2, 3.0]),
        velocity: DVector::from_vec(vec![-0.01, 0.0, 1.0 / 7.0]),
    };
    let wrench = telemetry::Wrench {
        force: V3::new(1.5, -2.25, 1.0 / 3.0),
        torque: V3::new(-0.125, 9.81, -1e-12),
    };
    let inertia = InertialParameters {
        mass: 42.5,
        com: V3::new(0.1, 0.2, -0.3),
        inertia: Matrix3::new(3.0, 0.1, -0.2, 0.1, 4.0, 0.3, -0.2, 0.3, 5.0),
    };
    vec![
        sample(Role::Base, false, Payload::Base(base)),
        sample(Role::Joints, false, Payload::Joints(joints)),
        sample(Role::Wrist, false, Payload::Wrench(wrench)),
        sample(Role::Contact, true, Payload::Wrench(wrench)),
        sample(Role::ObjectInertia, true, Payload::Inertia(inertia)),
    ]
}

#[test]
fn round_trip_every_payload() {
    let frames = Frames::default();
    for s in every_payload() {
        let role = s.channel.role;
        let bytes = encode(&s, &frames).unwrap();
        let schema = topics::schema_name(role);
        let d = decode_message(schema, &bytes).unwrap();
        assert_eq!(d.payload, s.payload, "{schema}");
        assert_eq!(decode(schema, &bytes).unwrap(), s.payload);
        if role == Role::ObjectInertia {
            assert_eq!(d.stamp_ns, None);
        } else {
            assert_eq!(d.stamp_ns, Some(s.stamp_ns));
            assert_eq!(d.frame_id.as_deref(), Some(frames.header_frame(role)));
        }
        assert_eq!(d.child_frame_id.as_deref(), frames.child_frame(role));
    }
}

#[test]
fn short_schema_names_decode_too() {
    let s = &every_payload()[2];
    let bytes = encode(s, &Frames::default()).unwrap();
    assert!(decode("geometry_msgs/WrenchStamped", &bytes).is_ok());
}

#[test]
fn vector3_and_time_byte_layout() {
    let v = Vector3 {
        x: 1.0,
        y: -2.0,
        z: 0.5,
    };
    let bytes = cdr::serialize::<_, _, cdr::CdrLe>(&v, cdr::Infinite).unwrap();
    let mut expected = vec![0u8, 1, 0, 0];
    for x in [1.0f64, -2.0, 0.5] {
        expected.extend_from_slice(&x.to_le_bytes());
    }
    assert_eq!(bytes, expected);
    assert_eq!(&bytes[4..12], &[0, 0, 0, 0, 0, 0, 0xf0, 0x3f]);

    let t = time_from_ns(3_000_000_004).unwrap();
    let bytes = cdr::serialize::<_, _, cdr::CdrLe>(&t, cdr::Infinite).unwrap();
    assert_eq!(bytes, [0, 1, 0, 0, 3, 0, 0, 0, 4, 0, 0, 0]);
}

#[test]
fn wrench_stamped_layout_pads_after_string() {
    // Header: sec, nanosec, len 3, "ab\0" ends at offset 15 (after the encapsulation
    // header); the first float64 is aligned to 16, so one padding byte.
    let msg = WrenchStamped {
        header: Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: "ab".into(),
        },
        wrench: Wrench {
            force: Vector3 {
                x: 1.0,
                y: 0.0,
                z: 0.0,
            },
            torque: Vector3::default(),
        },
    };
    let b = cdr::serialize::<_, _, cdr::CdrLe>(&msg, cdr::Infinite).unwrap();
    assert_eq!(b.len(), 4 + 16 + 48);
    assert_eq!(
        &b[..20],
        &[
            0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0, 0
        ]
    );
    assert_eq!(&b[20..28], &1.0f64.to_le_bytes());
}

#[test]
fn stamps_out_of_range_are_errors() {
    let mut s = every_payload().remove(2);
    s.stamp_ns = u64::MAX;
    let e = encode(&s, &Frames::default()).unwrap_err();
    assert!(matches!(e, EncodeError::StampOutOfRange { .. }), "{e}");
    let e = ns_from_time(
        topics::ODOMETRY_SCHEMA,
        Time {
            sec: -1,
            nanosec: 0,
        },
    );
    assert!(e.is_err());
    let e = ns_from_time(
        topics::ODOMETRY_SCHEMA,
        Time {
            sec: 0,
            nanosec: 1_000_000_000,
        },
    );
    assert!(e.is_err());
}

#[test]
fn mismatched_payload_is_an_error() {
    let mut s = every_payload().remove(0);
    s.channel.role = Role::Wrist;
    let e = encode(&s, &Frames::default()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "cannot encode a base payload on a `wrist` channel"
    );
}

#[test]
fn unknown_schema_lists_known_ones() {
    let e = decode("std_msgs/msg/String", &[0, 1, 0, 0]).unwrap_err();
    let text = e.to_string();
    assert!(text.contains("std_msgs/msg/String"), "{text}");
    for k in KNOWN_SCHEMAS {
        assert!(text.contains(k), "{text}");
    }
}

#[test]
fn truncated_messages_are_errors() {
    for s in every_payload() {
        let schema = topics::schema_name(s.channel.role);
        let bytes = encode(&s, &Frames::default()).unwrap();
        for n in 0..bytes.len() {
            assert!(decode(schema, &bytes[..n]).is_err(), "{schema} cut at {n}");
        }
    }
}

#[test]
fn random_bytes_never_panic() {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for round in 0..4000 {
        let len = (next() % 300) as usize;
        let mut data: Vec<u8> = (0..len).map(|_| next() as u8).collect();
        if round % 2 == 0 && data.len() >= 4 {
            data[..4].copy_from_slice(&[0, 1, 0, 0]);
        }
        for schema in KNOWN_SCHEMAS {
            let _ = decode(schema, &data);
        }
    }
}

#[test]
fn huge_lengths_fail_fast() {
    // JointState: header (stamp, empty frame) then a name count of 2^32 - 1.
    let mut data = vec![0u8, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0];
    data.extend_from_slice(&u32::MAX.to_le_bytes());
    assert!(decode(topics::JOINT_STATE_SCHEMA, &data).is_err());
    // WrenchStamped: a frame_id of 2^32 - 1 bytes.
    let mut data = vec![0u8, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0];
    data.extend_from_slice(&u32::MAX.to_le_bytes());
    data.extend_from_slice(b"abc");
    let e = decode(topics::WRENCH_STAMPED_SCHEMA, &data).unwrap_err();
    assert!(
        e.to_string().starts_with("geometry_msgs/msg/WrenchStamped"),
        "{e}"
    );
}

#[test]
fn bad_fields_are_errors() {
    let mut js = JointState {
        name: vec!["a".into(), "b".into()],
        position: vec![1.0, 2.0],
        velocity: vec![1.0],
        ..Default::default()
    };
    let bytes = cdr::serialize::<_, _, cdr::CdrLe>(&js, cdr::Infinite).unwrap();
    let e = decode(topics::JOINT_STATE_SCHEMA, &bytes).unwrap_err();
    assert!(e.to_string().contains("`velocity` has 1 entries"), "{e}");
    js.velocity.push(0.0);
    js.header.frame_id = "x".into();
    let mut bytes = cdr::serialize::<_, _, cdr::CdrLe>(&js, cdr::Infinite).unwrap();
    bytes[16] = 0xff; // the 'x' of frame_id: not UTF-8
    assert!(decode(topics::JOINT_STATE_SCHEMA, &bytes).is_err());
    let e = decode(topics::JOINT_STATE_SCHEMA, &[0x7f, 0, 0, 0, 0, 0]).unwrap_err();
    assert!(matches!(e, DecodeError::Encapsulation { .. }), "{e}");
}

#[test]
fn odometry_quaternions() {
    let frames = Frames::default();
    let with_q = |w: f64| {
        let mut s = every_payload().remove(0);
        if let Payload::Base(b) = &mut s.payload {
            b.orientation =
                UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(w, 0.0, 0.0, 0.0));
        }
        encode(&s, &frames).unwrap()
    };
    assert!(decode(topics::ODOMETRY_SCHEMA, &with_q(0.0)).is_err());
    assert!(decode(topics::ODOMETRY_SCHEMA, &with_q(f64::NAN)).is_err());
    // Norm 2 is not an orientation (refused, and counted by the pipeline); a norm off by
    // rounding is normalised.
    let e = decode(topics::ODOMETRY_SCHEMA, &with_q(2.0)).unwrap_err();
    assert!(e.to_string().contains("not a unit quaternion"), "{e}");
    let Payload::Base(d) = decode(topics::ODOMETRY_SCHEMA, &with_q(1.0 + 1e-4)).unwrap() else {
        unreachable!()
    };
    assert_eq!(d.orientation, UnitQuaternion::identity());
}

#[test]
fn schema_texts_follow_ros2msg() {
    let text = schema_text("nav_msgs/msg/Odometry").unwrap();
    assert!(text.starts_with("# This represents an estimate"));
    let sep = format!("\n{}\n", "=".repeat(80));
    let blocks: Vec<&str> = text.split(&sep).collect();
    let names: Vec<&str> = blocks[1..]
        .iter()
        .map(|b| b.lines().next().unwrap().strip_prefix("MSG: ").unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "geometry_msgs/PoseWithCovariance",
            "geometry_msgs/Pose",
            "geometry_msgs/Point",
            "geometry_msgs/Quaternion",
            "geometry_msgs/TwistWithCovariance",
            "geometry_msgs/Twist",
            "geometry_msgs/Vector3",
        ]
    );
    assert_eq!(
        schema_text("geometry_msgs/Inertia"),
        schema_text(topics::INERTIA_SCHEMA)
    );
    assert!(schema_text("geometry_msgs/msg/Nope").is_none());
    for k in KNOWN_SCHEMAS {
        assert!(schema_text(k).is_some(), "{k}");
    }
}

/// The declared dependencies of every definition are exactly the types its fields use.
#[test]
fn def_dependencies_match_field_types() {
    const PRIMITIVES: [&str; 4] = ["float64", "int32", "uint32", "string"];
    for def in DEFS {
        let pkg = def.name.split('/').next().unwrap();
        let mut used: Vec<String> = def
            .text
            .lines()
            .map(|l| l.split('#').next().unwrap().trim())
            .filter(|l| !l.is_empty())
            .map(|l| l.split_whitespace().next().unwrap())
            .map(|t| t.split('[').next().unwrap())
            .filter(|t| !PRIMITIVES.contains(t))
            .map(|t| {
                if t.contains('/') {
                    t.to_owned()
                } else {
                    format!("{pkg}/{t}")
                }
            })
            .collect();
        used.sort();
        used.dedup();
        let mut deps: Vec<String> = def.deps.iter().map(|d| d.to_string()).collect();
        deps.sort();
        assert_eq!(used, deps, "{}", def.name);
        for d in def.deps {
            assert!(find_def(d).is_some(), "{d}");
        }
    }
}
