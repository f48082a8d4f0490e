//! Charts over a logarithmic frequency axis (Bode magnitude and phase, coherence): stacked
//! panels sharing the x range, horizontal bands under the curves (the ISO 14839-3 zones, each
//! labelled at the right edge of the plot) and one legend in a column right of the panels,
//! never over the data.

use std::ops::Range;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{draw_legend, legend_width, register_font, rgb, Curve, Sample, Stroke};
use crate::{Error, Result};

/// A horizontal band `lo … hi` (a zone); ±∞ reach the edge of the panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// Legend text.
    pub name: String,
    /// Short label drawn inside the band at the right edge of the plot (e.g. "A").
    pub label: String,
    /// Lower edge in the panel's unit.
    pub lo: f64,
    /// Upper edge in the panel's unit.
    pub hi: f64,
    /// Fill colour (RGB), light enough for the curves over it.
    pub color: (u8, u8, u8),
}

/// One panel.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Y-axis label with unit.
    pub y_label: String,
    /// The curves, drawn in order.
    pub curves: Vec<Curve>,
    /// Bands, drawn under the grid and the curves.
    pub bands: Vec<Band>,
    /// Fixed y range (None: from the data and the finite band edges).
    pub y_range: Option<(f64, f64)>,
}

/// Panels over a log frequency axis.
#[derive(Debug, Clone)]
pub struct LogFrequencyChart {
    /// Title above the panels.
    pub title: String,
    /// Frequency range, Hz (> 0).
    pub x_range_hz: (f64, f64),
    /// Top to bottom.
    pub panels: Vec<Panel>,
}

/// Where a rendered chart put its parts, in pixels of the picture.
#[derive(Debug, Clone, PartialEq)]
pub struct LogLayout {
    /// Per panel, the plotting area (inside the axes): x and y pixel ranges.
    pub plots: Vec<(Range<i32>, Range<i32>)>,
    /// Per panel, its y range in the panel's unit (bottom, top of the plotting area).
    pub y_ranges: Vec<(f64, f64)>,
    /// The legend column, if the chart has one.
    pub legend: Option<(Range<i32>, Range<i32>)>,
}

/// A chart rendered into memory: RGB bytes, row-major, 3 per pixel.
#[derive(Debug, Clone)]
pub struct RenderedLog {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// RGB bytes.
    pub rgb: Vec<u8>,
    /// Where the parts went.
    pub layout: LogLayout,
}

impl RenderedLog {
    /// The colour of pixel (x, y).
    pub fn pixel(&self, x: u32, y: u32) -> (u8, u8, u8) {
        let i = 3 * (y as usize * self.width as usize + x as usize);
        (self.rgb[i], self.rgb[i + 1], self.rgb[i + 2])
    }
}

