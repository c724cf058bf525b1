//! `grapple identify`: recording -> aligner -> identifiers -> sinks, and the Table 6 print.

use super::IdentifyArgs;
use anyhow::{Context, bail};
use grapple::align::{FileAlignOptions, align_file};
use grapple::identify::summary::{SummaryBuilder, render_table};
use grapple::identify::{Fanout, Identifier, IdentifyConfig, Preset, Sink, SummaryRow};
use grapple::io::mapping::Mapping;
use grapple::io::mcap_read::{McapReader, ReadOptions};
use grapple::model::{RobotModel, from_toml_str, load_model};
use grapple::sink::parquet::ParquetSink;
use grapple::sink::report::{ReportSeries, write_report};
use grapple::sink::rerun::{RerunSink, RerunTarget};
use grapple::sink::{RunInfo, RunResults};
use grapple::telemetry::{InertialParameters, Payload};
use std::collections::BTreeMap;
use std::path::Path;

/// Everything a recording says about itself besides its telemetry.
pub struct RecordingFacts {
    /// The attached analysis model, if any.
    pub model: Option<RobotModel>,
    /// The `grapple.scenario` metadata.
    pub scenario: BTreeMap<String, String>,
    /// The true object parameters from `/truth/object_inertia`, if present.
    pub truth: Option<InertialParameters>,
}

/// Reads the model attachment, scenario metadata and truth of a recording.
pub fn recording_facts(path: &Path, lenient: bool) -> anyhow::Result<RecordingFacts> {
    let reader = McapReader::open(
        path,
        ReadOptions {
            lenient,
            ..Default::default()
        },
    )?;
    if reader.summary_channels().is_empty() {
        // No summary: make sure the file holds readable messages before anything else, so
        // a cut or corrupt file is reported as such rather than as a missing attachment.
        if let Some(Err(e)) = reader.messages()?.next() {
            return Err(e.into());
        }
    }
    let model =
        match reader.attachment("model.toml")? {
            Some(bytes) => {
                let text = String::from_utf8(bytes).with_context(|| {
                    format!("{}: attachment model.toml is not UTF-8", path.display())
                })?;
                Some(from_toml_str(&text).map_err(|e| {
                    anyhow::anyhow!("{}: attachment model.toml: {e}", path.display())
                })?)
            }
            None => None,
        };
    let scenario = reader
        .summary_metadata()
        .into_iter()
        .find(|m| m.name == grapple::io::topics::SCENARIO_METADATA_NAME)
        .map(|m| m.entries)
        .unwrap_or_default();
    let truth_topic = grapple::io::topics::default_topic(grapple::telemetry::Channel {
        role: grapple::telemetry::Role::ObjectInertia,
        truth: true,
    });
    let mut truth = None;
    if reader
        .summary_channels()
        .iter()
        .any(|c| c.topic == truth_topic)
        || reader.summary_channels().is_empty()
    {
        for m in reader.messages()?.take(10_000) {
            let Ok(m) = m else { break };
            if m.channel.topic == truth_topic {
                if let Ok(Payload::Inertia(p)) =
                    grapple::io::ros2::decode(&m.channel.schema_name, &m.data)
                {
                    truth = Some(p);
                }
                break;
            }
        }
    }
    Ok(RecordingFacts {
        model,
        scenario,
        truth,
    })
}

/// The configuration the arguments ask for.
pub fn config(a: &IdentifyArgs) -> anyhow::Result<(IdentifyConfig, String)> {
    let (mut cfg, name) = match &a.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read config {}", path.display()))?;
            let c = IdentifyConfig::from_toml_str(&text)
                .map_err(|e| anyhow::anyhow!("config {}: {e}", path.display()))?;
            (c, path.display().to_string())
        }
        None => {
            let p = Preset::from_name(&a.preset)
                .with_context(|| format!("unknown preset '{}': use grapple or paper", a.preset))?;
            (IdentifyConfig::preset(p), a.preset.clone())
        }
    };
    for (name, v) in [("--from", a.from), ("--to", a.to)] {
        if let Some(v) = v
            && !v.is_finite()
        {
            bail!("{name}: must be a number of seconds, got {v}");
        }
    }
    if let (Some(f), Some(t)) = (a.from, a.to)
        && f >= t
    {
        bail!("--from {f} s must come before --to {t} s");
    }
    if let Some(last) = a.last {
        cfg.summary_span = last;
        cfg.validate()
            .map_err(|e| anyhow::anyhow!("--last {last}: {e}"))?;
    }
    Ok((cfg, name))
}

/// One line per topic field with rejected samples: count, first and last time.
fn rejection_lines(results: &RunResults) -> String {
    let mut out = String::new();
    for g in results.rejection_groups() {
        out += &format!(
            "spike filter: {} sample(s) of {} {} replaced by the robust local trend, {:.3} s to {:.3} s\n",
            g.count, g.source.topic, g.source.field, g.first, g.last
        );
    }
    out
}

/// What one identification produced.
pub struct Outcome {
    /// Table 6 rows.
    pub summary: Vec<SummaryRow>,
    /// Run report.
    pub report: grapple::identify::RunReport,
}

