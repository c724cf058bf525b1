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
    // A recording in object storage is inspected from a whole local copy (inspect reads
    // every message); the report names the URL.
    let copy =
        grapple::run::remote::local_copy(&a.file).map_err(|e| anyhow::Error::msg(e.to_string()))?;
    let local = copy.as_ref().map_or(a.file.as_path(), |c| c.path());
    let mut report = inspect(
        local,
        &InspectOptions {
            mapping,
            ..Default::default()
        },
    )?;
    if copy.is_some() {
        report.file = a.file.display().to_string();
    }
    if a.suggest_mapping {
        // The recording's model, if it carries one, gives the joints' chain order.
        let order = grapple::run::recording_facts(local, false)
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
