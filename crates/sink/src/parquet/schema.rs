//! Arrow schemas of the exported tables, with units and frames in the field metadata
//! (keys `unit`, `frame`). Layouts are documented in `schemas/tables.md`.

use arrow::datatypes::{DataType, Field, Schema};
use grapple_physics::identify::output::{PARAMETER_NAMES, PARAMETER_UNITS};
use std::collections::HashMap;
use std::sync::Arc;

/// A field with a `unit` and, when not empty, a `frame` in its metadata.
pub fn field(name: &str, dt: DataType, nullable: bool, unit: &str, frame: &str) -> Field {
    let mut md = HashMap::new();
    if !unit.is_empty() {
        md.insert("unit".to_string(), unit.to_string());
    }
    if !frame.is_empty() {
        md.insert("frame".to_string(), frame.to_string());
    }
    Field::new(name, dt, nullable).with_metadata(md)
}

fn f64c(name: &str, unit: &str, frame: &str) -> Field {
    field(name, DataType::Float64, false, unit, frame)
}

fn text(name: &str) -> Field {
    field(name, DataType::Utf8, false, "", "")
}

fn xyz(out: &mut Vec<Field>, prefix: &str, unit: &str, frame: &str) {
    for c in ["x", "y", "z"] {
        out.push(f64c(&format!("{prefix}{c}"), unit, frame));
    }
}

fn list_f64(name: &str, unit: &str, joint_names: &[String]) -> Field {
    let item = Arc::new(Field::new("item", DataType::Float64, true));
    let mut f = field(name, DataType::List(item), false, unit, "joint");
    let mut md = f.metadata().clone();
    md.insert("joint_names".into(), joint_names.join(","));
    f = f.with_metadata(md);
    f
}

/// `telemetry`: one row per aligned sample.
pub fn telemetry(joint_names: &[String]) -> Schema {
    let mut f = vec![
        f64c("t", "s", ""),
        field("time_ns", DataType::Int64, false, "ns", ""),
        field("segment", DataType::Int32, false, "1", ""),
    ];
    xyz(&mut f, "base_p", "m", "world");
    for c in ["w", "x", "y", "z"] {
        f.push(f64c(&format!("base_q{c}"), "1", "base->world"));
    }
    xyz(&mut f, "base_v", "m/s", "base");
    xyz(&mut f, "base_w", "rad/s", "base");
    f.push(list_f64("joint_position", "rad", joint_names));
    f.push(list_f64("joint_velocity", "rad/s", joint_names));
    xyz(&mut f, "wrist_f", "N", "link_n");
    xyz(&mut f, "wrist_n", "N m", "link_n");
    xyz(&mut f, "contact_f", "N", "object");
    xyz(&mut f, "contact_n", "N m", "object");
    f.push(field("raw_wrist_samples", DataType::Int32, false, "1", ""));
    f.push(field(
        "raw_contact_samples",
        DataType::Int32,
        false,
        "1",
        "",
    ));
    Schema::new(f)
}

/// The ten parameter columns (mass nullable), object frame.
fn parameters(out: &mut Vec<Field>) {
    for (k, (name, unit)) in PARAMETER_NAMES.iter().zip(PARAMETER_UNITS).enumerate() {
        let frame = if k == 0 { "" } else { "object" };
        out.push(field(name, DataType::Float64, k == 0, unit, frame));
    }
}

/// `estimates`: one row per window x method x estimator.
pub fn estimates() -> Schema {
    let mut f = vec![
        f64c("t", "s", ""),
        field("window", DataType::Int64, false, "1", ""),
        text("method"),
        text("estimator"),
    ];
    parameters(&mut f);
    f.extend([
        text("solver_step1"),
        text("solver_step2"),
        f64c("residual_step1", "m/s", ""),
        f64c("residual_step2", "kg m^2/s", ""),
        text("physical"),
        field("physical_reason", DataType::Utf8, true, "", ""),
    ]);
    Schema::new(f)
}

/// `residuals`: long form, one row per window x method x estimator x step.
pub fn residuals() -> Schema {
    Schema::new(vec![
        f64c("t", "s", ""),
        field("window", DataType::Int64, false, "1", ""),
        text("method"),
        text("estimator"),
        field("step", DataType::Int32, false, "1", ""),
        field(
            "residual",
            DataType::Float64,
            false,
            "m/s (step 1), kg m^2/s (step 2)",
            "",
        ),
    ])
}

/// `events`: one row per solver switch.
pub fn events() -> Schema {
    Schema::new(vec![
        f64c("t", "s", ""),
        text("method"),
        text("estimator"),
        field("step", DataType::Int32, false, "1", ""),
        text("from_solver"),
        text("to_solver"),
        text("criterion"),
        f64c("threshold", "criterion", ""),
        f64c("value", "criterion", ""),
        field("update_index", DataType::Int64, false, "1", ""),
        text("kind"),
        field("reported", DataType::Boolean, false, "", ""),
    ])
}

/// `identifiability`: one row per window x method.
pub fn identifiability() -> Schema {
    Schema::new(vec![
        f64c("t", "s", ""),
        text("method"),
        f64c("condition", "1", ""),
        field("ill_conditioned", DataType::Boolean, false, "", ""),
    ])
}

/// `summary`: the paper's Table 6 as rows.
pub fn summary() -> Schema {
    Schema::new(vec![
        text("method"),
        text("estimator"),
        text("parameter"),
        text("unit"),
        f64c("mean", "column unit", "object"),
        field("truth", DataType::Float64, true, "column unit", "object"),
        field("error_percent", DataType::Float64, true, "%", ""),
        field("error_abs", DataType::Float64, true, "column unit", ""),
        field("ci95", DataType::Float64, true, "column unit", ""),
        field("ci95_covers", DataType::Utf8, true, "", ""),
        text("physical"),
        field("physical_reason", DataType::Utf8, true, "", ""),
        field(
            "nearest_physical",
            DataType::Float64,
            true,
            "column unit",
            "object",
        ),
    ])
}

/// `rejections`: samples the spike filter replaced.
pub fn rejections() -> Schema {
    Schema::new(vec![
        text("channel"),
        text("topic"),
        text("field"),
        f64c("t", "s", ""),
        field("time_ns", DataType::Int64, false, "ns", ""),
        f64c("score", "scaled MAD", ""),
    ])
}

/// `ill_conditioned`: stretches where a method's data did not identify all parameters.
pub fn ill_conditioned() -> Schema {
    Schema::new(vec![
        text("method"),
        f64c("from", "s", ""),
        f64c("to", "s", ""),
        f64c("worst_condition", "1", ""),
    ])
}

/// `lost_chunks`: the damaged chunks the reader skipped, one row each (an empty table for
/// a complete read). `file` is the recording, `offset` the chunk's byte offset, `length`
/// the bytes skipped, `start_ns`/`end_ns` the log times of the messages lost (ns since the
/// Unix epoch), `messages` how many (null when the file has no message index for them).
pub fn lost_chunks() -> Schema {
    Schema::new(vec![
        text("file"),
        field("offset", DataType::Int64, false, "byte", ""),
        field("length", DataType::Int64, false, "byte", ""),
        field("start_ns", DataType::Int64, false, "ns", ""),
        field("end_ns", DataType::Int64, false, "ns", ""),
        field("messages", DataType::Int64, true, "1", ""),
        text("reason"),
    ])
}
