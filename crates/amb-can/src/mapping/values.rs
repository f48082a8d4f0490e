//! The values of one period each way, in SI units, and the one place that says which field a
//! quantity reads or writes ([`Side::get`], [`Side::set`]: exhaustive matches over the
//! direction's quantity enum).

use std::f64::consts::TAU;

use super::quantity::{CtrlQuantity, EmuQuantity, Quantity};
use amb_core::plant::sensor::Reading;

/// The values of one side of the link: what one end sends and the other end decodes.
pub trait Side {
    /// The quantities of this direction.
    type Q: Copy + PartialEq + std::fmt::Debug;
    /// This direction's quantity, if `q` is one.
    fn quantity(q: Quantity) -> Option<Self::Q>;
    /// Whether `q` marks the loop frame (sent once per period and answered).
    fn is_loop(q: Self::Q) -> bool;
    /// The SI value of `q` for a signal of `bits` bits (counts wrap or saturate to it).
    fn get(&self, q: Self::Q, bits: u32) -> f64;
    /// Stores a decoded, finite SI value of `q`.
    fn set(&mut self, q: Self::Q, x: f64);
}

fn low_mask(bits: u32) -> u64 {
    u64::MAX >> (64 - bits.clamp(1, 64))
}

/// A count saturated to what `bits` can hold.
fn saturate(n: u64, bits: u32) -> f64 {
    n.min(low_mask(bits)) as f64
}

/// What the emulator sends in one period, in SI units. Sized once by [`EmulatorValues::new`];
/// the runtime overwrites it in place.
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatorValues {
    /// Per sensor: x then y displacement reading, m.
    pub displacement_m: Box<[f64]>,
    /// Per AMB axis (bearing-major, x then y): measured control current (i₊ − i₋)/2, A.
    pub control_current_a: Box<[f64]>,
    /// Rotor speed, Hz.
    pub speed_hz: f64,
    /// Rotor angle, rad, in [0, 2π).
    pub angle_rad: f64,
    /// Plant step number.
    pub step: u64,
    /// Bit k = touchdown bearing k in contact.
    pub touchdown_mask: u32,
    /// Emulator fault flags (`FaultFlags` bits; 0 = none).
    pub fault_flags: u32,
    /// What the supervision decided (`SupervisorState` code).
    pub supervisor: u32,
    /// Why the last trip happened (`TripCause` code, 0 = none).
    pub trip_cause: u32,
    /// Trips since start.
    pub trips: u64,
    /// Configured loop rate, Hz.
    pub loop_rate_hz: f64,
    /// Overruns since start.
    pub overruns: u64,
    /// Largest wake-up latency since the previous status frame, s.
    pub max_jitter_s: f64,
    /// Received frames rejected (kind, length, CRC) since start.
    pub bad_frames: u64,
    /// Repeated or out-of-sequence command counters since start.
    pub counter_errors: u64,
    /// Frames the kernel dropped from the receive queue since start.
    pub rx_dropped: u64,
    /// Bit k = fault k of the scenario active.
    pub faults_active: u32,
    /// Periods whose commands asked a coil for a current the amplifier cannot give.
    pub commands_out_of_range: u64,
    /// The interface version spoken ([`crate::version::INTERFACE`] when the emulator sends).
    pub interface: crate::version::InterfaceVersion,
}

impl EmulatorValues {
    /// Zeroed values for `sensors` sensors and `axes` AMB axes.
    pub fn new(sensors: usize, axes: usize) -> Self {
        EmulatorValues {
            displacement_m: vec![0.0; 2 * sensors].into(),
            control_current_a: vec![0.0; axes].into(),
            speed_hz: 0.0,
            angle_rad: 0.0,
            step: 0,
            touchdown_mask: 0,
            fault_flags: 0,
            supervisor: 0,
            trip_cause: 0,
            trips: 0,
            loop_rate_hz: 0.0,
            overruns: 0,
            max_jitter_s: 0.0,
            bad_frames: 0,
            counter_errors: 0,
            rx_dropped: 0,
            faults_active: 0,
            commands_out_of_range: 0,
            interface: crate::version::INTERFACE,
        }
    }

