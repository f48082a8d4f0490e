//! The drop's files: `drop.json`, `drop.csv`, `report.md` and the pictures, and the lines it
//! logs.

use std::path::{Path, PathBuf};

use super::*;
use crate::plot::{nice_range, Mark};

fn whirl_name(w: OrbitWhirl) -> &'static str {
    match w {
        OrbitWhirl::Forward => "forward",
        OrbitWhirl::Backward => "BACKWARD",
        OrbitWhirl::None => "none",
    }
}

/// Writes `drop.json`, `drop.csv` (per touchdown bearing), `report.md` and the pictures
/// (`drop-speed`, `drop-contact`, `drop-orbit`, PNG and SVG) into `dir`; returns the files.
pub fn write(r: &DropRun, dir: &Path) -> Result<Vec<PathBuf>> {
    let o = &r.outcome;
    let mut files = Vec::new();
    let jp = dir.join("drop.json");
    let text = serde_json::to_string_pretty(&json(r)).map_err(|e| Error::json("drop", e))?;
    std::fs::write(&jp, text).map_err(|e| Error::io(&jp, e))?;
    files.push(jp);
    let cp = dir.join("drop.csv");
    let mut csv = String::from(
        "touchdown,peak_normal_n,peak_time_s,rms_normal_n,mean_normal_n,new_contacts,\
         in_contact_s,in_contact_at_end\n",
    );
    for c in &o.contacts {
        csv += &format!(
            "{},{:.6e},{:.6},{:.6e},{:.6e},{},{:.6},{}\n",
            c.touchdown,
            c.peak_n,
            c.peak_time_s,
            c.rms_n,
            c.mean_n,
            c.contacts.new_contacts,
            c.contacts.in_contact_s,
            u8::from(c.contacts.at_end)
        );
    }
    std::fs::write(&cp, csv).map_err(|e| Error::io(&cp, e))?;
    files.push(cp);
    let mp = dir.join("report.md");
    std::fs::write(&mp, markdown(r)).map_err(|e| Error::io(&mp, e))?;
    files.push(mp);
    files.extend(pictures(r, dir)?);
    files.push(r.telemetry.clone());
    Ok(files)
}

/// The speed over time with the drop marked on it; the y axis from tick to tick (a labelled
/// tick at its top and bottom, however little the speed changes).
pub fn speed_chart(r: &DropRun) -> Chart {
    let tr = &r.trace;
    let t = &tr.base.time_s;
    let o = &r.outcome;
    let points: Vec<(f64, f64)> = t.iter().copied().zip(tr.speed_hz.iter().copied()).collect();
    let (lo, hi) = points
        .iter()
        .map(|p| p.1)
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    let pad = 0.05 * (hi - lo);
    // A speed does not go below zero, nor its axis.
    let bottom = if lo >= 0.0 {
        (lo - pad).max(0.0)
    } else {
        lo - pad
    };
    let at_drop = points.iter().find(|p| p.0 >= o.drop_s).copied();
    Chart {
        title: format!("{}: speed, drop at t = {:.3} s", r.rig, o.drop_s),
        x_label: "time [s]".into(),
        y_label: "speed [Hz]".into(),
        curves: vec![Curve::line("rotor speed", PALETTE[2], points)],
        marks: at_drop
            .map(|p| Mark {
                at: p,
                group: format!("drop: t = {:.3} s, {:.2} Hz", p.0, p.1),
            })
            .into_iter()
            .collect(),
        y_range: lo.is_finite().then(|| nice_range(bottom, hi + pad)),
        ..Chart::default()
    }
}

