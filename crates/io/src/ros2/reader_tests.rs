//! Unit tests of the hand-written CDR reader against the serde path it replaced.

use nalgebra::DVector;

use super::decoding::unit_quaternion;
use super::*;
use grapple_physics::telemetry::{self, BaseState};

/// The serde path `decode_message` took before the reader (Odometry, JointState,
/// WrenchStamped), kept as the reference.
fn serde_decode(schema: &'static str, data: &[u8]) -> Result<Decoded, DecodeError> {
    if !matches!(data, [0, 0 | 1, _, _, ..]) {
        return Err(DecodeError::Encapsulation {
            schema,
            header: data.iter().take(4).copied().collect(),
        });
    }
    fn from<T: for<'de> serde::Deserialize<'de>>(
        schema: &'static str,
        data: &[u8],
    ) -> Result<T, DecodeError> {
        cdr::deserialize_from(data, cdr::Bounded(data.len() as u64))
            .map_err(|source| DecodeError::Cdr { schema, source })
    }
    let with_header = |payload, h: Header, child| -> Result<Decoded, DecodeError> {
        Ok(Decoded {
            payload,
            stamp_ns: Some(ns_from_time(schema, h.stamp)?).filter(|s| *s != 0),
            frame_id: Some(h.frame_id),
            child_frame_id: child,
        })
    };
    match schema {
        topics::ODOMETRY_SCHEMA => {
            let m: Odometry = from(schema, data)?;
            let base = BaseState {
                position: m.pose.pose.position.into(),
                orientation: unit_quaternion(schema, &m.pose.pose.orientation)?,
                linear_velocity: m.twist.twist.linear.into(),
                angular_velocity: m.twist.twist.angular.into(),
            };
            with_header(Payload::Base(base), m.header, Some(m.child_frame_id))
        }
        topics::JOINT_STATE_SCHEMA => {
            let m: JointState = from(schema, data)?;
            if m.position.len() != m.name.len() || m.velocity.len() != m.name.len() {
                return Err(DecodeError::Field {
                    schema,
                    field: "position",
                    reason: "length".into(),
                });
            }
            let joints = telemetry::JointState {
                names: m.name,
                position: DVector::from_vec(m.position),
                velocity: DVector::from_vec(m.velocity),
            };
            with_header(Payload::Joints(joints), m.header, None)
        }
        _ => {
            let m: WrenchStamped = from(schema, data)?;
            let wrench = telemetry::Wrench {
                force: m.wrench.force.into(),
                torque: m.wrench.torque.into(),
            };
            with_header(Payload::Wrench(wrench), m.header, None)
        }
    }
}

/// Both paths agree: both errors, or equal values (compared by `Debug`, which is exact
/// for `f64` and treats NaN as equal to itself).
fn same(schema: &'static str, data: &[u8]) -> Result<Decoded, DecodeError> {
    let new = decode_message(schema, data);
    let old = serde_decode(schema, data);
    assert_eq!(
        format!("{:?}", new.as_ref().ok()),
        format!("{:?}", old.as_ref().ok()),
        "{schema} {data:02x?}: reader {new:?}, serde {old:?}"
    );
    new
}

fn header(frame: &str, sec: i32) -> Header {
    Header {
        stamp: Time {
            sec,
            nanosec: 123_456_789,
        },
        frame_id: frame.into(),
    }
}

fn vector(x: f64) -> Vector3 {
    Vector3 {
        x,
        y: -x / 3.0,
        z: 1e-300 * x,
    }
}

fn odometry(frame: &str, child: &str) -> Odometry {
    let q = 0.5f64.sqrt();
    Odometry {
        header: header(frame, 1_700_000_000),
        child_frame_id: child.into(),
        pose: PoseWithCovariance {
            pose: Pose {
                position: Point {
                    x: 0.1,
                    y: -2.5,
                    z: 7.0 / 3.0,
                },
                orientation: Quaternion {
                    x: 0.0,
                    y: q,
                    z: 0.0,
                    w: q,
                },
            },
            covariance: std::array::from_fn(|i| i as f64),
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: vector(0.7),
                angular: vector(-0.01),
            },
            covariance: [0.5; 36],
        },
    }
}

fn joint_state(frame: &str, names: &[String], effort: usize) -> JointState {
    JointState {
        header: header(frame, 7),
        name: names.to_vec(),
        position: (0..names.len()).map(|i| i as f64 / 7.0).collect(),
        velocity: (0..names.len()).map(|i| -(i as f64) * 1e-9).collect(),
        effort: vec![2.5; effort],
    }
}

