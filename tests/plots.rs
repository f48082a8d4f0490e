//! Every chart kind rendered through the real renderer and checked as an image (no golden
//! picture): not blank, each solid curve one continuous stroke across the pixel columns it
//! spans (a noisy 10 000-point trace included), the legend in a panel apart from the plot,
//! orbits at equal axis scales, the Campbell diagram's critical speeds on the 1× line and the
//! mode shapes' station marks at their positions; the damped Campbell map's 1× line and
//! low-frequency panel, the Bode chart's legend beside the panels and its ISO 14839-3 zone
//! bands, `simulate`'s x and y per sensor and its run-up's 1× amplitude beside the largest
//! radius.

use amb_core::rotor::{campbell, ModalModel};
use amb_rig::config::Rig;
use amb_rig::scenario::Scenario;
use amb_studies::plot::modes::{
    campbell_chart, critical_speeds, positions, shapes_chart, STATION_COLORS,
};
use amb_studies::plot::{Chart, Curve, Rendered, Stroke, SIZE_PX};
use amb_studies::sim::run::{charts, run_scenario};

fn root() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Close to `c` (the renderer blends nothing, but allow for rounding in the backend).
fn near(p: (u8, u8, u8), c: (u8, u8, u8)) -> bool {
    let d = |a: u8, b: u8| (a as i32 - b as i32).abs();
    d(p.0, c.0) + d(p.1, c.1) + d(p.2, c.2) <= 30
}

/// Per pixel column of the plot area, the rows (min, max) holding colour `c`.
fn spans(r: &Rendered, c: (u8, u8, u8)) -> Vec<Option<(u32, u32)>> {
    let (xs, ys) = &r.layout.plot;
    (xs.start..xs.end)
        .map(|x| {
            let rows: Vec<u32> = (ys.start..ys.end)
                .filter(|&y| near(r.pixel(x as u32, y as u32), c))
                .map(|y| y as u32)
                .collect();
            Some((*rows.first()?, *rows.last()?))
        })
        .collect()
}

/// The curve of colour `c` is one stroke: its pixels in the plot area form a single
/// 8-connected component (no fragment apart, however small), and it spans at least
/// `min_fraction` of the plot's width.
fn assert_continuous(r: &Rendered, c: (u8, u8, u8), min_fraction: f64, what: &str) {
    let (xs, ys) = &r.layout.plot;
    let (w, h) = (xs.len(), ys.len());
    let mut mask: Vec<bool> = (0..w * h)
        .map(|i| {
            let (x, y) = (xs.start as usize + i % w, ys.start as usize + i / w);
            near(r.pixel(x as u32, y as u32), c)
        })
        .collect();
    let s = spans(r, c);
    let first = s
        .iter()
        .position(Option::is_some)
        .unwrap_or_else(|| panic!("{what}: no pixel of {c:?}"));
    let last = s.iter().rposition(Option::is_some).unwrap();
    assert!(
        (last - first + 1) as f64 >= min_fraction * w as f64,
        "{what}: spans {} of {w} columns",
        last - first + 1
    );
    let mut components = Vec::new();
    for start in 0..w * h {
        if !mask[start] {
            continue;
        }
        mask[start] = false;
        let mut stack = vec![start];
        let mut size = 0usize;
        while let Some(i) = stack.pop() {
            size += 1;
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx >= 0 && ny >= 0 && (nx as usize) < w && (ny as usize) < h {
                        let j = ny as usize * w + nx as usize;
                        if mask[j] {
                            mask[j] = false;
                            stack.push(j);
                        }
                    }
                }
            }
        }
        components.push((start % w, start / w, size));
    }
    assert_eq!(
        components.len(),
        1,
        "{what}: {} pieces (column, row, pixels): {:?}",
        components.len(),
        &components[..components.len().min(8)]
    );
}

/// Not blank: a good share of the plot area is drawn (axes, grid, data).
fn assert_not_blank(r: &Rendered, what: &str) {
    let (xs, ys) = &r.layout.plot;
    let inked = xs
        .clone()
        .flat_map(|x| ys.clone().map(move |y| (x, y)))
        .filter(|&(x, y)| r.pixel(x as u32, y as u32) != (255, 255, 255))
        .count();
    assert!(inked > xs.len() * 2, "{what}: only {inked} pixels drawn");
}