fn pictures(r: &DropRun, dir: &Path) -> Result<Vec<PathBuf>> {
    let tr = &r.trace;
    let t = &tr.base.time_s;
    let o = &r.outcome;
    let mut files = Vec::new();
    let speed = speed_chart(r);
    files.extend(speed.write(dir, "drop-speed")?);
    let contact = Chart {
        title: format!("{}: touchdown normal forces", r.rig),
        x_label: "time [s]".into(),
        y_label: "normal force [N]".into(),
        curves: tr
            .normal_n
            .iter()
            .enumerate()
            .map(|(k, f)| {
                Curve::line(
                    format!("touchdown {k}"),
                    PALETTE[(2 + k) % PALETTE.len()],
                    t.iter().copied().zip(f.iter().copied()).collect(),
                )
            })
            .collect(),
        ..Chart::default()
    };
    files.extend(contact.write(dir, "drop-contact")?);
    let first = t.iter().position(|&x| x >= o.drop_s).unwrap_or(t.len());
    let c_um = o.clearance_m * 1e6;
    let mut curves: Vec<Curve> = tr
        .base
        .sensors
        .iter()
        .enumerate()
        .map(|(s, name)| {
            Curve::line(
                format!("sensor {name}"),
                PALETTE[(2 + s) % PALETTE.len()],
                (first..t.len())
                    .map(|i| (tr.base.xy_m[s][0][i] * 1e6, tr.base.xy_m[s][1][i] * 1e6))
                    .collect(),
            )
        })
        .collect();
    curves.push(
        Curve::line(
            "C_min",
            PALETTE[1],
            (0..=360)
                .map(|d| {
                    let a = f64::from(d).to_radians();
                    (c_um * a.cos(), c_um * a.sin())
                })
                .collect(),
        )
        .with_stroke(Stroke::Dashed),
    );
    let orbit = Chart {
        title: format!("{}: orbits after the drop", r.rig),
        x_label: "x [µm]".into(),
        y_label: "y [µm]".into(),
        curves,
        equal_aspect: true,
        ..Chart::default()
    };
    files.extend(orbit.write(dir, "drop-orbit")?);
    Ok(files)
}

