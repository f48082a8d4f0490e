//! Lift-off: the bias ramps linearly from 0 to its nominal value i₀ over a configurable time
//! while the control law acts, then stays at i₀ (centred levitation). The linear law inverts
//! the force law at the commanded bias, so it can produce its force at any bias (one coil
//! alone when the bias is small); a PID law's gain is k_i ∝ bias and grows with the ramp.

use super::Controller;

/// Where the lift-off sequence is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LiftOffPhase {
    /// Bias ramping up.
    Ramp,
    /// Bias at nominal.
    Levitating,
}

/// The bias-ramp sequence, advanced once per sample before [`Controller::update`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftOff {
    ramp_s: f64,
    step_s: f64,
    samples: u64,
}

impl LiftOff {
    /// Starts a lift-off of duration `ramp_s` (≥ 0; 0 = bias at once): sets the controller's
    /// bias to 0 and resets it (filters, integrators, delay line with zero bias).
    pub fn start(ramp_s: f64, controller: &mut Controller) -> Self {
        controller.set_bias_fraction(0.0);
        controller.reset();
        LiftOff {
            ramp_s: ramp_s.max(0.0),
            step_s: controller.step_s(),
            samples: 0,
        }
    }

    /// Time since the start, s.
    pub fn elapsed_s(&self) -> f64 {
        self.samples as f64 * self.step_s
    }

    /// Bias as a fraction of nominal now, 0 … 1.
    pub fn fraction(&self) -> f64 {
        if self.ramp_s == 0.0 {
            1.0
        } else {
            (self.elapsed_s() / self.ramp_s).min(1.0)
        }
    }

    /// The phase now.
    pub fn phase(&self) -> LiftOffPhase {
        if self.fraction() < 1.0 {
            LiftOffPhase::Ramp
        } else {
            LiftOffPhase::Levitating
        }
    }

    /// Applies this sample's bias to the controller and advances one sample; returns the
    /// bias fraction applied. The commanded bias per axis is then
    /// [`Controller::bias_a`].
    #[inline]
    pub fn advance(&mut self, controller: &mut Controller) -> f64 {
        let f = self.fraction();
        controller.set_bias_fraction(f);
        self.samples += 1;
        f
    }
}

#[cfg(test)]
mod tests {
    use super::super::{BearingSetup, ControllerConfig};
    use super::*;

    #[test]
    fn bias_ramps_linearly_then_holds() {
        let magnet = super::super::TEST_MAGNET;
        let setup = [BearingSetup {
            name: "a".into(),
            magnet,
            assigned_stiffness_n_per_m: 1e6,
            sensor: 0,
        }];
        let mut c = Controller::new(&ControllerConfig::linear(1000.0), &setup, 1, 1000.0).unwrap();
        let mut lift = LiftOff::start(0.5, &mut c);
        assert_eq!(c.bias_a(0), 0.0);
        let mut seen = Vec::new();
        for _ in 0..600 {
            lift.advance(&mut c);
            seen.push(c.bias_a(1));
        }
        assert_eq!(seen[0], 0.0);
        assert!((seen[250] - 1.5).abs() < 1e-12, "half way: {}", seen[250]);
        assert_eq!(seen[500], 3.0);
        assert_eq!(lift.phase(), LiftOffPhase::Levitating);
        assert!(seen.windows(2).all(|w| w[1] >= w[0]));
    }
}
