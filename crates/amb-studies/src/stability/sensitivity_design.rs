//! The linear law designed for the ISO 14839-3 sensitivity peak (`amb-hil design --target
//! sensitivity`): the stiffness k, the damping c and the velocity filter's cutoff that give
//! the smallest peak |G_s| over every AMB axis and every spin speed of a range, on the one
//! closed loop of the rig ([`LoopModel`]: the stability map's eigenvalues and the analytic
//! sensitivity), under three constraints stated before any design was run:
//!
//! * **Every closed-loop mode damped**, the flexural ones too, with the delays, the hold and
//!   the non-collocated sensors: for every rotor mode k at every speed ζ_k ≥
//!   min([`LEAST_LOG_DECREMENT`]/2π, ζ_own,k), and no other eigenvalue (a filter's) unstable.
//!   Ground: API 617's stability criterion, a logarithmic decrement δ > 0.1 (ζ ≈ δ/2π =
//!   0.016). As first stated the rule was δ ≥ 0.1 for every mode; the first run found no
//!   admissible point on the RSM rig, because its modes 7 and 8 (220 and 310 Hz) are damped
//!   only by the rotor's inner damping (δ = 0.05, ζ_own = 0.008), which no setting of the law
//!   raises to 0.1. So where a mode's own damping ratio ζ_own,k
//!   ([`LoopModel::own_damping_ratio`]) is below API 617's, the rule is that the controller
//!   takes none of it away. Chosen from the infeasibility, not from a peak.
//! * **The control current within the amplifier's limit for a stated disturbance**: the
//!   disturbance is the commissioning excitation itself, a sine of
//!   [`crate::commission::DEFAULT_AMPLITUDE_FRACTION`] × C_min at the reading (12.5 µm on the
//!   RSM rig) at any frequency of the band, one line at a time as the stepped sine plays it;
//!   the current it causes, |H·G_s|·d, must stay below min(i₀, i_max − i₀): the linear range
//!   (both coils keep current, what the commissioning report checks) and the amplifier's
//!   reach from the bias. A controller that cannot be commissioned with its own excitation is
//!   no design.
//! * **The noise gain at high frequency bounded**: the rms control current that the rig's
//!   sensor noise causes (white, σ² = noise² + resolution²/12 per sample, through |H·G_s|
//!   over 0 … Nyquist) stays below [`NOISE_FRACTION`] of the control range i_max − i₀ (0.05 A
//!   on the RSM rig: the order of an analog current stage's own offset and dead band, which
//!   the RSM rig's input dead space of 0.05 A was chosen on).
//!
//! The search: Nelder–Mead (argmin) over ln k, ln c, ln f_v from the rig's own controller,
//! restarted once from its best point, on the objective max |G_s| + 100 × the constraints'
//! relative violations (an exterior penalty: a design that violates one costs more than any
//! peak an admissible one has). The sensitivity is evaluated on a log grid of
//! [`SEARCH_POINTS_PER_DECADE`] over the band (the plant's response on it made once, the
//! candidate's controllers applied per evaluation); the result is rounded to three
//! significant digits, the [`format_controller`] table, and judged again on the
//! commissioning's fine grid ([`crate::commission::FINE_POINTS_PER_DECADE`]), so what is
//! printed is what a rig with that table gives.
//!
//! What is not searched: the law has no lead/lag stage, and notches are left as the rig has
//! them (a notch at a flexural mode trades that mode's damping for phase at the crossover;
//! the search would need the notch's frequency, width and depth per mode). The linear law's
//! k is one value for every bearing, as the `[controller.linear]` table has it.
//!
//! When the target is not met, [`Diagnosis`] says what limits the peak: the same controller
//! evaluated without the delays and with the sensors on the bearings (collocated), and the
//! closed-loop mode nearest the peak.

use std::f64::consts::PI;

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use nalgebra::Complex;

use super::{LoopModel, ModeEigen, Sampled};
use crate::commission::report::sensitivity_panels;
use crate::commission::{DEFAULT_AMPLITUDE_FRACTION, FINE_POINTS_PER_DECADE};
use crate::plot::bode::LogFrequencyChart;
use crate::plot::{Curve, Stroke, PALETTE};
use crate::{Error, Result};
use amb_core::control::{ControllerConfig, Law};
use amb_core::plant::bearing::BearingKind;
use amb_core::rotor::ModalModel;
use amb_rig::assembly::min_clearance_m;
use amb_rig::config::range::Range;
use amb_rig::config::Rig;
use amb_rig::zones::{Zone, SENSITIVITY_LIMITS};

/// Range of `--max-sensitivity` (the target peak |G_s|).
pub const TARGET_PEAK: Range = Range::new(1.1, 10.0, "");

