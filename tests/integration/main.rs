//! grapple's integration tests, one module per area, linked into one test binary (each
//! binary links the whole rerun/arrow tree, so one binary instead of fifteen saves minutes
//! of linking and gigabytes of disk). Run one area with `cargo test --test integration
//! <module>::`, e.g. `cargo test --test integration model_files::`.

mod common;
mod synthetic;

mod align_decisions;
mod align_interop;
mod align_stamps;
mod batch;
mod frames_clocks;
mod frames_interop;
mod hostile;
mod identify_cli;
mod identify_exact;
mod identify_physical;
mod identify_run;
mod identify_tuning;
mod interop_mcap;
mod model_files;
mod parquet_export;
mod rates;
mod reader_inspect;
mod reader_truncation;
mod recordings;
mod rerun_sink;
mod vendor_identify;
mod vendor_pinocchio;
mod verdict_events;
