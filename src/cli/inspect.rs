//! `grapple inspect`: what a recording holds, as text or JSON.

use super::InspectArgs;
use grapple::io::inspect::{InspectOptions, inspect};
use grapple::io::mapping::Mapping;

pub fn run(a: InspectArgs) -> anyhow::Result<()> {
    let mapping = match &a.mapping {
        Some(p) => Some(
            Mapping::from_file(p).map_err(|e| anyhow::anyhow!("mapping {}: {e}", p.display()))?,
        ),
        None => None,
    };
    let report = inspect(
        &a.file,
        &InspectOptions {
            mapping,
            ..Default::default()
        },
    )?;
    if a.json {
        println!("{}", report.to_json());
    } else {
        print!("{}", report.to_text());
    }
    Ok(())
}
