//! grapple's pipeline: one recording through every stage ([`run`]: its facts, the reader
//! and aligner of `grapple-io`, the identifiers of `grapple-physics`, the Parquet, report
//! and Rerun sinks) and a campaign of recordings ([`batch`]). See docs/design.md
//! section 7.

pub mod batch;
pub mod outputs;
pub mod run;
