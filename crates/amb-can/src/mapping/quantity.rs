//! The quantities a CAN mapping can carry: one enum per direction, so that a match over what
//! the emulator sends never has to consider what it receives, and every match is exhaustive —
//! adding a quantity is one variant here plus the compiler's list of what to fill in
//! ([`EmuQuantity::key`], [`EmuQuantity::dimension`], `EmulatorValues::get/set`, and the same
//! for [`CtrlQuantity`]).

use std::f64::consts::TAU;

/// Physical dimension of a quantity (what unit strings it accepts).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dimension {
    /// Metres: `m`, `mm`, `um` / `µm`.
    Length,
    /// Amperes: `A`, `mA`.
    Current,
    /// Rotation frequency or rate in Hz: `Hz`, `kHz`, `rpm`, `rad/s`.
    Frequency,
    /// Radians: `rad`, `deg`.
    Angle,
    /// Seconds: `s`, `ms`, `us` / `µs`.
    Time,
    /// A count, flag set or state: any unit, raw integer value.
    Count,
}

/// SI value per unit of `unit` for a quantity of `dim` (multiply a signal value by it to get
/// SI); `None` when the unit is unknown for that dimension.
pub fn unit_scale(unit: &str, dim: Dimension) -> Option<f64> {
    let u = unit.trim();
    match dim {
        Dimension::Length => match u {
            "m" => Some(1.0),
            "mm" => Some(1e-3),
            "um" | "µm" | "μm" => Some(1e-6),
            _ => None,
        },
        Dimension::Current => match u {
            "A" => Some(1.0),
            "mA" => Some(1e-3),
            _ => None,
        },
        Dimension::Frequency => match u {
            "Hz" => Some(1.0),
            "kHz" => Some(1e3),
            "rpm" => Some(1.0 / 60.0),
            "rad/s" => Some(1.0 / TAU),
            _ => None,
        },
        Dimension::Angle => match u {
            "rad" => Some(1.0),
            "deg" => Some(std::f64::consts::PI / 180.0),
            _ => None,
        },
        Dimension::Time => match u {
            "s" => Some(1.0),
            "ms" => Some(1e-3),
            "us" | "µs" | "μs" => Some(1e-6),
            _ => None,
        },
        Dimension::Count => Some(1.0),
    }
}

/// The rig's names that quantity keys refer to: sensors and bearings in file order.
#[derive(Debug, Clone, Copy)]
pub struct Names<'a> {
    /// `[[sensor]]` names.
    pub sensors: &'a [&'a str],
    /// `[[bearing]]` names (each an AMB with an x and a y axis).
    pub bearings: &'a [&'a str],
}

impl Names<'_> {
    fn sensor(&self, n: &str) -> Result<usize, String> {
        self.sensors
            .iter()
            .position(|s| *s == n)
            .ok_or_else(|| format!("no [[sensor]] named `{n}`"))
    }

    fn bearing(&self, n: &str) -> Result<usize, String> {
        self.bearings
            .iter()
            .position(|s| *s == n)
            .ok_or_else(|| format!("no [[bearing]] named `{n}`"))
    }

    fn axis(&self, b: &str, a: &str) -> Result<usize, String> {
        let b = self.bearing(b)?;
        match a {
            "x" => Ok(2 * b),
            "y" => Ok(2 * b + 1),
            _ => Err(format!("axis `{a}` is not `x` or `y`")),
        }
    }

    fn axis_key(&self, a: usize) -> (&str, &str) {
        (self.bearings[a / 2], if a % 2 == 0 { "x" } else { "y" })
    }
}

/// What the emulator sends to the controller. Indices refer to the rig: sensors and bearings
/// in file order; AMB axis `2·bearing + (0 for x, 1 for y)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EmuQuantity {
    /// `sensor.<s>.x`: displacement reading, m.
    SensorX(usize),
    /// `sensor.<s>.y`: displacement reading, m.
    SensorY(usize),
    /// `coil.<b>.x|y.current`: measured control current (i₊ − i₋)/2 of an axis, A.
    CoilCurrent(usize),
    /// `rotor.speed_hz`: rotor speed, Hz.
    RotorSpeedHz,
    /// `rotor.angle`: rotor angle from the keyphasor mark, rad, in [0, 2π).
    RotorAngle,
    /// `status.step`: plant step number (wrapped to the signal's width).
    Step,
    /// `status.touchdown`: bit k = touchdown bearing k in contact.
    Touchdown,
    /// `status.fault`: emulator fault flags (`FaultFlags` bits; a 1-bit signal gets "any").
    Fault,
    /// `status.supervisor`: what the supervision decided (`SupervisorState` codes).
    Supervisor,
    /// `status.trip_cause`: why the last trip happened (`TripCause` codes; 0 = none).
    TripCause,
    /// `status.trips`: watchdog and heartbeat trips since start (saturating).
    Trips,
    /// `status.loop_rate_hz`: the configured loop rate, Hz.
    LoopRateHz,
    /// `status.overruns`: periods whose work ended after the next deadline (saturating).
    Overruns,
    /// `status.max_jitter`: largest wake-up latency since the previous frame of the message, s.
    MaxJitter,
    /// `status.bad_frames`: received frames rejected (kind, length, CRC), saturating.
    BadFrames,
    /// `status.counter_errors`: repeated or out-of-sequence command counters, saturating.
    CounterErrors,
    /// `status.rx_dropped`: frames the kernel dropped from the receive queue, saturating.
    RxDropped,
    /// `status.faults_active`: bit k = fault k of the scenario is active.
    FaultsActive,
    /// `status.commands_out_of_range`: periods whose commands asked a coil for a current
    /// outside 0 … the amplifier's limit (saturating).
    CommandsOutOfRange,
    /// `status.interface_major`: the interface version this emulator speaks, major.
    InterfaceMajor,
    /// `status.interface_minor`: the interface version this emulator speaks, minor.
    InterfaceMinor,
}

