//! The linear law's damping from a stated damping-ratio target for the rigid-body modes
//! (`amb-hil design`).

use amb_core::control::{ControllerConfig, Law};
use amb_core::rotor::{ModalModel, ModeKind};
use amb_rig::config::range::Range;
use amb_rig::config::Rig;

use super::{LoopModel, SpeedPoint};
use crate::{Error, Result};

/// Range of `--rigid-damping-ratio`.
pub const TARGET_ZETA: Range = Range::new(0.01, 0.9, "");

/// Result of a design: the damping and what it gives.
#[derive(Debug, Clone)]
pub struct Design {
    /// The linear law's damping c, N·s/m.
    pub damping_n_s_per_m: f64,
    /// The least rigid-body damping ratio at that c over the speeds.
    pub rigid_min_zeta: f64,
    /// The least damping ratio of every mode at that c.
    pub min_zeta: f64,
    /// The scan: (c, least rigid-body ζ, least ζ of all modes).
    pub scan: Vec<(f64, f64, f64)>,
}

/// Least damping ratio over `points` of the modes where `pick(mode)` holds.
fn least_zeta(points: &[SpeedPoint], pick: &dyn Fn(usize) -> bool) -> f64 {
    points
        .iter()
        .flat_map(|p| p.modes.iter())
        .filter(|m| pick(m.mode))
        .map(|m| m.damping_ratio)
        .fold(f64::INFINITY, f64::min)
}

/// The smallest damping c of the linear law (k left as the rig has it) for which every
/// rigid-body mode has ζ ≥ `target` at every speed of `speeds_hz`: a logarithmic scan of c
/// over 200 … 2·10⁵ N·s/m, then bisection to 0.1 % between the last c below the target and
/// the first above it. The smallest such c, because more damping raises the gain at high
/// frequency (noise, and the phase-lagged flexural modes).
pub fn design(rig: &Rig, target: f64, speeds_hz: &[f64]) -> Result<Design> {
    let model = ModalModel::build(&rig.rotor, rig.modes)?;
    let base = rig
        .controller
        .clone()
        .ok_or_else(|| Error::Check("the rig has no [controller] section".into()))?;
    let Law::Linear {
        stiffness_n_per_m,
        integral_n_per_m_s,
        ..
    } = base.law
    else {
        return Err(Error::Check(
            "design derives the linear law's damping; the rig's law is pid".into(),
        ));
    };
    let rigid = |k: usize| model.kind(k) == ModeKind::RigidBody;
    let eval = |c: f64| -> Result<(f64, f64)> {
        let cfg = ControllerConfig {
            law: Law::Linear {
                stiffness_n_per_m,
                damping_n_s_per_m: c,
                integral_n_per_m_s,
            },
            ..base.clone()
        };
        let lm = LoopModel::new(rig, &model, Some(&cfg))?;
        let pts = lm.map(speeds_hz);
        Ok((least_zeta(&pts, &rigid), least_zeta(&pts, &|_| true)))
    };
    let mut scan = Vec::new();
    let mut bracket = None;
    let mut prev: Option<f64> = None;
    for i in 0..=30 {
        let c = 200.0 * 1000f64.powf(i as f64 / 30.0);
        let (zr, za) = eval(c)?;
        scan.push((c, zr, za));
        if zr >= target {
            bracket = Some((prev.unwrap_or(c), c));
            break;
        }
        prev = Some(c);
    }
    let Some((mut lo, mut hi)) = bracket else {
        let best = scan.iter().map(|s| s.1).fold(f64::NEG_INFINITY, f64::max);
        return Err(Error::Check(format!(
            "no damping in 200 … 2e5 N·s/m gives the rigid-body modes ζ ≥ {target} (best {best:.3})"
        )));
    };
    while hi - lo > 1e-3 * hi {
        let mid = 0.5 * (lo + hi);
        if eval(mid)?.0 >= target {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let (zr, za) = eval(hi)?;
    Ok(Design {
        damping_n_s_per_m: hi,
        rigid_min_zeta: zr,
        min_zeta: za,
        scan,
    })
}
