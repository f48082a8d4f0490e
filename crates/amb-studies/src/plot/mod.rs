//! Pictures (PNG and SVG) of line charts, drawn with plotters and an embedded font
//! (DejaVu Sans, `assets/fonts/`), so they render on a fresh machine without system fonts.
//!
//! One renderer for every chart: the legend sits in a panel of its own right of the plot, so
//! it never covers data; curves with more points than the plot has pixel columns are reduced
//! to the first, smallest, largest and last point of each column (min/max decimation: a noisy
//! trace stays one continuous stroke and keeps its peaks); orbits can ask for equal axis
//! scales; a chart may carry panels below it (one picture, the legends of equal width so
//! the plots line up) and a fixed y range (the curves clipped to it). Shell side: writes
//! files. The physics core never depends on it.

pub mod bode;
pub mod modes;

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{Error, Result};

static FONT: &[u8] = include_bytes!("../../../../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Size of the written pictures, px.
pub const SIZE_PX: (u32, u32) = (1000, 600);

/// Registers the embedded font as `sans-serif` (once per process).
fn register_font() {
    REGISTER.call_once(|| {
        // The font is embedded and known to parse; a failure would only lose the labels.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One curve of a [`LineChart`] (the simple form: solid line or markers).
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Points (x, y) in chart units.
    pub points: Vec<(f64, f64)>,
    /// Line colour (RGB).
    pub color: (u8, u8, u8),
    /// Draw markers instead of a line.
    pub markers: bool,
}

/// A line chart with labelled axes (the simple form of [`Chart`]).
#[derive(Debug, Clone)]
pub struct LineChart {
    /// Title above the plot.
    pub title: String,
    /// X-axis label with unit.
    pub x_label: String,
    /// Y-axis label with unit.
    pub y_label: String,
    /// The curves.
    pub series: Vec<Series>,
}

/// How a curve is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stroke {
    /// A continuous line.
    Solid,
    /// A dashed line (e.g. backward whirl).
    Dashed,
    /// A dot per point, no line.
    Markers,
    /// A dotted line (short dashes, close together).
    Dotted,
    /// A cross per point, no line (markers that stay apart from dots over them).
    Crosses,
}

/// One curve of a [`Chart`].
#[derive(Debug, Clone)]
pub struct Curve {
    /// Legend text; empty: not in the legend.
    pub name: String,
    /// Points (x, y) in chart units; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
    /// Colour (RGB).
    pub color: (u8, u8, u8),
    /// Line style.
    pub stroke: Stroke,
    /// Line width, px.
    pub width: u32,
}

impl Curve {
    /// A solid 2 px line.
    pub fn line(name: impl Into<String>, color: (u8, u8, u8), points: Vec<(f64, f64)>) -> Self {
        Curve {
            name: name.into(),
            points,
            color,
            stroke: Stroke::Solid,
            width: 2,
        }
    }

    /// The same curve with another stroke.
    pub fn with_stroke(mut self, stroke: Stroke) -> Self {
        self.stroke = stroke;
        self
    }
}

/// A vertical line across the plot at `x` (a station, a frequency); marks with the same
/// `group` share one legend entry.
#[derive(Debug, Clone)]
pub struct VLine {
    /// Position in x units.
    pub x: f64,
    /// Legend text of its group, e.g. "bearings (lower, upper)".
    pub group: String,
    /// Colour (RGB).
    pub color: (u8, u8, u8),
}

/// A short tick hanging from the top edge of the plot at `x` (a frequency of note that is
/// no spectral line); ticks with the same `group` share one legend entry.
#[derive(Debug, Clone)]
pub struct Tick {
    /// Position in x units.
    pub x: f64,
    /// Legend text of its group.
    pub group: String,
    /// Colour (RGB).
    pub color: (u8, u8, u8),
}

/// Length of a [`Tick`], px.
pub const TICK_PX: i32 = 16;

/// A marked point (e.g. a critical speed); points with the same `group` share a legend entry.
#[derive(Debug, Clone)]
pub struct Mark {
    /// Position (x, y) in chart units.
    pub at: (f64, f64),
    /// Legend text of its group.
    pub group: String,
}

/// A chart: curves, vertical marks, marked points, axes and a legend beside the plot.
#[derive(Debug, Clone, Default)]
pub struct Chart {
    /// Title above the plot.
    pub title: String,
    /// X-axis label with unit, e.g. `time [s]`.
    pub x_label: String,
    /// Y-axis label with unit, e.g. `displacement [µm]`.
    pub y_label: String,
    /// The curves, drawn in order.
    pub curves: Vec<Curve>,
    /// Vertical lines, drawn under the curves.
    pub vlines: Vec<VLine>,
    /// Marked points, drawn over the curves.
    pub marks: Vec<Mark>,
    /// Ticks at the top edge of the plot, drawn over the curves.
    pub ticks: Vec<Tick>,
    /// One unit on x is as long as one unit on y (orbits: a circle is a circle).
    pub equal_aspect: bool,
    /// Fixed y range (None: the data's, padded); curves are clipped to it.
    pub y_range: Option<(f64, f64)>,
    /// Further panels, stacked under this one in the same picture (equal heights).
    pub below: Vec<Chart>,
}

/// Where a rendered chart put its parts, in pixels of the picture.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChartLayout {
    /// The plotting area (inside the axes): x and y pixel ranges.
    pub plot: (Range<i32>, Range<i32>),
    /// The legend panel, if the chart has one.
    pub legend: Option<(Range<i32>, Range<i32>)>,
    /// The layouts of the panels below, in order.
    pub below: Vec<ChartLayout>,
}

/// A chart rendered into memory: RGB bytes, row-major, 3 per pixel.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// RGB bytes.
    pub rgb: Vec<u8>,
    /// Where the parts went.
    pub layout: ChartLayout,
}