fn y_bounds(p: &Panel) -> (f64, f64) {
    if let Some(r) = p.y_range {
        return r;
    }
    let ys = p
        .curves
        .iter()
        .flat_map(|s| s.points.iter().map(|q| q.1))
        .chain(p.bands.iter().flat_map(|b| [b.lo, b.hi]))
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

const MARGIN_PX: u32 = 10;

impl LogFrequencyChart {
    /// The legend: every named curve once (panels repeat them), then every band once.
    fn legend(&self) -> Vec<(String, Sample)> {
        let mut entries: Vec<(String, Sample)> = Vec::new();
        let mut seen: Vec<&str> = Vec::new();
        for p in &self.panels {
            for c in p.curves.iter().filter(|c| !c.name.is_empty()) {
                if !seen.contains(&c.name.as_str()) {
                    seen.push(&c.name);
                    entries.push((c.name.clone(), Sample::Line(c.color, c.stroke, c.width)));
                }
            }
        }
        for p in &self.panels {
            for b in &p.bands {
                if !seen.contains(&b.name.as_str()) {
                    seen.push(&b.name);
                    entries.push((b.name.clone(), Sample::Band(b.color)));
                }
            }
        }
        if entries.len() == 1 && matches!(entries[0].1, Sample::Line(..)) {
            entries.clear();
        }
        entries
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<LogLayout, String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        root.fill(&WHITE).map_err(e)?;
        let area = root.titled(&self.title, ("sans-serif", 20)).map_err(e)?;
        let entries = self.legend();
        let legend_w = legend_width(&area, &entries);
        let (w, _) = area.dim_in_pixel();
        let (plots_area, legend_area) = if legend_w == 0 {
            (area, None)
        } else {
            let (p, l) = area.split_horizontally(w - legend_w);
            (p, Some(l))
        };
        let areas = plots_area.split_evenly((self.panels.len().max(1), 1));
        let (x0, x1) = self.x_range_hz;
        let mut layout = LogLayout {
            plots: Vec::new(),
            y_ranges: Vec::new(),
            legend: None,
        };
        let label_font: TextStyle = ("sans-serif", 12).into_font().into();
        for (p, area) in self.panels.iter().zip(areas.iter()) {
            let (y0, y1) = y_bounds(p);
            let mut chart = ChartBuilder::on(area)
                .margin(MARGIN_PX)
                .x_label_area_size(40)
                .y_label_area_size(64)
                .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
                .map_err(e)?;
            for b in &p.bands {
                let (lo, hi) = (b.lo.max(y0), b.hi.min(y1));
                if lo < hi {
                    chart
                        .draw_series([Rectangle::new([(x0, lo), (x1, hi)], rgb(b.color).filled())])
                        .map_err(e)?;
                }
            }
            chart
                .configure_mesh()
                .x_desc("frequency [Hz]")
                .y_desc(&p.y_label)
                .label_style(("sans-serif", 13))
                .axis_desc_style(("sans-serif", 15))
                .light_line_style(RGBColor(225, 225, 225).mix(0.6))
                .bold_line_style(RGBColor(190, 190, 190).mix(0.6))
                .draw()
                .map_err(e)?;
            for c in &p.curves {
                let color = rgb(c.color);
                let style = color.stroke_width(c.width);
                let pts: Vec<(f64, f64)> = c
                    .points
                    .iter()
                    .copied()
                    .filter(|q| q.0 > 0.0 && q.0.is_finite() && q.1.is_finite())
                    .collect();
                match c.stroke {
                    Stroke::Solid => chart.draw_series(LineSeries::new(pts, style)).map(|_| ()),
                    Stroke::Dashed => chart
                        .draw_series(DashedLineSeries::new(pts, 9, 5, style))
                        .map(|_| ()),
                    Stroke::Dotted => chart
                        .draw_series(DashedLineSeries::new(pts, 2, 4, style))
                        .map(|_| ()),
                    Stroke::Markers => chart
                        .draw_series(pts.into_iter().map(|q| Circle::new(q, 3, color.filled())))
                        .map(|_| ()),
                    Stroke::Crosses => chart
                        .draw_series(
                            pts.into_iter()
                                .map(|q| Cross::new(q, 4, color.stroke_width(2))),
                        )
                        .map(|_| ()),
                }
                .map_err(e)?;
            }
            // Each band's label inside it at the right edge, where it has room.
            let (_, ph) = chart.plotting_area().dim_in_pixel();
            let px_per_unit = ph as f64 / (y1 - y0);
            for b in &p.bands {
                let (lo, hi) = (b.lo.max(y0), b.hi.min(y1));
                if (hi - lo) * px_per_unit < 12.0 {
                    continue;
                }
                let tw = area
                    .estimate_text_size(&b.label, &label_font)
                    .map_or(8 * b.label.len() as u32, |s| s.0) as i32;
                chart
                    .plotting_area()
                    .draw(
                        &(EmptyElement::at((x1, 0.5 * (lo + hi)))
                            + Text::new(b.label.clone(), (-tw - 6, -7), label_font.clone())),
                    )
                    .map_err(e)?;
            }
            layout.plots.push(chart.plotting_area().get_pixel_range());
            layout.y_ranges.push((y0, y1));
        }
        if let Some(l) = legend_area {
            draw_legend(&l, &entries).map_err(e)?;
            layout.legend = Some(l.get_pixel_range());
        }
        root.present().map_err(e)?;
        Ok(layout)
    }

    /// The picture's size: 1000 px wide, 380 px per panel.
    pub fn size_px(&self) -> (u32, u32) {
        (1000, 380 * self.panels.len().max(1) as u32)
    }

    /// Renders into memory at [`LogFrequencyChart::size_px`] (for tests).
    pub fn render(&self) -> Result<RenderedLog> {
        register_font();
        let size = self.size_px();
        let mut rgb = vec![0u8; 3 * size.0 as usize * size.1 as usize];
        let layout = {
            let area = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
            self.draw(&area)
                .map_err(|e| Error::io("<memory>", std::io::Error::other(e)))?
        };
        Ok(RenderedLog {
            width: size.0,
            height: size.1,
            rgb,
            layout,
        })
    }

    /// Writes `DIR/STEM.png` and `DIR/STEM.svg` ([`LogFrequencyChart::size_px`]).
    pub fn write(&self, dir: &Path, stem: &str) -> Result<[PathBuf; 2]> {
        register_font();
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let png = dir.join(format!("{stem}.png"));
        let svg = dir.join(format!("{stem}.svg"));
        let size = self.size_px();
        let fail = |path: &Path, e: String| Error::io(path, std::io::Error::other(e));
        self.draw(&BitMapBackend::new(&png, size).into_drawing_area())
            .map_err(|e| fail(&png, e))?;
        self.draw(&SVGBackend::new(&svg, size).into_drawing_area())
            .map_err(|e| fail(&svg, e))?;
        Ok([png, svg])
    }
}