/// The least logarithmic decrement of every closed-loop mode (API 617's stability
/// criterion, δ > 0.1), or the mode's own where that is less (module doc).
pub const LEAST_LOG_DECREMENT: f64 = 0.1;

/// The bound of the noise current as a fraction of the control range i_max − i₀.
pub const NOISE_FRACTION: f64 = 0.01;

/// How far inside each bound the search keeps, relative: the design rounded to three
/// significant digits, and judged on the fine grid, still holds them.
pub const SEARCH_MARGIN: f64 = 0.01;

/// Points per decade of the search's sensitivity grid.
pub const SEARCH_POINTS_PER_DECADE: usize = 60;

/// Lines of the noise current's grid over 0 … Nyquist (midpoints).
const NOISE_LINES: usize = 400;

/// The design's constraints, in numbers for the rig.
#[derive(Debug, Clone, Copy)]
pub struct Constraints {
    /// Least damping ratio of every closed-loop mode.
    pub least_zeta: f64,
    /// The disturbance at the reading, m (amplitude of one line).
    pub disturbance_m: f64,
    /// The current it may cause, A (amplitude).
    pub current_limit_a: f64,
    /// The sensor noise, m rms per sample.
    pub noise_m: f64,
    /// The noise current it may cause, A rms.
    pub noise_limit_a: f64,
}

/// One AMB's peak.
#[derive(Debug, Clone)]
pub struct AxisPeak {
    /// The bearing (its x and y axes share the peak: the rotor is axisymmetric).
    pub bearing: String,
    /// max |G_s|.
    pub peak: f64,
    /// At, Hz.
    pub frequency_hz: f64,
    /// At spin, Hz.
    pub speed_hz: f64,
    /// ISO 14839-3 zone of the peak.
    pub zone: Zone,
}

/// What a controller gives on the rig.
#[derive(Debug, Clone)]
pub struct Figures {
    /// Per AMB.
    pub peaks: Vec<AxisPeak>,
    /// Least damping ratio of a closed-loop rotor mode over the speeds, its speed (Hz) and
    /// the mode (1-based).
    pub least_zeta: (f64, f64, usize),
    /// The least ζ_k / ζ_required,k over the modes and speeds (≥ 1: the damping constraint
    /// holds; < 0: unstable).
    pub damping_ratio: f64,
    /// Largest current the disturbance causes, A.
    pub current_a: f64,
    /// Noise current, A rms.
    pub noise_a: f64,
}

impl Figures {
    /// The worst peak over the AMBs.
    pub fn worst(&self) -> Option<&AxisPeak> {
        self.peaks.iter().max_by(|a, b| a.peak.total_cmp(&b.peak))
    }

    /// Whether it satisfies `c`.
    pub fn admissible(&self, c: &Constraints) -> bool {
        self.damping_ratio >= 1.0
            && self.current_a <= c.current_limit_a
            && self.noise_a <= c.noise_limit_a
    }
}

/// What limits the peak of a design that misses the target.
#[derive(Debug, Clone)]
pub struct Diagnosis {
    /// The worst peak of the same controller with no delay (computation and amplifier lag).
    pub without_delay: f64,
    /// The worst peak of the same controller with the sensors on the bearings.
    pub collocated: f64,
    /// The closed-loop mode nearest the worst peak's frequency, at its speed.
    pub mode: Option<ModeEigen>,
    /// The constraints at their bound (within 2 %), in words.
    pub active: Vec<&'static str>,
}

/// A finished design.
#[derive(Debug, Clone)]
pub struct SensitivityDesign {
    /// Rig name.
    pub rig: String,
    /// The target peak |G_s|.
    pub target: f64,
    /// Speeds, Hz.
    pub speeds_hz: Vec<f64>,
    /// Band, Hz.
    pub band_hz: (f64, f64),
    /// The constraints.
    pub constraints: Constraints,
    /// The rig's controller and what it gives.
    pub before: (ControllerConfig, Figures),
    /// The design (rounded as printed) and what it gives.
    pub after: (ControllerConfig, Figures),
    /// Objective evaluations of the search.
    pub evaluations: usize,
    /// Why the target is missed (None: met).
    pub diagnosis: Option<Diagnosis>,
}

impl SensitivityDesign {
    /// Whether every AMB's peak is below the target and every constraint holds.
    pub fn met(&self) -> bool {
        let f = &self.after.1;
        f.admissible(&self.constraints) && f.peaks.iter().all(|p| p.peak <= self.target)
    }

    /// The rig with the designed controller.
    pub fn rig_with(&self, rig: &Rig) -> Rig {
        let mut r = rig.clone();
        r.controller = Some(self.after.0.clone());
        r
    }
}

