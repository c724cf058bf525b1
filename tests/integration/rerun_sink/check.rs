//! What a run into the Rerun sink promises, checked on the saved `.rrd` through the Rerun
//! Python SDK (`tests/interop/rerun_check.py`) and `rerun rrd print`.

use super::support::{Counts, python_view, rrd_print_rows};
use std::path::Path;

/// What every run promises, checked against the Python SDK's and the CLI's reading.
pub fn check_contents(bin: &Path, file: &Path, c: &Counts) {
    let v = python_view(file);
    assert_eq!(v["recordings"], 1);
    assert_eq!(v["blueprints"], 1);
    let ents = &v["entities"];
    let rows = |p: &str| {
        ents[p]["rows"]
            .as_u64()
            .unwrap_or_else(|| panic!("{p} missing"))
    };
    let ctype = |p: &str, comp: &str| {
        ents[p]["components"][comp]
            .as_str()
            .unwrap_or_else(|| panic!("{p} has no {comp}"))
            .to_string()
    };
    let windows = c.windows.len() as u64;
    for ((m, e), n) in &c.estimates {
        for p in grapple::identify::output::PARAMETER_NAMES {
            for root in ["estimates", "errors"] {
                let path = format!("/{root}/{p}/{m}/{e}");
                assert_eq!(rows(&path), *n, "{path}");
                assert_eq!(ctype(&path, "Scalars:scalars"), "rerun.components.Scalar");
                assert_eq!(ents[&path]["timelines"], serde_json::json!(["time"]));
            }
        }
        // ls-physical's a-priori residual is its LS's: drawn once, as ls's, beside ls.
        let beside_ls = e == "ls-physical"
            && c.estimates
                .iter()
                .any(|((m2, e2), _)| m2 == m && e2 == "ls");
        for s in [1, 2] {
            let path = format!("/residuals/{m}/step{s}/{e}");
            if beside_ls {
                assert!(ents.get(&path).is_none(), "{path} drawn under ls's");
            } else {
                assert_eq!(rows(&path), *n, "{path}");
            }
        }
        assert_eq!(rows(&format!("/physical/{m}/{e}")), *n);
    }
    for p in grapple::identify::output::PARAMETER_NAMES {
        assert_eq!(rows(&format!("/estimates/{p}/truth")), windows);
    }
    for (m, n) in &c.identifiability {
        assert_eq!(rows(&format!("/identifiability/{m}")), *n);
    }
    assert_eq!(rows("/events/switches"), c.events);
    assert_eq!(rows("/events/spikes"), c.rejections);
    assert_eq!(
        ctype("/events/switches", "TextLog:text"),
        "rerun.components.Text"
    );
    let widths = [
        ("angular_velocity", "base", 3),
        ("linear_velocity", "base", 3),
        ("position", "joints", 3),
        ("velocity", "joints", 3),
    ];
    for (leaf, group, w) in widths {
        let path = format!("/telemetry/{group}/{leaf}");
        assert_eq!(rows(&path), c.aligned, "{path}");
        assert_eq!(ents[&path]["widths"], serde_json::json!([w]), "{path}");
    }
    for path in [
        "/telemetry/wrist/force",
        "/telemetry/wrist/torque",
        "/telemetry/contact/force",
        "/telemetry/contact/torque",
    ] {
        assert_eq!(rows(path), c.aligned, "{path}");
    }
    // The scene at 10 Hz: one frame per 0.1 s of recording time, both ends included.
    let span = ents["/telemetry/joints/position"]["t_max"]
        .as_f64()
        .unwrap()
        - ents["/telemetry/joints/position"]["t_min"]
            .as_f64()
            .unwrap();
    let frames = (span / 0.1 + 1e-6).floor() as u64 + 1;
    for (path, comp, ty) in [
        (
            "/scene/spacecraft",
            "Boxes3D:half_sizes",
            "rerun.components.HalfSize3D",
        ),
        (
            "/scene/links",
            "LineStrips3D:strips",
            "rerun.components.LineStrip3D",
        ),
        (
            "/scene/joints",
            "Points3D:positions",
            "rerun.components.Position3D",
        ),
        (
            "/scene/grasp",
            "Points3D:positions",
            "rerun.components.Position3D",
        ),
        (
            "/scene/forces/contact",
            "Arrows3D:vectors",
            "rerun.components.Vector3D",
        ),
        (
            "/scene/forces/wrist_force",
            "Arrows3D:vectors",
            "rerun.components.Vector3D",
        ),
        (
            "/scene/forces/wrist_torque",
            "Arrows3D:vectors",
            "rerun.components.Vector3D",
        ),
        (
            "/scene/object/truth/com",
            "Points3D:positions",
            "rerun.components.Position3D",
        ),
        (
            "/scene/object/truth/inertia",
            "Ellipsoids3D:half_sizes",
            "rerun.components.HalfSize3D",
        ),
    ] {
        assert_eq!(rows(path), frames, "{path}");
        assert_eq!(ctype(path, comp), ty, "{path}");
    }
    for m in ["contact", "momentum"] {
        let path = format!("/scene/object/{m}/com");
        assert!(rows(&path) > 0 && rows(&path) <= frames, "{path}");
    }
    assert_eq!(ents["/summary"]["static_rows"].as_u64(), Some(2));
    // The blueprint: the 3D view, the event log, mass, centroid and inertia plots.
    let views = v["views"].as_array().unwrap();
    let origin = |o: &str| {
        views
            .iter()
            .find(|x| x["origin"] == o)
            .map(|x| x["class"].as_str().unwrap_or("").to_string())
    };
    assert_eq!(origin("/scene").as_deref(), Some("3D"));
    assert_eq!(origin("/events").as_deref(), Some("TextLog"));
    for p in grapple::identify::output::PARAMETER_NAMES {
        assert_eq!(
            origin(&format!("/estimates/{p}")).as_deref(),
            Some("TimeSeries"),
            "{p}"
        );
    }
    // Cross-check the row counts with the CLI's own reading.
    let printed = rrd_print_rows(bin, file);
    for ((m, e), n) in &c.estimates {
        let (r, cols) = &printed[&format!("/estimates/m/{m}/{e}")];
        assert_eq!((r, cols.as_str()), (n, "data columns: [Scalars:scalars]"));
    }
    assert_eq!(printed["/telemetry/base/angular_velocity"].0, c.aligned);
    assert_eq!(printed["/events/switches"].0, c.events);
}