impl Rendered {
    /// The colour of pixel (x, y).
    pub fn pixel(&self, x: u32, y: u32) -> (u8, u8, u8) {
        let i = 3 * (y as usize * self.width as usize + x as usize);
        (self.rgb[i], self.rgb[i + 1], self.rgb[i + 2])
    }
}

/// A palette that stays apart in print and on screen.
pub const PALETTE: [(u8, u8, u8); 8] = [
    (0, 0, 0),
    (140, 140, 140),
    (31, 119, 180),
    (214, 39, 40),
    (44, 160, 44),
    (255, 127, 14),
    (148, 103, 189),
    (23, 190, 207),
];

impl From<&LineChart> for Chart {
    fn from(c: &LineChart) -> Self {
        Chart {
            title: c.title.clone(),
            x_label: c.x_label.clone(),
            y_label: c.y_label.clone(),
            curves: c
                .series
                .iter()
                .map(|s| Curve {
                    name: s.name.clone(),
                    points: s.points.clone(),
                    color: s.color,
                    stroke: if s.markers {
                        Stroke::Markers
                    } else {
                        Stroke::Solid
                    },
                    width: 2,
                })
                .collect(),
            ..Chart::default()
        }
    }
}

impl LineChart {
    /// Writes `DIR/STEM.png` and `DIR/STEM.svg` (1000×600 px); returns both paths.
    pub fn write(&self, dir: &Path, stem: &str) -> Result<[PathBuf; 2]> {
        Chart::from(self).write(dir, stem)
    }
}

/// Reduces `points` to at most four per pixel column of `columns` columns over `x_range`:
/// of each run of consecutive points in one column, the first, the smallest and largest y
/// (in the order they came) and the last. The drawn polyline then covers the same pixels as
/// the full one — every peak kept, the runs joined from column to column.
pub fn decimate_min_max(
    points: &[(f64, f64)],
    x_range: (f64, f64),
    columns: u32,
) -> Vec<(f64, f64)> {
    let span = x_range.1 - x_range.0;
    if points.len() <= 4 * columns as usize || span <= 0.0 || !span.is_finite() {
        return points.to_vec();
    }
    let column = |x: f64| ((x - x_range.0) / span * columns as f64).floor() as i64;
    let mut out = Vec::with_capacity(4 * columns as usize + 4);
    let mut run: Vec<(f64, f64)> = Vec::new();
    let flush = |run: &mut Vec<(f64, f64)>, out: &mut Vec<(f64, f64)>| {
        if run.is_empty() {
            return;
        }
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in run.iter().enumerate() {
            if p.1 < run[lo].1 {
                lo = i;
            }
            if p.1 > run[hi].1 {
                hi = i;
            }
        }
        let mut keep = vec![0, lo.min(hi), lo.max(hi), run.len() - 1];
        keep.dedup();
        out.extend(keep.into_iter().map(|i| run[i]));
        run.clear();
    };
    let mut current = None;
    for &p in points {
        if !(p.0.is_finite() && p.1.is_finite()) {
            continue;
        }
        let c = column(p.0);
        if current != Some(c) {
            flush(&mut run, &mut out);
            current = Some(c);
        }
        run.push(p);
    }
    flush(&mut run, &mut out);
    out
}

