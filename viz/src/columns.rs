//! Buffered scalar series, sent with `send_columns` in batches so that memory stays bounded
//! and the viewer gets one chunk per batch instead of one message per sample.

use super::RerunError;
use ::rerun::components::{Color, MarkerShape};
use ::rerun::{RecordingStream, Scalars, SeriesLines, SeriesPoints, TimeColumn};

/// The timeline every row is on: recording time, s since the aligned timeline's origin.
pub const TIMELINE: &str = "time";

/// Rows a series holds before it is sent.
pub const BATCH_ROWS: usize = 1024;

/// How a series is drawn.
#[derive(Debug, Clone)]
pub(super) enum Style {
    /// Lines, one name and colour per value of a row.
    Lines {
        names: Vec<String>,
        colors: Vec<[u8; 3]>,
        width: f32,
    },
    /// Markers (switching events).
    Points { name: String, color: [u8; 3] },
}

#[derive(Debug)]
struct Series {
    path: String,
    width: usize,
    times: Vec<f64>,
    values: Vec<f64>,
    rows: u64,
}

/// Index of a series in [`Columns`].
pub(super) type SeriesId = usize;

/// All scalar series of a run.
#[derive(Debug, Default)]
pub(super) struct Columns {
    series: Vec<Series>,
    styles: Vec<(String, Style)>,
}

impl Columns {
    /// Adds a series of `width` values per row at `path`, drawn with `style`.
    pub(super) fn add(&mut self, path: String, width: usize, style: Style) -> SeriesId {
        self.styles.push((path.clone(), style));
        self.series.push(Series {
            path,
            width,
            times: Vec::new(),
            values: Vec::new(),
            rows: 0,
        });
        self.series.len() - 1
    }

    /// Logs the styles of the series added since the last call (static data).
    pub(super) fn send_styles(&mut self, rec: &RecordingStream) -> Result<(), RerunError> {
        for (path, style) in self.styles.drain(..) {
            match style {
                Style::Lines {
                    names,
                    colors,
                    width,
                } => {
                    let colors: Vec<Color> = colors
                        .iter()
                        .map(|c| Color::from_rgb(c[0], c[1], c[2]))
                        .collect();
                    let n = names.len();
                    rec.log_static(
                        path,
                        &SeriesLines::new()
                            .with_names(names)
                            .with_colors(colors)
                            .with_widths(vec![width; n]),
                    )?;
                }
                Style::Points { name, color } => {
                    let c = Color::from_rgb(color[0], color[1], color[2]);
                    let s = SeriesPoints::new()
                        .with_names([name])
                        .with_colors([c])
                        .with_markers([MarkerShape::Cross])
                        .with_marker_sizes([5.0]);
                    rec.log_static(path, &s)?;
                }
            }
        }
        Ok(())
    }

    /// Appends one row; sends the series when its batch is full.
    pub(super) fn push(
        &mut self,
        rec: &RecordingStream,
        id: SeriesId,
        t: f64,
        values: &[f64],
    ) -> Result<(), RerunError> {
        let Some(s) = self.series.get_mut(id) else {
            return Ok(());
        };
        if values.len() != s.width {
            return Ok(());
        }
        s.times.push(t);
        s.values.extend_from_slice(values);
        if s.times.len() >= BATCH_ROWS {
            send(rec, s)?;
        }
        Ok(())
    }

    /// Sends every buffered row.
    pub(super) fn flush(&mut self, rec: &RecordingStream) -> Result<(), RerunError> {
        for s in &mut self.series {
            send(rec, s)?;
        }
        Ok(())
    }

    /// Rows sent so far per entity path (for reports and tests).
    pub(super) fn rows(&self) -> Vec<(String, u64)> {
        self.series
            .iter()
            .map(|s| (s.path.clone(), s.rows + s.times.len() as u64))
            .collect()
    }
}

fn send(rec: &RecordingStream, s: &mut Series) -> Result<(), RerunError> {
    if s.times.is_empty() {
        return Ok(());
    }
    let n = s.times.len();
    let time = TimeColumn::new_duration_secs(TIMELINE, s.times.drain(..));
    let scalars = Scalars::new(s.values.drain(..)).columns(std::iter::repeat_n(s.width, n))?;
    rec.send_columns(s.path.as_str(), [time], scalars)?;
    s.rows += n as u64;
    Ok(())
}
