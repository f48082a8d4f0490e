//! The built-in controller of one AMB axis as a real discrete SISO system (notches, velocity
//! filter, integral, the law through the linearized inverse), exactly as
//! `amb_core::control` computes it: the stability map's and the sensitivity's controller.

use nalgebra::{DMatrix, DVector};

use super::{C64, PI};
use amb_core::control::{ControllerConfig, Law, Notch, VelocityFilter};

/// A decentralized axis controller as a real discrete SISO system from the measured
/// displacement to the control current: w' = A w + B y, i_c = C w + D y.
#[derive(Debug, Clone)]
pub(super) struct Siso {
    pub(super) a: DMatrix<f64>,
    pub(super) b: DVector<f64>,
    pub(super) c: DVector<f64>,
    pub(super) d: f64,
}

impl Siso {
    fn gain(d: f64) -> Siso {
        Siso {
            a: DMatrix::zeros(0, 0),
            b: DVector::zeros(0),
            c: DVector::zeros(0),
            d,
        }
    }

    pub(super) fn states(&self) -> usize {
        self.b.len()
    }

    /// `self` followed by `next`.
    fn then(&self, next: &Siso) -> Siso {
        let (n1, n2) = (self.states(), next.states());
        let mut a = DMatrix::zeros(n1 + n2, n1 + n2);
        a.view_mut((0, 0), (n1, n1)).copy_from(&self.a);
        a.view_mut((n1, n1), (n2, n2)).copy_from(&next.a);
        a.view_mut((n1, 0), (n2, n1))
            .copy_from(&(&next.b * self.c.transpose()));
        let mut b = DVector::zeros(n1 + n2);
        b.rows_mut(0, n1).copy_from(&self.b);
        b.rows_mut(n1, n2).copy_from(&(&next.b * self.d));
        let mut c = DVector::zeros(n1 + n2);
        c.rows_mut(0, n1).copy_from(&(&self.c * next.d));
        c.rows_mut(n1, n2).copy_from(&next.c);
        Siso {
            a,
            b,
            c,
            d: next.d * self.d,
        }
    }

    /// Frequency response at `f_hz` for sample period `t_s`.
    pub(super) fn response(&self, f_hz: f64, t_s: f64) -> C64 {
        let n = self.states();
        let z = C64::from_polar(1.0, 2.0 * PI * f_hz * t_s);
        let mut m = DMatrix::<C64>::identity(n, n) * z - self.a.map(|v| C64::new(v, 0.0));
        let b = self.b.map(|v| C64::new(v, 0.0));
        if n == 0 || !m.try_inverse_mut() {
            return C64::new(self.d, 0.0);
        }
        let x = m * b;
        self.c.map(|v| C64::new(v, 0.0)).dot(&x) + self.d
    }
}

/// The notch as a SISO block (y = b₀u + s₁, s₁' = b₁u − a₁y + s₂, s₂' = b₂u − a₂y).
fn notch_siso(n: &Notch) -> Siso {
    let (b, a) = n.coefficients();
    Siso {
        a: DMatrix::from_row_slice(2, 2, &[-a[0], 1.0, -a[1], 0.0]),
        b: DVector::from_column_slice(&[b[1] - a[0] * b[0], b[2] - a[1] * b[0]]),
        c: DVector::from_column_slice(&[1.0, 0.0]),
        d: b[0],
    }
}

/// Bearing `bearing`'s controller (its notches, then the law) from the measured displacement
/// to the control current, A/m: k_i and k_s the magnet's current gain (N/A) and negative
/// stiffness (N/m) at the bias, `assigned_n_per_m` the stiffness the basis assigned there
/// (the linear law's default k), `step_s` the loop period.
pub(super) fn axis_controller(
    config: &ControllerConfig,
    bearing: &str,
    assigned_n_per_m: f64,
    ki: f64,
    ks: f64,
    step_s: f64,
) -> Siso {
    let mut chain = Siso::gain(1.0);
    for nc in &config.notches {
        if nc.bearing.as_ref().is_none_or(|x| x == bearing) {
            chain = chain.then(&notch_siso(&Notch::new(&nc.spec, step_s)));
        }
    }
    let alpha = VelocityFilter::new(step_s, config.velocity_cutoff_hz).alpha();
    let beta = (1.0 - alpha) / step_s;
    // Output i_c = lx·x + lv·v' + li·I' with v' = αv + β(x − prev),
    // I' = I + g·T·x; states (prev, v[, I]).
    let (lx, lv, li, g) = match config.law {
        Law::Linear {
            stiffness_n_per_m,
            damping_n_s_per_m,
            integral_n_per_m_s,
        } => {
            let k = stiffness_n_per_m.unwrap_or(assigned_n_per_m);
            (
                -(k + ks) / ki,
                -damping_n_s_per_m / ki,
                -1.0 / ki,
                integral_n_per_m_s,
            )
        }
        Law::Pid {
            proportional_a_per_m,
            integral_a_per_m_s,
            derivative_a_s_per_m,
        } => (
            -proportional_a_per_m,
            -derivative_a_s_per_m,
            -1.0,
            integral_a_per_m_s,
        ),
    };
    let with_i = g != 0.0;
    let ns = if with_i { 3 } else { 2 };
    let mut a = DMatrix::zeros(ns, ns);
    a[(1, 0)] = -beta;
    a[(1, 1)] = alpha;
    let mut bb = DVector::zeros(ns);
    bb[0] = 1.0;
    bb[1] = beta;
    let mut c = DVector::zeros(ns);
    c[0] = -lv * beta;
    c[1] = lv * alpha;
    let mut d = lx + lv * beta;
    if with_i {
        a[(2, 2)] = 1.0;
        bb[2] = g * step_s;
        c[2] = li;
        d += li * g * step_s;
    }
    let law = Siso { a, b: bb, c, d };
    chain.then(&law)
}

#[cfg(test)]
mod tests {
    use super::*;
    use amb_core::control::NotchSpec;

    /// The notch as a state-space block has the biquad's own frequency response
    /// (`Notch::gain_at`) to round-off, at the centre, off it and near Nyquist.
    #[test]
    fn notch_block_has_the_biquads_response() {
        let t = 1.0 / 5000.0;
        let spec = NotchSpec {
            frequency_hz: 77.5,
            width_hz: 10.0,
            depth_db: 30.0,
        };
        let n = Notch::new(&spec, t);
        let block = notch_siso(&n);
        for f in [1.0, 60.0, 77.5, 90.0, 2400.0] {
            let a = block.response(f, t).norm();
            let b = n.gain_at(f, t);
            assert!((a - b).abs() < 1e-9, "{f} Hz: {a} vs {b}");
        }
    }

    /// Blocks in series multiply their responses: notch, gain 3, notch = 3 × notch² (to
    /// 1e-6 relative: the lightly damped poles near the unit circle cost digits in the
    /// (zI − A)⁻¹ of the check).
    #[test]
    fn series_blocks_multiply() {
        let t = 1e-4;
        let n = notch_siso(&Notch::new(
            &NotchSpec {
                frequency_hz: 40.0,
                width_hz: 5.0,
                depth_db: f64::INFINITY,
            },
            t,
        ));
        let both = n.then(&Siso::gain(3.0)).then(&n);
        for f in [10.0, 39.0, 40.0, 200.0] {
            let want = n.response(f, t) * n.response(f, t) * 3.0;
            let got = both.response(f, t);
            assert!(
                (got - want).norm() < 1e-6 * want.norm().max(0.1),
                "{f} Hz: {got} vs {want}"
            );
        }
    }
}