/// What the controller sends to the emulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CtrlQuantity {
    /// `coil.<b>.x|y.command`: commanded control current of an axis, A.
    CoilCommand(usize),
    /// `coil.<b>.bias`: commanded bias current of a bearing's coils, A.
    Bias(usize),
    /// `drive.speed_command_hz`: drive speed command, Hz.
    SpeedCommandHz,
    /// `drive.enable`: drive enable (non-zero = on).
    DriveEnable,
    /// `ctrl.state`: controller state (0 init, 1 lift-off, 2 levitating, 3 landing, 4 fault).
    CtrlState,
    /// `ctrl.fault`: controller fault flags.
    CtrlFault,
    /// `ctrl.loop_rate_hz`: the loop rate the controller is designed for, Hz (0: not said).
    LoopRateHz,
    /// `ctrl.interface_major`: the interface major the controller is written for (0: not said).
    InterfaceMajor,
}

/// A quantity of either direction, as a mapping key names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Sent by the emulator.
    Emu(EmuQuantity),
    /// Sent by the controller.
    Ctrl(CtrlQuantity),
}

/// Every key form, for the error message of an unknown key.
const KEY_FORMS: &str = "sensor.<s>.x|y, coil.<b>.x|y.current, coil.<b>.x|y.command, \
    coil.<b>.bias, rotor.speed_hz, rotor.angle, status.step|touchdown|fault|supervisor|\
    trip_cause|trips|loop_rate_hz|overruns|max_jitter|bad_frames|counter_errors|rx_dropped|\
    faults_active|commands_out_of_range|interface_major|interface_minor, \
    drive.speed_command_hz|enable, ctrl.state|fault|loop_rate_hz|interface_major";

impl Quantity {
    /// Parses a mapping key against the rig's names.
    pub fn parse(key: &str, names: Names) -> Result<Quantity, String> {
        let parts: Vec<&str> = key.split('.').collect();
        use CtrlQuantity as C;
        use EmuQuantity as E;
        Ok(match parts.as_slice() {
            ["sensor", s, "x"] => Quantity::Emu(E::SensorX(names.sensor(s)?)),
            ["sensor", s, "y"] => Quantity::Emu(E::SensorY(names.sensor(s)?)),
            ["coil", b, a, "current"] => Quantity::Emu(E::CoilCurrent(names.axis(b, a)?)),
            ["coil", b, a, "command"] => Quantity::Ctrl(C::CoilCommand(names.axis(b, a)?)),
            ["coil", b, "bias"] => Quantity::Ctrl(C::Bias(names.bearing(b)?)),
            ["rotor", "speed_hz"] => Quantity::Emu(E::RotorSpeedHz),
            ["rotor", "angle"] => Quantity::Emu(E::RotorAngle),
            ["status", s] => Quantity::Emu(match *s {
                "step" => E::Step,
                "touchdown" => E::Touchdown,
                "fault" => E::Fault,
                "supervisor" => E::Supervisor,
                "trip_cause" => E::TripCause,
                "trips" => E::Trips,
                "loop_rate_hz" => E::LoopRateHz,
                "overruns" => E::Overruns,
                "max_jitter" => E::MaxJitter,
                "bad_frames" => E::BadFrames,
                "counter_errors" => E::CounterErrors,
                "rx_dropped" => E::RxDropped,
                "faults_active" => E::FaultsActive,
                "commands_out_of_range" => E::CommandsOutOfRange,
                "interface_major" => E::InterfaceMajor,
                "interface_minor" => E::InterfaceMinor,
                _ => return Err(format!("`{key}` is not a mappable quantity ({KEY_FORMS})")),
            }),
            ["drive", "speed_command_hz"] => Quantity::Ctrl(C::SpeedCommandHz),
            ["drive", "enable"] => Quantity::Ctrl(C::DriveEnable),
            ["ctrl", "state"] => Quantity::Ctrl(C::CtrlState),
            ["ctrl", "fault"] => Quantity::Ctrl(C::CtrlFault),
            ["ctrl", "loop_rate_hz"] => Quantity::Ctrl(C::LoopRateHz),
            ["ctrl", "interface_major"] => Quantity::Ctrl(C::InterfaceMajor),
            _ => return Err(format!("`{key}` is not a mappable quantity ({KEY_FORMS})")),
        })
    }