    /// Fills the plant part: `displacement` per sensor x then y (`Outputs::displacement`),
    /// `coil_current` per AMB axis + coil then − coil (`Outputs::coil_current`), speed in
    /// rad/s, angle in rad (any turn count: wrapped to [0, 2π)). Extra or missing entries are
    /// ignored / left as they were.
    pub fn fill_plant(
        &mut self,
        displacement: &[Reading],
        coil_current: &[Reading],
        speed_rad_s: f64,
        angle_rad: f64,
        step: u64,
    ) {
        for (d, r) in self.displacement_m.iter_mut().zip(displacement) {
            *d = r.value;
        }
        for (c, pair) in self
            .control_current_a
            .iter_mut()
            .zip(coil_current.chunks_exact(2))
        {
            *c = 0.5 * (pair[0].value - pair[1].value);
        }
        self.speed_hz = speed_rad_s / TAU;
        self.angle_rad = angle_rad.rem_euclid(TAU);
        if self.angle_rad >= TAU {
            self.angle_rad = 0.0;
        }
        self.step = step;
    }
}

impl Side for EmulatorValues {
    type Q = EmuQuantity;

    fn quantity(q: Quantity) -> Option<EmuQuantity> {
        match q {
            Quantity::Emu(q) => Some(q),
            Quantity::Ctrl(_) => None,
        }
    }

    fn is_loop(q: EmuQuantity) -> bool {
        matches!(q, EmuQuantity::SensorX(_) | EmuQuantity::SensorY(_))
    }

    fn get(&self, q: EmuQuantity, bits: u32) -> f64 {
        use EmuQuantity as E;
        match q {
            E::SensorX(s) => self.displacement_m[2 * s],
            E::SensorY(s) => self.displacement_m[2 * s + 1],
            E::CoilCurrent(a) => self.control_current_a[a],
            E::RotorSpeedHz => self.speed_hz,
            E::RotorAngle => self.angle_rad,
            E::Step => (self.step & low_mask(bits)) as f64,
            E::Touchdown => f64::from(self.touchdown_mask),
            E::Fault if bits == 1 => f64::from(self.fault_flags != 0),
            E::Fault => (u64::from(self.fault_flags) & low_mask(bits)) as f64,
            E::Supervisor => f64::from(self.supervisor),
            E::TripCause => f64::from(self.trip_cause),
            E::Trips => saturate(self.trips, bits),
            E::LoopRateHz => self.loop_rate_hz,
            E::Overruns => saturate(self.overruns, bits),
            E::MaxJitter => self.max_jitter_s,
            E::BadFrames => saturate(self.bad_frames, bits),
            E::CounterErrors => saturate(self.counter_errors, bits),
            E::RxDropped => saturate(self.rx_dropped, bits),
            E::FaultsActive => (u64::from(self.faults_active) & low_mask(bits)) as f64,
            E::CommandsOutOfRange => saturate(self.commands_out_of_range, bits),
            E::InterfaceMajor => f64::from(self.interface.major),
            E::InterfaceMinor => f64::from(self.interface.minor),
        }
    }

    fn set(&mut self, q: EmuQuantity, x: f64) {
        use EmuQuantity as E;
        match q {
            E::SensorX(s) => self.displacement_m[2 * s] = x,
            E::SensorY(s) => self.displacement_m[2 * s + 1] = x,
            E::CoilCurrent(a) => self.control_current_a[a] = x,
            E::RotorSpeedHz => self.speed_hz = x,
            E::RotorAngle => self.angle_rad = x,
            E::Step => self.step = x as u64,
            E::Touchdown => self.touchdown_mask = x as u32,
            E::Fault => self.fault_flags = x as u32,
            E::Supervisor => self.supervisor = x as u32,
            E::TripCause => self.trip_cause = x as u32,
            E::Trips => self.trips = x as u64,
            E::LoopRateHz => self.loop_rate_hz = x,
            E::Overruns => self.overruns = x as u64,
            E::MaxJitter => self.max_jitter_s = x,
            E::BadFrames => self.bad_frames = x as u64,
            E::CounterErrors => self.counter_errors = x as u64,
            E::RxDropped => self.rx_dropped = x as u64,
            E::FaultsActive => self.faults_active = x as u32,
            E::CommandsOutOfRange => self.commands_out_of_range = x as u64,
            E::InterfaceMajor => self.interface.major = x as u32,
            E::InterfaceMinor => self.interface.minor = x as u32,
        }
    }
}