/// A plant's frequency response at one frequency, AMB readings over AMB commands.
type Response = nalgebra::DMatrix<Complex<f64>>;

/// The plant's response on a frequency grid at a set of speeds: per speed and frequency the
/// forward P(+f) and backward P(−f) of [`LoopModel::plant_response`], and per speed the
/// sampled plants for the eigenvalues. Made once; every candidate controller is applied to it.
struct Grid {
    freqs_hz: Vec<f64>,
    speeds_hz: Vec<f64>,
    /// [speed][frequency] → (P(+f), P(−f)).
    p: Vec<Vec<(Response, Response)>>,
    /// [speed] → (sampled for sign +1, for −1).
    sampled: Vec<(Sampled, Sampled)>,
    /// Standstill plant on the noise grid: (f, P(+f)).
    noise: Vec<(f64, Response)>,
}

impl Grid {
    fn new(m: &LoopModel, speeds_hz: &[f64], band_hz: (f64, f64), per_decade: usize) -> Grid {
        let (lo, hi) = band_hz;
        let n = ((hi / lo).log10() * per_decade as f64).ceil().max(2.0) as usize;
        let freqs_hz: Vec<f64> = (0..=n)
            .map(|i| lo * (hi / lo).powf(i as f64 / n as f64))
            .collect();
        let sampled: Vec<(Sampled, Sampled)> = speeds_hz
            .iter()
            .map(|&v| (m.sample(v, 1.0), m.sample(v, -1.0)))
            .collect();
        let nb = m.amb.len();
        let nan = || nalgebra::DMatrix::from_element(nb, nb, Complex::new(f64::NAN, 0.0));
        let p = speeds_hz
            .iter()
            .zip(&sampled)
            .map(|(&v, pair)| {
                freqs_hz
                    .iter()
                    .map(|&f| {
                        let fw = if f > v { &pair.0 } else { &pair.1 };
                        (
                            m.plant_response(fw, f).unwrap_or_else(nan),
                            m.plant_response(&pair.1, -f).unwrap_or_else(nan),
                        )
                    })
                    .collect()
            })
            .collect();
        let nyquist = 0.5 / m.step_s;
        let still = m.sample(0.0, 1.0);
        let noise = (0..NOISE_LINES)
            .map(|i| {
                let f = (i as f64 + 0.5) / NOISE_LINES as f64 * nyquist;
                (f, m.plant_response(&still, f).unwrap_or_else(nan))
            })
            .collect();
        Grid {
            freqs_hz,
            speeds_hz: speeds_hz.to_vec(),
            p,
            sampled,
            noise,
        }
    }

    /// What `m` (a candidate on this grid's plant) gives. `m`'s AMB names name the peaks.
    fn figures(&self, m: &LoopModel, c: &Constraints) -> Figures {
        let nb = m.amb.len();
        let mut peaks: Vec<AxisPeak> = m
            .amb
            .iter()
            .map(|a| AxisPeak {
                bearing: a.name.clone(),
                peak: 0.0,
                frequency_hz: 0.0,
                speed_hz: 0.0,
                zone: Zone::A,
            })
            .collect();
        let mut current = 0.0f64;
        for (si, &v) in self.speeds_hz.iter().enumerate() {
            for (fi, &f) in self.freqs_hz.iter().enumerate() {
                let (pf, pb) = &self.p[si][fi];
                let r = m.loop_response(pf, f).zip(m.loop_response(pb, -f)).map(
                    |((sf, cf), (sb, cb))| {
                        let g: Vec<f64> = (0..nb)
                            .map(|j| 0.5 * (sf[j] + sb[j].conj()).norm())
                            .collect();
                        let i: Vec<f64> = (0..nb)
                            .map(|j| 0.5 * (cf[j] + cb[j].conj()).norm())
                            .collect();
                        (g, i)
                    },
                );
                for j in 0..nb {
                    let (g, i) = r
                        .as_ref()
                        .map_or((f64::INFINITY, f64::INFINITY), |(g, i)| (g[j], i[j]));
                    let g = if g.is_finite() { g } else { f64::INFINITY };
                    if g > peaks[j].peak || peaks[j].peak == 0.0 {
                        peaks[j].peak = g;
                        peaks[j].frequency_hz = f;
                        peaks[j].speed_hz = v;
                    }
                    current = current.max(if i.is_finite() { i } else { f64::INFINITY });
                }
            }
        }
        for p in &mut peaks {
            p.zone = Zone::of(p.peak, &SENSITIVITY_LIMITS);
        }
        let mut noise2 = 0.0;
        for (f, p) in &self.noise {
            let i = m.loop_response(p, *f).map_or(f64::INFINITY, |(_, cur)| {
                cur.iter().map(|x| x.norm_sqr()).fold(0.0, f64::max)
            });
            noise2 += i / NOISE_LINES as f64;
        }
        let mut damping_ratio = f64::INFINITY;
        let mut least_zeta = (f64::INFINITY, 0.0, 0);
        for (&v, pair) in self.speeds_hz.iter().zip(&self.sampled) {
            let (r, z, k) = damping(m, c, v, pair);
            damping_ratio = damping_ratio.min(r);
            if z < least_zeta.0 {
                least_zeta = (z, v, k);
            }
        }
        Figures {
            peaks,
            least_zeta,
            damping_ratio,
            current_a: current * c.disturbance_m,
            noise_a: noise2.sqrt() * c.noise_m,
        }
    }
}

