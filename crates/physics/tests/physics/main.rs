//! The physics crate's integration tests, one module per area, in one binary: exact
//! identification, physically consistent estimates, rates, tuning and model files. They
//! build and link no MCAP, Arrow, Parquet or Rerun crate (`cargo test -p grapple-physics`).
//! Run one area with `cargo test -p grapple-physics --test physics rates::`.

mod bias_compensation;
mod identify_exact;
mod identify_physical;
mod identify_tuning;
mod model_files;
mod rates;
mod spacecraft_model;