/// The legend is a panel right of the plot area, never over it.
fn assert_legend_apart(r: &Rendered, what: &str) {
    let legend = r
        .layout
        .legend
        .as_ref()
        .unwrap_or_else(|| panic!("{what}: no legend"));
    assert!(
        legend.0.start >= r.layout.plot.0.end,
        "{what}: legend x {:?} overlaps plot x {:?}",
        legend.0,
        r.layout.plot.0
    );
}

/// Curve `i` of `chart` rendered alone (the vertical marks kept, they lie under it), so that
/// the curves that cross it cannot hide a break.
fn alone(chart: &Chart, i: usize) -> (Rendered, (u8, u8, u8)) {
    let mut one = chart.clone();
    one.curves = vec![chart.curves[i].clone()];
    one.marks.clear();
    (one.render(SIZE_PX).unwrap(), chart.curves[i].color)
}

/// Colours of curves in the tests, apart from the axes, grid and each other.
const BLUE: (u8, u8, u8) = (31, 119, 180);
const RED: (u8, u8, u8) = (214, 39, 40);

/// A noisy trace of 10 000 points (a fast sine with noise) renders as one
/// continuous stroke across the plot (the PNG rasterization once broke it into fragments),
/// with its extremes kept: the stroke reaches within 3 px of the top and bottom of the data.
#[test]
fn a_noisy_trace_is_one_continuous_stroke() {
    let mut seed = 12345u64;
    let mut noise = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    // 10 s of a 10 Hz orbit's x with sensor noise, as `simulate` draws it: 100 periods on
    // ~750 pixel columns, steep flanks and sharp peaks.
    let pts: Vec<(f64, f64)> = (0..10_000)
        .map(|i| {
            let t = i as f64 * 1e-3;
            (
                t,
                10.0 * (std::f64::consts::TAU * 10.0 * t).sin() + 0.3 * noise(),
            )
        })
        .collect();
    let two = Chart {
        title: "noisy".into(),
        x_label: "time [s]".into(),
        y_label: "displacement [µm]".into(),
        curves: vec![
            Curve::line("upper sensor, x", BLUE, pts.clone()),
            Curve::line(
                "lower sensor, x",
                RED,
                pts.iter().map(|p| (p.0, p.1 - 30.0)).collect(),
            ),
        ],
        ..Chart::default()
    };
    let r = two.render(SIZE_PX).unwrap();
    assert_not_blank(&r, "noisy");
    assert_legend_apart(&r, "noisy");
    assert_continuous(&r, BLUE, 0.95, "noisy upper");
    assert_continuous(&r, RED, 0.95, "noisy lower");
    // Peaks kept: the red trace (lowest data) reaches the bottom padding of the plot (5 %).
    let s = spans(&r, RED);
    let lowest = s.iter().flatten().map(|p| p.1).max().unwrap();
    let plot_bottom = r.layout.plot.1.end as u32;
    let pad = (0.05 / 1.1 * r.layout.plot.1.len() as f64) as u32;
    assert!(
        lowest + pad + 4 >= plot_bottom,
        "lowest red row {lowest}, plot bottom {plot_bottom}, pad {pad}"
    );
}

/// Orbits at equal scales: a circle of radius 1 µm (offset, 400 points) is drawn as wide as
/// it is high, within 3 %.
#[test]
fn an_orbit_circle_is_round() {
    let circle: Vec<(f64, f64)> = (0..=400)
        .map(|i| {
            let a = i as f64 / 400.0 * std::f64::consts::TAU;
            (5.0 + a.cos(), -2.0 + a.sin())
        })
        .collect();
    let chart = Chart {
        title: "orbit".into(),
        x_label: "x [µm]".into(),
        y_label: "y [µm]".into(),
        curves: vec![Curve::line("upper sensor", BLUE, circle)],
        equal_aspect: true,
        ..Chart::default()
    };
    let r = chart.render(SIZE_PX).unwrap();
    assert_not_blank(&r, "orbit");
    assert_continuous(&r, BLUE, 0.2, "orbit");
    let s = spans(&r, BLUE);
    let cols: Vec<usize> = (0..s.len()).filter(|&i| s[i].is_some()).collect();
    let w = (cols.last().unwrap() - cols[0]) as f64;
    let h = (s.iter().flatten().map(|p| p.1).max().unwrap()
        - s.iter().flatten().map(|p| p.0).min().unwrap()) as f64;
    assert!((w / h - 1.0).abs() < 0.03, "circle drawn {w} × {h} px");
}

