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
    if a.suggest_mapping {
        // The recording's model, if it carries one, gives the joints' chain order.
        let order = grapple::run::recording_facts(&a.file, false)
            .ok()
            .and_then(|f| f.model)
            .map(|m| m.joint_names());
        let m = grapple::io::suggest::suggest_mapping(&report, order.as_deref());
        print!("{}", grapple::io::suggest::to_toml(&report.file, &m));
    } else if a.json {
        println!("{}", report.to_json());
    } else {
        print!("{}", report.to_text());
    }
    Ok(())
}