/// Legend entries: (text, how the sample is drawn).
pub(crate) enum Sample {
    /// Colour, stroke, line width px.
    Line((u8, u8, u8), Stroke, u32),
    VLine((u8, u8, u8)),
    Tick((u8, u8, u8)),
    Band((u8, u8, u8)),
    Mark,
}

const MARGIN_PX: u32 = 12;
const X_LABEL_AREA_PX: u32 = 44;
const Y_LABEL_AREA_PX: u32 = 72;
const LEGEND_FONT: u32 = 14;
const LEGEND_ROW_PX: i32 = 20;
const LEGEND_SAMPLE_PX: i32 = 26;

pub(crate) fn rgb(c: (u8, u8, u8)) -> RGBColor {
    RGBColor(c.0, c.1, c.2)
}

/// A "nice" range around `lo … hi`: both ends on a multiple of a 1-2-5 step of about a
/// sixth of the span, so the axis has a labelled tick at its top and bottom.
pub fn nice_range(lo: f64, hi: f64) -> (f64, f64) {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return (lo - 0.5, hi + 0.5);
    }
    let raw = span / 6.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let (a, b) = ((lo / step).floor() * step, (hi / step).ceil() * step);
    // A hair beyond the end ticks, so rounding cannot drop their labels.
    (a - 1e-9 * step, b + 1e-9 * step)
}

/// The runs of the polyline `points` inside `lo ≤ y ≤ hi`, cut where it leaves the band
/// (the crossing points interpolated), so nothing is drawn outside a fixed y range.
pub fn clip_y(points: &[(f64, f64)], lo: f64, hi: f64) -> Vec<Vec<(f64, f64)>> {
    let inside = |p: (f64, f64)| p.1 >= lo && p.1 <= hi;
    let cross = |a: (f64, f64), b: (f64, f64), y: f64| {
        let t = (y - a.1) / (b.1 - a.1);
        (a.0 + t * (b.0 - a.0), y)
    };
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut run: Vec<(f64, f64)> = Vec::new();
    for (i, &p) in points.iter().enumerate() {
        let prev = i.checked_sub(1).map(|j| points[j]);
        match (prev, inside(p)) {
            (Some(a), true) if !inside(a) => {
                run.push(cross(a, p, if a.1 > hi { hi } else { lo }));
                run.push(p);
            }
            (_, true) => run.push(p),
            (Some(a), false) => {
                if inside(a) {
                    run.push(cross(a, p, if p.1 > hi { hi } else { lo }));
                } else if (a.1 - hi) * (p.1 - hi) < 0.0 && (a.1 - lo) * (p.1 - lo) < 0.0 {
                    // Straight through the band.
                    let (e, f) = if a.1 > hi { (hi, lo) } else { (lo, hi) };
                    runs.push(vec![cross(a, p, e), cross(a, p, f)]);
                }
                if !run.is_empty() {
                    runs.push(std::mem::take(&mut run));
                }
            }
            (None, false) => {}
        }
    }
    if !run.is_empty() {
        runs.push(run);
    }
    runs
}

impl Chart {
    fn finite(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.curves
            .iter()
            .flat_map(|c| c.points.iter().copied())
            .chain(self.marks.iter().map(|m| m.at))
            .filter(|p| p.0.is_finite() && p.1.is_finite())
    }

