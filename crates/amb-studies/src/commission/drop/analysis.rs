//! The drop's figures from the emulator's telemetry: contact forces, whirl windows, the
//! spin's energy balance and the coast-down (see the parent module's doc).

use std::path::Path;

use super::*;

/// The run's telemetry as the drop analysis needs it.
#[derive(Debug, Clone, Default)]
pub struct DropTrace {
    /// Sensors, touchdown bits and time ([`transient::read_trace`]).
    pub base: transient::Trace,
    /// Rotor speed per row, Hz.
    pub speed_hz: Vec<f64>,
    /// Per touchdown bearing: normal force per row, N.
    pub normal_n: Vec<Vec<f64>>,
    /// Per touchdown bearing: friction torque per row, N·m.
    pub torque_nm: Vec<Vec<f64>>,
    /// The plant's friction-work counter per row, J.
    pub friction_work_j: Vec<f64>,
}

/// Reads `telemetry.csv` of the emulator: [`transient::read_trace`]'s columns plus `speed`,
/// `touchdown<k>_normal`, `touchdown<k>_friction_torque` and `friction_work`.
pub fn read_trace(path: &Path) -> Result<DropTrace> {
    let table = transient::Table::read(path)?;
    let mut normal_n = Vec::new();
    let mut torque_nm = Vec::new();
    while let Ok(c) = table.col(&format!("touchdown{}_normal", normal_n.len())) {
        let t = table.col(&format!("touchdown{}_friction_torque", normal_n.len()))?;
        normal_n.push(table.column(c));
        torque_nm.push(table.column(t));
    }
    Ok(DropTrace {
        base: transient::trace_of(&table)?,
        speed_hz: table.column(table.col("speed")?),
        normal_n,
        torque_nm,
        friction_work_j: table.column(table.col("friction_work")?),
    })
}

/// One touchdown bearing's contact forces after the drop.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ContactForces {
    /// Index k of the `[[touchdown]]`.
    pub touchdown: usize,
    /// Peak normal force, N.
    pub peak_n: f64,
    /// Its time, s.
    pub peak_time_s: f64,
    /// RMS of the normal force after the drop, N.
    pub rms_n: f64,
    /// Mean normal force after the drop, N.
    pub mean_n: f64,
    /// Contacts after the drop.
    pub contacts: Contacts,
}

/// The whirl at one sensor in one window.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct WhirlWindow {
    /// Sensor name.
    pub sensor: String,
    /// Window start and end, s.
    pub from_s: f64,
    /// End, s.
    pub to_s: f64,
    /// Mean speed in the window, Hz.
    pub speed_hz: f64,
    /// Net turns in the sense of the spin (negative: backward).
    pub net_turns: f64,
    /// RMS radius of the orbit about its mean, m.
    pub orbit_rms_m: f64,
    /// Revolutions of the sensor position about the catcher's centre in the sense of the spin
    /// ([`revolutions`] outside r = [`REVOLUTION_RADIUS_FRACTION`]·C_min): how far the
    /// journal travelled round its catcher.
    pub revolutions: f64,
    /// Direction.
    pub direction: OrbitWhirl,
}

/// The spin's energy.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Energy {
    /// Rotor polar moment of inertia J_p, kg·m².
    pub polar_inertia_kg_m2: f64,
    /// ½·J_p·Ω² at the drop, J.
    pub at_drop_j: f64,
    /// ½·J_p·Ω² at the end, J.
    pub at_end_j: f64,
    /// Kinetic-energy loss, J.
    pub loss_j: f64,
    /// Dissipated by the touchdown friction from the drop to the end, the plant's counter, J.
    pub dissipated_j: f64,
    /// The same recomputed from the telemetry, ∫−ΣT·Ω dt (trapezoid over the rows), J.
    pub dissipated_from_telemetry_j: f64,
    /// |dissipated − loss| / loss.
    pub balance_error: f64,
    /// |dissipated from telemetry − loss| / loss.
    pub balance_error_telemetry: f64,
    /// Both within their tolerances ([`BALANCE_TOLERANCE_PLANT`],
    /// [`BALANCE_TOLERANCE_TELEMETRY`]).
    pub balance_closes: bool,
}