/// Logs what a drop gave: each contact's peak force, the whirl, the energy balance and the
/// coast-down, the files; warns when the energy balance does not close.
pub fn announce(r: &DropRun, files: &[PathBuf], out: &Path) {
    let o = &r.outcome;
    for c in &o.contacts {
        tracing::info!(
            "touchdown {}: peak normal force {:.1} N at t = {:.4} s, RMS {:.1} N",
            c.touchdown,
            c.peak_n,
            c.peak_time_s,
            c.rms_n
        );
    }
    tracing::info!(
        "whirl: {}; energy at the drop {:.1} J, dissipated {:.1} J (balance {}); {}; wrote {}",
        if o.backward_whirl {
            "BACKWARD whirl after the drop"
        } else {
            "no backward whirl"
        },
        o.energy.at_drop_j,
        o.energy.dissipated_j,
        if o.energy.balance_closes {
            "closes"
        } else {
            "does not close"
        },
        match o.coast.time_to_stop_s {
            Some(s) => format!("stopped {s:.3} s after the drop"),
            None => format!(
                "did not stop: {:.2} Hz at the end, {:.3} rad/s²",
                o.coast.speed_at_end_hz, o.coast.deceleration_rad_s2
            ),
        },
        files
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    if !o.energy.balance_closes {
        tracing::warn!(
            "the energy balance does not close (plant counter {:.2e}, telemetry {:.2e} of the \
             loss): see {}",
            o.energy.balance_error,
            o.energy.balance_error_telemetry,
            out.join("report.md").display()
        );
    }
}

/// `report.md` of a drop: the run, the verdict, the contact forces, the whirl windows, the
/// energy balance and the coast-down.
fn markdown(r: &DropRun) -> String {
    let o = &r.outcome;
    let e = &o.energy;
    let c = &o.coast;
    let mut md = format!(
        "# Commissioning rehearsal: drop onto the touchdown bearings — {}\n\n\
         Controller on `{}`, {}. Levitated at {:.2} Hz; at t = {:.3} s `{}` on every {} and \
         `drive.trip` (the drive lets go of the rotor); run to t = {:.3} s ({} steps). \
         Supervision trips: {}.\n\n\
         Modelled: the catchers are fixed rings with Coulomb friction (μ from the rig, no \
         inner-race spin-up, no windage): the coast-down is a dry-friction one, \
         J_p·dΩ/dt = ΣT_k.\n\n",
        r.rig,
        r.plan.iface,
        if r.plan.lockstep {
            "lock-step (virtual time: exact and repeatable)"
        } else {
            "real time (includes the bus's and the controller's own timing)"
        },
        r.plan.speed_hz,
        o.drop_s,
        r.plan.fault.name(),
        match r.plan.fault {
            BearingKill::AmplifierDead => "axis",
            BearingKill::CoilOpen => "coil",
        },
        o.drop_s + r.plan.duration_s,
        r.summary.steps,
        r.summary.watchdog_trips,
    );
    md += &format!(
        "**{}** {}\n\n",
        if o.backward_whirl {
            "BACKWARD WHIRL after the drop."
        } else {
            "No backward whirl after the drop."
        },
        if o.on_catchers_at_end {
            "The rotor is on its catchers at the end."
        } else {
            "The rotor is NOT on its catchers at the end."
        }
    );
    md += &format!(
        "## Contact forces (after the drop)\n\n\
         | touchdown | peak F_n, N | at t, s | RMS F_n, N | mean F_n, N | new contacts | in \
         contact, s | at the end |\n|---|---|---|---|---|---|---|---|\n{}",
        o.contacts
            .iter()
            .map(|c| format!(
                "| {} | {:.1} | {:.4} | {:.1} | {:.1} | {} | {:.3} | {} |\n",
                c.touchdown,
                c.peak_n,
                c.peak_time_s,
                c.rms_n,
                c.mean_n,
                c.contacts.new_contacts,
                c.contacts.in_contact_s,
                if c.contacts.at_end { "yes" } else { "no" }
            ))
            .collect::<String>()
    );
    md += &format!(
        "\n## Whirl (relative to the spin; backward = rolling round the catcher against the \
         spin, the dangerous one)\n\n\
         Net turns of the orbit about its mean in the sense of the spin (src/commission/whirl.rs), \
         and revolutions of the sensor position round the catcher's centre (at r ≥ {} × C_min); \
         a direction where both are ±{} or more the same way (less than one: a partial rub, \
         not a sustained whirl). Windows: the first {:.0} ms after the drop, then the rest.\n\n\
         | sensor | from t, s | to t, s | mean speed, Hz | orbit RMS, µm | net turns | \
         revolutions | whirl |\n|---|---|---|---|---|---|---|---|\n{}",
        REVOLUTION_RADIUS_FRACTION,
        whirl::MIN_TURNS,
        FIRST_WINDOW_S * 1e3,
        o.whirl
            .iter()
            .map(|w| format!(
                "| {} | {:.3} | {:.3} | {:.2} | {:.1} | {:+.1} | {:+.2} | {} |\n",
                w.sensor,
                w.from_s,
                w.to_s,
                w.speed_hz,
                w.orbit_rms_m * 1e6,
                w.net_turns,
                w.revolutions,
                whirl_name(w.direction)
            ))
            .collect::<String>()
    );
    md += &format!(
        "\n## Energy of the spin\n\n\
         J_p = {:.4} kg·m² (shaft elements and disks). ½·J_p·Ω² at the drop {:.1} J, at the \
         end {:.1} J: loss {:.1} J. Dissipated by the touchdown friction: {:.1} J (the plant's \
         counter; balance error {:.2e}, tolerance {:.0e}), {:.1} J recomputed from the \
         telemetry's torques, ∫−ΣT·Ω dt (error {:.2e}, tolerance {:.0e}): the balance \
         **{}**.\n\n",
        e.polar_inertia_kg_m2,
        e.at_drop_j,
        e.at_end_j,
        e.loss_j,
        e.dissipated_j,
        e.balance_error,
        BALANCE_TOLERANCE_PLANT,
        e.dissipated_from_telemetry_j,
        e.balance_error_telemetry,
        BALANCE_TOLERANCE_TELEMETRY,
        if e.balance_closes {
            "closes"
        } else {
            "does NOT close"
        }
    );
    md += &format!(
        "## Coast-down\n\n{}. Mean deceleration {:.3} rad/s² ({:.3} Hz/s); from the telemetry's \
         friction torques −ΣT̄/J_p = {:.3} rad/s²; the most the contacts allow, \
         Σμ·R·F̄_n/J_p = {:.3} rad/s² (saturated sliding friction; less while a journal \
         rolls).\n\n",
        match c.time_to_stop_s {
            Some(s) => format!(
                "Stopped (below {:.0} % of {:.2} Hz) **{s:.3} s** after the drop",
                STOP_FRACTION * 100.0,
                r.plan.speed_hz
            ),
            None => format!(
                "**Did not stop within {:.3} s**: {:.3} Hz at the end (from {:.3} Hz at the drop)",
                r.plan.duration_s, c.speed_at_end_hz, c.speed_at_drop_hz
            ),
        },
        c.deceleration_rad_s2,
        c.deceleration_rad_s2 / std::f64::consts::TAU,
        c.deceleration_from_torque_rad_s2,
        c.deceleration_bound_rad_s2,
    );
    md += "Pictures: drop-speed.png (speed), drop-contact.png (normal forces), drop-orbit.png \
           (orbits at the sensors after the drop, with the clearance circle). The telemetry (one \
           row per step) is telemetry.csv; the per-catcher figures are in drop.csv.\n";
    md
}