    /// The mapping key, with the rig's names.
    pub fn key(&self, names: Names) -> String {
        match self {
            Quantity::Emu(q) => q.key(names),
            Quantity::Ctrl(q) => q.key(names),
        }
    }

    /// Its physical dimension.
    pub fn dimension(&self) -> Dimension {
        match self {
            Quantity::Emu(q) => q.dimension(),
            Quantity::Ctrl(q) => q.dimension(),
        }
    }
}

impl EmuQuantity {
    /// The mapping key, with the rig's names.
    pub fn key(&self, names: Names) -> String {
        use EmuQuantity as E;
        match *self {
            E::SensorX(s) => format!("sensor.{}.x", names.sensors[s]),
            E::SensorY(s) => format!("sensor.{}.y", names.sensors[s]),
            E::CoilCurrent(a) => {
                let (b, xy) = names.axis_key(a);
                format!("coil.{b}.{xy}.current")
            }
            E::RotorSpeedHz => "rotor.speed_hz".into(),
            E::RotorAngle => "rotor.angle".into(),
            E::Step => "status.step".into(),
            E::Touchdown => "status.touchdown".into(),
            E::Fault => "status.fault".into(),
            E::Supervisor => "status.supervisor".into(),
            E::TripCause => "status.trip_cause".into(),
            E::Trips => "status.trips".into(),
            E::LoopRateHz => "status.loop_rate_hz".into(),
            E::Overruns => "status.overruns".into(),
            E::MaxJitter => "status.max_jitter".into(),
            E::BadFrames => "status.bad_frames".into(),
            E::CounterErrors => "status.counter_errors".into(),
            E::RxDropped => "status.rx_dropped".into(),
            E::FaultsActive => "status.faults_active".into(),
            E::CommandsOutOfRange => "status.commands_out_of_range".into(),
            E::InterfaceMajor => "status.interface_major".into(),
            E::InterfaceMinor => "status.interface_minor".into(),
        }
    }

    /// Its physical dimension.
    pub fn dimension(&self) -> Dimension {
        use EmuQuantity as E;
        match self {
            E::SensorX(_) | E::SensorY(_) => Dimension::Length,
            E::CoilCurrent(_) => Dimension::Current,
            E::RotorSpeedHz | E::LoopRateHz => Dimension::Frequency,
            E::RotorAngle => Dimension::Angle,
            E::MaxJitter => Dimension::Time,
            E::Step
            | E::Touchdown
            | E::Fault
            | E::Supervisor
            | E::TripCause
            | E::Trips
            | E::Overruns
            | E::BadFrames
            | E::CounterErrors
            | E::RxDropped
            | E::FaultsActive
            | E::CommandsOutOfRange
            | E::InterfaceMajor
            | E::InterfaceMinor => Dimension::Count,
        }
    }

    /// Every quantity of a rig with `sensors` sensors and `bearings` AMB bearings (for tests
    /// and documentation). The match makes the compiler list a new variant here too.
    pub fn all(sensors: usize, bearings: usize) -> Vec<EmuQuantity> {
        use EmuQuantity as E;
        let mut out = Vec::new();
        let singles = [
            E::RotorSpeedHz,
            E::RotorAngle,
            E::Step,
            E::Touchdown,
            E::Fault,
            E::Supervisor,
            E::TripCause,
            E::Trips,
            E::LoopRateHz,
            E::Overruns,
            E::MaxJitter,
            E::BadFrames,
            E::CounterErrors,
            E::RxDropped,
            E::FaultsActive,
            E::CommandsOutOfRange,
            E::InterfaceMajor,
            E::InterfaceMinor,
        ];
        for q in singles
            .iter()
            .chain([E::SensorX(0), E::CoilCurrent(0)].iter())
        {
            match *q {
                E::SensorX(_) | E::SensorY(_) => {
                    for s in 0..sensors {
                        out.extend([E::SensorX(s), E::SensorY(s)]);
                    }
                }
                E::CoilCurrent(_) => out.extend((0..2 * bearings).map(E::CoilCurrent)),
                E::RotorSpeedHz
                | E::RotorAngle
                | E::Step
                | E::Touchdown
                | E::Fault
                | E::Supervisor
                | E::TripCause
                | E::Trips
                | E::LoopRateHz
                | E::Overruns
                | E::MaxJitter
                | E::BadFrames
                | E::CounterErrors
                | E::RxDropped
                | E::FaultsActive
                | E::CommandsOutOfRange
                | E::InterfaceMajor
                | E::InterfaceMinor => out.push(*q),
            }
        }
        out
    }
}

