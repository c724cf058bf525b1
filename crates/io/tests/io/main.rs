//! The I/O crate's integration tests, one module per area, in one binary: the reader on
//! truncated and inspected files, the official Python writers' and readers' files, and
//! the aligner's decisions and stamps (`cargo test -p grapple-io`). Run one area with
//! `cargo test -p grapple-io --test io reader_truncation::`.

mod align_decisions;
mod align_interop;
mod align_stamps;
mod fuzz_regressions;
mod interop_mcap;
mod reader_damage;
mod reader_inspect;
mod reader_official;
mod reader_sparse;
mod reader_truncation;
