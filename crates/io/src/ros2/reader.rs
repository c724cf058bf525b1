//! A hand-written CDR reader for the three hot layouts, `nav_msgs/Odometry`,
//! `sensor_msgs/JointState` and `geometry_msgs/WrenchStamped`: borrowed views of one
//! message, with no allocation (docs/design.md section 6).
//!
//! It accepts exactly what the serde path (`cdr::deserialize_from` over the structs of
//! `wire`) accepts: the encapsulation header `00 00` (big-endian) or `00 01`
//! (little-endian), options ignored; alignment of every primitive to its size, relative to
//! the end of that header, padding bytes not checked; strings as a `u32` length then that
//! many bytes, one trailing NUL dropped when present (a string without one is taken as it
//! is, as serde did), UTF-8 (checked by [`Text::to_str`], or skipped when the bytes equal
//! a string already checked); sequences as a `u32` count; `float64[36]` skipped; bytes
//! after the message ignored. Every length and count is checked against the bytes left
//! before anything is read, so a damaged one fails at once.

use super::{DecodeError, Quaternion, Time, Vector3};

/// A cursor over one CDR message (the 4-byte encapsulation header included, so `at` is
/// the offset in the message; alignment is relative to the end of the header).
#[derive(Debug, Clone)]
pub(crate) struct Reader<'a> {
    data: &'a [u8],
    at: usize,
    big: bool,
    schema: &'static str,
}

/// Size of the encapsulation header.
const HEADER: usize = 4;

// The per-field reads are forced inline: each is a few instructions, and inlined their
// `Result`s stay in registers (callgrind: about a third fewer instructions per message).
impl<'a> Reader<'a> {
    /// A reader past the encapsulation header of `data`, a message of `schema`; plain CDR
    /// only (`00 00` big-endian, `00 01` little-endian).
    pub(crate) fn new(schema: &'static str, data: &'a [u8]) -> Result<Self, DecodeError> {
        let big = match data {
            [0, e @ (0 | 1), _, _, ..] => *e == 0,
            _ => {
                return Err(DecodeError::Encapsulation {
                    schema,
                    header: data.iter().take(HEADER).copied().collect(),
                });
            }
        };
        Ok(Self {
            data,
            at: HEADER,
            big,
            schema,
        })
    }

    #[cold]
    fn short(&self, field: &'static str, need: usize) -> DecodeError {
        DecodeError::Truncated {
            schema: self.schema,
            field,
            at: self.at,
            need,
            left: self.left(),
        }
    }

    #[inline(always)]
    fn left(&self) -> usize {
        self.data.len() - self.at
    }

