//! Charts over a logarithmic frequency axis (Bode magnitude and phase, coherence), stacked
//! panels sharing the x range, with horizontal limit lines (ISO zone limits).

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::{register_font, Series};
use crate::{Error, Result};

/// A horizontal limit line.
#[derive(Debug, Clone)]
pub struct Limit {
    /// Legend text.
    pub name: String,
    /// Its y value in the panel's unit.
    pub y: f64,
    /// Colour (RGB).
    pub color: (u8, u8, u8),
}

/// One panel.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Y-axis label with unit.
    pub y_label: String,
    /// The curves.
    pub series: Vec<Series>,
    /// Limit lines.
    pub limits: Vec<Limit>,
    /// Fixed y range (None: from the data and limits).
    pub y_range: Option<(f64, f64)>,
}

/// Panels over a log frequency axis.
#[derive(Debug, Clone)]
pub struct LogFrequencyChart {
    /// Title above the first panel.
    pub title: String,
    /// Frequency range, Hz (> 0).
    pub x_range_hz: (f64, f64),
    /// Top to bottom.
    pub panels: Vec<Panel>,
}

fn y_bounds(p: &Panel) -> (f64, f64) {
    if let Some(r) = p.y_range {
        return r;
    }
    let ys = p
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|q| q.1))
        .chain(p.limits.iter().map(|l| l.y))
        .filter(|y| y.is_finite());
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
        (a.min(y), b.max(y))
    });
    if !lo.is_finite() || hi <= lo {
        return (lo.min(0.0) - 1.0, hi.max(0.0) + 1.0);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

impl LogFrequencyChart {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<(), String> {
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let areas = root.split_evenly((self.panels.len().max(1), 1));
        let (x0, x1) = self.x_range_hz;
        for (i, (p, area)) in self.panels.iter().zip(areas.iter()).enumerate() {
            let (y0, y1) = y_bounds(p);
            let mut b = ChartBuilder::on(area);
            if i == 0 {
                b.caption(&self.title, ("sans-serif", 20));
            }
            let mut chart = b
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(64)
                .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc("frequency [Hz]")
                .y_desc(&p.y_label)
                .label_style(("sans-serif", 13))
                .axis_desc_style(("sans-serif", 15))
                .draw()
                .map_err(|e| e.to_string())?;
            for l in &p.limits {
                let c = RGBColor(l.color.0, l.color.1, l.color.2);
                chart
                    .draw_series(LineSeries::new([(x0, l.y), (x1, l.y)], c.stroke_width(1)))
                    .map_err(|e| e.to_string())?
                    .label(l.name.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c));
            }
            for s in &p.series {
                let c = RGBColor(s.color.0, s.color.1, s.color.2);
                let pts = s
                    .points
                    .iter()
                    .copied()
                    .filter(|q| q.0 > 0.0 && q.0.is_finite() && q.1.is_finite());
                let drawn = if s.markers {
                    chart.draw_series(pts.map(|q| Circle::new(q, 3, c.filled())))
                } else {
                    chart.draw_series(LineSeries::new(pts, c.stroke_width(2)))
                };
                drawn
                    .map_err(|e| e.to_string())?
                    .label(s.name.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c));
            }
            if p.series.len() + p.limits.len() > 1 {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperLeft)
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 12))
                    .draw()
                    .map_err(|e| e.to_string())?;
            }
        }
        root.present().map_err(|e| e.to_string())
    }

    /// Writes `DIR/STEM.png` and `DIR/STEM.svg` (1000 px wide, 380 px per panel).
    pub fn write(&self, dir: &Path, stem: &str) -> Result<[PathBuf; 2]> {
        register_font();
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let png = dir.join(format!("{stem}.png"));
        let svg = dir.join(format!("{stem}.svg"));
        let size = (1000, 380 * self.panels.len().max(1) as u32);
        let fail = |path: &Path, e: String| Error::io(path, std::io::Error::other(e));
        self.draw(&BitMapBackend::new(&png, size).into_drawing_area())
            .map_err(|e| fail(&png, e))?;
        self.draw(&SVGBackend::new(&svg, size).into_drawing_area())
            .map_err(|e| fail(&svg, e))?;
        Ok([png, svg])
    }
}