/// At `speed_hz`: (the least ratio ζ_k / ζ_required,k over the rotor modes, with
/// ζ_required,k = min(ζ_least, the mode's own damping ratio); the least ζ of a mode and that
/// mode (1-based)). An unstable eigenvalue outside the modes (a filter's) gives a ratio −1.
fn damping(
    m: &LoopModel,
    c: &Constraints,
    speed_hz: f64,
    pair: &(Sampled, Sampled),
) -> (f64, f64, usize) {
    let p = m.at_speed_sampled(speed_hz, pair);
    let mut ratio = if p.other_unstable.is_empty() {
        f64::INFINITY
    } else {
        -1.0
    };
    let mut least = (f64::INFINITY, 0);
    for e in &p.modes {
        let required = c.least_zeta.min(m.own_damping_ratio(e.mode));
        ratio = ratio.min(e.damping_ratio / required);
        if e.damping_ratio < least.0 {
            least = (e.damping_ratio, e.mode + 1);
        }
    }
    (ratio, least.0, least.1)
}

/// The constraints of [`design_for_sensitivity`] for `rig` (see the module doc).
pub fn constraints(rig: &Rig) -> Result<Constraints> {
    let plant = rig.plant_config()?;
    let (bias, reach) = plant
        .bearings
        .iter()
        .filter_map(|b| match b.kind {
            BearingKind::Amb(m) => Some((m.bias_current_a, m.max_current_a - m.bias_current_a)),
            BearingKind::Linear { .. } => None,
        })
        .fold((f64::INFINITY, f64::INFINITY), |a, b| {
            (a.0.min(b.0), a.1.min(b.1))
        });
    if !bias.is_finite() {
        return Err(Error::Check("the rig has no AMB: nothing to design".into()));
    }
    let clearance = min_clearance_m(rig)?.ok_or_else(|| {
        Error::Usage("the rig has no [[touchdown]] bearings: no commissioning excitation".into())
    })?;
    let noise_m = plant
        .sensors
        .iter()
        .map(|s| (s.channel.noise_rms.powi(2) + s.channel.resolution.powi(2) / 12.0).sqrt())
        .fold(0.0, f64::max);
    Ok(Constraints {
        least_zeta: LEAST_LOG_DECREMENT / (2.0 * PI),
        disturbance_m: DEFAULT_AMPLITUDE_FRACTION * clearance,
        current_limit_a: bias.min(reach),
        noise_m,
        noise_limit_a: NOISE_FRACTION * reach,
    })
}

/// The linear law with stiffness `k`, damping `c` and velocity cutoff `f_v` on `base`'s
/// delay and notches.
fn candidate(base: &ControllerConfig, k: f64, c: f64, f_v: f64) -> ControllerConfig {
    let integral = match base.law {
        Law::Linear {
            integral_n_per_m_s, ..
        } => integral_n_per_m_s,
        Law::Pid { .. } => 0.0,
    };
    ControllerConfig {
        law: Law::Linear {
            stiffness_n_per_m: Some(k),
            damping_n_s_per_m: c,
            integral_n_per_m_s: integral,
        },
        velocity_cutoff_hz: f_v,
        ..base.clone()
    }
}

/// Three significant digits.
fn round3(x: f64) -> f64 {
    let e = 10f64.powi(x.abs().log10().floor() as i32 - 2);
    (x / e).round() * e
}

/// The search's objective on a grid.
struct Objective<'a> {
    model: &'a LoopModel,
    grid: &'a Grid,
    base: &'a ControllerConfig,
    constraints: Constraints,
    /// Box of ln k, ln c, ln f_v.
    bounds: [(f64, f64); 3],
    evaluations: std::cell::Cell<usize>,
}

