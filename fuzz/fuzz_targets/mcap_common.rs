// Shared by the two MCAP targets: the input as a file, read through the reader and the
// whole file pipeline (decoders, aligner). The reader needs a path, so each process writes
// its input to one scratch file of its own.

use grapple_io::align::{FileAlignOptions, align_file};
use grapple_io::mcap_read::{McapReader, ReadOptions};
use std::path::PathBuf;

fn scratch() -> PathBuf {
    let dir = if std::path::Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    dir.join(format!("grapple-fuzz-{}.mcap", std::process::id()))
}

pub fn run(data: &[u8], force_linear: bool) {
    let path = scratch();
    if std::fs::write(&path, data).is_err() {
        return;
    }
    for strict in [false, true] {
        let read = ReadOptions {
            strict,
            force_linear,
        };
        if let Ok(r) = McapReader::open(&path, read) {
            let _ = r.mode();
            let _ = r.message_span_ns();
            let _ = r.attachment("model.toml");
            if let Ok(mut m) = r.messages() {
                for x in m.by_ref() {
                    if x.is_err() && strict {
                        break;
                    }
                }
                let _ = m.lost();
            }
        }
    }
    let options = FileAlignOptions {
        read: ReadOptions {
            strict: false,
            force_linear,
        },
        ..Default::default()
    };
    if let Ok(samples) = align_file(&path, options) {
        for s in samples {
            if s.is_err() {
                break;
            }
        }
    }
}
