//! The physics crate's integration tests, one module per area, in one binary: exact
//! identification, physically consistent estimates (and their outside referee, CVXPY
//! through the venv's Python), rates, tuning and model files. They build and link no MCAP,
//! Arrow, Parquet or Rerun crate (`cargo test -p grapple-physics`).
//! Run one area with `cargo test -p grapple-physics --test physics rates::`.

mod bias_compensation;
mod identify_exact;
mod identify_physical;
mod identify_tuning;
mod model_files;
mod physical_referee;
mod rates;
mod spacecraft_model;
