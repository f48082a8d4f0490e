//! The integrator's limits at a rate: what the plant warns of at start-up.

use crate::rotor::{ModalModel, StationKind};

use super::bearing::BearingKind;
use super::PlantConfig;

/// Limit of ω·h for a force that the substep treats explicitly (held over the substep at its
/// midpoint value): beyond it the coupling of that force is under-resolved.
pub const EXPLICIT_OMEGA_H_LIMIT: f64 = 0.5;

/// The integrator's limits, checked once at start-up (see ARCHITECTURE.md, "Integrator"):
/// modes are propagated exactly at any rate, but forces are held over a substep, so a mode
/// with ω_k·h > 0.5, a contact or bearing spring whose frequency on the rotor mass is that
/// fast, or a mode above the Nyquist frequency of the polling rate are reported. (The relay
/// amplifier needs no check: its switching instants are solved in closed form.)
pub(super) fn integration_warnings(
    model: &ModalModel,
    config: &PlantConfig,
    h: f64,
) -> Vec<String> {
    let mut out = Vec::new();
    for k in 0..model.modes() {
        let wh = model.omega_sq[k].sqrt() * h;
        let f = model.frequency_hz(k);
        if wh > EXPLICIT_OMEGA_H_LIMIT {
            out.push(format!(
                "mode {} ({f:.1} Hz) is fast for the {:.1} µs substep (ω·h = {wh:.2} > {EXPLICIT_OMEGA_H_LIMIT}): its forced response is under-resolved; raise [loop] substeps or keep fewer modes",
                k + 1,
                h * 1e6
            ));
        }
        if f > 0.5 * config.rate_hz {
            out.push(format!(
                "mode {} ({f:.1} Hz) lies above the Nyquist frequency of the {} Hz polling rate: the controller sees it aliased",
                k + 1,
                config.rate_hz
            ));
        }
    }
    let max_shape_sq = |kind: StationKind, name: &str| {
        model
            .station(kind, name)
            .map_or(0.0, |s| s.shape.iter().map(|p| p * p).fold(0.0, f64::max))
    };
    let mut springs: Vec<(String, f64, f64)> = config
        .touchdowns
        .iter()
        .map(|t| {
            (
                format!("touchdown at {}", t.station),
                t.element.contact_stiffness_n_per_m,
                max_shape_sq(t.kind, &t.station),
            )
        })
        .collect();
    for b in &config.bearings {
        if let BearingKind::Linear {
            stiffness_n_per_m, ..
        } = b.kind
        {
            springs.push((
                format!("linear bearing {}", b.name),
                (stiffness_n_per_m - b.assigned_stiffness_n_per_m).abs(),
                max_shape_sq(StationKind::Bearing, &b.name),
            ));
        }
    }
    for (what, k, phi2) in springs {
        let wh = (k * phi2 / model.mass_kg).sqrt() * h;
        if wh > EXPLICIT_OMEGA_H_LIMIT {
            out.push(format!("{what}: stiffness {k:e} N/m gives ω·h = {wh:.2} > {EXPLICIT_OMEGA_H_LIMIT}; raise [loop] substeps"));
        }
    }
    out
}