fn rsm() -> (Rig, ModalModel) {
    let rig = Rig::load(&root().join("hil/rsm.toml")).unwrap();
    let model = ModalModel::build(&rig.rotor, rig.modes).unwrap();
    (rig, model)
}

/// Campbell diagram of the RSM rotor to 30 Hz: not blank, legend apart, the 1× line one
/// black stroke, and every marked critical speed a 1× crossing: |f(ν) − ν| < 1e-4 Hz for
/// the branch it names, recomputed at ν.
#[test]
fn campbell_marks_critical_speeds_on_the_1x_line() {
    let (rig, model) = rsm();
    let speeds: Vec<f64> = (0..=30).map(|i| i as f64).collect();
    let diagram = campbell(&model, &speeds);
    let crit = critical_speeds(&model, &diagram);
    assert!(
        !crit.is_empty(),
        "the RSM rotor has critical speeds below 30 Hz"
    );
    for c in &crit {
        let p = &campbell(&model, &[c.speed_hz])[0];
        let f = if c.forward {
            &p.forward_hz
        } else {
            &p.backward_hz
        }[c.mode];
        assert!((f - c.speed_hz).abs() < 1e-4, "{c:?}: f = {f}");
    }
    let chart = campbell_chart(&rig.name, &model, &diagram);
    assert_eq!(
        chart.marks.len(),
        crit.iter()
            .filter(|c| c.mode < chart.curves.len() / 2)
            .count()
    );
    let r = chart.render(SIZE_PX).unwrap();
    assert_not_blank(&r, "campbell");
    assert_legend_apart(&r, "campbell");
    // The forward whirl branches (solid) are continuous; backward ones are dashed.
    for (i, c) in chart
        .curves
        .iter()
        .enumerate()
        .filter(|c| c.1.stroke == Stroke::Solid)
    {
        let (one, color) = alone(&chart, i);
        assert_continuous(&one, color, 0.9, &c.name);
    }
    assert!(chart.curves.iter().any(|c| c.name == "1× rotation"));
}

/// Mode shapes of the RSM rotor: each bearing, sensor, disk and touchdown has its mark (pixels
/// of its kind's colour in the column of its axial position), the legend apart, mode 1 one
/// stroke.
#[test]
fn mode_shapes_mark_the_stations() {
    let (rig, model) = rsm();
    // A touchdown apart from the bearings (on the rig they coincide, and one mark covers
    // the other).
    let stations = positions(&model, &[("touchdown0".into(), 1.0)]);
    for kind in ["bearing", "sensor", "disk", "touchdown"] {
        assert!(stations.iter().any(|s| s.kind == kind), "{kind}");
    }
    let chart = shapes_chart(&rig.name, &model, &stations);
    let r = chart.render(SIZE_PX).unwrap();
    assert_not_blank(&r, "mode shapes");
    assert_legend_apart(&r, "mode shapes");
    for (i, c) in chart.curves.iter().enumerate() {
        let (one, color) = alone(&chart, i);
        assert_continuous(&one, color, 0.9, &c.name);
    }
    // Each mode its own colour.
    let mut colors: Vec<_> = chart.curves.iter().map(|c| c.color).collect();
    colors.dedup();
    assert_eq!(colors.len(), chart.curves.len());
    let (xs, _) = &r.layout.plot;
    let (z0, z1) = (model.node_z_m[0], *model.node_z_m.last().unwrap());
    for st in &stations {
        let color = STATION_COLORS.iter().find(|c| c.0 == st.kind).unwrap().1;
        let col = xs.start as f64 + (st.z_m - z0) / (z1 - z0) * (xs.len() as f64 - 1.0);
        let s = spans(&r, color);
        let c = (col.round() as i32 - xs.start) as usize;
        let found = (c.saturating_sub(2)..(c + 3).min(s.len())).any(|i| s[i].is_some());
        assert!(
            found,
            "{} {} at z = {} m: no mark in column {c}",
            st.kind, st.name, st.z_m
        );
    }
}

