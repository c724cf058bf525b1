//! View properties that the Rust blueprint API of rerun 0.36.3 cannot set (it has no
//! `eye_controls` on `Spatial3DView` nor `axis_y` on `TimeSeriesView`, which the Python
//! API has): the blueprint is built with that API, captured through an in-memory stream,
//! and sent with extra property chunks (`view/{id}/EyeControls3D`, `view/{id}/ScalarAxis`,
//! the paths the viewer and the Python API use) in the same blueprint store. Views are
//! found by their display name. Every time series view also gets a [`TimeAxis`] showing the
//! whole recording ([`whole_run`]; see `viz/README.md`, "Layout").

use super::RerunError;
use ::rerun::blueprint::{Blueprint, BlueprintActivation};
use ::rerun::external::re_sdk_types::blueprint::archetypes::{
    EyeControls3D, ScalarAxis, TextLogColumns, TimeAxis, ViewBlueprint,
};
use ::rerun::external::re_sdk_types::blueprint::components::{
    LinkAxis, TimeRange as TimeRangeComponent,
};
use ::rerun::external::re_sdk_types::datatypes::TimeRange;
use ::rerun::log::{Chunk, LogMsg, RowId};
use ::rerun::{AsComponents, RecordingStream, RecordingStreamBuilder, StoreKind};
use ::rerun::{TimePoint, Timeline};

/// The blueprint as sent: its store and its views (display name, entity path, class).
#[derive(Debug, Clone)]
pub(super) struct SentBlueprint {
    store: ::rerun::StoreId,
    views: Vec<View>,
    /// The blueprint's activation command, sent again after later properties.
    activation: Vec<LogMsg>,
    /// Blueprint time of the next property chunks (later ones win).
    next_time: i64,
}

/// A view of the sent blueprint.
#[derive(Debug, Clone)]
struct View {
    name: String,
    path: String,
    class: String,
}

/// Class identifier of Rerun's time series views.
const TIME_SERIES: &str = "TimeSeries";

/// The x axis of a plot over the whole recording (both ends unbounded), instead of the
/// viewer's default for runs over a minute (the last +-30 s around the time cursor).
pub(super) fn whole_run() -> TimeAxis {
    TimeAxis::new()
        .with_link(LinkAxis::Independent)
        .with_view_range(TimeRangeComponent(TimeRange::EVERYTHING))
}

fn err(e: impl std::fmt::Display) -> RerunError {
    RerunError::Blueprint(e.to_string())
}

/// The view a blueprint chunk describes, if it names one.
fn view_of(chunk: &Chunk) -> Option<View> {
    let first = |c: ::rerun::ComponentIdentifier| {
        chunk
            .iter_slices::<String>(c)
            .find_map(|s| s.first().map(|n| n.as_str().to_string()))
    };
    let name = first(ViewBlueprint::descriptor_display_name().component)?;
    Some(View {
        name,
        path: chunk.entity_path().to_string(),
        class: first(ViewBlueprint::descriptor_class_identifier().component).unwrap_or_default(),
    })
}

/// Sends `bp` to `rec` (activated as the default and active blueprint) with the view
/// properties `initial` gives for it, and returns what is needed to add properties to its
/// views later. The initial properties go before the activation command, as the Python
/// API's inline view properties do: the web viewer did not apply property chunks that
/// arrived right after it (issue 24).
pub(super) fn send(
    rec: &RecordingStream,
    bp: &Blueprint,
    initial: impl FnOnce(&SentBlueprint) -> Vec<(String, Property)>,
) -> Result<SentBlueprint, RerunError> {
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
    for m in &msgs {
        if let LogMsg::ArrowMsg(_, a) = m {
            views.extend(view_of(&Chunk::from_arrow_msg(a).map_err(err)?));
        }
    }
    let (activation, msgs): (Vec<_>, Vec<_>) = msgs
        .into_iter()
        .partition(|m| matches!(m, LogMsg::BlueprintActivationCommand(_)));
    let mut sent = SentBlueprint {
        store,
        views,
        activation: activation.clone(),
        next_time: 1,
    };
    let props = initial(&sent);
    let extra = sent.messages(&props)?;
    for m in msgs.into_iter().chain(extra).chain(activation) {
        rec.record_msg(m);
    }
    Ok(sent)
}

impl SentBlueprint {
    /// The entity path of the view named `name` (`/view/{id}`).
    pub(super) fn view(&self, name: &str) -> Option<&str> {
        self.views
            .iter()
            .find(|v| v.name == name)
            .map(|v| v.path.as_str())
    }

    /// The names of the time series views.
    pub(super) fn time_series(&self) -> Vec<String> {
        self.views
            .iter()
            .filter(|v| v.class == TIME_SERIES)
            .map(|v| v.name.clone())
            .collect()
    }

    /// Sends the `properties` (view name, property archetype) into the blueprint store,
    /// then the activation command again: the viewer makes the active blueprint a copy of
    /// the sent one when it activates it, and a property that arrives later reached the
    /// screen only once the stream had ended (issue 24). Names that match no view are
    /// skipped. Returns how many were sent.
    pub(super) fn set(
        &mut self,
        rec: &RecordingStream,
        properties: &[(String, Property)],
    ) -> Result<usize, RerunError> {
        let msgs = self.messages(properties)?;
        let n = msgs.len();
        for m in msgs.into_iter().chain(self.activation.iter().cloned()) {
            rec.record_msg(m);
        }
        Ok(n)
    }

    /// The messages of [`SentBlueprint::set`], at the next blueprint time.
    fn messages(&mut self, properties: &[(String, Property)]) -> Result<Vec<LogMsg>, RerunError> {
        let time = TimePoint::default().with(Timeline::new_sequence("blueprint"), self.next_time);
        self.next_time += 1;
        let mut out = Vec::new();
        for (view, p) in properties {
            let Some(path) = self.view(view) else {
                continue;
            };
            let (leaf, arch): (&str, &dyn AsComponents) = match p {
                Property::Eye(e) => ("EyeControls3D", e.as_ref()),
                Property::YRange(a) => ("ScalarAxis", a),
                Property::XRange(a) => ("TimeAxis", a),
                Property::LogColumns(a) => ("TextLogColumns", a),
            };
            let path = format!("{}/{leaf}", path.trim_start_matches('/'));
            let chunk = Chunk::builder(path)
                .with_archetype(RowId::new(), time.clone(), arch)
                .build()
                .map_err(err)?;
            let msg = chunk.to_arrow_msg().map_err(err)?;
            out.push(LogMsg::ArrowMsg(self.store.clone(), msg));
        }
        Ok(out)
    }
}

/// A view property.
#[derive(Debug, Clone)]
pub(super) enum Property {
    /// The 3D view's camera.
    Eye(Box<EyeControls3D>),
    /// A time series view's y range.
    YRange(ScalarAxis),
    /// A time series view's time range ([`whole_run`]).
    XRange(TimeAxis),
    /// A text log view's columns.
    LogColumns(TextLogColumns),
}