/// Runs one identification as the arguments say; prints the table (or JSON).
pub fn run(a: IdentifyArgs) -> anyhow::Result<Outcome> {
    let path = &a.file;
    let facts = recording_facts(path, a.lenient)?;
    let model = match &a.model {
        Some(m) => load_model(m).map_err(|e| anyhow::anyhow!("model {}: {e}", m.display()))?,
        None => match facts.model.clone() {
            Some(m) => m,
            None => bail!(
                "{}: the recording has no model.toml attachment; give one with --model FILE",
                path.display()
            ),
        },
    };
    let (cfg, config_name) = config(&a)?;
    let mapping = match &a.mapping {
        Some(p) => Some(
            Mapping::from_file(p).map_err(|e| anyhow::anyhow!("mapping {}: {e}", p.display()))?,
        ),
        None => None,
    };
    let options = FileAlignOptions {
        read: ReadOptions {
            lenient: a.lenient,
            ..Default::default()
        },
        mapping,
        joint_names: model.joint_names(),
        ..Default::default()
    };
    let mut samples = align_file(path, options)?;
    let info = RunInfo {
        scenario: facts.scenario.clone(),
        truth: facts.truth,
        ..RunInfo::new(path, model.clone(), &config_name, &cfg)
    };
    let mut summary = SummaryBuilder::new(cfg.summary_span);
    let mut series = ReportSeries::default();
    let mut parquet = match &a.parquet {
        Some(dir) => Some(ParquetSink::create(dir, &info)?),
        None => None,
    };
    let mut rerun = match &a.rerun {
        Some(target) => match RerunSink::new(RerunTarget::parse(target)?, &info) {
            Ok(s) => Some(s),
            Err(e) => {
                eprintln!(
                    "warning: Rerun sink unavailable ({e}); identification goes on without it"
                );
                None
            }
        },
        None => None,
    };
    let mut identifier = Identifier::new(model.clone(), cfg.clone());
    let mut failure = None;
    let report = {
        let mut list: Vec<&mut dyn Sink> = vec![&mut summary];
        if a.report.is_some() {
            list.push(&mut series);
        }
        if let Some(p) = parquet.as_mut() {
            list.push(p);
        }
        if let Some(r) = rerun.as_mut() {
            list.push(r);
        }
        let mut sinks = Fanout(list);
        let (from, to) = (
            a.from.unwrap_or(f64::NEG_INFINITY),
            a.to.unwrap_or(f64::INFINITY),
        );
        for s in samples.by_ref() {
            match s {
                Ok(s) if s.t < from => {}
                Ok(s) if s.t > to => break,
                Ok(s) => identifier.push(s, &mut sinks),
                Err(e) => {
                    failure = Some(e);
                    break;
                }
            }
        }
        identifier.finish(&mut sinks)
    };
    let mut rows = summary.finish(facts.truth.as_ref());
    grapple::identify::summary::attach_uncertainty(&mut rows, &report.uncertainty);
    let results = RunResults {
        summary: &rows,
        report: &report,
        align_report: samples.report().to_text(),
        topics: samples
            .roles()
            .map(|rm| {
                rm.roles
                    .iter()
                    .map(|(role, rt)| (role.name().to_string(), rt.topic.clone()))
                    .collect()
            })
            .unwrap_or_default(),
    };
    if let Some(p) = parquet {
        p.finish(&results)?;
    }
    if let Some(Err(e)) = rerun.map(|r| r.finish(&results)) {
        eprintln!("warning: Rerun sink: {e}");
    }
    if let Some(dir) = &a.report {
        write_report(dir, &info, &results, &series)?;
    }
    if a.quiet {
    } else if a.json {
        let v = serde_json::json!({
            "recording": path.display().to_string(),
            "config": config_name,
            "summary": rows,
            "windows": report.windows,
            "rejected": report.rejected_counts,
            "rejected_samples": report.rejected.iter().map(|r| {
                let src = results.source_of(r.channel);
                serde_json::json!({
                    "channel": r.channel,
                    "topic": src.topic,
                    "field": src.field,
                    "t": r.t,
                    "time_ns": r.time_ns,
                    "score": r.score,
                })
            }).collect::<Vec<_>>(),
            "ill_conditioned": report.ill_conditioned,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{}: {} windows, config {config_name}, mean over the last {} s",
            path.display(),
            report.windows,
            cfg.summary_span
        );
        print!("{}", render_table(&rows));
        print!("{}", rejection_lines(&results));
        for ill in &report.ill_conditioned {
            println!(
                "warning: {} method ill-conditioned from {:.2} s to {:.2} s (condition number up to {:.3e})",
                ill.method.name(),
                ill.from,
                ill.to,
                ill.worst
            );
        }
    }
    if let Some(at) = samples.stopped_at() {
        eprintln!(
            "warning: {}: reading stopped at byte {at} (file truncated); results cover the data before it",
            path.display()
        );
    }
    if let Some(e) = failure {
        bail!("{e} (results above cover the data before this point)");
    }
    if report.windows == 0 {
        let range = match (a.from, a.to) {
            (None, None) => String::new(),
            (f, t) => format!(
                " between {} and {}",
                f.map_or("the start".into(), |f| format!("{f} s")),
                t.map_or("the end".into(), |t| format!("{t} s"))
            ),
        };
        bail!(
            "{}: no identification window could be formed{range}",
            path.display()
        );
    }
    Ok(Outcome {
        summary: rows,
        report,
    })
}
