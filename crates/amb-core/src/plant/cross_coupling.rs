//! Cross-coupled (circulation) stiffness at a station, standing in for the seal and generator
//! forces of the paper's reference [5]: f = k_xy·(−y, x). Positive k_xy drives forward whirl.

/// One cross-coupled stiffness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrossCoupling {
    /// k_xy, N/m.
    pub stiffness_n_per_m: f64,
}

impl CrossCoupling {
    /// Force (f_x, f_y) on the rotor, N, at displacement (x, y).
    #[inline]
    pub fn force(&self, x_m: f64, y_m: f64) -> (f64, f64) {
        (-self.stiffness_n_per_m * y_m, self.stiffness_n_per_m * x_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Over a forward circular orbit the force does positive work: it feeds forward whirl.
    #[test]
    fn feeds_forward_whirl() {
        let k = CrossCoupling {
            stiffness_n_per_m: 1e5,
        };
        let (r, w) = (1e-4, 10.0);
        let mut power = 0.0;
        for i in 0..100 {
            let t = i as f64 * 0.01;
            let (x, y) = (r * (w * t).cos(), r * (w * t).sin());
            let (vx, vy) = (-r * w * (w * t).sin(), r * w * (w * t).cos());
            let (fx, fy) = k.force(x, y);
            power += fx * vx + fy * vy;
        }
        assert!(power > 0.0);
    }
}