    /// The axis ranges: the data's, y padded by 5 % (or the fixed one), x widened to the
    /// vertical marks and ticks.
    fn bounds(&self) -> ((f64, f64), (f64, f64)) {
        let mut x = (f64::INFINITY, f64::NEG_INFINITY);
        let mut y = (f64::INFINITY, f64::NEG_INFINITY);
        for (px, py) in self.finite() {
            x = (x.0.min(px), x.1.max(px));
            y = (y.0.min(py), y.1.max(py));
        }
        let marks = self.vlines.iter().map(|v| v.x);
        for vx in marks.chain(self.ticks.iter().map(|t| t.x)) {
            if vx.is_finite() {
                x = (x.0.min(vx), x.1.max(vx));
            }
        }
        let widen = |(lo, hi): (f64, f64), pad: f64| {
            if !lo.is_finite() {
                (0.0, 1.0)
            } else if hi - lo <= f64::EPSILON * hi.abs().max(1.0) {
                (
                    lo - 0.5 * lo.abs().max(1e-12),
                    hi + 0.5 * hi.abs().max(1e-12),
                )
            } else {
                let p = (hi - lo) * pad;
                (lo - p, hi + p)
            }
        };
        let pad_x = if self.equal_aspect { 0.05 } else { 0.0 };
        let y = match self.y_range {
            Some((lo, hi)) if lo < hi => (lo, hi),
            _ => widen(y, 0.05),
        };
        (widen(x, pad_x), y)
    }

    fn legend(&self) -> Vec<(String, Sample)> {
        let mut entries: Vec<(String, Sample)> = self
            .curves
            .iter()
            .filter(|c| !c.name.is_empty())
            .map(|c| (c.name.clone(), Sample::Line(c.color, c.stroke, c.width)))
            .collect();
        let mut groups: Vec<&str> = Vec::new();
        for v in &self.vlines {
            if !groups.contains(&v.group.as_str()) {
                groups.push(&v.group);
                entries.push((v.group.clone(), Sample::VLine(v.color)));
            }
        }
        for t in &self.ticks {
            if !groups.contains(&t.group.as_str()) {
                groups.push(&t.group);
                entries.push((t.group.clone(), Sample::Tick(t.color)));
            }
        }
        for m in &self.marks {
            if !groups.contains(&m.group.as_str()) {
                groups.push(&m.group);
                entries.push((m.group.clone(), Sample::Mark));
            }
        }
        // One named curve and nothing else: the title says what it is.
        if entries.len() == 1 && matches!(entries[0].1, Sample::Line(..)) {
            entries.clear();
        }
        entries
    }

    /// Width of this panel's legend in `area` (0: none).
    fn legend_width<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> u32 {
        legend_width(area, &self.legend())
    }

