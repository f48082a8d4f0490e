//! AMB force element: per bearing axis a differential pair of electromagnets,
//! f = k·(i₊²/(g₀−x)² − i₋²/(g₀+x)²), k = k₀·cos α (k₀ = μ₀N²A/4 of one magnet, α the pole
//! half-angle of a radial bearing), from the actual coil currents and the air gap.

/// Parameters of one radial AMB (both axes alike).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Electromagnet {
    /// Effective force constant k = k₀·cos α, N·m²/A².
    pub force_constant_n_m2_per_a2: f64,
    /// Nominal air gap g₀ at the centred rotor, m.
    pub gap_m: f64,
    /// Bias current i₀ of each coil, A.
    pub bias_current_a: f64,
    /// Largest coil current the amplifier can drive, A.
    pub max_current_a: f64,
}

/// Smallest air gap used in the force law, as a fraction of g₀: the rotor can only get this
/// close numerically (the touchdown bearing stops it well before), and the force stays finite.
pub const MIN_GAP_FRACTION: f64 = 0.02;

impl Electromagnet {
    /// Force constant from turns N, pole face area A (m²) and pole half-angle α (rad):
    /// k = μ₀N²A/4·cos α.
    pub fn force_constant_from_winding(turns: f64, pole_area_m2: f64, pole_angle_rad: f64) -> f64 {
        const MU0: f64 = 4.0e-7 * std::f64::consts::PI;
        MU0 * turns * turns * pole_area_m2 / 4.0 * pole_angle_rad.cos()
    }

    /// Force on the rotor along the axis, N, for coil currents `i_plus` (the magnet on the +
    /// side) and `i_minus` (A) at rotor displacement `x_m`.
    #[inline]
    pub fn force_n(&self, i_plus: f64, i_minus: f64, x_m: f64) -> f64 {
        let g_min = MIN_GAP_FRACTION * self.gap_m;
        let g_plus = (self.gap_m - x_m).max(g_min);
        let g_minus = (self.gap_m + x_m).max(g_min);
        self.force_constant_n_m2_per_a2
            * (i_plus * i_plus / (g_plus * g_plus) - i_minus * i_minus / (g_minus * g_minus))
    }

    /// Current stiffness k_i = 4k·i₀/g₀², N/A.
    pub fn current_gain_n_per_a(&self) -> f64 {
        4.0 * self.force_constant_n_m2_per_a2 * self.bias_current_a / (self.gap_m * self.gap_m)
    }

    /// Negative (open-loop) position stiffness k_s = 4k·i₀²/g₀³, N/m: f ≈ k_i·i_c + k_s·x.
    pub fn position_stiffness_n_per_m(&self) -> f64 {
        4.0 * self.force_constant_n_m2_per_a2 * self.bias_current_a.powi(2) / self.gap_m.powi(3)
    }

    /// Largest force the pair can produce at the centre, N (one coil at its maximum).
    pub fn max_force_n(&self) -> f64 {
        self.force_constant_n_m2_per_a2 * (self.max_current_a / self.gap_m).powi(2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn magnet() -> Electromagnet {
        Electromagnet {
            force_constant_n_m2_per_a2: 2.0e-5,
            gap_m: 5e-4,
            bias_current_a: 3.0,
            max_current_a: 8.0,
        }
    }

    /// Test 6 of the plant issue: the force is odd in (i_c, x) (symmetric pair), zero at the
    /// centre with equal currents, and equal to k_i·i_c + k_s·x up to an error that grows as x³
    /// (the x² terms cancel between the two magnets); at x = 0 exactly linear in i_c.
    #[test]
    fn force_is_symmetric_and_linearizes_with_cubic_error() {
        let m = magnet();
        let (i0, ki, ks) = (
            m.bias_current_a,
            m.current_gain_n_per_a(),
            m.position_stiffness_n_per_m(),
        );
        assert_eq!(m.force_n(i0, i0, 0.0), 0.0);
        for &(ic, x) in &[(0.5, 1e-5), (-1.0, 3e-5), (0.2, -2e-5)] {
            let f = m.force_n(i0 + ic, i0 - ic, x);
            let mirrored = m.force_n(i0 - ic, i0 + ic, -x);
            assert!((f + mirrored).abs() <= 1e-12 * f.abs(), "odd symmetry");
        }
        // At x = 0: f = k((i0+ic)² − (i0−ic)²)/g0² = 4k·i0·ic/g0² = k_i·ic exactly.
        for ic in [-2.0, -0.3, 0.7, 2.5] {
            let f = m.force_n(i0 + ic, i0 - ic, 0.0);
            assert!((f - ki * ic).abs() <= 1e-12 * (ki * ic).abs());
        }
        // Error vs the linearization at i_c = 0: e(x) = f − k_s x ≈ c·x³; halving x divides
        // it by 8 within 2% (the next term is x⁵).
        let err = |x: f64| m.force_n(i0, i0, x) - ks * x;
        for x in [4e-5, 2e-5, 1e-5] {
            let ratio = err(x) / err(x / 2.0);
            assert!((ratio - 8.0).abs() < 0.16, "x = {x}: ratio {ratio}");
        }
        // The cubic coefficient: k·i0²·(8/g0⁵)… from the series of 1/(g0∓x)²: 8k·i0²/g0⁵·x³.
        let x = 1e-5;
        let c3 = 8.0 * m.force_constant_n_m2_per_a2 * i0 * i0 / m.gap_m.powi(5);
        assert!((err(x) - c3 * x.powi(3)).abs() < 0.01 * c3 * x.powi(3));
    }

    #[test]
    fn force_constant_from_winding_has_the_textbook_value() {
        // μ0·N²·A/4·cos α for N = 100, A = 1e-3 m², α = 22.5°.
        let k = Electromagnet::force_constant_from_winding(100.0, 1e-3, 22.5f64.to_radians());
        let expect = 4e-7 * std::f64::consts::PI * 1e4 * 1e-3 / 4.0 * 22.5f64.to_radians().cos();
        assert!((k - expect).abs() < 1e-15);
    }
}