impl Objective<'_> {
    fn controller(&self, x: &[f64]) -> ControllerConfig {
        let v: Vec<f64> = x
            .iter()
            .zip(&self.bounds)
            .map(|(x, (lo, hi))| x.clamp(*lo, *hi).exp())
            .collect();
        candidate(self.base, v[0], v[1], v[2])
    }

    fn value(&self, x: &[f64]) -> f64 {
        self.evaluations.set(self.evaluations.get() + 1);
        let outside: f64 = x
            .iter()
            .zip(&self.bounds)
            .map(|(x, (lo, hi))| (lo - x).max(0.0) + (x - hi).max(0.0))
            .sum();
        let f = self.grid.figures(
            &self.model.with_controller(&self.controller(x)),
            &self.constraints,
        );
        let c = &self.constraints;
        let peak = f.worst().map_or(f64::INFINITY, |p| p.peak);
        let m = 1.0 + SEARCH_MARGIN;
        let violation = (m - f.damping_ratio).max(0.0)
            + (m * f.current_a / c.current_limit_a - 1.0).max(0.0)
            + (m * f.noise_a / c.noise_limit_a - 1.0).max(0.0)
            + outside;
        let j = peak.min(1e3) + 100.0 * violation.min(1e3);
        if j.is_finite() {
            j
        } else {
            1e6
        }
    }
}

/// Nelder–Mead from `start` with a simplex of ×1.5 steps; returns the best point.
fn search(obj: &Objective, start: &[f64], iterations: u64) -> Result<Vec<f64>> {
    let mut simplex = vec![start.to_vec()];
    for i in 0..start.len() {
        let mut v = start.to_vec();
        v[i] += 1.5f64.ln();
        simplex.push(v);
    }
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(1e-4)
        .map_err(|e| Error::Check(format!("Nelder–Mead: {e}")))?;
    let res = Executor::new(obj, solver)
        .configure(|s| s.max_iters(iterations))
        .run()
        .map_err(|e| Error::Check(format!("Nelder–Mead: {e}")))?;
    Ok(res
        .state()
        .get_best_param()
        .cloned()
        .unwrap_or_else(|| start.to_vec()))
}

impl CostFunction for &Objective<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Vec<f64>) -> std::result::Result<f64, argmin::core::Error> {
        Ok(self.value(x))
    }
}

/// Designs the linear law of `rig` for the smallest peak |G_s| over its AMBs and `speeds_hz`
/// on `band_hz`, against `target` (module doc), with at most `iterations` Nelder–Mead
/// iterations per start (the search restarts once from its best point).
pub fn design_for_sensitivity(
    rig: &Rig,
    target: f64,
    speeds_hz: &[f64],
    band_hz: (f64, f64),
    iterations: u64,
) -> Result<SensitivityDesign> {
    let built = ModalModel::build(&rig.rotor, rig.modes)?;
    let base = rig
        .controller
        .clone()
        .ok_or_else(|| Error::Check("the rig has no [controller] section".into()))?;
    let model = LoopModel::new(rig, &built, Some(&base))?;
    if !model.is_sampled() {
        return Err(Error::Check("the rig has no AMB: nothing to design".into()));
    }
    let (lo, hi) = band_hz;
    let nyquist = 0.5 * rig.loop_rate_hz;
    if !(lo > 0.0 && hi > lo && hi < nyquist) {
        return Err(Error::Usage(format!(
            "--band {lo}-{hi}: needs 0 < low < high < the Nyquist frequency {nyquist} Hz"
        )));
    }
    let constraints = constraints(rig)?;
    let coarse = Grid::new(&model, speeds_hz, band_hz, SEARCH_POINTS_PER_DECADE);
    let fine = Grid::new(&model, speeds_hz, band_hz, FINE_POINTS_PER_DECADE);
    let before = fine.figures(&model, &constraints);
    let (k0, c0) = match base.law {
        Law::Linear {
            stiffness_n_per_m,
            damping_n_s_per_m,
            ..
        } => {
            let assigned = model
                .amb
                .iter()
                .map(|a| a.assigned_n_per_m.ln())
                .sum::<f64>()
                / model.amb.len() as f64;
            (
                stiffness_n_per_m.map_or(assigned, f64::ln),
                damping_n_s_per_m.ln(),
            )
        }
        Law::Pid { .. } => {
            return Err(Error::Check(
                "design derives the linear law; the rig's law is pid".into(),
            ))
        }
    };
    let obj = Objective {
        model: &model,
        grid: &coarse,
        base: &base,
        constraints,
        bounds: [
            (1e4f64.ln(), 1e8f64.ln()),
            (10f64.ln(), 1e6f64.ln()),
            (10f64.ln(), (0.45 * rig.loop_rate_hz).ln()),
        ],
        evaluations: std::cell::Cell::new(0),
    };
    let start = vec![k0, c0.max(obj.bounds[1].0), base.velocity_cutoff_hz.ln()];
    let first = search(&obj, &start, iterations)?;
    let best = search(&obj, &first, iterations)?;
    let raw = obj.controller(&best);
    let Law::Linear {
        stiffness_n_per_m: Some(k),
        damping_n_s_per_m: c,
        ..
    } = raw.law
    else {
        unreachable!("candidate() makes the linear law with k")
    };
    let designed = candidate(&base, round3(k), round3(c), round3(raw.velocity_cutoff_hz));
    let designed_model = model.with_controller(&designed);
    let after = fine.figures(&designed_model, &constraints);
    let mut out = SensitivityDesign {
        rig: rig.name.clone(),
        target,
        speeds_hz: speeds_hz.to_vec(),
        band_hz,
        constraints,
        before: (base.clone(), before),
        after: (designed, after),
        evaluations: obj.evaluations.get(),
        diagnosis: None,
    };
    if !out.met() {
        out.diagnosis = Some(diagnose(&designed_model, &fine, &out));
    }
    Ok(out)
}