/// The charts of `amb-hil simulate` on a short constant-speed run of the RSM rig: the
/// spectrum instead of an amplitude-vs-speed frame, every chart not blank with its legend
/// apart; the displacement a panel per sensor with its x (solid, one continuous stroke) and
/// y (dashed) over the whole run.
#[test]
fn simulate_charts_of_a_constant_speed_run() {
    let scenario = Scenario::constant("c22", 22.0, 0.4);
    let run = run_scenario(&root().join("hil/rsm.toml"), &scenario, &[], false).unwrap();
    let all = charts(&run);
    let stems: Vec<&str> = all.iter().map(|c| c.0).collect();
    assert_eq!(stems, ["displacement", "spectrum", "orbits"]);
    for (stem, chart) in &all {
        let r = chart.render((SIZE_PX.0, chart.height_px())).unwrap();
        assert_not_blank(&r, stem);
        assert_legend_apart(&r, stem);
        if *stem == "displacement" {
            let panels: Vec<&Chart> = std::iter::once(chart).chain(&chart.below).collect();
            assert_eq!(panels.len(), 2, "a panel per sensor");
            for (panel, sensor) in panels.iter().zip(["lower", "upper"]) {
                let names: Vec<&str> = panel.curves.iter().map(|c| c.name.as_str()).collect();
                assert_eq!(
                    names,
                    [format!("{sensor} sensor, x"), format!("{sensor} sensor, y")]
                );
                assert_eq!(panel.curves[0].stroke, Stroke::Solid);
                assert_eq!(panel.curves[1].stroke, Stroke::Dashed);
                assert!(panel
                    .curves
                    .iter()
                    .all(|c| c.points.len() == run.rows.len()));
                assert_eq!(panel.y_label, "displacement [µm]");
                let (one, color) = alone(panel, 0);
                assert_continuous(&one, color, 0.95, &format!("{sensor} x"));
            }
        }
        if *stem == "orbits" {
            assert!(chart.equal_aspect);
        }
    }
}

/// The horizontal rotor sags in y: the displacement picture shows it, so the largest radius
/// of its x and y points is the summary's peak radius of each sensor (within 1 %: a row
/// every step, as the summary's peak is over every step); x alone would show a fraction of
/// it.
#[test]
fn simulate_displacement_of_a_horizontal_rotor_shows_the_sag() {
    let mut scenario = Scenario::constant("c5", 5.0, 0.3);
    scenario.decimation = 1;
    let horizontal =
        amb_rig::config::Override::flag("rotor.orientation", "\"horizontal\"").unwrap();
    let run = run_scenario(
        &root().join("hil/rsm.toml"),
        &scenario,
        &[horizontal],
        false,
    )
    .unwrap();
    let (_, chart) = charts(&run).into_iter().next().unwrap();
    let panels: Vec<&Chart> = std::iter::once(&chart).chain(&chart.below).collect();
    for panel in panels {
        let sensor = panel.curves[0].name.split(' ').next().unwrap().to_string();
        let peak_um = run.summary.peak_displacement_m[&sensor].as_f64().unwrap() * 1e6;
        let (x, y) = (&panel.curves[0].points, &panel.curves[1].points);
        let drawn = x
            .iter()
            .zip(y)
            .map(|(a, b)| a.1.hypot(b.1))
            .fold(0.0, f64::max);
        let x_only = x.iter().map(|a| a.1.abs()).fold(0.0, f64::max);
        eprintln!("{sensor}: peak {peak_um:.1} µm, drawn {drawn:.1}, x alone {x_only:.1}");
        assert!(
            (drawn / peak_um - 1.0).abs() < 0.01,
            "{sensor}: {drawn} vs {peak_um} µm"
        );
    }
}

