//! The interface version: one source for the DBCs' `VERSION`, the interface control document
//! and `EMU_STATUS` page 4 (`InterfaceMajor`, `InterfaceMinor`). The major changes when a
//! frame's layout or meaning changes so that a client written for another major cannot work;
//! the minor when something is added that a client of the same major may ignore
//! (`docs/interface.md`, "Versions": the policy and the changelog).

/// A major.minor interface version.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InterfaceVersion {
    /// Incompatible changes.
    pub major: u32,
    /// Compatible additions.
    pub minor: u32,
}

/// The version this build speaks.
pub const INTERFACE: InterfaceVersion = InterfaceVersion { major: 2, minor: 0 };

impl InterfaceVersion {
    /// The DBC `VERSION` string of the shipped databases: `amb-hil interface 2.0`.
    pub fn dbc_version(&self) -> String {
        format!("amb-hil interface {}.{}", self.major, self.minor)
    }

    /// Whether a controller that says it is written for `major` is served: its major is this
    /// one's, or 0 (not said: a client of interface 1, which had no such signal).
    pub fn serves(&self, major: u32) -> bool {
        major == 0 || major == self.major
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_controller_of_this_major_or_none_is_served() {
        assert!(INTERFACE.serves(0));
        assert!(INTERFACE.serves(INTERFACE.major));
        assert!(!INTERFACE.serves(INTERFACE.major + 1));
        assert!(!INTERFACE.serves(1));
        assert_eq!(INTERFACE.dbc_version(), "amb-hil interface 2.0");
    }
}