fn diagnose(m: &LoopModel, grid: &Grid, d: &SensitivityDesign) -> Diagnosis {
    let c = &d.constraints;
    let worst = |f: &Figures| f.worst().map_or(f64::NAN, |p| p.peak);
    // The counterfactual plants differ from the grid's: their own grid at the speeds.
    let other = |lm: LoopModel| {
        let g = Grid::new(&lm, &grid.speeds_hz, d.band_hz, SEARCH_POINTS_PER_DECADE);
        worst(&g.figures(&lm, c))
    };
    let f = &d.after.1;
    let mode = f.worst().and_then(|p| {
        m.at_speed(p.speed_hz).modes.into_iter().min_by(|a, b| {
            (a.frequency_hz - p.frequency_hz)
                .abs()
                .total_cmp(&(b.frequency_hz - p.frequency_hz).abs())
        })
    });
    let mut active = Vec::new();
    if f.damping_ratio < 1.02 {
        active.push("the least damping ratio");
    }
    if f.current_a > 0.98 * c.current_limit_a {
        active.push("the control current for the commissioning excitation");
    }
    if f.noise_a > 0.98 * c.noise_limit_a {
        active.push("the noise current");
    }
    Diagnosis {
        without_delay: other(m.without_delay()),
        collocated: other(m.collocated()),
        mode,
        active,
    }
}

/// The `[controller]` table of `c` to paste into a rig file.
pub fn format_controller(c: &ControllerConfig) -> String {
    let mut t = format!(
        "[controller]\nlaw = \"linear\"\ndelay_samples = {}\nvelocity_cutoff_hz = {}\n\n[controller.linear]\n",
        c.delay_samples, c.velocity_cutoff_hz
    );
    if let Law::Linear {
        stiffness_n_per_m,
        damping_n_s_per_m,
        integral_n_per_m_s,
    } = c.law
    {
        if let Some(k) = stiffness_n_per_m {
            t += &format!("stiffness = {k:e}\n");
        }
        t += &format!("damping = {damping_n_s_per_m}\n");
        if integral_n_per_m_s != 0.0 {
            t += &format!("integral = {integral_n_per_m_s}\n");
        }
    }
    t
}

fn law_line(c: &ControllerConfig) -> String {
    match c.law {
        Law::Linear {
            stiffness_n_per_m,
            damping_n_s_per_m,
            ..
        } => format!(
            "k = {}, c = {damping_n_s_per_m:.0} N·s/m, velocity cutoff {} Hz, delay {} sample(s)",
            stiffness_n_per_m.map_or("each bearing's assigned stiffness".to_string(), |k| {
                format!("{k:.3e} N/m")
            }),
            c.velocity_cutoff_hz,
            c.delay_samples
        ),
        Law::Pid { .. } => "pid".to_string(),
    }
}

