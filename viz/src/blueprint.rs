//! The viewer layout grapple sends with every Rerun recording (see `viz/README.md`).
//!
//! Compiled into the crate as `grapple::sink::rerun::blueprint`; the entity paths it names
//! are the ones `viz/src/lib.rs` logs.

use ::rerun::blueprint::components::{PanelState, PlayState};
use ::rerun::blueprint::{
    Blueprint, BlueprintPanel, ContainerLike, Grid, Horizontal, SelectionPanel, Spatial3DView,
    Tabs, TextDocumentView, TextLogView, TimePanel, TimeSeriesView, Vertical,
};
use ::rerun::external::re_sdk_types::blueprint::archetypes::TextLogColumns;
use ::rerun::external::re_sdk_types::blueprint::components::{TextLogColumn, TimelineColumn};
use ::rerun::external::re_sdk_types::blueprint::datatypes as bp;

/// Plot panel of parameter `p` for one method: its estimates (`estimates/{p}/{method}`)
/// with the truth as the reference line and its solver-switch markers, or its errors
/// (`errors/{p}/{method}`) with the zero line. One panel per method, so each method gets
/// its own y range: a 0.1 % contact error stays readable beside a 300 % momentum error.
fn plot(root: &str, p: &str, method: &str, title: &str) -> ContainerLike {
    let mut contents = vec![
        format!("+ /{root}/{p}/{method}/**"),
        format!("+ /{root}/{p}/truth"),
    ];
    if root == "estimates" {
        contents.push(format!("+ /{root}/{p}/switches/{method}/**"));
    }
    TimeSeriesView::new(title)
        .with_origin(format!("/{root}/{p}"))
        .with_contents(contents)
        .into()
}

/// The columns of the event log (view [`EVENTS`]): level and text, each row's text starting
/// with its time (`lanes::log_event`); the `time` and entity path columns hidden, since
/// the viewer sizes them on its first frame, before any row, and then cuts them off.
pub fn event_columns() -> TextLogColumns {
    let kind = |kind, visible: bool| {
        TextLogColumn(bp::TextLogColumn {
            kind,
            visible: visible.into(),
        })
    };
    TextLogColumns::new()
        .with_timeline_columns([TimelineColumn(bp::TimelineColumn {
            visible: false.into(),
            timeline: crate::columns::TIMELINE.into(),
        })])
        .with_text_log_columns([
            kind(bp::TextLogColumnKind::LogLevel, true),
            kind(bp::TextLogColumnKind::Body, true),
            kind(bp::TextLogColumnKind::EntityPath, false),
        ])
}

/// Title of the event log view (its columns: [`event_columns`]).
pub const EVENTS: &str = "Events";

/// Unit of parameter `p` in plot titles.
fn unit(p: &str) -> &'static str {
    match p {
        "m" => "kg",
        "ax" | "ay" | "az" => "m",
        _ => "kg m2",
    }
}

/// Title of the plot of `root` (`estimates` or `errors`) of parameter `p` for `method`
/// (the sink finds the view by it to set its y range).
pub fn plot_title(root: &str, method: &str, p: &str) -> String {
    match root {
        "estimates" => format!("{method}: {p} ({})", unit(p)),
        _ => format!("{method}: {p} error (%)"),
    }
}

/// Title of a method's residual plot of step `k` (1 or 2), the norm of the a-priori
/// residual (docs/design.md section 7; Eq 75).
pub fn residual_title(method: &str, k: usize) -> String {
    format!("{method} residual, step {k}")
}

/// A tab of plots: per method a row of estimates, then (with truth) per method a row of
/// errors in %.
fn group(name: &str, methods: &[&str], params: &[&str], roots: &[&str]) -> ContainerLike {
    let mut views: Vec<ContainerLike> = Vec::new();
    for root in roots {
        for m in methods {
            views.extend(
                params
                    .iter()
                    .map(|p| plot(root, p, m, &plot_title(root, m, p))),
            );
        }
    }
    Grid::new(views)
        .with_grid_columns(if params.len() == 1 {
            methods.len().max(1) as u32
        } else {
            params.len().min(3) as u32
        })
        .with_name(name)
        .into()
}