fn wrench(frame: &str) -> WrenchStamped {
    WrenchStamped {
        header: header(frame, 0),
        wrench: Wrench {
            force: vector(1.5),
            torque: vector(-9.81),
        },
    }
}

/// Every layout in both byte orders, with frames and names of 0 to 8 bytes (so every
/// padding of 0 to 3 bytes after a string), no names and empty sequences.
fn messages() -> Vec<(&'static str, Vec<u8>)> {
    fn both<T: serde::Serialize>(out: &mut Vec<(&'static str, Vec<u8>)>, s: &'static str, m: &T) {
        out.push((
            s,
            cdr::serialize::<_, _, cdr::CdrLe>(m, cdr::Infinite).unwrap(),
        ));
        out.push((
            s,
            cdr::serialize::<_, _, cdr::CdrBe>(m, cdr::Infinite).unwrap(),
        ));
    }
    let texts: Vec<String> = (0..=8).map(|n| "abcdefgh"[..n].to_owned()).collect();
    let mut out = Vec::new();
    for (i, t) in texts.iter().enumerate() {
        both(
            &mut out,
            topics::ODOMETRY_SCHEMA,
            &odometry(t, &texts[8 - i]),
        );
        both(&mut out, topics::WRENCH_STAMPED_SCHEMA, &wrench(t));
        let names: Vec<String> = texts.iter().skip(i).cloned().collect();
        both(
            &mut out,
            topics::JOINT_STATE_SCHEMA,
            &joint_state(t, &names, i % 3),
        );
        both(
            &mut out,
            topics::JOINT_STATE_SCHEMA,
            &joint_state(t, &names[..1], 0),
        );
    }
    both(&mut out, topics::JOINT_STATE_SCHEMA, &JointState::default());
    let frames = Frames::default();
    for s in tests::every_payload().into_iter().take(4) {
        out.push((
            topics::schema_name(s.channel.role),
            encode(&s, &frames).unwrap(),
        ));
    }
    out
}

#[test]
fn reader_and_serde_decode_alike() {
    for (schema, b) in messages() {
        same(schema, &b).unwrap_or_else(|e| panic!("{schema}: {e}"));
    }
}

#[test]
fn every_truncation_is_an_error_naming_the_schema() {
    for (schema, b) in messages() {
        for n in 0..b.len() {
            let e = same(schema, &b[..n]).unwrap_err().to_string();
            assert!(e.starts_with(schema), "{e}");
        }
    }
}

#[test]
fn damaged_bytes_decode_alike() {
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for (schema, b) in messages() {
        for _ in 0..60 {
            let mut d = b.clone();
            for _ in 0..1 + next() % 3 {
                let i = 4 + (next() as usize) % (d.len() - 4);
                d[i] = match next() % 4 {
                    0 => 0,
                    1 => 0xff,
                    _ => next() as u8,
                };
            }
            let _ = same(schema, &d);
        }
    }
}

#[test]
fn huge_lengths_and_counts_fail_fast() {
    let js = cdr::serialize::<_, _, cdr::CdrLe>(&joint_state("", &["a".into()], 1), cdr::Infinite)
        .unwrap();
    // After the encapsulation header: sec, nanosec, the frame_id's length (at 12), its NUL
    // (+3 padding), the name count at 20, the first name's length at 24, "a\0" (+2), the
    // position count at 32.
    for at in [12, 20, 24, 32] {
        let mut d = js.clone();
        d[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = same(topics::JOINT_STATE_SCHEMA, &d).unwrap_err();
        assert!(
            matches!(e, DecodeError::Truncated { need, .. } if need >= u32::MAX as usize),
            "{e}"
        );
    }
    let e = decode_message(topics::JOINT_STATE_SCHEMA, &{
        let mut d = js.clone();
        d[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        d
    })
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "sensor_msgs/msg/JointState: invalid CDR: `header.frame_id` at byte 16 needs {} bytes, {} left",
            u32::MAX,
            js.len() - 16
        )
    );
}

#[test]
fn bad_strings() {
    // Not UTF-8: an error naming the field, in a frame id and in a joint name.
    let names = ["ab".to_owned(), "cd".to_owned()];
    let mut b =
        cdr::serialize::<_, _, cdr::CdrLe>(&joint_state("x", &names, 0), cdr::Infinite).unwrap();
    b[16] = 0xc3; // the 'x' of frame_id: a lead byte with no continuation
    let e = same(topics::JOINT_STATE_SCHEMA, &b)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`header.frame_id` is not UTF-8"), "{e}");
    b[16] = b'x';
    b[36] = 0xff; // the 'c' of the second name (lengths at 20, 24 and 32)
    let e = same(topics::JOINT_STATE_SCHEMA, &b)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`name` is not UTF-8"), "{e}");
    // No NUL: taken as it is, as the serde path did; one NUL only is dropped.
    let mut w = cdr::serialize::<_, _, cdr::CdrLe>(&wrench("abc"), cdr::Infinite).unwrap();
    w[19] = b'd'; // the NUL of "abc"
    let d = same(topics::WRENCH_STAMPED_SCHEMA, &w).unwrap();
    assert_eq!(d.frame_id.as_deref(), Some("abcd"));
    w[19] = 0;
    w[18] = 0;
    let d = same(topics::WRENCH_STAMPED_SCHEMA, &w).unwrap();
    assert_eq!(d.frame_id.as_deref(), Some("ab\0"));
    // A zero length is the empty string (the NUL becomes padding before the force).
    let mut e = cdr::serialize::<_, _, cdr::CdrLe>(&wrench(""), cdr::Infinite).unwrap();
    e[12] = 0;
    let d = same(topics::WRENCH_STAMPED_SCHEMA, &e).unwrap();
    assert_eq!(d.frame_id.as_deref(), Some(""));
}

#[test]
fn encapsulation_headers() {
    let w = cdr::serialize::<_, _, cdr::CdrBe>(&wrench("f"), cdr::Infinite).unwrap();
    assert_eq!(&w[..2], &[0, 0]);
    assert!(same(topics::WRENCH_STAMPED_SCHEMA, &w).is_ok());
    for h in [[0u8, 2], [0, 3], [1, 1], [0x7f, 0]] {
        let mut d = w.clone();
        d[..2].copy_from_slice(&h);
        let e = same(topics::WRENCH_STAMPED_SCHEMA, &d).unwrap_err();
        assert!(matches!(e, DecodeError::Encapsulation { .. }), "{e}");
    }
    // Options bytes are ignored, trailing bytes too.
    let mut d = w.clone();
    d[2..4].copy_from_slice(&[9, 9]);
    d.extend_from_slice(&[1, 2, 3]);
    assert!(same(topics::WRENCH_STAMPED_SCHEMA, &d).is_ok());
}

#[test]
fn a_spare_lends_its_allocations() {
    let names: Vec<String> = (1..=7).map(|i| format!("joint_{i}")).collect();
    let b =
        cdr::serialize::<_, _, cdr::CdrLe>(&joint_state("f", &names, 0), cdr::Infinite).unwrap();
    let first = decode_message(topics::JOINT_STATE_SCHEMA, &b).unwrap();
    let Payload::Joints(j) = &first.payload else {
        unreachable!()
    };
    let ptrs: Vec<*const u8> = j.names.iter().map(|n| n.as_ptr()).collect();
    let (pos, frame) = (
        j.position.as_ptr(),
        first.frame_id.as_ref().unwrap().as_ptr(),
    );
    let again = decode_message_reusing(topics::JOINT_STATE_SCHEMA, &b, Some(first)).unwrap();
    assert_eq!(
        again,
        decode_message(topics::JOINT_STATE_SCHEMA, &b).unwrap()
    );
    let Payload::Joints(j) = &again.payload else {
        unreachable!()
    };
    assert_eq!(j.names.iter().map(|n| n.as_ptr()).collect::<Vec<_>>(), ptrs);
    assert_eq!(j.position.as_ptr(), pos);
    assert_eq!(again.frame_id.as_ref().unwrap().as_ptr(), frame);
    // A name that differs from the spare's is checked: not UTF-8 is an error.
    let mut bad = b.clone();
    let at = b.windows(7).position(|w| w == b"joint_7").unwrap();
    bad[at] = 0xff;
    assert!(matches!(
        decode_message_reusing(topics::JOINT_STATE_SCHEMA, &bad, Some(again.clone())),
        Err(DecodeError::Field { field: "name", .. })
    ));
    // A spare of other names, another length or another type gives the same result.
    let all = messages();
    let odometry = decode_message(all[0].0, &all[0].1).unwrap();
    for (schema, b2) in &all {
        let spares = [
            Some(again.clone()),
            decode_message(schema, b2).ok(),
            Some(odometry.clone()),
        ];
        for spare in spares {
            let d = decode_message_reusing(schema, b2, spare).unwrap();
            assert_eq!(d, decode_message(schema, b2).unwrap(), "{schema}");
        }
    }
}
