//! The sink crate's integration tests: Parquet export and its readers
//! (`cargo test -p grapple-sink`).

mod parquet_export;