/// The layout: 3D scene and event log on the left; tabs of plots on the right (mass,
/// centroid, inertia with both methods on the same axes, residuals, identifiability and
/// physical verdict, telemetry). `methods` as in `RunInfo::methods`.
pub fn blueprint(methods: &[grapple_physics::identify::Method], with_truth: bool) -> Blueprint {
    let left = Vertical::new([
        Spatial3DView::new("Scene").with_origin("/scene").into(),
        TextLogView::new(EVENTS).with_origin("/events").into(),
    ])
    .with_row_shares([3.0, 1.0]);
    let residuals: Vec<ContainerLike> = methods
        .iter()
        .flat_map(|m| {
            let m = m.name();
            [1, 2].map(|k| {
                TimeSeriesView::new(residual_title(m, k))
                    .with_origin(format!("/residuals/{m}/step{k}"))
                    .into()
            })
        })
        .collect();
    let telemetry: Vec<ContainerLike> = [
        (
            "base angular velocity (rad/s, base frame)",
            "/telemetry/base/angular_velocity",
        ),
        (
            "base linear velocity (m/s, base frame)",
            "/telemetry/base/linear_velocity",
        ),
        ("joint angles (rad)", "/telemetry/joints/position"),
        ("joint rates (rad/s)", "/telemetry/joints/velocity"),
        ("wrist force (N, link n frame)", "/telemetry/wrist/force"),
        ("wrist torque (N m, about p_n)", "/telemetry/wrist/torque"),
        (
            "contact force (N, object frame)",
            "/telemetry/contact/force",
        ),
        (
            "contact torque (N m, object frame)",
            "/telemetry/contact/torque",
        ),
    ]
    .into_iter()
    .map(|(title, path)| TimeSeriesView::new(title).with_origin(path).into())
    .collect();
    let health = Vertical::new([
        TimeSeriesView::new("log10 condition number")
            .with_origin("/identifiability")
            .into(),
        TimeSeriesView::new("physical (1) / not (0)")
            .with_origin("/physical")
            .into(),
    ]);
    let inertia = ["Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz"];
    let names: Vec<&str> = methods.iter().map(|m| m.name()).collect();
    let with_errors: &[&str] = if with_truth {
        &["estimates", "errors"]
    } else {
        &["estimates"]
    };
    let mut tabs = vec![
        group("Mass", &names, &["m"], with_errors),
        group("Centroid", &names, &["ax", "ay", "az"], with_errors),
        group("Inertia", &names, &inertia, &["estimates"]),
    ];
    if with_truth {
        tabs.push(group("Inertia error", &names, &inertia, &["errors"]));
    }
    tabs.push(
        Grid::new(residuals)
            .with_grid_columns(2)
            .with_name("Residuals")
            .into(),
    );
    tabs.push(health.with_name("Identifiability").into());
    tabs.push(
        TextDocumentView::new("Summary")
            .with_origin("/summary")
            .into(),
    );
    tabs.push(
        Grid::new(telemetry)
            .with_grid_columns(2)
            .with_name("Telemetry")
            .into(),
    );
    let right = Tabs::new(tabs);
    // Side panels folded away so the views get the window; the time cursor follows the
    // latest data, so a saved run opens on its end (converged estimates, whole plots).
    Blueprint::new(Horizontal::new([left.into(), right.into()]).with_column_shares([2.0, 3.0]))
        .with_auto_views(false)
        .with_blueprint_panel(BlueprintPanel::from_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::from_state(PanelState::Collapsed))
        .with_time_panel(
            TimePanel::new()
                .with_state(PanelState::Collapsed)
                .with_timeline(crate::columns::TIMELINE)
                .with_play_state(PlayState::Following),
        )
}
