//! Figures as data ([`Figure`], [`Panel`], [`Line`]) and their rendering to PNG and SVG
//! with plotters. Text uses DejaVu Sans, embedded in the binary (`viz/fonts/`).

use super::ReportError;
use plotters::coord::Shift;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

static FONT: &[u8] = include_bytes!("../../../../viz/fonts/DejaVuSans.ttf");

/// Registers the embedded font as `sans-serif` (once).
fn font() -> Result<(), ReportError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(ReportError::Plot("cannot load the embedded font".into()))
    }
}

/// One polyline of a panel.
#[derive(Debug, Clone)]
pub struct Line {
    /// Legend text.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// Points `(x, y)`; non-finite points break the line.
    pub points: Vec<(f64, f64)>,
}

/// A vertical mark (a solver switch).
#[derive(Debug, Clone)]
pub struct Mark {
    /// Position on the x axis.
    pub x: f64,
    /// Colour (of the lane that switched).
    pub color: RGBColor,
}

/// One chart.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    /// Caption above the chart.
    pub caption: String,
    /// y-axis label, with unit.
    pub y_label: String,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// Draw points (circles) instead of lines.
    pub scatter: bool,
    /// Polylines.
    pub lines: Vec<Line>,
    /// Horizontal reference (the true value), drawn dashed black.
    pub truth: Option<f64>,
    /// Vertical marks.
    pub marks: Vec<Mark>,
    /// Smallest y span shown (linear axes), so near-constant data is not blown up.
    pub min_span: f64,
}

/// A grid of panels sharing an x axis label.
#[derive(Debug, Clone)]
pub struct Figure {
    /// File stem (`convergence_mass` -> `.png` and `.svg`).
    pub name: String,
    /// Title.
    pub title: String,
    /// x-axis label, with unit.
    pub x_label: String,
    /// Columns of the grid.
    pub columns: usize,
    /// Panels, row-major.
    pub panels: Vec<Panel>,
}