/// The design's text: the constraints, the controller before and after with their peaks per
/// AMB and zones, the verdict and, when missed, what limits it; then the table to paste.
pub fn format_design(d: &SensitivityDesign) -> String {
    use std::fmt::Write;
    let c = &d.constraints;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "sensitivity design of the linear law for rig {}: target peak |G_s| ≤ {} (ISO 14839-3 \
         zone A below 3, B below 4, C below 5) on every AMB axis, {}–{} Hz, at {} … {} Hz spin",
        d.rig,
        d.target,
        d.band_hz.0,
        d.band_hz.1,
        d.speeds_hz.first().copied().unwrap_or(0.0),
        d.speeds_hz.last().copied().unwrap_or(0.0)
    );
    let _ = writeln!(
        t,
        "constraints: every closed-loop mode ζ ≥ {:.4} (log decrement {LEAST_LOG_DECREMENT}, \
         API 617) or, where the rotor's own damping is less, its own; control current ≤ {:.2} A for a {:.1} µm line at the reading (the \
         commissioning excitation); sensor-noise current ≤ {:.3} A rms (noise {:.2e} m rms)",
        c.least_zeta,
        c.current_limit_a,
        c.disturbance_m * 1e6,
        c.noise_limit_a,
        c.noise_m
    );
    for (label, (ctrl, f)) in [("before (the rig's)", &d.before), ("designed", &d.after)] {
        let _ = writeln!(t, "{label}: {}", law_line(ctrl));
        for p in &f.peaks {
            let _ = writeln!(
                t,
                "  {:<10} peak |G_s| {:.2} ({:.1} dB) at {:.1} Hz, {:.1} Hz spin: zone {}",
                format!("{}.x/y", p.bearing),
                p.peak,
                amb_rig::zones::db(p.peak),
                p.frequency_hz,
                p.speed_hz,
                p.zone.letter()
            );
        }
        let _ =
            writeln!(
            t,
            "  least ζ {:.4} (mode {} at {:.1} Hz spin){}; current {:.2} A; noise current {:.4} \
             A rms{}",
            f.least_zeta.0,
            f.least_zeta.2,
            f.least_zeta.1,
            if f.least_zeta.0 < 0.0 { ": UNSTABLE" } else { "" },
            f.current_a,
            f.noise_a,
            if f.admissible(c) {
                ""
            } else {
                " — violates a constraint"
            }
        );
    }
    let _ = writeln!(
        t,
        "search: Nelder–Mead (argmin) over k, c and the velocity cutoff, {} evaluations",
        d.evaluations
    );
    if d.met() {
        let _ = writeln!(t, "target met on every AMB axis");
    } else if let Some(g) = &d.diagnosis {
        let worst = d.after.1.worst().map_or(f64::NAN, |p| p.peak);
        let _ = writeln!(
            t,
            "target NOT met: best worst-axis peak {worst:.2}; the same controller gives {:.2} \
             without the delays and {:.2} with collocated sensors",
            g.without_delay, g.collocated
        );
        let mode = match &g.mode {
            Some(m) => format!(
                "mode {} ({:?}, {:.1} Hz, ζ {:.3})",
                m.mode + 1,
                m.whirl,
                m.frequency_hz,
                m.damping_ratio
            ),
            None => "no mode".to_string(),
        };
        let limit = if g.without_delay <= d.target && g.without_delay <= g.collocated {
            "the delay: without it the same controller meets the target".to_string()
        } else if g.collocated <= d.target {
            "the non-collocation: with collocated sensors the same controller meets the target"
                .to_string()
        } else if !g.active.is_empty() {
            format!(
                "the constraints at their bound ({}); neither the delay nor the \
                 non-collocation alone",
                g.active.join(", ")
            )
        } else {
            format!("{mode}, near the peak")
        };
        let _ = writeln!(t, "what limits it: {limit}; the peak sits at {mode}");
    }
    let _ = writeln!(t, "\n{}", format_controller(&d.after.0));
    t
}

/// What `rig`'s own controller gives against the design's constraints, at `speeds_hz` over
/// `band_hz` on the commissioning's fine grid: the figures [`design_for_sensitivity`]
/// prints, for a rig file as it is (e.g. one with a designed `[controller]` pasted in).
pub fn evaluate(
    rig: &Rig,
    speeds_hz: &[f64],
    band_hz: (f64, f64),
) -> Result<(Figures, Constraints)> {
    let built = ModalModel::build(&rig.rotor, rig.modes)?;
    let model = LoopModel::new(rig, &built, None)?;
    if !model.is_sampled() {
        return Err(Error::Check("the rig has no AMB with a controller".into()));
    }
    let c = constraints(rig)?;
    let grid = Grid::new(&model, speeds_hz, band_hz, FINE_POINTS_PER_DECADE);
    Ok((grid.figures(&model, &c), c))
}