/// The coast-down.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CoastDown {
    /// Speed at the drop, Hz.
    pub speed_at_drop_hz: f64,
    /// Speed at the end, Hz.
    pub speed_at_end_hz: f64,
    /// Time from the drop to the first sample below [`STOP_FRACTION`] of the speed before
    /// the drop, s (None: did not stop within the run).
    pub time_to_stop_s: Option<f64>,
    /// Mean deceleration from the drop to the stop (or the end), rad/s².
    pub deceleration_rad_s2: f64,
    /// Mean deceleration the friction torques of the telemetry give, −ΣT̄/J_p, rad/s².
    pub deceleration_from_torque_rad_s2: f64,
    /// The most the contacts allow, Σμ_k·R_k·F̄_n,k/J_p (saturated Coulomb friction), rad/s².
    pub deceleration_bound_rad_s2: f64,
}

/// The figures of a drop.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DropOutcome {
    /// Drop time, s.
    pub drop_s: f64,
    /// C_min, m.
    pub clearance_m: f64,
    /// Per touchdown bearing.
    pub contacts: Vec<ContactForces>,
    /// Whirl per sensor and window.
    pub whirl: Vec<WhirlWindow>,
    /// Backward whirl in some window at some sensor.
    pub backward_whirl: bool,
    /// The spin's energy.
    pub energy: Energy,
    /// The coast-down.
    pub coast: CoastDown,
    /// At the end every touchdown bearing touches or every sensor reads r ≥ 0.97·C_min
    /// (on the catchers; see [`transient::Outcome::succeeded`] for why not the bits alone).
    pub on_catchers_at_end: bool,
}

/// Friction μ and journal radius R of each touchdown bearing.
pub type Catcher = (f64, f64);

/// The figures of `tr` (see the module doc): drop at `drop_s`, speed before it `speed_hz`,
/// C_min `clearance_m`, polar moment of inertia `polar_inertia_kg_m2`, catchers' (μ, R).
pub fn analyse(
    tr: &DropTrace,
    drop_s: f64,
    speed_hz: f64,
    clearance_m: f64,
    polar_inertia_kg_m2: f64,
    catchers: &[Catcher],
) -> DropOutcome {
    let t = &tr.base.time_s;
    let n = t.len();
    let first = t.iter().position(|&x| x >= drop_s).unwrap_or(n);
    let land = transient::analyse(
        &tr.base,
        Manoeuvre::Land,
        drop_s,
        clearance_m,
        catchers.len(),
    );
    let whirl = whirl_windows(tr, drop_s, first, clearance_m);
    let on_catchers_at_end = n > 0
        && (land.contacts.iter().all(|c| c.at_end)
            || land
                .sensors
                .iter()
                .all(|s| s.end_m >= (1.0 - transient::SETTLING_BAND_FRACTION) * clearance_m));
    DropOutcome {
        drop_s,
        clearance_m,
        contacts: contact_forces(tr, first, &land.contacts),
        backward_whirl: whirl.iter().any(|w| w.direction == OrbitWhirl::Backward),
        whirl,
        energy: energy(tr, first, polar_inertia_kg_m2),
        coast: coast_down(tr, drop_s, first, speed_hz, polar_inertia_kg_m2, catchers),
        on_catchers_at_end,
    }
}

/// Duration of row `i` (to the next row), s; 0 for the last.
fn span(t: &[f64], i: usize) -> f64 {
    if i + 1 < t.len() {
        t[i + 1] - t[i]
    } else {
        0.0
    }
}

/// Σ of the touchdown friction torques in row `i`, N·m.
fn torque(tr: &DropTrace, i: usize) -> f64 {
    tr.torque_nm.iter().map(|c| c[i]).sum::<f64>()
}

/// Spin speed in row `i`, rad/s.
fn omega(tr: &DropTrace, i: usize) -> f64 {
    tr.speed_hz[i] * std::f64::consts::TAU
}