    /// Draws the chart and its panels below on `root`; `raster`: a bitmap backend (see the
    /// solid strokes).
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        raster: bool,
    ) -> Result<ChartLayout, String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        root.fill(&WHITE).map_err(e)?;
        let panels: Vec<&Chart> = std::iter::once(self).chain(&self.below).collect();
        let areas = root.split_evenly((panels.len(), 1));
        // One legend width for all panels, so their plots share the x pixels.
        let legend_w = panels
            .iter()
            .zip(&areas)
            .map(|(p, a)| p.legend_width(a))
            .max()
            .unwrap_or(0);
        let mut layouts = Vec::new();
        for (p, a) in panels.iter().zip(&areas) {
            layouts.push(p.draw_panel(a, raster, legend_w)?);
        }
        root.present().map_err(e)?;
        let mut layout = layouts.remove(0);
        layout.below = layouts;
        Ok(layout)
    }

    /// Draws this chart alone (not its panels below) on `root`, the legend `legend_w` px wide.
    fn draw_panel<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        raster: bool,
        legend_w: u32,
    ) -> Result<ChartLayout, String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        let area = root.titled(&self.title, ("sans-serif", 22)).map_err(e)?;
        let entries = self.legend();
        let (w, _) = area.dim_in_pixel();
        let (plot_area, legend_area) = if legend_w == 0 {
            (area, None)
        } else {
            let (p, l) = area.split_horizontally(w - legend_w);
            (p, (!entries.is_empty()).then_some(l))
        };
        let ((mut x0, mut x1), (mut y0, mut y1)) = self.bounds();
        let build = |x: Range<f64>, y: Range<f64>| {
            ChartBuilder::on(&plot_area)
                .margin(MARGIN_PX)
                .x_label_area_size(X_LABEL_AREA_PX)
                .y_label_area_size(Y_LABEL_AREA_PX)
                .build_cartesian_2d(x, y)
        };
        if self.equal_aspect {
            // Measure the plotting area, then widen the axis whose units are shorter.
            let probe = build(x0..x1, y0..y1).map_err(e)?;
            let (pw, ph) = probe.plotting_area().dim_in_pixel();
            let per_px = ((x1 - x0) / pw.max(1) as f64).max((y1 - y0) / ph.max(1) as f64);
            let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
            (x0, x1) = (cx - 0.5 * per_px * pw as f64, cx + 0.5 * per_px * pw as f64);
            (y0, y1) = (cy - 0.5 * per_px * ph as f64, cy + 0.5 * per_px * ph as f64);
        }
        let mut chart = build(x0..x1, y0..y1).map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(215, 215, 215))
            .draw()
            .map_err(e)?;
        let (columns, _) = chart.plotting_area().dim_in_pixel();
        for v in self.vlines.iter().filter(|v| v.x.is_finite()) {
            chart
                .draw_series(DashedLineSeries::new(
                    [(v.x, y0), (v.x, y1)],
                    6,
                    4,
                    rgb(v.color).stroke_width(1),
                ))
                .map_err(e)?;
        }
        for c in &self.curves {
            let color = rgb(c.color);
            let pts: Vec<(f64, f64)> = c
                .points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            let pts = decimate_min_max(&pts, (x0, x1), columns);
            let runs = if self.y_range.is_some() {
                clip_y(&pts, y0, y1)
            } else {
                vec![pts]
            };
            for pts in runs {
                let dashed = |on: u32, off: u32| {
                    DashedLineSeries::new(pts.clone(), on, off, color.stroke_width(c.width))
                };
                match c.stroke {
                    Stroke::Markers => chart
                        .draw_series(pts.iter().map(|&p| Circle::new(p, 2, color.filled())))
                        .map(|_| ()),
                    Stroke::Crosses => chart
                        .draw_series(pts.iter().map(|&p| Cross::new(p, 4, color.stroke_width(2))))
                        .map(|_| ()),
                    // A raster backend strokes a wide polyline as one polygon, whose joins
                    // break apart at the sharp turns of a noisy trace (fragments and miter
                    // spikes): there each segment is its own stroke. Vector output keeps one
                    // path.
                    Stroke::Solid if raster && c.width > 1 => chart
                        .draw_series(pts.windows(2).map(|w| {
                            PathElement::new(vec![w[0], w[1]], color.stroke_width(c.width))
                        }))
                        .map(|_| ()),
                    Stroke::Solid => chart
                        .draw_series(LineSeries::new(pts.clone(), color.stroke_width(c.width)))
                        .map(|_| ()),
                    Stroke::Dashed => chart.draw_series(dashed(9, 5)).map(|_| ()),
                    Stroke::Dotted => chart.draw_series(dashed(2, 4)).map(|_| ()),
                }
                .map_err(e)?;
            }
        }
        let plot = chart.plotting_area().get_pixel_range();
        for t in self
            .ticks
            .iter()
            .filter(|t| t.x.is_finite() && t.x >= x0 && t.x <= x1)
        {
            let c = rgb(t.color);
            chart
                .plotting_area()
                .draw(
                    &(EmptyElement::at((t.x, y1))
                        + PathElement::new(vec![(0, 0), (0, TICK_PX)], c.stroke_width(3))
                        + Polygon::new(vec![(-6, 0), (6, 0), (0, 9)], c.filled())),
                )
                .map_err(e)?;
        }
        for m in self
            .marks
            .iter()
            .filter(|m| m.at.0.is_finite() && m.at.1.is_finite())
        {
            chart
                .draw_series([
                    Circle::new(m.at, 6, WHITE.filled()),
                    Circle::new(m.at, 6, BLACK.stroke_width(2)),
                ])
                .map_err(e)?;
        }
        let legend = match legend_area {
            Some(l) => {
                draw_legend(&l, &entries).map_err(e)?;
                Some(l.get_pixel_range())
            }
            None => None,
        };
        Ok(ChartLayout {
            plot,
            legend,
            below: Vec::new(),
        })
    }

    /// The picture's height for `width`: [`SIZE_PX`]'s for one panel, 380 px more for each
    /// panel below.
    pub fn height_px(&self) -> u32 {
        SIZE_PX.1 + 380 * self.below.len() as u32
    }

    /// Renders into memory at `size` px (for tests and callers that want pixels).
    pub fn render(&self, size: (u32, u32)) -> Result<Rendered> {
        register_font();
        let mut rgb = vec![0u8; 3 * size.0 as usize * size.1 as usize];
        let layout = {
            let area = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
            self.draw(&area, true)
                .map_err(|e| Error::io("<memory>", std::io::Error::other(e)))?
        };
        Ok(Rendered {
            width: size.0,
            height: size.1,
            rgb,
            layout,
        })
    }

    /// Writes `DIR/STEM.png` and `DIR/STEM.svg` ([`SIZE_PX`] wide, [`Chart::height_px`]
    /// high); returns both paths.
    pub fn write(&self, dir: &Path, stem: &str) -> Result<[PathBuf; 2]> {
        register_font();
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let png = dir.join(format!("{stem}.png"));
        let svg = dir.join(format!("{stem}.svg"));
        let size = (SIZE_PX.0, self.height_px());
        let fail = |path: &Path, e: String| Error::io(path, std::io::Error::other(e));
        self.draw(&BitMapBackend::new(&png, size).into_drawing_area(), true)
            .map_err(|e| fail(&png, e))?;
        self.draw(&SVGBackend::new(&svg, size).into_drawing_area(), false)
            .map_err(|e| fail(&svg, e))?;
        Ok([png, svg])
    }
}

