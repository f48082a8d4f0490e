//! The plant of a rig as an FMI 3.0 co-simulation FMU, for control engineers' own tools
//! (FMPy, Simulink, OpenModelica): [`layout`] derives the variables from the rig,
//! [`instance`] is one instance (state machine, parameters, inputs, the `amb-core` plant
//! step), [`fmi3`] the C entry points of the shared library ([`fmi2`] those of FMI 2.0,
//! for the tools that import only 2.0), and [`package`] writes the
//! `.fmu` archive (`amb-hil fmu`). The step is `Plant::step` as `amb-hil simulate` runs it,
//! built by the same assembly (`amb_rig::assembly::build_plant`), so the two agree bit for bit.

pub mod fmi2;
pub mod fmi3;
pub mod instance;
pub mod layout;
pub mod package;
