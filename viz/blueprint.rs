//! The viewer layout grapple sends with every Rerun recording (see `viz/README.md`).
//!
//! Compiled into the crate as `grapple::sink::rerun::blueprint`; the entity paths it names
//! are the ones `src/sink/rerun.rs` logs.

use ::rerun::blueprint::{
    Blueprint, ContainerLike, Grid, Horizontal, Spatial3DView, Tabs, TextDocumentView, TextLogView,
    TimeSeriesView, Vertical,
};

/// Plot panel of one parameter (`estimates/{p}`) or its error (`errors/{p}`).
fn plot(root: &str, p: &str, title: &str) -> ContainerLike {
    TimeSeriesView::new(title)
        .with_origin(format!("/{root}/{p}"))
        .into()
}

/// A tab of plots: estimates on the first row, errors in % below.
fn group(name: &str, params: &[(&str, &str)], with_errors: bool) -> ContainerLike {
    let mut views: Vec<ContainerLike> = params
        .iter()
        .map(|(p, unit)| plot("estimates", p, &format!("{p} ({unit})")))
        .collect();
    if with_errors {
        views.extend(
            params
                .iter()
                .map(|(p, _)| plot("errors", p, &format!("{p} error (%)"))),
        );
    }
    Grid::new(views)
        .with_grid_columns(params.len().min(3) as u32)
        .with_name(name)
        .into()
}

/// The layout: 3D scene and event log on the left; tabs of plots on the right (mass,
/// centroid, inertia with both methods on the same axes, residuals, identifiability and
/// physical verdict, telemetry). `methods` as in `RunInfo::methods`.
pub fn blueprint(methods: &[crate::identify::Method], with_truth: bool) -> Blueprint {
    let left = Vertical::new([
        Spatial3DView::new("Scene").with_origin("/scene").into(),
        TextLogView::new("Events").with_origin("/events").into(),
    ])
    .with_row_shares([3.0, 1.0]);
    let residuals: Vec<ContainerLike> = methods
        .iter()
        .flat_map(|m| {
            let m = m.name();
            [1, 2].map(|k| {
                TimeSeriesView::new(format!("{m} residual, step {k}"))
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
    let inertia = [
        ("Ixx", "kg m2"),
        ("Iyy", "kg m2"),
        ("Izz", "kg m2"),
        ("Ixy", "kg m2"),
        ("Ixz", "kg m2"),
        ("Iyz", "kg m2"),
    ];
    let mut tabs = vec![
        group("Mass", &[("m", "kg")], with_truth),
        group(
            "Centroid",
            &[("ax", "m"), ("ay", "m"), ("az", "m")],
            with_truth,
        ),
        group("Inertia", &inertia, false),
    ];
    if with_truth {
        let errs: Vec<ContainerLike> = inertia
            .iter()
            .map(|(p, _)| plot("errors", p, &format!("{p} error (%)")))
            .collect();
        tabs.push(
            Grid::new(errs)
                .with_grid_columns(3)
                .with_name("Inertia error")
                .into(),
        );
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
    Blueprint::new(Horizontal::new([left.into(), right.into()]).with_column_shares([2.0, 3.0]))
        .with_auto_views(false)
}
