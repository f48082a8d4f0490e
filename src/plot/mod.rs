//! Pictures (PNG and SVG) of line charts, drawn with plotters and an embedded font
//! (DejaVu Sans, `assets/fonts/`), so they render on a fresh machine without system fonts.
//!
//! Shell side: writes files. The physics core never depends on it.

pub mod bode;
pub mod modes;

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{Error, Result};

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Registers the embedded font as `sans-serif` (once per process).
fn register_font() {
    REGISTER.call_once(|| {
        // The font is embedded and known to parse; a failure would only lose the labels.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One curve of a chart.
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

/// A line chart with labelled axes.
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

impl LineChart {
    fn bounds(&self) -> ((f64, f64), (f64, f64)) {
        let mut x = (f64::INFINITY, f64::NEG_INFINITY);
        let mut y = (f64::INFINITY, f64::NEG_INFINITY);
        for &(px, py) in self.series.iter().flat_map(|s| s.points.iter()) {
            if px.is_finite() && py.is_finite() {
                x = (x.0.min(px), x.1.max(px));
                y = (y.0.min(py), y.1.max(py));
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
        (widen(x, 0.0), widen(y, 0.05))
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let ((x0, x1), (y0, y1)) = self.bounds();
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(72)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .draw()
            .map_err(|e| e.to_string())?;
        for s in &self.series {
            let color = RGBColor(s.color.0, s.color.1, s.color.2);
            let pts = s
                .points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite());
            let drawn = if s.markers {
                chart.draw_series(pts.map(|p| Circle::new(p, 2, color.filled())))
            } else {
                chart.draw_series(LineSeries::new(pts, color.stroke_width(2)))
            };
            drawn
                .map_err(|e| e.to_string())?
                .label(s.name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color));
        }
        if self.series.len() > 1 {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .draw()
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())
    }

    /// Writes `DIR/STEM.png` and `DIR/STEM.svg` (1000×600 px); returns both paths.
    pub fn write(&self, dir: &Path, stem: &str) -> Result<[PathBuf; 2]> {
        register_font();
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let png = dir.join(format!("{stem}.png"));
        let svg = dir.join(format!("{stem}.svg"));
        let fail = |path: &Path, e: String| Error::io(path, std::io::Error::other(e));
        self.draw(&BitMapBackend::new(&png, (1000, 600)).into_drawing_area())
            .map_err(|e| fail(&png, e))?;
        self.draw(&SVGBackend::new(&svg, (1000, 600)).into_drawing_area())
            .map_err(|e| fail(&svg, e))?;
        Ok([png, svg])
    }
}