/// Width of a legend panel of `entries` in `area` (0: none), at most 2/5 of it.
pub(crate) fn legend_width<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(String, Sample)],
) -> u32 {
    if entries.is_empty() {
        return 0;
    }
    let font: TextStyle = ("sans-serif", LEGEND_FONT).into_font().into();
    let text_w = entries
        .iter()
        .map(|(t, _)| {
            area.estimate_text_size(t, &font)
                .map_or(8 * t.len() as u32, |s| s.0)
        })
        .max()
        .unwrap_or(0);
    (text_w + LEGEND_SAMPLE_PX as u32 + 3 * MARGIN_PX).min(area.dim_in_pixel().0 * 2 / 5)
}

/// The legend panel: one row per entry, a sample of the stroke and the text.
pub(crate) fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(String, Sample)],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let x = MARGIN_PX as i32;
    let top = MARGIN_PX as i32 + 6;
    for (i, (text, sample)) in entries.iter().enumerate() {
        let y = top + i as i32 * LEGEND_ROW_PX;
        let dashes = |on: i32, period: i32, c: (u8, u8, u8), w: u32| -> Result<(), _> {
            let mut dx = 0;
            while dx < LEGEND_SAMPLE_PX - 4 {
                let end = (dx + on).min(LEGEND_SAMPLE_PX - 4);
                area.draw(&PathElement::new(
                    [(x + dx, y), (x + end, y)],
                    rgb(c).stroke_width(w),
                ))?;
                dx += period;
            }
            Ok(())
        };
        match sample {
            Sample::Line(c, Stroke::Markers, _) => {
                for dx in [4, 13, 22] {
                    area.draw(&Circle::new((x + dx, y), 2, rgb(*c).filled()))?;
                }
            }
            Sample::Line(c, Stroke::Solid, w) => area.draw(&PathElement::new(
                [(x, y), (x + LEGEND_SAMPLE_PX - 4, y)],
                rgb(*c).stroke_width(*w),
            ))?,
            Sample::Line(c, Stroke::Dashed, w) => dashes(8, 13, *c, *w)?,
            Sample::Line(c, Stroke::Dotted, w) => dashes(2, 6, *c, *w)?,
            Sample::Line(c, Stroke::Crosses, _) => {
                for dx in [4, 13, 22] {
                    area.draw(&Cross::new((x + dx, y), 4, rgb(*c).stroke_width(2)))?;
                }
            }
            Sample::Band(c) => {
                area.draw(&Rectangle::new(
                    [(x, y - 7), (x + LEGEND_SAMPLE_PX - 4, y + 7)],
                    rgb(*c).filled(),
                ))?;
                area.draw(&Rectangle::new(
                    [(x, y - 7), (x + LEGEND_SAMPLE_PX - 4, y + 7)],
                    RGBColor(120, 120, 120).stroke_width(1),
                ))?;
            }
            Sample::VLine(c) => {
                for dy in [-8, 0] {
                    area.draw(&PathElement::new(
                        [(x + 10, y + dy), (x + 10, y + dy + 5)],
                        rgb(*c).stroke_width(1),
                    ))?;
                }
            }
            Sample::Tick(c) => {
                area.draw(&PathElement::new(
                    [(x + 10, y - 8), (x + 10, y + 6)],
                    rgb(*c).stroke_width(3),
                ))?;
                area.draw(&Polygon::new(
                    vec![(x + 4, y - 8), (x + 16, y - 8), (x + 10, y + 1)],
                    rgb(*c).filled(),
                ))?;
            }
            Sample::Mark => {
                area.draw(&Circle::new((x + 10, y), 6, BLACK.stroke_width(2)))?;
            }
        }
        area.draw(&Text::new(
            text.clone(),
            (x + LEGEND_SAMPLE_PX + 4, y - LEGEND_FONT as i32 / 2 - 1),
            ("sans-serif", LEGEND_FONT).into_font(),
        ))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Min/max decimation keeps each column's extremes, in order, and shrinks long inputs to
    /// at most four points per column.
    #[test]
    fn decimation_keeps_extremes() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|i| (i as f64 / 10_000.0, ((i * 7919) % 101) as f64 - 50.0))
            .collect();
        let d = decimate_min_max(&pts, (0.0, 1.0), 100);
        assert!(d.len() <= 400, "{}", d.len());
        for c in 0..100 {
            let col: Vec<f64> = pts[c * 100..(c + 1) * 100].iter().map(|p| p.1).collect();
            let kept: Vec<f64> = d
                .iter()
                .filter(|p| (p.0 * 100.0).floor() as usize == c)
                .map(|p| p.1)
                .collect();
            let max = col.iter().copied().fold(f64::MIN, f64::max);
            let min = col.iter().copied().fold(f64::MAX, f64::min);
            assert!(kept.contains(&max) && kept.contains(&min), "column {c}");
        }
        assert!(d.windows(2).all(|w| w[0].0 <= w[1].0), "order kept");
    }

    /// Clipping to 0 ≤ y ≤ 1: a line from (0, −1) to (4, 3) enters at (1, 0) and leaves at
    /// (2, 1); one that jumps across the band in one segment keeps its crossing; the runs
    /// outside are dropped.
    #[test]
    fn clipping_cuts_at_the_band_edges() {
        let runs = clip_y(&[(0.0, -1.0), (4.0, 3.0)], 0.0, 1.0);
        assert_eq!(runs, vec![vec![(1.0, 0.0), (2.0, 1.0)]]);
        let runs = clip_y(&[(0.0, 0.5), (1.0, 2.0), (2.0, 3.0), (3.0, 0.5)], 0.0, 1.0);
        assert_eq!(runs.len(), 2);
        assert_eq!(runs[0], vec![(0.0, 0.5), (1.0 / 3.0, 1.0)]);
        assert_eq!(runs[1], vec![(2.0 + 2.0 / 2.5, 1.0), (3.0, 0.5)]);
        assert!(clip_y(&[(0.0, 5.0), (1.0, 6.0)], 0.0, 1.0).is_empty());
    }

    /// A nice range puts both ends on a multiple of a 1-2-5 step: 0.3 … 24.9 becomes 0 … 25
    /// (step 5), 24.9975 … 25.0001 becomes 24.9975 … 25.0005 (step 0.0005).
    #[test]
    fn nice_range_ends_on_ticks() {
        let (a, b) = nice_range(0.3, 24.9);
        assert!(a.abs() < 1e-6 && (b - 25.0).abs() < 1e-6, "{a} {b}");
        let (a, b) = nice_range(24.9975, 25.0001);
        assert!(
            (a - 24.9975).abs() < 1e-7 && (b - 25.0005).abs() < 1e-7,
            "{a} {b}"
        );
    }
}
