//! Discrete unbalance: a mass·eccentricity U at a station and phase β on the rotor. With
//! θ = φ + β, the force on the shaft is f = U·(φ'² cos θ + φ'' sin θ, φ'² sin θ − φ'' cos θ):
//! centrifugal plus the angular-acceleration term of run-ups.

/// One unbalance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unbalance {
    /// Mass times eccentricity U, kg·m.
    pub magnitude_kg_m: f64,
    /// Angular position on the rotor β, rad.
    pub phase_rad: f64,
}

impl Unbalance {
    /// Force (f_x, f_y) on the shaft, N, at rotor angle φ, speed φ' and acceleration φ''.
    #[inline]
    pub fn force(&self, angle_rad: f64, speed_rad_s: f64, accel_rad_s2: f64) -> (f64, f64) {
        self.force_at(
            (angle_rad + self.phase_rad).sin_cos(),
            speed_rad_s,
            accel_rad_s2,
        )
    }

    /// [`Unbalance::force`] with (sin θ, cos θ) of θ = φ + β given: the plant rotates its
    /// shared (sin φ, cos φ) by the precomputed phase.
    #[inline]
    pub fn force_at(&self, (s, c): (f64, f64), speed_rad_s: f64, accel_rad_s2: f64) -> (f64, f64) {
        let w2 = speed_rad_s * speed_rad_s;
        (
            self.magnitude_kg_m * (w2 * c + accel_rad_s2 * s),
            self.magnitude_kg_m * (w2 * s - accel_rad_s2 * c),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The force is −U·r̈ of the eccentric point r = (cos θ, sin θ): checked against a central
    /// finite difference of the position at θ = φ₀ + φ'₀t + φ''t²/2.
    #[test]
    fn force_is_minus_mass_times_acceleration_of_the_eccentric_point() {
        let u = Unbalance {
            magnitude_kg_m: 2e-3,
            phase_rad: 0.4,
        };
        let (phi0, w, a) = (0.3, 60.0, 5.0);
        let pos = |t: f64| {
            let th = phi0 + w * t + 0.5 * a * t * t + 0.4;
            (th.cos(), th.sin())
        };
        let h = 1e-5;
        let (p0, pp, pm) = (pos(0.0), pos(h), pos(-h));
        let acc = (
            (pp.0 - 2.0 * p0.0 + pm.0) / (h * h),
            (pp.1 - 2.0 * p0.1 + pm.1) / (h * h),
        );
        let f = u.force(phi0, w, a);
        assert!((f.0 + 2e-3 * acc.0).abs() < 1e-4 * f.0.abs().max(1.0));
        assert!((f.1 + 2e-3 * acc.1).abs() < 1e-4 * f.1.abs().max(1.0));
    }
}
