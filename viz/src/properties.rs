//! View properties that the Rust blueprint API of rerun 0.36.3 cannot set (it has no
//! `eye_controls` on `Spatial3DView` nor `axis_y` on `TimeSeriesView`, which the Python
//! API has): the blueprint is built with that API, captured through an in-memory stream,
//! and sent with extra property chunks (`view/{id}/EyeControls3D`, `view/{id}/ScalarAxis`,
//! the paths the viewer and the Python API use) in the same blueprint store. Views are
//! found by their display name.

use super::RerunError;
use ::rerun::blueprint::{Blueprint, BlueprintActivation};
use ::rerun::external::re_sdk_types::blueprint::archetypes::{
    EyeControls3D, ScalarAxis, ViewBlueprint,
};
use ::rerun::log::{Chunk, LogMsg, RowId};
use ::rerun::{AsComponents, RecordingStream, RecordingStreamBuilder, StoreKind};
use ::rerun::{TimePoint, Timeline};

/// The blueprint as sent: its store and its views' entity paths by display name.
#[derive(Debug, Clone)]
pub(super) struct SentBlueprint {
    store: ::rerun::StoreId,
    views: Vec<(String, String)>,
    /// Blueprint time of the next property chunks (later ones win).
    next_time: i64,
}

fn err(e: impl std::fmt::Display) -> RerunError {
    RerunError::Blueprint(e.to_string())
}

/// Sends `bp` to `rec` (activated as the default and active blueprint) and returns what is
/// needed to add properties to its views later.
pub(super) fn send(rec: &RecordingStream, bp: &Blueprint) -> Result<SentBlueprint, RerunError> {
    let (mem, storage) = RecordingStreamBuilder::new("grapple").memory()?;
    bp.send(&mem, BlueprintActivation::default())?;
    mem.flush_blocking().map_err(err)?;
    let msgs: Vec<LogMsg> = storage
        .take()
        .into_iter()
        .filter(|m| m.store_id().kind() == StoreKind::Blueprint)
        .collect();
    let store = msgs
        .first()
        .map(|m| m.store_id().clone())
        .ok_or_else(|| err("the blueprint produced no messages"))?;
    let mut views = Vec::new();
    let name = ViewBlueprint::descriptor_display_name().component;
    for m in &msgs {
        if let LogMsg::ArrowMsg(_, a) = m {
            let chunk = Chunk::from_arrow_msg(a).map_err(err)?;
            let path = chunk.entity_path().to_string();
            for names in chunk.iter_slices::<String>(name) {
                if let Some(n) = names.first() {
                    views.push((n.as_str().to_string(), path.clone()));
                }
            }
        }
    }
    for m in msgs {
        rec.record_msg(m);
    }
    Ok(SentBlueprint {
        store,
        views,
        next_time: 1,
    })
}

impl SentBlueprint {
    /// The entity path of the view named `name` (`/view/{id}`).
    pub(super) fn view(&self, name: &str) -> Option<&str> {
        self.views
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, p)| p.as_str())
    }

    /// Sends the `properties` (view name, property archetype) into the blueprint store;
    /// names that match no view are skipped. Returns how many were sent.
    pub(super) fn set(
        &mut self,
        rec: &RecordingStream,
        properties: &[(String, Property)],
    ) -> Result<usize, RerunError> {
        let time = TimePoint::default().with(Timeline::new_sequence("blueprint"), self.next_time);
        self.next_time += 1;
        let mut sent = 0;
        for (view, p) in properties {
            let Some(path) = self.view(view) else {
                continue;
            };
            let (leaf, arch): (&str, &dyn AsComponents) = match p {
                Property::Eye(e) => ("EyeControls3D", e.as_ref()),
                Property::YRange(a) => ("ScalarAxis", a),
            };
            let path = format!("{}/{leaf}", path.trim_start_matches('/'));
            let chunk = Chunk::builder(path)
                .with_archetype(RowId::new(), time.clone(), arch)
                .build()
                .map_err(err)?;
            let msg = chunk.to_arrow_msg().map_err(err)?;
            rec.record_msg(LogMsg::ArrowMsg(self.store.clone(), msg));
            sent += 1;
        }
        Ok(sent)
    }
}

/// A view property.
#[derive(Debug, Clone)]
pub(super) enum Property {
    /// The 3D view's camera.
    Eye(Box<EyeControls3D>),
    /// A time series view's y range.
    YRange(ScalarAxis),
}
