//! Figures of a rig file that tests derive their bounds from.

use std::path::Path;

use amb_rig::config::load_rig;

/// The largest dead-space offset x* = k_i·D/k over the rig's AMBs, m: inside the dead space D
/// on the control-current command the coils get no control current, so the rotor rests where
/// the law's stiffness k (the linear law's, or the assigned one) outweighs the negative
/// stiffness by D's worth of force — k_i·(K_p·x − D) = k_s·x with k_i·K_p = k + k_s. Zero
/// without a dead space or without the linear law.
pub fn dead_space_offset_m(rig_path: &Path) -> f64 {
    let rig = load_rig(rig_path, &[]).unwrap();
    let plant = rig.plant_config().unwrap();
    let d = plant.amplifier.input_dead_zone_a;
    plant
        .bearings
        .iter()
        .filter_map(|b| match (b.kind, rig.controller.as_ref().map(|c| c.law)) {
            (
                amb_core::plant::bearing::BearingKind::Amb(m),
                Some(amb_core::control::Law::Linear {
                    stiffness_n_per_m, ..
                }),
            ) => Some(
                m.current_gain_n_per_a() * d
                    / stiffness_n_per_m.unwrap_or(b.assigned_stiffness_n_per_m),
            ),
            _ => None,
        })
        .fold(0.0, f64::max)
}