/// A run whose speed changes draws amplitude against rotation frequency (not the spectrum):
/// per sensor its largest radius and its 1× amplitude, with the ISO 14839-2 zone limits.
#[test]
fn simulate_charts_of_a_run_up() {
    // At the rig's 1 Hz/s to 8 Hz: a 0.5 Hz bin lasts 0.5 s, two revolutions from 4 Hz on,
    // so the 1× amplitude has bins from there.
    let mut scenario = Scenario::constant("runup", 0.0, 8.2);
    scenario.segments = vec![amb_rig::scenario::SpeedSegment {
        to_hz: 8.0,
        rate_hz_per_s: Some(1.0),
        hold_s: 0.0,
    }];
    let run = run_scenario(&root().join("hil/rsm.toml"), &scenario, &[], false).unwrap();
    let all = charts(&run);
    let stems: Vec<&str> = all.iter().map(|c| c.0).collect();
    assert_eq!(stems, ["displacement", "amplitude_vs_speed", "orbits"]);
    let (_, amp) = &all[1];
    let r = amp.render(SIZE_PX).unwrap();
    assert_not_blank(&r, "amplitude_vs_speed");
    assert_legend_apart(&r, "amplitude_vs_speed");
    let (limits, sensors): (Vec<_>, Vec<_>) = amp
        .curves
        .iter()
        .partition(|c| c.name.starts_with("ISO 14839-2"));
    // Per sensor the largest radius (dotted) and the 1× amplitude (solid) of its bins.
    let names: Vec<&str> = sensors.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "lower sensor, largest radius",
            "lower sensor, 1×",
            "upper sensor, largest radius",
            "upper sensor, 1×"
        ]
    );
    for pair in sensors.chunks(2) {
        assert_eq!(
            (pair[0].stroke, pair[1].stroke),
            (Stroke::Dotted, Stroke::Solid)
        );
        assert_eq!(pair[0].color, pair[1].color);
    }
    assert!(
        sensors.iter().all(|c| c.points.len() >= 5),
        "bins along the run-up"
    );
    assert_eq!(limits.len(), 3, "the zone limits A/B, B/C, C/D are drawn");
}

/// A picture in memory, of either renderer.
trait Pixels {
    fn size(&self) -> (u32, u32);
    fn pixel(&self, x: u32, y: u32) -> (u8, u8, u8);
}

impl Pixels for Rendered {
    fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }
    fn pixel(&self, x: u32, y: u32) -> (u8, u8, u8) {
        Rendered::pixel(self, x, y)
    }
}

impl Pixels for amb_studies::plot::bode::RenderedLog {
    fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }
    fn pixel(&self, x: u32, y: u32) -> (u8, u8, u8) {
        amb_studies::plot::bode::RenderedLog::pixel(self, x, y)
    }
}

/// Pixels of near-`c` colour within `r` px of (x, y).
fn ink_near(img: &impl Pixels, (x, y): (i32, i32), c: (u8, u8, u8), r: i32) -> bool {
    let (w, h) = img.size();
    (-r..=r).any(|dy| {
        (-r..=r).any(|dx| {
            let (px, py) = (x + dx, y + dy);
            px >= 0
                && py >= 0
                && (px as u32) < w
                && (py as u32) < h
                && near(img.pixel(px as u32, py as u32), c)
        })
    })
}

/// The pixel of data point (x, y) in a plot area spanning `xr` × `yr` in data units.
fn to_px(
    plot: &(std::ops::Range<i32>, std::ops::Range<i32>),
    (xr, yr): ((f64, f64), (f64, f64)),
    (x, y): (f64, f64),
) -> (i32, i32) {
    let (xs, ys) = plot;
    let px = xs.start as f64 + (x - xr.0) / (xr.1 - xr.0) * (xs.len() as f64 - 1.0);
    let py = (ys.end - 1) as f64 - (y - yr.0) / (yr.1 - yr.0) * (ys.len() as f64 - 1.0);
    (px.round() as i32, py.round() as i32)
}

