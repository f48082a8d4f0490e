//! One decentralized AMB axis controller: measured displacement → notches → velocity filter
//! and integrator → control law → control current.

use super::filter::{Notch, NotchSpec, VelocityFilter};
use super::inverse::ForceInverse;
use crate::plant::amb::Electromagnet;

/// The law of one axis with its gains resolved (defaults filled in).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AxisLaw {
    /// Desired force f_d = −(k·x + c·v + k_I·∫x dt), made by the inverse force law.
    Linear {
        /// k, N/m.
        stiffness_n_per_m: f64,
        /// c, N·s/m.
        damping_n_s_per_m: f64,
        /// k_I, N/(m·s).
        integral_n_per_m_s: f64,
    },
    /// Control current i_c = −(K_p·x + K_i·∫x dt + K_d·v).
    Pid {
        /// K_p, A/m.
        proportional_a_per_m: f64,
        /// K_i, A/(m·s).
        integral_a_per_m_s: f64,
        /// K_d, A·s/m.
        derivative_a_s_per_m: f64,
    },
}

/// State and constants of one axis. [`AxisController::update`] allocates nothing.
#[derive(Debug, Clone)]
pub struct AxisController {
    law: AxisLaw,
    inverse: ForceInverse,
    step_s: f64,
    notches: Box<[Notch]>,
    velocity: VelocityFilter,
    /// Integral term in the law's output unit (N for linear, A for PID), already × gain.
    integral: f64,
    /// Bound of |integral| (the actuator's reach: largest force, or largest control current
    /// at the nominal bias).
    integral_limit: f64,
    /// Saturation of the last output (+1, −1, 0): conditional-integration anti-windup.
    last_saturated: i8,
    primed: bool,
}

impl AxisController {
    /// An axis with law `law` on electromagnet `magnet`, sampled every `step_s`, velocity
    /// cutoff `velocity_cutoff_hz` and the notches `notches` on the measured signal.
    pub fn new(
        law: AxisLaw,
        magnet: &Electromagnet,
        step_s: f64,
        velocity_cutoff_hz: f64,
        notches: &[NotchSpec],
    ) -> Self {
        let inverse = ForceInverse::new(magnet);
        let integral_limit = match law {
            AxisLaw::Linear { .. } => inverse.force_limit_n(0.0, 1.0),
            AxisLaw::Pid { .. } => magnet.max_current_a,
        };
        AxisController {
            law,
            inverse,
            step_s,
            notches: notches.iter().map(|n| Notch::new(n, step_s)).collect(),
            velocity: VelocityFilter::new(step_s, velocity_cutoff_hz),
            integral: 0.0,
            integral_limit,
            last_saturated: 0,
            primed: false,
        }
    }

    /// The law.
    pub fn law(&self) -> AxisLaw {
        self.law
    }

    /// The integral term now (N for the linear law, A for PID).
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// Forgets filters and integrator.
    pub fn reset(&mut self) {
        self.velocity.reset();
        self.integral = 0.0;
        self.last_saturated = 0;
        self.primed = false;
    }

    /// Control current for the newest sample `measured_m` at bias `bias_a`, A, within
    /// ±(i_max − bias).
    #[inline]
    pub fn update(&mut self, measured_m: f64, bias_a: f64) -> f64 {
        if !self.primed {
            self.primed = true;
            for n in self.notches.iter_mut() {
                n.settle_at(measured_m);
            }
        }
        let mut x = measured_m;
        for n in self.notches.iter_mut() {
            x = n.update(x);
        }
        let v = self.velocity.update(x);
        // Conditional integration: do not integrate further into a saturated output.
        let gain = match self.law {
            AxisLaw::Linear {
                integral_n_per_m_s, ..
            } => integral_n_per_m_s,
            AxisLaw::Pid {
                integral_a_per_m_s, ..
            } => integral_a_per_m_s,
        };
        let d_integral = gain * x * self.step_s;
        // The output moves by −d_integral; skip if that deepens the last saturation.
        let deepens = (self.last_saturated > 0 && d_integral < 0.0)
            || (self.last_saturated < 0 && d_integral > 0.0);
        if !deepens {
            self.integral =
                (self.integral + d_integral).clamp(-self.integral_limit, self.integral_limit);
        }
        let (control, saturated) = match self.law {
            AxisLaw::Linear {
                stiffness_n_per_m,
                damping_n_s_per_m,
                ..
            } => {
                let f = -(stiffness_n_per_m * x + damping_n_s_per_m * v + self.integral);
                let c = self.inverse.control_current(f, x, bias_a);
                (c.control_a, c.saturated)
            }
            AxisLaw::Pid {
                proportional_a_per_m,
                derivative_a_s_per_m,
                ..
            } => {
                let i = -(proportional_a_per_m * x + derivative_a_s_per_m * v + self.integral);
                let lim = self.inverse.control_limit_a(bias_a);
                if i > lim {
                    (lim, 1)
                } else if i < -lim {
                    (-lim, -1)
                } else {
                    (i, 0)
                }
            }
        };
        self.last_saturated = saturated;
        control
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn magnet() -> Electromagnet {
        super::super::TEST_MAGNET
    }

    /// Linear law, static: the force the plant law makes from the output current at the
    /// measured displacement is −k·x (velocity 0 for a held displacement).
    #[test]
    fn linear_law_makes_a_linear_force() {
        let m = magnet();
        let k = 6.37e5;
        for x in [-2e-4, -1e-5, 3e-6, 1.2e-4] {
            let mut axis = AxisController::new(
                AxisLaw::Linear {
                    stiffness_n_per_m: k,
                    damping_n_s_per_m: 3000.0,
                    integral_n_per_m_s: 0.0,
                },
                &m,
                1e-4,
                1000.0,
                &[],
            );
            let mut ic = 0.0;
            for _ in 0..3 {
                ic = axis.update(x, 3.0);
            }
            let f = m.force_n(3.0 + ic, 3.0 - ic, x);
            assert!((f + k * x).abs() < 1e-9 * (k * x).abs(), "x {x}: {f}");
        }
    }

    /// PID with a constant error: the integral grows by K_i·x·T per sample until the output
    /// saturates, then stops (anti-windup), and unwinds at once when the error reverses.
    #[test]
    fn pid_integral_stops_at_saturation() {
        let m = magnet();
        let (kp, ki) = (1000.0, 2e5);
        let mut axis = AxisController::new(
            AxisLaw::Pid {
                proportional_a_per_m: kp,
                integral_a_per_m_s: ki,
                derivative_a_s_per_m: 0.0,
            },
            &m,
            1e-4,
            1000.0,
            &[],
        );
        let x = 1e-3;
        let first = axis.update(x, 3.0);
        assert!((first + kp * x + ki * x * 1e-4).abs() < 1e-12);
        let mut out = 0.0;
        for _ in 0..1000 {
            out = axis.update(x, 3.0);
        }
        assert_eq!(out, -5.0, "saturated at −(i_max − i₀)");
        // The integral stopped within one sample's step of the limit: K_p·x + I ≈ 5 A.
        let i = axis.integral();
        assert!(
            i > 5.0 - kp * x && i < 5.0 - kp * x + ki * x * 1e-4 + 1e-12,
            "I = {i}"
        );
        // Reversed error: the output leaves saturation immediately.
        let back = axis.update(-x, 3.0);
        assert!(back > -5.0, "{back}");
    }
}
