//! Buffered 3D scene rows, sent with `send_columns` (one chunk per entity per flush).

use super::RerunError;
use super::columns::TIMELINE;
use ::rerun::{
    Arrows3D, Boxes3D, Ellipsoids3D, LineStrips3D, Points3D, Quaternion, RecordingStream,
    TimeColumn,
};

/// What a track's rows are.
#[derive(Debug, Clone, Copy)]
pub(super) enum Kind {
    /// `Boxes3D` centers (`a`) and quaternions.
    Box,
    /// `LineStrips3D`, one strip per row.
    Strip,
    /// `Points3D` positions (`a`), `lens` per row.
    Points,
    /// `Arrows3D` origins (`a`) and vectors (`b`).
    Arrows,
    /// `Ellipsoids3D` centers (`a`), half sizes (`b`), quaternions; 0 or 1 per row.
    Ellipsoid,
}

/// The rows of one scene entity since its last flush.
#[derive(Debug)]
pub(super) struct Track {
    path: String,
    kind: Kind,
    times: Vec<f64>,
    lens: Vec<usize>,
    a: Vec<[f32; 3]>,
    b: Vec<[f32; 3]>,
    q: Vec<Quaternion>,
    strips: Vec<Vec<[f32; 3]>>,
    /// Points' labels, one per point of `a` (only for rows of [`Track::labelled`]).
    labels: Vec<String>,
}

impl Track {
    /// An empty track at `path`.
    pub(super) fn new(path: impl Into<String>, kind: Kind) -> Self {
        Self {
            path: path.into(),
            kind,
            times: Vec::new(),
            lens: Vec::new(),
            a: Vec::new(),
            b: Vec::new(),
            q: Vec::new(),
            strips: Vec::new(),
            labels: Vec::new(),
        }
    }

    /// A row of points `a` with their labels `labels` (one each; a track whose rows are
    /// all labelled sends the labels with the positions).
    pub(super) fn labelled(&mut self, t: f64, a: &[[f32; 3]], labels: &[String]) {
        self.row(t, a, &[], None);
        self.labels.extend_from_slice(labels);
    }

    /// A row of points (or of one box, arrow or ellipsoid when `b` / `q` are given).
    pub(super) fn row(&mut self, t: f64, a: &[[f32; 3]], b: &[[f32; 3]], q: Option<Quaternion>) {
        self.times.push(t);
        self.lens.push(a.len());
        self.a.extend_from_slice(a);
        self.b.extend_from_slice(b);
        if !a.is_empty() {
            self.q.extend(q);
        }
    }

    /// True when no row is buffered.
    pub(super) fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Largest norm of the buffered `b` vectors (arrows: their vectors), 0 when none.
    pub(super) fn max_b(&self) -> f64 {
        self.b
            .iter()
            .map(|v| v.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>().sqrt())
            .fold(0.0, f64::max)
    }

    /// Multiplies the buffered `b` vectors by `scale` and shortens any longer than `cap`
    /// to `cap` (arrows: from newtons to metres).
    pub(super) fn scale_b(&mut self, scale: f64, cap: f64) {
        for v in &mut self.b {
            let n = v.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>().sqrt() * scale;
            let f = if n > cap { scale * cap / n } else { scale };
            *v = v.map(|x| (f64::from(x) * f) as f32);
        }
    }

    /// A row of one line strip.
    pub(super) fn strip(&mut self, t: f64, strip: Vec<[f32; 3]>) {
        self.times.push(t);
        self.lens.push(1);
        self.strips.push(strip);
    }

    /// Sends the buffered rows.
    pub(super) fn flush(&mut self, rec: &RecordingStream) -> Result<(), RerunError> {
        if self.times.is_empty() {
            return Ok(());
        }
        let time = [TimeColumn::new_duration_secs(
            TIMELINE,
            self.times.drain(..),
        )];
        let lens: Vec<usize> = std::mem::take(&mut self.lens);
        let (a, b, q) = (
            std::mem::take(&mut self.a),
            std::mem::take(&mut self.b),
            std::mem::take(&mut self.q),
        );
        let path = self.path.as_str();
        match self.kind {
            Kind::Box => {
                let cols = Boxes3D::update_fields().with_centers(a).with_quaternions(q);
                rec.send_columns(path, time, cols.columns(lens)?)?;
            }
            Kind::Strip => {
                let strips = std::mem::take(&mut self.strips);
                let cols = LineStrips3D::update_fields().with_strips(strips);
                rec.send_columns(path, time, cols.columns(lens)?)?;
            }
            Kind::Points => {
                let labels = std::mem::take(&mut self.labels);
                let mut cols = Points3D::update_fields().with_positions(a);
                if !labels.is_empty() {
                    cols = cols.with_labels(labels);
                }
                rec.send_columns(path, time, cols.columns(lens)?)?;
            }
            Kind::Arrows => {
                let cols = Arrows3D::update_fields().with_origins(a).with_vectors(b);
                rec.send_columns(path, time, cols.columns(lens)?)?;
            }
            Kind::Ellipsoid => {
                let cols = Ellipsoids3D::update_fields()
                    .with_centers(a)
                    .with_half_sizes(b)
                    .with_quaternions(q);
                rec.send_columns(path, time, cols.columns(lens)?)?;
            }
        }
        Ok(())
    }
}
