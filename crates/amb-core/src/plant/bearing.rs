//! Bearings of the plant. The modal basis holds the assigned stiffness k_a at every bearing
//! (a device of the basis only), so each bearing first adds back +k_a·x_b; then
//! an AMB applies its electromagnet forces from the actual coil currents, and a linear bearing
//! its spring–damper −k·x − c·ẋ. With no coil current an AMB rotor is thus free.

use super::amb::Electromagnet;

/// What sits at a bearing cross-section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BearingKind {
    /// Active magnetic bearing: a differential electromagnet pair per axis (x, y).
    Amb(Electromagnet),
    /// Linear spring–damper (validation runs, conventional bearings).
    Linear {
        /// Stiffness k, N/m.
        stiffness_n_per_m: f64,
        /// Damping c, N·s/m.
        damping_n_s_per_m: f64,
    },
}

/// One bearing as the plant sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct BearingConfig {
    /// Name of the bearing station in the modal model.
    pub name: String,
    /// Assigned stiffness of the basis at this bearing, N/m.
    pub assigned_stiffness_n_per_m: f64,
    /// The device.
    pub kind: BearingKind,
}
