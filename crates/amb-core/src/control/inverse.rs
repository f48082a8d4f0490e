//! Inverse of the differential electromagnet force law: the control current that makes an
//! AMB axis produce a wanted force at a given displacement and bias.
//!
//! The plant's force law (see [`crate::plant::amb`]) with coil currents i₊ = i₀ + i_c and
//! i₋ = i₀ − i_c, both clamped at 0 by the amplifier:
//!
//! `f(i_c) = k·(max(0, i₀+i_c)²/a² − max(0, i₀−i_c)²/b²)`, a = g₀ − x, b = g₀ + x.
//!
//! f is continuous and strictly increasing in i_c (for i₀ > 0 or i_c ≠ 0), so the inverse is
//! unique. Three pieces:
//!
//! * |i_c| ≤ i₀ (both coils on): multiplying out gives the quadratic
//!   `D·i_c² + 2i₀(a² + b²)·i_c + i₀²·D − f·a²b²/k = 0`, D = b² − a² = 4g₀x, whose root near
//!   the linear solution is `i_c = −2C / (B + √(B² − 4DC))` (B = 2i₀(a²+b²), C = i₀²D −
//!   f·a²b²/k): no cancellation as x → 0, where it becomes i_c = f·g₀²/(4k·i₀) = f/k_i.
//! * f above f(i₀) = k(2i₀)²/a²: only the + coil carries current, i_c = a·√(f/k) − i₀.
//! * f below f(−i₀) = −k(2i₀)²/b²: only the − coil, i_c = i₀ − b·√(−f/k).
//!
//! The result is then saturated at the coil limit, |i_c| ≤ i_max − i₀ (both coils within
//! 0 … i_max). The displacement used is clamped to ±[`MAX_GAP_FRACTION`]·g₀ so that a wild
//! reading cannot produce a singular gap.

use crate::plant::amb::Electromagnet;

/// Largest |x|/g₀ the inverse uses; readings beyond are clamped to it.
pub const MAX_GAP_FRACTION: f64 = 0.9;

/// The inverse force law of one axis, with its constants copied once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceInverse {
    k: f64,
    gap_m: f64,
    max_current_a: f64,
}

/// A control current and whether the coil limit cut it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Current {
    /// Control current i_c, A, within ±(i_max − i₀).
    pub control_a: f64,
    /// +1 if cut at the upper limit, −1 at the lower, 0 if not cut.
    pub saturated: i8,
}

impl ForceInverse {
    /// The inverse for the electromagnet pair `magnet` (its bias is not used: the bias is an
    /// argument of every call, so a bias ramp is inverted correctly).
    pub fn new(magnet: &Electromagnet) -> Self {
        ForceInverse {
            k: magnet.force_constant_n_m2_per_a2,
            gap_m: magnet.gap_m,
            max_current_a: magnet.max_current_a,
        }
    }

    /// Largest |i_c| at bias `bias_a`: both coils stay within 0 … i_max.
    #[inline]
    pub fn control_limit_a(&self, bias_a: f64) -> f64 {
        (self.max_current_a - bias_a).max(0.0)
    }

    /// Largest force magnitude the pair can produce at displacement `x_m` towards the + side
    /// (sign +1) or the − side (sign −1), N, with the + (−) coil at i_max and the other off.
    #[inline]
    pub fn force_limit_n(&self, x_m: f64, sign: f64) -> f64 {
        let x = self.clamp_x(x_m);
        let g = if sign >= 0.0 {
            self.gap_m - x
        } else {
            self.gap_m + x
        };
        self.k * (self.max_current_a / g).powi(2)
    }

    #[inline]
    fn clamp_x(&self, x_m: f64) -> f64 {
        let lim = MAX_GAP_FRACTION * self.gap_m;
        x_m.clamp(-lim, lim)
    }