/// The damped Campbell chart of `amb-hil stability` (RSM rig, 0–30 Hz): both panels carry the
/// 1× line from (0, 0) to (30, 30); the panel below shows the rigid-body modes and the first
/// flexural one — every one of them below its axis top, and the next mode above it (else it
/// would not be a low-frequency panel) — and there the 1× line is drawn where it belongs: of
/// 15 points along f = ν inside the panel, at least 10 have black within 2 px (it is dashed).
#[test]
fn stability_map_has_the_1x_line_and_a_low_frequency_panel() {
    use amb_core::rotor::ModeKind;
    use amb_studies::stability::map::{frequency_chart, low_modes, stability_map, SYNCHRONOUS};
    let (rig, _) = rsm();
    let speeds: Vec<f64> = (0..=30).map(f64::from).collect();
    let map = stability_map(&rig, &speeds).unwrap();
    let chart = frequency_chart(&map);
    assert_eq!(chart.below.len(), 1);
    let low = &chart.below[0];
    for panel in [&chart, low] {
        let one_x = panel.curves.iter().find(|c| c.name == SYNCHRONOUS).unwrap();
        assert_eq!(one_x.points, [(0.0, 0.0), (30.0, 30.0)]);
    }
    let (modes, top) = low_modes(&map);
    assert_eq!(low.y_range, Some((0.0, top)));
    let first_flexural = map
        .basis
        .iter()
        .position(|b| b.1 == ModeKind::Flexural)
        .unwrap();
    assert_eq!(modes, 0..first_flexural + 1);
    assert!(map.basis[..first_flexural]
        .iter()
        .all(|b| b.1 == ModeKind::RigidBody));
    for p in &map.points {
        for m in &p.modes {
            if modes.contains(&m.mode) {
                assert!(
                    m.frequency_hz < top,
                    "mode {} at {}",
                    m.mode + 1,
                    p.speed_hz
                );
            } else if m.mode == modes.end {
                assert!(
                    m.frequency_hz > top,
                    "mode {} inside the low panel",
                    m.mode + 1
                );
            }
        }
    }
    assert_eq!(low.curves.len(), 2 * modes.len() + 1);
    let r = chart.render((SIZE_PX.0, chart.height_px())).unwrap();
    assert_eq!(r.layout.below.len(), 1);
    assert_legend_apart(&r, "stability");
    let lr = &r.layout.below[0];
    assert!(lr.plot.1.start > r.layout.plot.1.end, "the panel is below");
    assert_eq!(lr.plot.0, r.layout.plot.0, "the panels share the x pixels");
    let hits = (1..=15)
        .map(|i| i as f64 / 16.0 * top)
        .filter(|&f| {
            ink_near(
                &r,
                to_px(&lr.plot, ((0.0, 30.0), (0.0, top)), (f, f)),
                (0, 0, 0),
                2,
            )
        })
        .count();
    assert!(hits >= 10, "1× line found at {hits} of 15 points");
}

/// The ISO 14839-3 zones of the Bode chart are bands whose edges are 20·log10 of 3, 4 and 5
/// (A below 3, B below 4, C below 5, D above), each labelled with its limit.
#[test]
fn bode_zone_bands_are_the_iso_14839_3_limits_in_db() {
    use amb_studies::commission::report::zone_bands;
    let b = zone_bands();
    let db = |r: f64| 20.0 * r.log10();
    let edges = [f64::NEG_INFINITY, db(3.0), db(4.0), db(5.0), f64::INFINITY];
    assert_eq!(b.len(), 4);
    for (i, (band, zone)) in b.iter().zip(["A", "B", "C", "D"]).enumerate() {
        assert_eq!((band.lo, band.hi), (edges[i], edges[i + 1]), "zone {zone}");
        assert!(
            band.label.starts_with(&format!("{zone}: ")),
            "{}",
            band.label
        );
    }
    assert!(b[0].label.contains("< 3 (9.5 dB)") && b[3].label.contains("≥ 5 (14.0 dB)"));
}

