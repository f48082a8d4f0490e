//! What the coils do after a trip: a stated sequence per rotor orientation, so that "safe"
//! means what a bench engineer means — the rotor lands on its touchdown bearings and the coils
//! de-energize in a known order.
//!
//! `land` (the default), in this order: the control currents go to zero at once (nothing
//! stabilizes the rotor any more); then
//! * horizontal rotor: the bias currents of all bearings ramp linearly to zero over
//!   `bias_ramp_s` — gravity lands the rotor on the touchdown bearings while the magnets
//!   weaken (no inductive kick from a current step);
//! * vertical rotor (no radial gravity): the bias is held — the biased magnets' negative
//!   stiffness pulls the rotor onto the touchdown bearings — until every touchdown bearing
//!   reports contact or `land_hold_s` has passed, then it ramps to zero over `bias_ramp_s`.
//!
//! `zero` switches every coil off at once; `hold-bias` keeps the bias and zeroes the control
//! currents for as long as the trip lasts.

use amb_core::plant::AxisCommand;
use amb_core::rotor::Orientation;

/// The safe-state policy of a trip.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SafeState {
    /// Land on the touchdown bearings, then de-energize (per orientation; see the module doc).
    Land,
    /// All coil currents zero at once.
    Zero,
    /// Control currents zero, bias kept.
    HoldBias,
}

impl std::str::FromStr for SafeState {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "land" => Ok(SafeState::Land),
            "zero" => Ok(SafeState::Zero),
            "hold-bias" => Ok(SafeState::HoldBias),
            _ => Err(format!("`{s}` is not a safe state (land, zero, hold-bias)")),
        }
    }
}

/// The sequence of one safe state on one rig, in steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafeSequence {
    /// The policy.
    pub policy: SafeState,
    /// The rotor's orientation.
    pub orientation: Orientation,
    /// Vertical `land`: longest hold of the bias before the ramp, steps.
    pub land_hold_steps: u64,
    /// `land`: duration of the bias ramp to zero, steps (0: a step).
    pub bias_ramp_steps: u64,
}

impl SafeSequence {
    /// Steps after the trip at which the `land` bias ramp starts: at once on a horizontal
    /// rotor; on a vertical one when it has landed, at the latest at the hold limit.
    fn ramp_from(&self, landed_at: Option<u64>) -> u64 {
        match self.orientation {
            Orientation::Horizontal => 0,
            Orientation::Vertical => landed_at
                .unwrap_or(self.land_hold_steps)
                .min(self.land_hold_steps),
        }
    }

    /// The coil commands `steps_in` steps after the trip: `bias_at_trip` is the bias each
    /// axis had (the last valid command); `landed_at` the step count after the trip at which
    /// every touchdown bearing first touched (vertical `land`), if it has.
    pub fn commands(
        &self,
        steps_in: u64,
        landed_at: Option<u64>,
        bias_at_trip: &[f64],
        out: &mut [AxisCommand],
    ) {
        let scale = match self.policy {
            SafeState::Zero => 0.0,
            SafeState::HoldBias => 1.0,
            SafeState::Land => {
                let ramp_from = self.ramp_from(landed_at);
                let into = steps_in.saturating_sub(ramp_from);
                if steps_in < ramp_from {
                    1.0
                } else if self.bias_ramp_steps == 0 || into >= self.bias_ramp_steps {
                    0.0
                } else {
                    1.0 - into as f64 / self.bias_ramp_steps as f64
                }
            }
        };
        for (o, b) in out.iter_mut().zip(bias_at_trip) {
            o.control_a = 0.0;
            o.bias_a = scale * b;
        }
    }

    /// Whether the sequence has reached its end state (nothing changes after this).
    pub fn finished(&self, steps_in: u64, landed_at: Option<u64>) -> bool {
        match self.policy {
            SafeState::Zero | SafeState::HoldBias => true,
            SafeState::Land => steps_in >= self.ramp_from(landed_at) + self.bias_ramp_steps,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seq(policy: SafeState, orientation: Orientation) -> SafeSequence {
        SafeSequence {
            policy,
            orientation,
            land_hold_steps: 100,
            bias_ramp_steps: 50,
        }
    }

    fn at(s: &SafeSequence, steps_in: u64, landed: Option<u64>) -> Vec<(f64, f64)> {
        let mut out = [AxisCommand {
            bias_a: 9.0,
            control_a: 9.0,
        }; 2];
        s.commands(steps_in, landed, &[2.0, 4.0], &mut out);
        out.iter().map(|a| (a.bias_a, a.control_a)).collect()
    }

    #[test]
    fn control_currents_go_to_zero_at_once_in_every_policy() {
        for p in [SafeState::Land, SafeState::Zero, SafeState::HoldBias] {
            for o in [Orientation::Horizontal, Orientation::Vertical] {
                assert!(at(&seq(p, o), 0, None).iter().all(|c| c.1 == 0.0));
            }
        }
    }

    #[test]
    fn horizontal_land_ramps_the_bias_from_the_trip() {
        let s = seq(SafeState::Land, Orientation::Horizontal);
        assert_eq!(at(&s, 0, None), vec![(2.0, 0.0), (4.0, 0.0)]);
        assert_eq!(at(&s, 25, None), vec![(1.0, 0.0), (2.0, 0.0)]);
        assert_eq!(at(&s, 50, None), vec![(0.0, 0.0), (0.0, 0.0)]);
        assert!(!s.finished(49, None) && s.finished(50, None));
    }

    #[test]
    fn vertical_land_holds_the_bias_until_landed_then_ramps() {
        let s = seq(SafeState::Land, Orientation::Vertical);
        assert_eq!(at(&s, 30, None), vec![(2.0, 0.0), (4.0, 0.0)], "held");
        // Landed 20 steps after the trip: the ramp starts there.
        assert_eq!(at(&s, 45, Some(20)), vec![(1.0, 0.0), (2.0, 0.0)]);
        assert!(s.finished(70, Some(20)));
        // Never landed: the ramp starts at the hold limit.
        assert_eq!(at(&s, 125, None), vec![(1.0, 0.0), (2.0, 0.0)]);
        assert!(!s.finished(149, None) && s.finished(150, None));
    }

    #[test]
    fn zero_and_hold_bias() {
        let z = seq(SafeState::Zero, Orientation::Vertical);
        assert_eq!(at(&z, 0, None), vec![(0.0, 0.0), (0.0, 0.0)]);
        let h = seq(SafeState::HoldBias, Orientation::Vertical);
        assert_eq!(at(&h, 1_000_000, None), vec![(2.0, 0.0), (4.0, 0.0)]);
    }

    #[test]
    fn policies_parse() {
        assert_eq!("land".parse::<SafeState>(), Ok(SafeState::Land));
        assert_eq!("zero".parse::<SafeState>(), Ok(SafeState::Zero));
        assert_eq!("hold-bias".parse::<SafeState>(), Ok(SafeState::HoldBias));
        assert!("drop".parse::<SafeState>().is_err());
    }
}
