//! Static equilibria for initial states: [`Plant::settle`] puts the rotor at rest (zero
//! velocity, not spinning) where the modal static balance holds,
//! `m·Ω·C = F(C)` in both planes, F the bearings (assigned stiffness added back, AMB forces
//! from the steady coil currents of the given commands, or the linear springs), gravity, the
//! touchdown contacts (static: k·p, no damping or friction at rest) and the mechanical faults
//! in force.
//!
//! Newton on the 2n modal coordinates with a central-difference Jacobian, a step cap (no
//! station moves more than a quarter of the smallest clearance or air gap per iteration, so
//! the contacts are met rather than jumped), a backtracking line search on ‖residual‖₂ and a
//! homotopy in the coil currents (0, ¼, …, 1 of the steady ones), which keeps a rotor that
//! the coils pull onto its catchers there rather than at an unstable floating balance.

use nalgebra::{DMatrix, DVector};

use super::amplifier::dead_zone;
use super::{AxisCommand, Plant, Stage};
use crate::{ModelError, Result};

/// Where [`Plant::settle`] left the rotor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settled {
    /// Newton iterations, all homotopy stages together.
    pub iterations: usize,
    /// Largest modal force left unbalanced at the end, N.
    pub residual_n: f64,
    /// Largest modal force term balanced (|m·ω_k²·C_k| or gravity's), N: the residual's scale.
    pub force_scale_n: f64,
    /// Touchdown bearings in contact at rest.
    pub contacts: usize,
}

/// Newton iterations per homotopy stage.
const MAX_ITERATIONS: usize = 60;
/// Halvings of the line search.
const MAX_HALVINGS: usize = 40;
/// Converged when the residual is below this share of the force scale (plus 1 nN).
const RELATIVE_TOLERANCE: f64 = 1e-10;
/// Central-difference step of the Jacobian, m of modal coordinate.
const JACOBIAN_STEP_M: f64 = 1e-10;

impl Plant {
    /// Puts the rotor in the static equilibrium of the axis commands `axes` (one per AMB
    /// axis, as [`Plant::step`] takes them): every modal rate zero, spin speed and
    /// acceleration zero (the angle is kept), the sample lags full of the commands, each coil
    /// at the steady current of its reference (see
    /// [`CoilAmplifier::steady_current_a`](super::amplifier::CoilAmplifier::steady_current_a);
    /// faults in force apply), and the modal coordinates solving the static balance under
    /// gravity, the coil forces, the touchdown contacts and the mechanical faults.
    ///
    /// The search starts from the present modal coordinates. A rotor with no radial load and
    /// no current (vertical, coils off) is already balanced at the centre and stays there:
    /// Φᵀ K_free Φ is positive definite in a truncated basis (rigid motions are resisted by a
    /// small residual stiffness), and contacts only push inwards, so C = 0 is its only
    /// equilibrium.
    ///
    /// Errors: a wrong number of commands, no equilibrium found within the iteration budget,
    /// or one outside the air gap (a horizontal rotor with no catchers and too little
    /// current falls). The state is then left at the last iterate.
    pub fn settle(&mut self, axes: &[AxisCommand]) -> Result<Settled> {
        if axes.len() != self.axes() {
            return Err(ModelError::Plant(format!(
                "settle: expected {} axis commands, got {}",
                self.axes(),
                axes.len()
            )));
        }
        let d = self.amplifier.input_dead_zone_a;
        for (a, cmd) in axes.iter().enumerate() {
            self.lags[a].0.fill(cmd.bias_a);
            self.lags[a].1.fill(cmd.control_a);
            let control = dead_zone(cmd.control_a, d);
            self.coil_reference[2 * a] = cmd.bias_a + control;
            self.coil_reference[2 * a + 1] = cmd.bias_a - control;
        }
        let steady: Vec<f64> = self
            .coils
            .iter()
            .zip(self.coil_reference.iter())
            .map(|(c, &r)| c.steady_current_a(r))
            .collect();
        self.c1_dot.fill(0.0);
        self.c2_dot.fill(0.0);
        self.speed_rad_s = 0.0;
        self.accel_rad_s2 = 0.0;
        self.inner_f1.fill(0.0);
        self.inner_f2.fill(0.0);
        let contacts_before = self.contacts_started;

        let n = self.n;
        let mut x = DVector::from_iterator(2 * n, self.c1.iter().chain(self.c2.iter()).copied());
        let cap = self.settle_step_cap_m();
        let stages: &[f64] = if steady.iter().all(|&i| i == 0.0) {
            &[1.0]
        } else {
            &[0.0, 0.25, 0.5, 0.75, 1.0]
        };
        let mut iterations = 0;
        let mut r = DVector::zeros(2 * n);
        for &share in stages {
            for (coil, &i) in self.coils.iter_mut().zip(&steady) {
                coil.current_a = share * i;
            }
            iterations += self.newton(&mut x, &mut r, cap);
        }
        self.static_residual(&x, &mut r);
        let residual_n = r.amax();
        let force_scale_n = self.force_scale_n();
        self.contacts_started = contacts_before;
        self.sample_outputs();
        // The equilibrium's contacts are the state at the start, not onsets.
        self.contact_mask = self.contact_mask_now();
        let contacts = self
            .outputs
            .contact
            .iter()
            .filter(|c| c.normal_n > 0.0)
            .count();
        // (NaN is not converged.)
        let converged = residual_n <= RELATIVE_TOLERANCE * force_scale_n + 1e-9;
        if !converged {
            return Err(ModelError::Plant(format!(
                "settle: no static equilibrium found: {residual_n:.3e} N of modal force left \
                 unbalanced after {iterations} Newton iterations"
            )));
        }
        if let Some(excess) = self.outside_gap_m() {
            return Err(ModelError::Plant(format!(
                "settle: the static equilibrium lies outside the air gap (a bearing at {excess:.3e} m): \
                 the rotor is not held (no catcher, too little current)"
            )));
        }
        Ok(Settled {
            iterations,
            residual_n,
            force_scale_n,
            contacts,
        })
    }