/// Each touchdown bearing's peak, RMS and mean normal force from row `first` on, with its
/// contacts.
fn contact_forces(tr: &DropTrace, first: usize, contacts: &[Contacts]) -> Vec<ContactForces> {
    let t = &tr.base.time_s;
    let n = t.len();
    let after = first..n;
    let rows = after.len().max(1) as f64;
    contacts
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let f = &tr.normal_n[k];
            let (peak_n, at) = after.clone().map(|i| (f[i], i)).fold(
                (0.0, first.min(n.saturating_sub(1))),
                |p, x| {
                    if x.0 > p.0 {
                        x
                    } else {
                        p
                    }
                },
            );
            ContactForces {
                touchdown: k,
                peak_n,
                peak_time_s: t.get(at).copied().unwrap_or(0.0),
                rms_n: (after.clone().map(|i| f[i] * f[i]).sum::<f64>() / rows).sqrt(),
                mean_n: after.clone().map(|i| f[i]).sum::<f64>() / rows,
                contacts: c.clone(),
            }
        })
        .collect()
}

/// The whirl of every sensor in two windows: the first [`FIRST_WINDOW_S`] after the drop
/// (row `first`), then the rest.
fn whirl_windows(tr: &DropTrace, drop_s: f64, first: usize, clearance_m: f64) -> Vec<WhirlWindow> {
    let t = &tr.base.time_s;
    let n = t.len();
    let split = t
        .iter()
        .position(|&x| x >= drop_s + FIRST_WINDOW_S)
        .unwrap_or(n);
    let windows = [(first, split), (split, n)];
    let mut whirl_out = Vec::new();
    for (s, name) in tr.base.sensors.iter().enumerate() {
        for &(a, b) in &windows {
            if b <= a + 1 {
                continue;
            }
            let speed = tr.speed_hz[a..b].iter().sum::<f64>() / (b - a) as f64;
            let (x, y) = (&tr.base.xy_m[s][0][a..b], &tr.base.xy_m[s][1][a..b]);
            let len = (b - a) as f64;
            let (mx, my) = (x.iter().sum::<f64>() / len, y.iter().sum::<f64>() / len);
            let orbit_rms_m = (x
                .iter()
                .zip(y)
                .map(|(x, y)| (x - mx).powi(2) + (y - my).powi(2))
                .sum::<f64>()
                / len)
                .sqrt();
            let revolutions = revolutions(x, y, REVOLUTION_RADIUS_FRACTION * clearance_m)
                * if speed < 0.0 { -1.0 } else { 1.0 };
            let direction = match whirl::direction(x, y, speed) {
                OrbitWhirl::Forward if revolutions >= whirl::MIN_TURNS => OrbitWhirl::Forward,
                OrbitWhirl::Backward if revolutions <= -whirl::MIN_TURNS => OrbitWhirl::Backward,
                _ => OrbitWhirl::None,
            };
            whirl_out.push(WhirlWindow {
                sensor: name.clone(),
                from_s: t[a],
                to_s: t[b - 1],
                speed_hz: speed,
                net_turns: whirl::net_turns(x, y, speed),
                orbit_rms_m,
                revolutions,
                direction,
            });
        }
    }
    whirl_out
}

