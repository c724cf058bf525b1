//! Read + decode + align a synthetic 7-joint recording (every sensor at 1 kHz, written by
//! `RecordingWriter`: CDR, zstd chunks) against a bare iteration of the same file's
//! messages with the `mcap` crate. Prints both times and their ratio, then runs criterion.
//!
//! Environment:
//! * `GRAPPLE_BENCH_SECONDS` recording length, s (default 20, so `cargo bench` is quick;
//!   3600 for the one-hour figure).
//! * `GRAPPLE_BENCH_FILE` where the recording lives (default `target/bench_7dof_<s>s.mcap`);
//!   written if missing.
//! * `GRAPPLE_BENCH_ONLY` = `align` | `bare` | `read` (grapple's reader only) | `decode`
//!   (reader + decoder) | `write`: do that once and exit (for `/usr/bin/time -v`
//!   peak-memory measurements and a breakdown of the time).

use criterion::Criterion;
use grapple_io::align::{FileAlignOptions, align_file};
use grapple_io::json::decode_any;
use grapple_io::mcap_read::{McapReader, ReadOptions};
use grapple_io::mcap_write::{RecordingMeta, RecordingWriter};
use grapple_physics::telemetry::{BaseState, Channel, JointState, Payload, Role, Sample, Wrench};
use nalgebra::{DVector, UnitQuaternion, Vector3};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const T0: u64 = 1_700_000_000_000_000_000;

fn names() -> Vec<String> {
    (1..=7).map(|i| format!("joint_{i}")).collect()
}

fn write(path: &Path, seconds: u64) {
    let mut w = RecordingWriter::create(path, &RecordingMeta::default()).expect("writer");
    let names = names();
    for k in 0..seconds * 1000 {
        let t = k as f64 * 1e-3;
        let log = T0 + k * 1_000_000;
        let (s, c) = (t.sin(), t.cos());
        let payloads = [
            (
                Role::Base,
                Payload::Base(BaseState {
                    position: Vector3::new(s, c, t),
                    orientation: UnitQuaternion::from_euler_angles(0.1 * s, 0.2 * c, 0.3 * s),
                    linear_velocity: Vector3::new(c, -s, 1.0),
                    angular_velocity: Vector3::new(0.1 * c, 0.2 * s, 0.3),
                }),
            ),
            (
                Role::Joints,
                Payload::Joints(JointState {
                    names: names.clone(),
                    position: DVector::from_fn(7, |i, _| (t + i as f64).sin()),
                    velocity: DVector::from_fn(7, |i, _| (t + i as f64).cos()),
                }),
            ),
            (
                Role::Wrist,
                Payload::Wrench(Wrench {
                    force: Vector3::new(s, c, 1.0),
                    torque: Vector3::new(c, s, 0.5),
                }),
            ),
            (
                Role::Contact,
                Payload::Wrench(Wrench {
                    force: Vector3::new(c, s, 2.0),
                    torque: Vector3::zeros(),
                }),
            ),
        ];
        for (role, payload) in payloads {
            let jitter = (k * 7919 % 200) * 1000; // up to 0.2 ms
            let sample = Sample {
                channel: Channel { role, truth: false },
                log_time_ns: log + jitter,
                stamp_ns: log,
                payload,
            };
            w.write(&sample).expect("write");
        }
    }
    w.finish().expect("finish");
}

/// Bare iteration with the `mcap` crate: every message's bytes touched once.
fn bare(path: &Path) -> (u64, u64) {
    let buf = std::fs::read(path).expect("read");
    let mut n = 0u64;
    let mut bytes = 0u64;
    for m in mcap::MessageStream::new(&buf).expect("stream") {
        let m = m.expect("message");
        n += 1;
        bytes += m.data.len() as u64 + u64::from(m.data.first().copied().unwrap_or(0));
    }
    (n, bytes)
}

/// Read, decode and align; returns the number of aligned samples.
fn align(path: &Path) -> u64 {
    let opts = FileAlignOptions {
        joint_names: names(),
        ..Default::default()
    };
    let mut n = 0u64;
    for s in align_file(path, opts).expect("open") {
        std::hint::black_box(s.expect("sample"));
        n += 1;
    }
    n
}

fn best_of(runs: usize, f: impl Fn() -> u64) -> (Duration, u64) {
    let mut best = Duration::MAX;
    let mut out = 0;
    for _ in 0..runs {
        let t = Instant::now();
        out = f();
        best = best.min(t.elapsed());
    }
    (best, out)
}

fn main() {
    let seconds: u64 = std::env::var("GRAPPLE_BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let path: PathBuf = std::env::var_os("GRAPPLE_BENCH_FILE")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("target/bench_7dof_{seconds}s.mcap"))
        });
    let only = std::env::var("GRAPPLE_BENCH_ONLY").ok();
    if !path.exists() || only.as_deref() == Some("write") {
        let t = Instant::now();
        write(&path, seconds);
        eprintln!(
            "wrote {} ({} s of data) in {:.1} s",
            path.display(),
            seconds,
            t.elapsed().as_secs_f64()
        );
    }
    match only.as_deref() {
        Some("write") => return,
        Some("bare") => {
            let t = Instant::now();
            let (n, _) = bare(&path);
            println!("bare: {n} messages in {:.3} s", t.elapsed().as_secs_f64());
            return;
        }
        Some("read") | Some("decode") => {
            let decode = only.as_deref() == Some("decode");
            let t = Instant::now();
            let r = McapReader::open(&path, ReadOptions::default()).expect("open");
            let mut n = 0u64;
            for m in r.messages().expect("messages") {
                let m = m.expect("message");
                if decode {
                    let d =
                        decode_any(&m.channel.message_encoding, &m.channel.schema_name, &m.data);
                    std::hint::black_box(d.is_ok());
                }
                n += 1;
            }
            println!(
                "{}: {n} messages in {:.3} s",
                only.as_deref().unwrap_or(""),
                t.elapsed().as_secs_f64()
            );
            return;
        }
        Some("align") => {
            let (d, n) = best_of(1, || align(&path));
            println!("align: {n} samples in {:.3} s", d.as_secs_f64());
            return;
        }
        _ => {}
    }
    let runs = if seconds > 600 { 1 } else { 3 };
    let (tb, nb) = best_of(runs, || bare(&path).0);
    let (ta, na) = best_of(runs, || align(&path));
    println!(
        "read_align: {seconds} s recording, {nb} messages: bare mcap iteration {:.3} s, read+decode+align {:.3} s \
         ({na} aligned samples), ratio {:.2}",
        tb.as_secs_f64(),
        ta.as_secs_f64(),
        ta.as_secs_f64() / tb.as_secs_f64()
    );
    if seconds > 120 {
        return;
    }
    let mut c = Criterion::default().sample_size(10).configure_from_args();
    c.bench_function("bare_mcap_iteration", |b| b.iter(|| bare(&path)));
    c.bench_function("read_decode_align", |b| b.iter(|| align(&path)));
    c.final_summary();
}