    /// Newton iterations from `x` until the residual stops falling or meets the tolerance;
    /// returns the iterations taken. `r` is scratch.
    fn newton(&mut self, x: &mut DVector<f64>, r: &mut DVector<f64>, cap_m: f64) -> usize {
        let dim = x.len();
        let mut jac = DMatrix::zeros(dim, dim);
        let (mut rp, mut rm) = (DVector::zeros(dim), DVector::zeros(dim));
        let mut trial = x.clone();
        self.static_residual(x, r);
        for it in 0..MAX_ITERATIONS {
            let norm = r.norm();
            if r.amax() <= RELATIVE_TOLERANCE * self.force_scale_n() + 1e-9 {
                // One more step polishes to round-off when it still helps.
                if it > 0 || norm == 0.0 {
                    return it;
                }
            }
            for k in 0..dim {
                trial.copy_from(x);
                trial[k] += JACOBIAN_STEP_M;
                self.static_residual(&trial, &mut rp);
                trial[k] -= 2.0 * JACOBIAN_STEP_M;
                self.static_residual(&trial, &mut rm);
                jac.set_column(k, &((&rp - &rm) / (2.0 * JACOBIAN_STEP_M)));
            }
            let Some(step) = jac.clone().lu().solve(&(-&*r)) else {
                return it;
            };
            // Share t of the full Newton step taken: along it the linearized residual falls
            // by t·‖r‖, of which the line search asks a small part (Armijo).
            let largest = self.largest_station_motion_m(&step);
            let mut t = 1.0;
            if largest > cap_m {
                t = cap_m / largest;
            }
            let mut accepted = false;
            for _ in 0..MAX_HALVINGS {
                trial.copy_from(x);
                trial.axpy(t, &step, 1.0);
                self.static_residual(&trial, &mut rp);
                if rp.norm() < (1.0 - 1e-4 * t) * norm {
                    accepted = true;
                    break;
                }
                t *= 0.5;
            }
            if !accepted {
                self.static_residual(x, r);
                return it;
            }
            x.copy_from(&trial);
            r.copy_from(&rp);
        }
        MAX_ITERATIONS
    }

    /// Modal static residual at coordinates `x` = (C₁, C₂) with zero rates: F(C) − m·Ω·C.
    /// Leaves the plant's coordinates at `x`.
    fn static_residual(&mut self, x: &DVector<f64>, r: &mut DVector<f64>) {
        let n = self.n;
        self.c1.copy_from_slice(&x.as_slice()[..n]);
        self.c2.copy_from_slice(&x.as_slice()[n..]);
        self.evaluate_forces(Stage::Midpoint);
        for k in 0..n {
            let s = self.mass_kg * self.omega_sq[k];
            r[k] = self.f1[k] - s * self.c1[k];
            r[n + k] = self.f2[k] - s * self.c2[k];
        }
    }

    /// Scale of the balanced forces at the present coordinates, N.
    fn force_scale_n(&self) -> f64 {
        let elastic = (0..self.n)
            .map(|k| {
                let s = self.mass_kg * self.omega_sq[k];
                (s * self.c1[k]).abs().max((s * self.c2[k]).abs())
            })
            .fold(0.0, f64::max);
        let gravity = self
            .gravity_force
            .iter()
            .fold(0.0f64, |a, g| a.max(g.abs()));
        elastic.max(gravity).max(1.0)
    }

    /// A quarter of the smallest touchdown clearance or AMB air gap (∞ if neither exists).
    fn settle_step_cap_m(&self) -> f64 {
        let clearance = self
            .touchdowns
            .iter()
            .map(|(_, t)| t.clearance_m)
            .fold(f64::INFINITY, f64::min);
        let gap = self
            .bearings
            .iter()
            .filter_map(|b| match b.kind {
                super::BearingKind::Amb(m) => Some(m.gap_m),
                super::BearingKind::Linear { .. } => None,
            })
            .fold(f64::INFINITY, f64::min);
        0.25 * clearance.min(gap)
    }

    /// Largest displacement a modal step moves a bearing or touchdown station, m.
    fn largest_station_motion_m(&self, step: &DVector<f64>) -> f64 {
        let n = self.n;
        let (s1, s2) = (&step.as_slice()[..n], &step.as_slice()[n..]);
        self.bearings
            .iter()
            .map(|b| &b.shape)
            .chain(self.touchdowns.iter().map(|(s, _)| s))
            .map(|shape| {
                shape
                    .displacement(s1)
                    .abs()
                    .max(shape.displacement(s2).abs())
            })
            .fold(0.0, f64::max)
    }

    /// How far the farthest AMB journal sits beyond its air gap, if any does.
    fn outside_gap_m(&self) -> Option<f64> {
        self.bearings.iter().find_map(|b| match b.kind {
            super::BearingKind::Amb(m) => {
                let x = b.shape.displacement(&self.c1);
                let y = b.shape.displacement(&self.c2);
                let r = x.hypot(y);
                (r >= m.gap_m).then_some(r)
            }
            super::BearingKind::Linear { .. } => None,
        })
    }
}
