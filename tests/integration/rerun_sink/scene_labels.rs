//! Where the scene's labels must be in a viewer's screenshot of a demo recording's end
//! (issue 24, "no scene label overlaps another"): the label boxes grapple's layout rule
//! computes for the recording's last frame (`grapple::sink::rerun::labels`, the viewer's
//! own placement rule), passed to the viewer scripts, which read each box's crop with
//! Tesseract: a label read whole inside its own box, which overlaps no other, is a label
//! no other overlaps, and a wrong model of the viewer's placement reads nothing.

use grapple::align::{FileAlignOptions, align_file};
use grapple::kinematics::forward;
use grapple::model::RobotModel;
use grapple::sink::rerun::labels::Screen;
use grapple::sink::rerun::scene::{
    JOINT_LABEL_COLOR, box_half_sizes, fixed_labels, joint_labels, view,
};
use std::path::{Path, PathBuf};

/// `recordings/{name}.mcap`.
fn recording(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("recordings/{name}.mcap"))
}

/// The true model of `recordings/{name}.mcap` (its scenario metadata's).
pub(super) fn true_model(name: &str) -> RobotModel {
    crate::common::true_model(&recording(name))
}

/// The labels certainly on screen at the end of `recordings/{name}.mcap` (the truth's and
/// the methods' names with the scene's estimator `shown` (its name and its place among the
/// run's estimators, which picks its lanes' colour), the arrows' names, the
/// spacecraft's, the joints' and the grasp point's; not the not-physical notes, which
/// come and go): per label the text to read (without the arrows' scales, whose numbers
/// are the run's), its background in Scene view pixels and its text's colour.
pub(super) fn expected_scene_labels(name: &str, shown: (&str, usize)) -> serde_json::Value {
    let path = recording(name);
    let model = true_model(name);
    let opts = FileAlignOptions {
        joint_names: model.joint_names(),
        ..Default::default()
    };
    let mut samples = align_file(&path, opts).unwrap().map(|s| s.unwrap());
    let kin = |s: &grapple::telemetry::AlignedSample| {
        forward(&model, &s.base, &s.joint_position, &s.joint_velocity)
    };
    let first = kin(&samples.next().unwrap());
    let last = kin(&samples.last().unwrap());
    let half = box_half_sizes(&model);
    let (eye, stacks) = view(&first, half);
    let screen = Screen::new(eye.0, eye.1);
    let fixed = fixed_labels(&last, &stacks, eye, &model.base.name, shown);
    let joints = joint_labels(&model, &last, eye, &fixed);
    let boxes = fixed.into_iter().chain(
        joints
            .iter()
            .filter_map(|(p, l)| screen.label_box(p, l))
            .map(|b| b.with_color(JOINT_LABEL_COLOR)),
    );
    let labels: Vec<serde_json::Value> = boxes
        .filter(|b| !b.text.contains("NOT PHYSICAL"))
        .map(|b| {
            let read = b
                .text
                .split(", 1 m =")
                .next()
                .unwrap_or(&b.text)
                .to_string();
            serde_json::json!({"text": read, "rect": b.rect, "color": b.color})
        })
        .collect();
    serde_json::json!(labels)
}
