//! The rotor model of the paper's section II: a series of homogeneous cylinder segments joined
//! by rigid couplings or flexible clutches, bending as Timoshenko beams ([`fe`]), reduced to
//! the lowest eigenmodes on the assigned AMB stiffness ([`modal`]), with the Campbell diagram
//! of the gyroscopic modal model ([`campbell`]).
//!
//! Everything here is built once at start-up from a validated [`RotorSpec`]; nothing in this
//! module runs inside the plant step. Pure computation: no I/O.

pub mod campbell;
pub mod fe;
pub mod modal;

pub use campbell::{campbell, CampbellPoint};
pub use fe::FeModel;
pub use modal::{ModalModel, ModeKind, Station, StationKind};

/// Direction of the rotor axis: gravity acts transversely only on a horizontal rotor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Orientation {
    /// Axis vertical: gravity is axial, no static lateral load.
    Vertical,
    /// Axis horizontal: gravity acts along −y of the fixed frame.
    Horizontal,
}

/// Isotropic linear-elastic material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Young's modulus E, Pa.
    pub youngs_modulus_pa: f64,
    /// Shear modulus G, Pa.
    pub shear_modulus_pa: f64,
    /// Density ρ, kg/m³.
    pub density_kg_per_m3: f64,
    /// Poisson's ratio ν (used in the Timoshenko shear coefficient).
    pub poisson_ratio: f64,
}

impl Material {
    /// Structural steel: E = 210 GPa, ν = 0.3, ρ = 7850 kg/m³.
    pub const STEEL: Material = Material {
        youngs_modulus_pa: 2.1e11,
        shear_modulus_pa: 2.1e11 / (2.0 * 1.3),
        density_kg_per_m3: 7850.0,
        poisson_ratio: 0.3,
    };
}

/// The joint from one segment to the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Joint {
    /// Rigid coupling: the two segments share a node.
    Rigid,
    /// Flexible clutch: two nodes at the same axial position joined by springs.
    Clutch {
        /// Spring between the two lateral displacements, N/m.
        lateral_stiffness_n_per_m: f64,
        /// Spring between the two slopes, N·m/rad.
        angular_stiffness_nm_per_rad: f64,
    },
}

/// One homogeneous cylinder part of the rotor.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Axial length, m.
    pub length_m: f64,
    /// Outer diameter, m.
    pub outer_diameter_m: f64,
    /// Inner (bore) diameter, m; 0 for a solid shaft.
    pub inner_diameter_m: f64,
    /// Number of equal Timoshenko elements before station nodes are inserted.
    pub elements: usize,
    /// Material of this segment.
    pub material: Material,
    /// Joint to the next segment (ignored on the last one).
    pub joint: Joint,
}

/// A rigid disk (impeller, generator core, thrust collar…) lumped at a node.
#[derive(Debug, Clone, PartialEq)]
pub struct Disk {
    /// Name, for tables and telemetry.
    pub name: String,
    /// Axial position from the first end, m.
    pub position_m: f64,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Polar moment of inertia about the spin axis, kg·m².
    pub polar_inertia_kg_m2: f64,
    /// Diametral (transverse) moment of inertia, kg·m².
    pub diametral_inertia_kg_m2: f64,
}

/// A support at which the stiffness of the modal basis is assigned (an AMB cross-section).
#[derive(Debug, Clone, PartialEq)]
pub struct Support {
    /// Name of the bearing.
    pub name: String,
    /// Axial position, m.
    pub position_m: f64,
    /// Assigned isotropic stiffness, N/m.
    pub assigned_stiffness_n_per_m: f64,
}

/// A named axial position at which the plant needs mode values (sensor, force station…).
#[derive(Debug, Clone, PartialEq)]
pub struct StationSpec {
    /// Name (unique within its kind).
    pub name: String,
    /// What the station is.
    pub kind: StationKind,
    /// Axial position, m.
    pub position_m: f64,
}

/// Everything needed to build the rotor model, validated by the configuration layer.
#[derive(Debug, Clone, PartialEq)]
pub struct RotorSpec {
    /// Direction of the rotor axis.
    pub orientation: Orientation,
    /// Segments from the first end (z = 0) on.
    pub segments: Vec<Segment>,
    /// Rigid disks.
    pub disks: Vec<Disk>,
    /// Supports with the assigned stiffness (the AMB cross-sections).
    pub supports: Vec<Support>,
    /// Further stations (sensors, unbalances, force stations).
    pub stations: Vec<StationSpec>,
}

impl RotorSpec {
    /// Total length, m.
    pub fn length_m(&self) -> f64 {
        self.segments.iter().map(|s| s.length_m).sum()
    }
}

/// Timoshenko shear coefficient κ of a hollow circular section (Cowper 1966):
/// κ = 6(1+ν)(1+r²)² / ((7+6ν)(1+r²)² + (20+12ν)r²), r = d_i/d_o.
pub fn shear_coefficient(poisson_ratio: f64, outer_diameter_m: f64, inner_diameter_m: f64) -> f64 {
    let nu = poisson_ratio;
    let r = inner_diameter_m / outer_diameter_m;
    let a = (1.0 + r * r).powi(2);
    6.0 * (1.0 + nu) * a / ((7.0 + 6.0 * nu) * a + (20.0 + 12.0 * nu) * r * r)
}
