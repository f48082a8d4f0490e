//! Campbell diagram of the gyroscopic modal model: whirl frequencies vs spin speed.
//!
//! With z = C₁ + i·C₂ the modal equations `m C₁'' + ν G C₂' + m Ω C₁ = 0`,
//! `m C₂'' − ν G C₁' + m Ω C₂ = 0` become `m z'' − i ν G z' + m Ω z = 0`. For z = v·e^{iωt}:
//! ω·[v; w] = [[0, I], [Ω, (ν/m) G]]·[v; w] with w = ω v — a real matrix whose eigenvalues ω
//! are real (the system is conservative). ω > 0 is forward whirl, ω < 0 backward whirl.

use nalgebra::DMatrix;

use super::modal::ModalModel;

/// Whirl frequencies at one spin speed.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CampbellPoint {
    /// Spin speed ν, Hz.
    pub speed_hz: f64,
    /// Forward-whirl frequencies, Hz, ascending (one per mode).
    pub forward_hz: Vec<f64>,
    /// Backward-whirl frequencies, Hz, ascending (one per mode).
    pub backward_hz: Vec<f64>,
}

/// Computes forward and backward whirl frequencies at each spin speed (Hz).
pub fn campbell(model: &ModalModel, speeds_hz: &[f64]) -> Vec<CampbellPoint> {
    let n = model.modes();
    let two_pi = 2.0 * std::f64::consts::PI;
    speeds_hz
        .iter()
        .map(|&speed_hz| {
            let nu = two_pi * speed_hz;
            let mut a = DMatrix::zeros(2 * n, 2 * n);
            for k in 0..n {
                a[(k, n + k)] = 1.0;
                a[(n + k, k)] = model.omega_sq[k];
            }
            let g = &model.gyroscopic * (nu / model.mass_kg);
            a.view_mut((n, n), (n, n)).copy_from(&g);
            let eig = a.complex_eigenvalues();
            let mut forward: Vec<f64> = Vec::with_capacity(n);
            let mut backward: Vec<f64> = Vec::with_capacity(n);
            for w in eig.iter() {
                // Eigenvalues are real up to round-off; the sign tells the whirl direction.
                let f = w.re / two_pi;
                if f >= 0.0 {
                    forward.push(f);
                } else {
                    backward.push(-f);
                }
            }
            forward.sort_by(f64::total_cmp);
            backward.sort_by(f64::total_cmp);
            CampbellPoint {
                speed_hz,
                forward_hz: forward,
                backward_hz: backward,
            }
        })
        .collect()
}