    /// The next `n` bytes.
    #[inline(always)]
    fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], DecodeError> {
        if n > self.left() {
            return Err(self.short(field, n));
        }
        let s = &self.data[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }

    /// Skips the padding up to a multiple of `size` after the header.
    #[inline(always)]
    fn align(&mut self, size: usize, field: &'static str) -> Result<(), DecodeError> {
        let pad = (size - (self.at - HEADER) % size) % size;
        self.take(pad, field).map(|_| ())
    }

    /// The next aligned `N` bytes, in little-endian order.
    #[inline(always)]
    fn word<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], DecodeError> {
        self.align(N, field)?;
        let mut w = [0u8; N];
        w.copy_from_slice(self.take(N, field)?);
        if self.big {
            w.reverse();
        }
        Ok(w)
    }

    #[inline(always)]
    fn u32(&mut self, field: &'static str) -> Result<u32, DecodeError> {
        self.word(field).map(u32::from_le_bytes)
    }

    #[inline(always)]
    fn i32(&mut self, field: &'static str) -> Result<i32, DecodeError> {
        self.word(field).map(i32::from_le_bytes)
    }

    #[inline(always)]
    fn f64(&mut self, field: &'static str) -> Result<f64, DecodeError> {
        self.word(field).map(f64::from_le_bytes)
    }

    #[inline(always)]
    fn vector3(&mut self, field: &'static str) -> Result<Vector3, DecodeError> {
        Ok(Vector3 {
            x: self.f64(field)?,
            y: self.f64(field)?,
            z: self.f64(field)?,
        })
    }

    #[inline(always)]
    fn quaternion(&mut self, field: &'static str) -> Result<Quaternion, DecodeError> {
        Ok(Quaternion {
            x: self.f64(field)?,
            y: self.f64(field)?,
            z: self.f64(field)?,
            w: self.f64(field)?,
        })
    }

    /// A string: its `u32` length (NUL included) checked against the bytes left first,
    /// then one trailing NUL dropped; UTF-8 is checked by [`Text::to_str`].
    #[inline(always)]
    fn string(&mut self, field: &'static str) -> Result<Text<'a>, DecodeError> {
        let n = self.u32(field)? as usize;
        let bytes = self.take(n, field)?;
        Ok(Text {
            bytes: bytes.strip_suffix(&[0]).unwrap_or(bytes),
            schema: self.schema,
            field,
        })
    }

    /// `n` aligned `float64` (a fixed array, or a sequence's elements), as bytes.
    #[inline(always)]
    fn f64_bytes(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], DecodeError> {
        if n == 0 {
            // serde reads no padding for no element.
            return Ok(&[]);
        }
        self.align(8, field)?;
        self.take(n.saturating_mul(8), field)
    }

    /// A `float64[]`: its count checked against the bytes left, no copy.
    fn f64_seq(&mut self, field: &'static str) -> Result<F64s<'a>, DecodeError> {
        let n = self.u32(field)? as usize;
        Ok(F64s {
            bytes: self.f64_bytes(n, field)?,
            big: self.big,
        })
    }

    /// `std_msgs/Header`.
    fn header(&mut self) -> Result<HeaderRef<'a>, DecodeError> {
        Ok(HeaderRef {
            stamp: Time {
                sec: self.i32("header.stamp.sec")?,
                nanosec: self.u32("header.stamp.nanosec")?,
            },
            frame_id: self.string("header.frame_id")?,
        })
    }
}

/// A string in place, its NUL dropped, not yet checked for UTF-8 (docs/design.md
/// section 6).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Text<'a> {
    bytes: &'a [u8],
    schema: &'static str,
    field: &'static str,
}

impl<'a> Text<'a> {
    /// The bytes: equal to a `str`'s, they are that string (and so UTF-8).
    pub fn bytes(self) -> &'a [u8] {
        self.bytes
    }

    /// The string, checked for UTF-8 (an error names the field).
    pub fn to_str(self) -> Result<&'a str, DecodeError> {
        std::str::from_utf8(self.bytes).map_err(|e| DecodeError::Field {
            schema: self.schema,
            field: self.field,
            reason: format!("is not UTF-8 ({e})"),
        })
    }
}

/// `std_msgs/Header`, borrowed (docs/design.md section 6).
#[derive(Debug, Clone, Copy)]
pub(crate) struct HeaderRef<'a> {
    /// The stamp as on the wire.
    pub stamp: Time,
    /// The frame id.
    pub frame_id: Text<'a>,
}

/// A `float64[]` in place: its elements' bytes (docs/design.md section 6).
#[derive(Debug, Clone, Copy)]
pub(crate) struct F64s<'a> {
    bytes: &'a [u8],
    big: bool,
}

impl F64s<'_> {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.bytes.len() / 8
    }

    /// The elements in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = f64> + '_ {
        self.bytes.chunks_exact(8).map(|c| {
            let mut w = [0u8; 8];
            w.copy_from_slice(c);
            if self.big {
                w.reverse();
            }
            f64::from_le_bytes(w)
        })
    }
}

/// A `string[]` in place, every length already checked (docs/design.md section 6).
#[derive(Debug, Clone)]
pub(crate) struct Names<'a> {
    first: Reader<'a>,
    count: usize,
}