    /// Control current giving force `force_n` at displacement `x_m` and bias `bias_a`,
    /// saturated at ±(i_max − i₀).
    #[inline]
    pub fn control_current(&self, force_n: f64, x_m: f64, bias_a: f64) -> Current {
        let x = self.clamp_x(x_m);
        let i0 = bias_a.max(0.0);
        let a = self.gap_m - x;
        let b = self.gap_m + x;
        let k = self.k;
        let f_top = k * (2.0 * i0 / a).powi(2);
        let f_bottom = -k * (2.0 * i0 / b).powi(2);
        let ic = if force_n >= f_top {
            a * (force_n / k).sqrt() - i0
        } else if force_n <= f_bottom {
            i0 - b * (-force_n / k).sqrt()
        } else {
            let (a2, b2) = (a * a, b * b);
            let d = b2 - a2;
            let bq = 2.0 * i0 * (a2 + b2);
            let c = i0 * i0 * d - force_n * a2 * b2 / k;
            // In this branch the discriminant is ≥ 0 (a root exists in [−i₀, i₀]); guard the
            // round-off at the branch ends.
            let disc = (bq * bq - 4.0 * d * c).max(0.0);
            -2.0 * c / (bq + disc.sqrt())
        };
        let lim = self.control_limit_a(i0);
        if ic > lim {
            Current {
                control_a: lim,
                saturated: 1,
            }
        } else if ic < -lim {
            Current {
                control_a: -lim,
                saturated: -1,
            }
        } else {
            Current {
                control_a: ic,
                saturated: 0,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn magnet() -> Electromagnet {
        super::super::TEST_MAGNET
    }

    /// The force law applied to the plant's coil currents (references clamped at 0 … i_max).
    fn forward(m: &Electromagnet, ic: f64, x: f64, i0: f64) -> f64 {
        let c = |i: f64| i.clamp(0.0, m.max_current_a);
        m.force_n(c(i0 + ic), c(i0 - ic), x)
    }

    /// Round trip: for forces across the whole range (both coils, one coil, either side),
    /// displacements up to ±0.6 g₀ and biases 0 … i₀, the plant's force of the inverse's
    /// current equals the wanted force within 1e-9 relative (unless the limit cut it).
    #[test]
    fn inverse_round_trips_through_the_plant_force_law() {
        let m = magnet();
        let inv = ForceInverse::new(&m);
        for &i0 in &[0.0, 0.3, 1.5, 3.0] {
            for &x in &[-3e-4, -1e-4, -1e-6, 0.0, 2e-6, 5e-5, 3e-4] {
                for &f in &[
                    -9000.0, -3000.0, -200.0, -1.0, 0.0, 0.5, 150.0, 2500.0, 9000.0,
                ] {
                    let c = inv.control_current(f, x, i0);
                    if c.saturated != 0 {
                        continue;
                    }
                    let got = forward(&m, c.control_a, x, i0);
                    let tol = 1e-9 * f.abs().max(1.0);
                    assert!(
                        (got - f).abs() <= tol,
                        "i0 {i0}, x {x}, f {f}: got {got} with ic {}",
                        c.control_a
                    );
                }
            }
        }
    }

    /// At the centre and bias i₀ the inverse is the linear gain: i_c = f/k_i exactly.
    #[test]
    fn at_the_centre_the_inverse_is_f_over_ki() {
        let m = magnet();
        let inv = ForceInverse::new(&m);
        let ki = m.current_gain_n_per_a();
        for f in [-5000.0, -10.0, 0.0, 10.0, 5000.0] {
            let c = inv.control_current(f, 0.0, m.bias_current_a);
            assert!((c.control_a - f / ki).abs() <= 1e-12 * (f / ki).abs().max(1e-12));
        }
    }

    /// Off centre, zero force needs a current that cancels the negative stiffness:
    /// to first order i_c = −k_s·x/k_i = −i₀·x/g₀.
    #[test]
    fn zero_force_off_centre_cancels_the_negative_stiffness() {
        let m = magnet();
        let inv = ForceInverse::new(&m);
        let x = 1e-6;
        let c = inv.control_current(0.0, x, m.bias_current_a);
        let expect = -m.bias_current_a * x / m.gap_m;
        assert!((c.control_a - expect).abs() < 1e-5 * expect.abs());
        assert!(forward(&m, c.control_a, x, m.bias_current_a).abs() < 1e-9);
    }

    /// Beyond the coil limit the current is cut at ±(i_max − i₀) and flagged.
    #[test]
    fn saturates_at_the_coil_limit() {
        let m = magnet();
        let inv = ForceInverse::new(&m);
        let f_max = inv.force_limit_n(0.0, 1.0);
        let c = inv.control_current(2.0 * f_max, 0.0, 3.0);
        assert_eq!(
            c,
            Current {
                control_a: 5.0,
                saturated: 1
            }
        );
        let c = inv.control_current(-2.0 * f_max, 0.0, 3.0);
        assert_eq!(
            c,
            Current {
                control_a: -5.0,
                saturated: -1
            }
        );
        // With no bias one coil alone reaches i_max: exactly the force limit.
        let c = inv.control_current(f_max, 0.0, 0.0);
        assert!((c.control_a - 8.0).abs() < 1e-12 && c.saturated == 0);
    }
}
