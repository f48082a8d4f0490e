//! The core's typed error: why a rotor, modal basis, plant or controller could not be built.

/// Result alias of the core.
pub type Result<T, E = ModelError> = std::result::Result<T, E>;

/// Why the numerical model could not be built. Each variant renders as one line that says
/// which part failed and why; the shell adds the file and key where it knows them.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ModelError {
    /// The rotor's geometry or finite-element assembly (no segments, bad station).
    #[error("rotor: {0}")]
    Rotor(String),
    /// The modal basis (mass matrix not positive definite, too many modes).
    #[error("modal basis: {0}")]
    Basis(String),
    /// The plant's configuration (rate, substeps, forces that cannot be built).
    #[error("plant: {0}")]
    Plant(String),
    /// The built-in controller's configuration.
    #[error("controller: {0}")]
    Controller(String),
}