/// Lane colours: contact in blues and greens, momentum in reds and oranges.
pub fn lane_color(contact: bool, k: usize) -> RGBColor {
    const CONTACT: [RGBColor; 5] = [
        RGBColor(31, 119, 180),
        RGBColor(44, 160, 44),
        RGBColor(23, 190, 207),
        RGBColor(148, 103, 189),
        RGBColor(0, 0, 128),
    ];
    const MOMENTUM: [RGBColor; 5] = [
        RGBColor(214, 39, 40),
        RGBColor(255, 127, 14),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(188, 189, 34),
    ];
    if contact {
        CONTACT[k % 5]
    } else {
        MOMENTUM[k % 5]
    }
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// A robust y range: 2nd-98th percentile of the points in the last 80% of the x span, the
/// truth included, padded by 10%.
fn y_range(panel: &Panel, x: (f64, f64)) -> (f64, f64) {
    let from = x.0 + 0.2 * (x.1 - x.0);
    let mut v: Vec<f64> = panel
        .lines
        .iter()
        .flat_map(|l| l.points.iter())
        .filter(|(px, py)| *px >= from && py.is_finite() && (!panel.log_y || *py > 0.0))
        .map(|p| if panel.log_y { p.1.log10() } else { p.1 })
        .collect();
    v.sort_by(f64::total_cmp);
    let (mut lo, mut hi) = if v.is_empty() {
        (0.0, 1.0)
    } else {
        (percentile(&v, 0.02), percentile(&v, 0.98))
    };
    if let Some(t) = panel.truth.filter(|t| t.is_finite() && !panel.log_y) {
        lo = lo.min(t);
        hi = hi.max(t);
    }
    if !panel.log_y && hi - lo < panel.min_span {
        let c = 0.5 * (lo + hi);
        (lo, hi) = (c - 0.5 * panel.min_span, c + 0.5 * panel.min_span);
    }
    let scale = lo.abs().max(hi.abs());
    let pad = if hi > lo && hi - lo > 1e-9 * scale {
        0.1 * (hi - lo)
    } else if scale > 0.0 {
        0.1 * scale
    } else {
        1.0
    };
    let (lo, hi) = (lo - pad, hi + pad);
    if panel.log_y {
        (10f64.powf(lo), 10f64.powf(hi))
    } else {
        (lo, hi)
    }
}

/// Pieces of a line inside `[lo, hi]`: points are clamped to the range, and non-finite
/// points break the line.
fn segments(points: &[(f64, f64)], lo: f64, hi: f64) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for &(x, y) in points {
        if !(x.is_finite() && y.is_finite()) {
            if out.last().is_some_and(|s| !s.is_empty()) {
                out.push(Vec::new());
            }
            continue;
        }
        if let Some(s) = out.last_mut() {
            s.push((x, y.clamp(lo, hi)));
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

fn err<E: std::fmt::Debug>(e: E) -> ReportError {
    ReportError::Plot(format!("{e:?}"))
}

fn draw_panel<DB, Y>(
    area: &DrawingArea<DB, Shift>,
    p: &Panel,
    x: (f64, f64),
    x_label: &str,
    y: (f64, f64),
    y_spec: Y,
    legend: bool,
) -> Result<(), ReportError>
where
    DB: DrawingBackend,
    Y: AsRangedCoord<Value = f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(area)
        .caption(&p.caption, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(84)
        .build_cartesian_2d(x.0..x.1, y_spec)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(&p.y_label)
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .light_line_style(RGBColor(238, 238, 238))
        .y_labels(if p.log_y { 6 } else { 10 })
        .draw()
        .map_err(err)?;
    for m in &p.marks {
        let s = ShapeStyle::from(m.color.mix(0.8)).stroke_width(2);
        chart
            .draw_series(DashedLineSeries::new([(m.x, y.0), (m.x, y.1)], 6, 4, s))
            .map_err(err)?;
    }
    if let Some(t) = p.truth {
        let s = ShapeStyle::from(BLACK).stroke_width(2);
        chart
            .draw_series(DashedLineSeries::new([(x.0, t), (x.1, t)], 10, 6, s))
            .map_err(err)?
            .label("truth")
            .legend(|(a, b)| PathElement::new([(a, b), (a + 24, b)], BLACK.stroke_width(2)));
    }
    for l in &p.lines {
        let color = l.color;
        if p.scatter {
            let pts = l
                .points
                .iter()
                .filter(|q| q.0.is_finite() && q.1.is_finite())
                .map(|&(a, b)| Circle::new((a, b.clamp(y.0, y.1)), 4, color.filled()));
            let anno = chart.draw_series(pts).map_err(err)?;
            anno.label(&l.label)
                .legend(move |(a, b)| Circle::new((a + 12, b), 4, color.filled()));
            continue;
        }
        let mut first = true;
        for seg in segments(&l.points, y.0, y.1) {
            let anno = chart
                .draw_series(LineSeries::new(seg, color.stroke_width(2)))
                .map_err(err)?;
            if first {
                anno.label(&l.label).legend(move |(a, b)| {
                    PathElement::new([(a, b), (a + 24, b)], color.stroke_width(3))
                });
                first = false;
            }
        }
    }
    if legend {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 15))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

fn render<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, f: &Figure) -> Result<(), ReportError> {
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(&f.title, ("sans-serif", 28)).map_err(err)?;
    let cols = f.columns.max(1);
    let rows = f.panels.len().div_ceil(cols).max(1);
    let areas = root.split_evenly((rows, cols));
    let xs = f
        .panels
        .iter()
        .flat_map(|p| p.lines.iter())
        .flat_map(|l| l.points.iter())
        .map(|p| p.0)
        .filter(|x| x.is_finite());
    let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    let x = if x1 > x0 {
        (x0, x1)
    } else if x0.is_finite() {
        (x0 - 0.5, x0 + 0.5)
    } else {
        (0.0, 1.0)
    };
    // A legend on the first panel and on each panel whose lines differ from the previous
    // panel's (the first panel of each method).
    let labels = |p: &Panel| p.lines.iter().map(|l| l.label.clone()).collect::<Vec<_>>();
    let mut previous: Option<Vec<String>> = None;
    for (p, area) in f.panels.iter().zip(areas.iter()) {
        let y = y_range(p, x);
        let legend = previous.as_ref() != Some(&labels(p));
        previous = Some(labels(p));
        if p.log_y {
            draw_panel(area, p, x, &f.x_label, y, (y.0..y.1).log_scale(), legend)?;
        } else {
            draw_panel(area, p, x, &f.x_label, y, y.0..y.1, legend)?;
        }
    }
    root.present().map_err(err)
}

/// Writes `dir/NAME.png` and `dir/NAME.svg` (each atomically) and returns their paths.
pub fn write_figure(dir: &Path, f: &Figure, size: (u32, u32)) -> Result<Vec<PathBuf>, ReportError> {
    font()?;
    let png = dir.join(format!("{}.png", f.name));
    let tmp = dir.join(format!(".{}.partial.png", f.name));
    let r = render(BitMapBackend::new(&tmp, size).into_drawing_area(), f)
        .and_then(|()| std::fs::rename(&tmp, &png).map_err(|e| ReportError::Io(png.clone(), e)));
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r?;
    let svg = dir.join(format!("{}.svg", f.name));
    let mut text = String::new();
    render(
        SVGBackend::with_string(&mut text, size).into_drawing_area(),
        f,
    )?;
    crate::parquet::write_atomic(&svg, text.as_bytes())
        .map_err(|e| ReportError::Io(svg.clone(), e))?;
    Ok(vec![png, svg])
}