/// The before/after Bode chart of a design: the analytic standstill G_s of every AMB of
/// `before` (the rig as it was) and of `after` (the rig with the designed controller) over
/// `band_hz`, magnitude over the ISO 14839-3 zone bands and phase: one colour per bearing,
/// dashed before and solid after.
pub fn bode_chart(before: &Rig, after: &Rig, band_hz: (f64, f64)) -> Result<LogFrequencyChart> {
    let built = ModalModel::build(&before.rotor, before.modes)?;
    let (lo, hi) = band_hz;
    let n = ((hi / lo).log10() * FINE_POINTS_PER_DECADE as f64)
        .ceil()
        .max(2.0) as usize;
    let freqs: Vec<f64> = (0..=n)
        .map(|i| lo * (hi / lo).powf(i as f64 / n as f64))
        .collect();
    let (mut mag, mut phase) = (vec![], vec![]);
    for (label, rig, stroke) in [
        ("before", before, Stroke::Dashed),
        ("designed", after, Stroke::Solid),
    ] {
        let m = LoopModel::new(rig, &built, None)?;
        let g: Vec<Vec<Complex<f64>>> = freqs.iter().map(|&f| m.sensitivity(f)).collect();
        for (j, name) in m.amb_names().iter().enumerate() {
            let color = PALETTE[[2, 3, 4, 6, 5, 7][j % 6]];
            let pts = |v: &dyn Fn(Complex<f64>) -> f64| -> Vec<(f64, f64)> {
                freqs.iter().zip(&g).map(|(&f, g)| (f, v(g[j]))).collect()
            };
            let curve =
                |points| Curve::line(format!("{name} {label}"), color, points).with_stroke(stroke);
            mag.push(curve(pts(&|g| amb_rig::zones::db(g.norm()))));
            phase.push(curve(pts(&|g| g.arg().to_degrees())));
        }
    }
    Ok(LogFrequencyChart {
        title: format!(
            "Analytic sensitivity G_s at standstill, {}: before and after the design",
            before.name
        ),
        x_range_hz: band_hz,
        panels: sensitivity_panels(mag, phase),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rsm() -> Rig {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../hil/rsm.toml");
        amb_rig::config::load_rig(&path, &[]).unwrap()
    }

    /// The grid's sensitivity at standstill is the commissioning's analytic one
    /// ([`LoopModel::sensitivity`], which ISO 14839-3's measurement is compared with): the
    /// same peak on the same grid to round-off, so the design optimizes what is measured.
    #[test]
    fn grid_peak_at_standstill_is_the_commissioning_peak() {
        let rig = rsm();
        let built = ModalModel::build(&rig.rotor, rig.modes).unwrap();
        let m = LoopModel::new(&rig, &built, None).unwrap();
        let c = constraints(&rig).unwrap();
        let g = Grid::new(&m, &[0.0], (1.0, 2000.0), FINE_POINTS_PER_DECADE);
        let f = g.figures(&m, &c);
        for (j, p) in f.peaks.iter().enumerate() {
            let (want, at) = crate::commission::fine_peak(&m, j, (1.0, 2000.0));
            assert!((p.peak - want).abs() < 1e-9 * want, "{} vs {want}", p.peak);
            assert_eq!(p.frequency_hz, at);
        }
    }

    /// The search lowers the worst peak of the RSM rig's damping-ratio design (4.46/4.68 at
    /// standstill, zone C) and ends admissible: every mode damped as required, the
    /// excitation's current and the noise current within their bounds (at standstill only,
    /// 40 iterations per start, to keep the test short).
    #[test]
    fn search_lowers_the_peak_within_the_constraints() {
        let rig = rsm();
        let d = design_for_sensitivity(&rig, 3.0, &[0.0], (1.0, 2000.0), 40).unwrap();
        let (before, after) = (&d.before.1, &d.after.1);
        let worst = |f: &Figures| f.worst().unwrap().peak;
        assert!(
            worst(after) < worst(before) - 0.5,
            "{} vs {}",
            worst(after),
            worst(before)
        );
        assert!(
            after.admissible(&d.constraints),
            "{after:?} {:?}",
            d.constraints
        );
        assert!(format_design(&d).contains("[controller.linear]"));
    }

    /// The shipped hil/rsm-commissioned.toml (the design pasted into the RSM rig) gives what
    /// its comment says, at standstill and at 25 Hz: zone A on both AMBs and every
    /// constraint held; the RSM rig's own controller is in zone C there.
    #[test]
    fn the_commissioned_rig_is_zone_a_within_the_constraints() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../hil/rsm-commissioned.toml");
        let rig = amb_rig::config::load_rig(&path, &[]).unwrap();
        let (f, c) = evaluate(&rig, &[0.0, 25.0], (1.0, 2000.0)).unwrap();
        assert!(f.admissible(&c), "{f:?} {c:?}");
        for p in &f.peaks {
            assert_eq!(p.zone, Zone::A, "{p:?}");
        }
        let (g, _) = evaluate(&rsm(), &[0.0, 25.0], (1.0, 2000.0)).unwrap();
        for p in &g.peaks {
            assert_eq!(p.zone, Zone::C, "{p:?}");
        }
    }
}