/// The newest command values received from the controller, in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerCommands {
    /// Per AMB axis (bearing-major, x then y): commanded control current, A.
    pub control_a: Box<[f64]>,
    /// Per bearing: commanded bias current, A (0 until received).
    pub bias_a: Box<[f64]>,
    /// Drive speed command, Hz.
    pub speed_command_hz: f64,
    /// Drive enable.
    pub drive_enable: bool,
    /// Controller state.
    pub ctrl_state: u32,
    /// Controller fault flags.
    pub ctrl_fault: u32,
    /// The loop rate the controller says it is designed for, Hz (0: not said).
    pub loop_rate_hz: f64,
    /// The interface major the controller says it is written for (0: not said).
    pub interface_major: u32,
}

impl ControllerCommands {
    /// Zero commands for `bearings` AMB bearings.
    pub fn new(bearings: usize) -> Self {
        ControllerCommands {
            control_a: vec![0.0; 2 * bearings].into(),
            bias_a: vec![0.0; bearings].into(),
            speed_command_hz: 0.0,
            drive_enable: false,
            ctrl_state: 0,
            ctrl_fault: 0,
            loop_rate_hz: 0.0,
            interface_major: 0,
        }
    }

    /// Writes the plant input per axis: bias of the axis's bearing, control current.
    pub fn axis_commands(&self, out: &mut [amb_core::plant::AxisCommand]) {
        for (a, cmd) in out.iter_mut().enumerate().take(self.control_a.len()) {
            cmd.control_a = self.control_a[a];
            cmd.bias_a = self.bias_a[a / 2];
        }
    }

    /// Drive speed command, rad/s (0 when the drive is disabled).
    pub fn speed_command_rad_s(&self) -> f64 {
        if self.drive_enable {
            self.speed_command_hz * TAU
        } else {
            0.0
        }
    }
}

impl Side for ControllerCommands {
    type Q = CtrlQuantity;

    fn quantity(q: Quantity) -> Option<CtrlQuantity> {
        match q {
            Quantity::Ctrl(q) => Some(q),
            Quantity::Emu(_) => None,
        }
    }

    fn is_loop(q: CtrlQuantity) -> bool {
        matches!(q, CtrlQuantity::CoilCommand(_))
    }

    fn get(&self, q: CtrlQuantity, _bits: u32) -> f64 {
        use CtrlQuantity as C;
        match q {
            C::CoilCommand(a) => self.control_a[a],
            C::Bias(b) => self.bias_a[b],
            C::SpeedCommandHz => self.speed_command_hz,
            C::DriveEnable => f64::from(u8::from(self.drive_enable)),
            C::CtrlState => f64::from(self.ctrl_state),
            C::CtrlFault => f64::from(self.ctrl_fault),
            C::LoopRateHz => self.loop_rate_hz,
            C::InterfaceMajor => f64::from(self.interface_major),
        }
    }

    fn set(&mut self, q: CtrlQuantity, x: f64) {
        use CtrlQuantity as C;
        match q {
            C::CoilCommand(a) => self.control_a[a] = x,
            C::Bias(b) => self.bias_a[b] = x,
            C::SpeedCommandHz => self.speed_command_hz = x,
            C::DriveEnable => self.drive_enable = x != 0.0,
            C::CtrlState => self.ctrl_state = x as u32,
            C::CtrlFault => self.ctrl_fault = x as u32,
            C::LoopRateHz => self.loop_rate_hz = x,
            C::InterfaceMajor => self.interface_major = x as u32,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every quantity reads back what was stored (set → get), counts saturate to the width.
    #[test]
    fn set_then_get_round_trips_every_quantity() {
        let mut v = EmulatorValues::new(2, 4);
        for (i, q) in EmuQuantity::all(2, 2).into_iter().enumerate() {
            let x = (i + 1) as f64;
            v.set(q, x);
            let bits = if q == EmuQuantity::Fault { 8 } else { 32 };
            assert_eq!(v.get(q, bits), x, "{q:?}");
        }
        v.overruns = 70_000;
        assert_eq!(v.get(EmuQuantity::Overruns, 16), 65_535.0);
        v.fault_flags = 0x12;
        assert_eq!(v.get(EmuQuantity::Fault, 1), 1.0);
        let mut c = ControllerCommands::new(2);
        for (i, q) in CtrlQuantity::all(2).into_iter().enumerate() {
            let x = if q == CtrlQuantity::DriveEnable {
                1.0
            } else {
                (i + 1) as f64
            };
            c.set(q, x);
            assert_eq!(c.get(q, 32), x, "{q:?}");
        }
    }
}