impl CtrlQuantity {
    /// The mapping key, with the rig's names.
    pub fn key(&self, names: Names) -> String {
        use CtrlQuantity as C;
        match *self {
            C::CoilCommand(a) => {
                let (b, xy) = names.axis_key(a);
                format!("coil.{b}.{xy}.command")
            }
            C::Bias(b) => format!("coil.{}.bias", names.bearings[b]),
            C::SpeedCommandHz => "drive.speed_command_hz".into(),
            C::DriveEnable => "drive.enable".into(),
            C::CtrlState => "ctrl.state".into(),
            C::CtrlFault => "ctrl.fault".into(),
            C::LoopRateHz => "ctrl.loop_rate_hz".into(),
            C::InterfaceMajor => "ctrl.interface_major".into(),
        }
    }

    /// Its physical dimension.
    pub fn dimension(&self) -> Dimension {
        use CtrlQuantity as C;
        match self {
            C::CoilCommand(_) | C::Bias(_) => Dimension::Current,
            C::SpeedCommandHz | C::LoopRateHz => Dimension::Frequency,
            C::DriveEnable | C::CtrlState | C::CtrlFault | C::InterfaceMajor => Dimension::Count,
        }
    }

    /// Every quantity of a rig with `bearings` AMB bearings (tests, documentation).
    pub fn all(bearings: usize) -> Vec<CtrlQuantity> {
        use CtrlQuantity as C;
        let mut out = Vec::new();
        for q in [
            C::CoilCommand(0),
            C::Bias(0),
            C::SpeedCommandHz,
            C::DriveEnable,
            C::CtrlState,
            C::CtrlFault,
            C::LoopRateHz,
            C::InterfaceMajor,
        ] {
            match q {
                C::CoilCommand(_) => out.extend((0..2 * bearings).map(C::CoilCommand)),
                C::Bias(_) => out.extend((0..bearings).map(C::Bias)),
                C::SpeedCommandHz
                | C::DriveEnable
                | C::CtrlState
                | C::CtrlFault
                | C::LoopRateHz
                | C::InterfaceMajor => out.push(q),
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const NAMES: Names = Names {
        sensors: &["lower", "upper"],
        bearings: &["lower", "upper"],
    };

    #[test]
    fn units() {
        assert_eq!(unit_scale("um", Dimension::Length), Some(1e-6));
        assert_eq!(unit_scale("µm", Dimension::Length), Some(1e-6));
        assert_eq!(unit_scale("mm", Dimension::Length), Some(1e-3));
        assert_eq!(unit_scale("mA", Dimension::Current), Some(1e-3));
        assert_eq!(unit_scale("rpm", Dimension::Frequency), Some(1.0 / 60.0));
        assert_eq!(unit_scale("us", Dimension::Time), Some(1e-6));
        assert_eq!(
            unit_scale("deg", Dimension::Angle),
            Some(std::f64::consts::PI / 180.0)
        );
        assert_eq!(unit_scale("A", Dimension::Length), None);
        assert_eq!(unit_scale("", Dimension::Current), None);
        assert_eq!(unit_scale("whatever", Dimension::Count), Some(1.0));
    }

    /// Every quantity of both directions: key → parse → the same quantity.
    #[test]
    fn every_key_round_trips() {
        let emu = EmuQuantity::all(2, 2);
        let ctrl = CtrlQuantity::all(2);
        assert_eq!(emu.len(), 4 + 4 + 18);
        assert_eq!(ctrl.len(), 4 + 2 + 6);
        let all = emu
            .into_iter()
            .map(Quantity::Emu)
            .chain(ctrl.into_iter().map(Quantity::Ctrl));
        for q in all {
            let key = q.key(NAMES);
            assert_eq!(Quantity::parse(&key, NAMES), Ok(q), "{key}");
        }
        assert_eq!(
            Quantity::parse("coil.upper.y.command", NAMES),
            Ok(Quantity::Ctrl(CtrlQuantity::CoilCommand(3)))
        );
        assert!(Quantity::parse("coil.upper.z.command", NAMES).is_err());
        assert!(Quantity::parse("rotor.speed", NAMES).is_err());
        assert!(Quantity::parse("status.nothing", NAMES).is_err());
        assert!(Quantity::parse("sensor.middle.x", NAMES)
            .unwrap_err()
            .contains("no [[sensor]] named `middle`"));
    }
}
