//! grapple's cross-stage and command-line tests, one module per area, linked into one test
//! binary (each binary links the whole rerun/arrow tree, so one binary instead of ten saves
//! minutes of linking and gigabytes of disk). Each crate's own stage tests live in that
//! crate (`crates/*/tests/`). Run one area with `cargo test --test integration
//! <module>::`, e.g. `cargo test --test integration identify_cli::`.

mod common;

mod batch;
mod frames_clocks;
mod frames_interop;
mod hostile;
mod identify_cli;
mod identify_run;
mod object_store;
mod recordings;
mod rerun_sink;
mod vendor_identify;
mod vendor_pinocchio;
mod verdict_events;