/// The spin's kinetic energy at the drop (row `first`) and at the end, and the friction's
/// work on it: the plant's counter and ∫−ΣT·Ω dt from the telemetry; `polar_inertia_kg_m2`
/// J_p.
fn energy(tr: &DropTrace, first: usize, polar_inertia_kg_m2: f64) -> Energy {
    let jp = polar_inertia_kg_m2;
    let t = &tr.base.time_s;
    let n = t.len();
    let omega = |i: usize| omega(tr, i);
    let ke = |i: usize| 0.5 * jp * omega(i).powi(2);
    let (at_drop_j, at_end_j) = if first < n {
        (ke(first), ke(n - 1))
    } else {
        (0.0, 0.0)
    };
    let loss_j = at_drop_j - at_end_j;
    let torque = |i: usize| torque(tr, i);
    let dissipated_j = if first < n {
        tr.friction_work_j[n - 1] - tr.friction_work_j[first]
    } else {
        0.0
    };
    let dissipated_from_telemetry_j = (first..n.saturating_sub(1))
        .map(|i| -0.5 * (torque(i) * omega(i) + torque(i + 1) * omega(i + 1)) * span(t, i))
        .sum::<f64>();
    let rel = |x: f64| {
        if loss_j > 0.0 {
            (x - loss_j).abs() / loss_j
        } else {
            0.0
        }
    };
    Energy {
        polar_inertia_kg_m2: jp,
        at_drop_j,
        at_end_j,
        loss_j,
        dissipated_j,
        dissipated_from_telemetry_j,
        balance_error: rel(dissipated_j),
        balance_error_telemetry: rel(dissipated_from_telemetry_j),
        balance_closes: rel(dissipated_j) <= BALANCE_TOLERANCE_PLANT
            && rel(dissipated_from_telemetry_j) <= BALANCE_TOLERANCE_TELEMETRY,
    }
}

/// The coast-down from the drop at `drop_s` (row `first`) at `speed_hz`: the time to stop
/// (below [`STOP_FRACTION`] of it), the mean deceleration, the one the friction torques give
/// and the most the contacts allow, Σμ·R·F̄_n/J_p.
fn coast_down(
    tr: &DropTrace,
    drop_s: f64,
    first: usize,
    speed_hz: f64,
    polar_inertia_kg_m2: f64,
    catchers: &[Catcher],
) -> CoastDown {
    let t = &tr.base.time_s;
    let n = t.len();
    let jp = polar_inertia_kg_m2;
    let omega = |i: usize| omega(tr, i);
    let torque = |i: usize| torque(tr, i);
    let stop = (first..n).find(|&i| tr.speed_hz[i] < STOP_FRACTION * speed_hz);
    let end = stop.unwrap_or(n.saturating_sub(1));
    let (speed_at_drop_hz, speed_at_end_hz) = if first < n {
        (tr.speed_hz[first], tr.speed_hz[n - 1])
    } else {
        (0.0, 0.0)
    };
    let elapsed = if first < n { t[end] - t[first] } else { 0.0 };
    let mean_over = |f: &dyn Fn(usize) -> f64| {
        if end > first {
            (first..end).map(|i| f(i) * span(t, i)).sum::<f64>() / elapsed
        } else {
            0.0
        }
    };
    CoastDown {
        speed_at_drop_hz,
        speed_at_end_hz,
        time_to_stop_s: stop.map(|i| t[i] - drop_s),
        deceleration_rad_s2: if elapsed > 0.0 {
            (omega(first) - omega(end)) / elapsed
        } else {
            0.0
        },
        deceleration_from_torque_rad_s2: -mean_over(&torque) / jp,
        deceleration_bound_rad_s2: mean_over(&|i| {
            catchers
                .iter()
                .enumerate()
                .map(|(k, &(mu, r))| mu * r * tr.normal_n[k][i])
                .sum::<f64>()
        }) / jp,
    }
}

/// Revolutions of (x, y) about the origin, positive from x toward y: the sum of the angle
/// steps (each in (−π, π]) from one sample at r ≥ `min_radius_m` to the next such sample
/// (samples nearer the origin are passed over, so the path is taken round the disc of that
/// radius the short way: the angle of a point near the centre means nothing, and a loop that
/// dips into the disc and out again does not count a turn).
pub fn revolutions(x: &[f64], y: &[f64], min_radius_m: f64) -> f64 {
    let mut last: Option<f64> = None;
    let mut total = 0.0;
    for (&x, &y) in x.iter().zip(y) {
        if x.hypot(y) < min_radius_m {
            continue;
        }
        let a = y.atan2(x);
        if let Some(l) = last {
            let mut d = a - l;
            if d > std::f64::consts::PI {
                d -= std::f64::consts::TAU;
            } else if d <= -std::f64::consts::PI {
                d += std::f64::consts::TAU;
            }
            total += d;
        }
        last = Some(a);
    }
    total / std::f64::consts::TAU
}