impl<'a> Names<'a> {
    /// Number of names.
    pub fn len(&self) -> usize {
        self.count
    }

    /// The names in order (read again from the checked bytes).
    pub fn iter(&self) -> impl Iterator<Item = Text<'a>> + use<'a> {
        let mut r = self.first.clone();
        // Every element was read once already, so `string` cannot fail here.
        (0..self.count).map_while(move |_| r.string("name").ok())
    }
}

/// `nav_msgs/Odometry`, borrowed; covariances skipped (docs/design.md section 6).
#[derive(Debug, Clone, Copy)]
pub(crate) struct OdometryRef<'a> {
    /// Stamp and parent frame.
    pub header: HeaderRef<'a>,
    /// The body frame.
    pub child_frame_id: Text<'a>,
    /// `pose.pose.position`.
    pub position: Vector3,
    /// `pose.pose.orientation`, as on the wire.
    pub orientation: Quaternion,
    /// `twist.twist.linear`.
    pub linear: Vector3,
    /// `twist.twist.angular`.
    pub angular: Vector3,
}

impl<'a> OdometryRef<'a> {
    /// Reads a whole Odometry message.
    pub fn read(schema: &'static str, data: &'a [u8]) -> Result<Self, DecodeError> {
        let mut r = Reader::new(schema, data)?;
        let header = r.header()?;
        let child_frame_id = r.string("child_frame_id")?;
        let position = r.vector3("pose.pose.position")?;
        let orientation = r.quaternion("pose.pose.orientation")?;
        r.f64_bytes(36, "pose.covariance")?;
        let linear = r.vector3("twist.twist.linear")?;
        let angular = r.vector3("twist.twist.angular")?;
        r.f64_bytes(36, "twist.covariance")?;
        Ok(Self {
            header,
            child_frame_id,
            position,
            orientation,
            linear,
            angular,
        })
    }
}

/// `sensor_msgs/JointState`, borrowed; efforts checked, not kept (docs/design.md
/// section 6).
#[derive(Debug, Clone)]
pub(crate) struct JointStateRef<'a> {
    /// Stamp (frame unused).
    pub header: HeaderRef<'a>,
    /// Joint names.
    pub names: Names<'a>,
    /// Positions.
    pub position: F64s<'a>,
    /// Velocities.
    pub velocity: F64s<'a>,
}

impl<'a> JointStateRef<'a> {
    /// Reads a whole JointState message.
    pub fn read(schema: &'static str, data: &'a [u8]) -> Result<Self, DecodeError> {
        let mut r = Reader::new(schema, data)?;
        let header = r.header()?;
        let count = r.u32("name")? as usize;
        // Each name takes at least its 4-byte length.
        if count > r.left() / 4 {
            return Err(r.short("name", count.saturating_mul(4)));
        }
        let first = r.clone();
        for _ in 0..count {
            r.string("name")?;
        }
        let position = r.f64_seq("position")?;
        let velocity = r.f64_seq("velocity")?;
        r.f64_seq("effort")?;
        Ok(Self {
            header,
            names: Names { first, count },
            position,
            velocity,
        })
    }
}

/// `geometry_msgs/WrenchStamped`, borrowed (docs/design.md section 6).
#[derive(Debug, Clone, Copy)]
pub(crate) struct WrenchStampedRef<'a> {
    /// Stamp and sensor frame.
    pub header: HeaderRef<'a>,
    /// Force.
    pub force: Vector3,
    /// Torque.
    pub torque: Vector3,
}

impl<'a> WrenchStampedRef<'a> {
    /// Reads a whole WrenchStamped message.
    pub fn read(schema: &'static str, data: &'a [u8]) -> Result<Self, DecodeError> {
        let mut r = Reader::new(schema, data)?;
        Ok(Self {
            header: r.header()?,
            force: r.vector3("wrench.force")?,
            torque: r.vector3("wrench.torque")?,
        })
    }
}