/// A Bode chart as `commission sensitivity` draws it (two panels; four control axes whose
/// peaks lie at 1–7 Hz, the upper left where a legend inside the plot sat): the legend is a
/// column right of both plot areas; each zone band is filled where it belongs (the pixel in
/// the middle of its dB range, in a column no curve passes, has its colour) with its label's
/// dark text at the plot's right edge; the x and y curves of one axis are drawn in different
/// strokes, so neither hides the other.
#[test]
fn bode_legend_is_outside_and_the_zones_are_bands() {
    use amb_studies::commission::report::zone_bands;
    use amb_studies::plot::bode::{LogFrequencyChart, Panel};
    let peak = |f: f64, p: f64| 16.0 * (-((f / p).ln().powi(2)) * 4.0).exp();
    let freqs: Vec<f64> = (0..60).map(|i| 10f64.powf(i as f64 / 59.0 * 3.0)).collect();
    let mut mag = Vec::new();
    for (i, (name, p)) in [
        ("lower.x", 2.0),
        ("lower.y", 2.0),
        ("upper.x", 7.0),
        ("upper.y", 7.0),
    ]
    .into_iter()
    .enumerate()
    {
        let color = [BLUE, BLUE, RED, RED][i];
        let y = name.ends_with('y');
        let pts: Vec<(f64, f64)> = freqs.iter().map(|&f| (f, peak(f, p))).collect();
        let m = Curve::line(format!("{name} measured"), color, pts.clone());
        let a = Curve::line(format!("{name} analytic"), color, pts);
        mag.push(m.with_stroke(if y { Stroke::Crosses } else { Stroke::Markers }));
        mag.push(a.with_stroke(if y { Stroke::Dashed } else { Stroke::Solid }));
    }
    let chart = LogFrequencyChart {
        title: "bode".into(),
        x_range_hz: (1.0, 1000.0),
        panels: vec![
            Panel {
                y_label: "|G_s| [dB]".into(),
                curves: mag.clone(),
                bands: zone_bands(),
                y_range: Some((-5.0, 20.0)),
            },
            Panel {
                y_label: "phase [deg]".into(),
                curves: mag,
                bands: vec![],
                y_range: Some((-185.0, 185.0)),
            },
        ],
    };
    let r = chart.render().unwrap();
    let legend = r.layout.legend.clone().expect("a legend");
    for plot in &r.layout.plots {
        assert!(
            legend.0.start >= plot.0.end,
            "legend x {:?} overlaps plot x {:?}",
            legend.0,
            plot.0
        );
    }
    let (plot, (y0, y1)) = (&r.layout.plots[0], r.layout.y_ranges[0]);
    let row = |v: f64| (plot.1.end - 1) as f64 - (v - y0) / (y1 - y0) * (plot.1.len() as f64 - 1.0);
    // 200 Hz: the curves are at 0 dB there, inside zone A, away from its middle.
    let col = plot.0.start + (plot.0.len() as f64 * (200f64.log10() / 3.0)) as i32;
    for band in zone_bands() {
        let (lo, hi) = (band.lo.max(y0), band.hi.min(y1));
        // (A grid line may cross the middle row: any of the 7 rows around it.)
        let mid = row(0.5 * (lo + hi)).round() as i32;
        assert!(
            ink_near(&r, (col, mid), band.color, 3),
            "{}: not filled around row {mid}",
            band.name
        );
        // The label: dark pixels in the band's rows near the right edge.
        let dark = (plot.0.end - 120..plot.0.end - 2)
            .flat_map(|x| (row(hi).ceil() as i32..row(lo).floor() as i32).map(move |y| (x, y)))
            .filter(|&(x, y)| {
                let q = r.pixel(x as u32, y as u32);
                q.0 < 90 && q.1 < 90 && q.2 < 90
            })
            .count();
        assert!(dark > 20, "{}: no label ({dark} dark pixels)", band.name);
    }
    // x and y of an axis: same colour, different strokes.
    let p0 = &chart.panels[0].curves;
    for pair in p0.chunks(4) {
        assert_ne!(
            pair[0].stroke, pair[2].stroke,
            "{} vs {}",
            pair[0].name, pair[2].name
        );
        assert_ne!(
            pair[1].stroke, pair[3].stroke,
            "{} vs {}",
            pair[1].name, pair[3].name
        );
    }
}
