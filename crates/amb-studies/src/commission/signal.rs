//! Excitation signals of a sensitivity measurement and the estimate of G_s from what the
//! loop recorded.
//!
//! A design is a list of steps, each a table played on every axis in turn: `settle_blocks`
//! blocks skipped for the transient, then `blocks` averaged, a block being one table length.
//!
//! * Periodic excitation, one step: one period of N samples (f₀ = rate/N ≤ the band's lower
//!   end), the measured lines on the DFT grid k·f₀, log-spaced over the band. `multisine`:
//!   equal amplitudes on the lines, Schroeder phases φ_l = −π·l(l−1)/L (a low crest factor);
//!   `chirp`: a logarithmic sweep over the band in one period, repeated. The table is scaled
//!   to the peak amplitude asked for.
//! * `sine-sweep` (stepped sine, what a dynamic signal analyser does): one step per line, the
//!   lines log-spaced over the band; the table of line l is one block of N_l samples holding
//!   k_l whole periods, so that f_l = k_l·rate/N_l exactly (leakage-free: the single-bin DFT
//!   at bin k_l sees no other frequency of the excitation; no window). k_l is the least number
//!   of periods that fills [`MIN_BLOCK_SAMPLES`] samples, N_l = round(k_l·rate/f), the line
//!   moves to k_l·rate/N_l (≤ 1/(2·N_l) off the log grid, relatively). The table is a sine
//!   (it starts at zero: no step at the switch) scaled to the peak amplitude asked for: the
//!   whole amplitude on one line. Settling per line: at least `settle_periods` periods and at
//!   least `line_settle_s`, rounded up to whole blocks (the caller states the rule for
//!   `line_settle_s`; `commission::line_settle_s`).
//!
//! Estimate per line of a step after its settling blocks, over P blocks: Y_p(k) the DFT of
//! the sent reading in block p, D(k) of the excitation (the same every block):
//! G_s = mean_p Y_p / D (the H1 estimate with a noise-free input), coherence
//! γ² = |Σ Y_p|² / (P·Σ|Y_p|²) (1 for a noise-free periodic response; noise, drift, a
//! transient not yet died out or a non-linearity lower it). The same estimate for every kind.

use std::f64::consts::PI;

use nalgebra::Complex;

/// The kind of excitation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExcitationKind {
    /// Equal-amplitude lines, Schroeder phases.
    Multisine,
    /// Logarithmic sweep over the band, once per period.
    Chirp,
    /// Stepped sine: one frequency at a time, log-spaced over the band.
    SineSweep,
}

impl std::str::FromStr for ExcitationKind {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "multisine" => Ok(ExcitationKind::Multisine),
            "chirp" => Ok(ExcitationKind::Chirp),
            "sine-sweep" => Ok(ExcitationKind::SineSweep),
            _ => Err(format!(
                "`{s}` is not an excitation (multisine, chirp, sine-sweep)"
            )),
        }
    }
}

impl ExcitationKind {
    /// The number of lines `--lines` defaults to: 60 for a periodic excitation (one period
    /// carries them all), 30 for a stepped sine (each line costs its own settling: 30 lines
    /// over three decades are 10 a decade, a ratio of 1.26 between neighbours, fine enough to
    /// put a line within ±12 % of any resonance).
    pub fn default_lines(self) -> usize {
        match self {
            ExcitationKind::Multisine | ExcitationKind::Chirp => 60,
            ExcitationKind::SineSweep => 30,
        }
    }

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ExcitationKind::Multisine => "multisine",
            ExcitationKind::Chirp => "chirp",
            ExcitationKind::SineSweep => "sine-sweep",
        }
    }
}

/// Least samples in a stepped-sine block: a line's frequency moves by at most 1/400 of
/// itself from the log grid to fit whole periods into the block, and the single-bin DFT
/// averages 200 samples of sensor noise per block.
pub const MIN_BLOCK_SAMPLES: usize = 200;

/// How long each step is held.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Periodic excitation: periods skipped for the transient; stepped sine: the least
    /// periods of the line skipped.
    pub settle_periods: usize,
    /// Blocks (periods) averaged per step.
    pub blocks: usize,
    /// Stepped sine: the least settling time per line, s.
    pub line_settle_s: f64,
}

/// One step of a design: a table played on an axis, its lines and settling.
#[derive(Debug, Clone)]
pub struct Step {
    /// One block (a period of a periodic excitation; whole periods of a sine), m.
    pub table_m: Vec<f64>,
    /// DFT bins of the measured lines in the block (frequency k·rate/N).
    pub bins: Vec<usize>,
    /// Blocks skipped for the transient.
    pub settle_blocks: usize,
}

/// A designed excitation: its steps and lines.
#[derive(Debug, Clone)]
pub struct Design {
    /// The kind.
    pub kind: ExcitationKind,
    /// The steps, in order of frequency.
    pub steps: Vec<Step>,
    /// Blocks averaged per step.
    pub blocks: usize,
    /// Sample rate, Hz.
    pub rate_hz: f64,
}

impl Design {
    /// Frequency of bin `k` of step `s`, Hz.
    pub fn frequency_hz(&self, s: usize, k: usize) -> f64 {
        k as f64 * self.rate_hz / self.steps[s].table_m.len() as f64
    }

    /// Every line's frequency, in order, Hz.
    pub fn frequencies_hz(&self) -> Vec<f64> {
        (0..self.steps.len())
            .flat_map(|s| {
                self.steps[s]
                    .bins
                    .iter()
                    .map(move |&k| self.frequency_hz(s, k))
            })
            .collect()
    }

    /// The number of lines.
    pub fn lines(&self) -> usize {
        self.steps.iter().map(|s| s.bins.len()).sum()
    }

    /// Steps of the loop step `s` of the design takes on one axis.
    pub fn step_len(&self, s: usize) -> usize {
        (self.steps[s].settle_blocks + self.blocks) * self.steps[s].table_m.len()
    }

    /// The time one axis takes, s.
    pub fn duration_per_axis_s(&self) -> f64 {
        (0..self.steps.len())
            .map(|s| self.step_len(s))
            .sum::<usize>() as f64
            / self.rate_hz
    }
}

fn scale_to_peak(table: &mut [f64], amplitude_m: f64) {
    let peak = table.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if peak > 0.0 {
        for v in table {
            *v *= amplitude_m / peak;
        }
    }
}

/// Designs `kind` over `band_hz` at `rate_hz` with about `lines` lines, peak `amplitude_m`,
/// held as `timing` says. The band must lie in (0, rate/2).
pub fn design(
    kind: ExcitationKind,
    band_hz: (f64, f64),
    rate_hz: f64,
    lines: usize,
    amplitude_m: f64,
    timing: &Timing,
) -> Design {
    let steps = match kind {
        ExcitationKind::SineSweep => stepped_sine(band_hz, rate_hz, lines, amplitude_m, timing),
        _ => vec![periodic(kind, band_hz, rate_hz, lines, amplitude_m, timing)],
    };
    Design {
        kind,
        steps,
        blocks: timing.blocks.max(1),
        rate_hz,
    }
}

fn periodic(
    kind: ExcitationKind,
    band_hz: (f64, f64),
    rate_hz: f64,
    lines: usize,
    amplitude_m: f64,
    timing: &Timing,
) -> Step {
    let (lo, hi) = band_hz;
    let n = (rate_hz / lo).ceil().max(8.0) as usize;
    let f0 = rate_hz / n as f64;
    let k_hi = ((hi / f0).floor() as usize).min(n / 2 - 1).max(1);
    let k_lo = ((lo / f0).ceil() as usize).clamp(1, k_hi);
    let lines = lines.max(2);
    let mut bins: Vec<usize> = (0..lines)
        .map(|l| {
            let r = l as f64 / (lines - 1) as f64;
            (k_lo as f64 * (k_hi as f64 / k_lo as f64).powf(r)).round() as usize
        })
        .collect();
    bins.dedup();
    let mut table = vec![0.0; n];
    match kind {
        ExcitationKind::Multisine => {
            let l = bins.len() as f64;
            for (i, &k) in bins.iter().enumerate() {
                let li = (i + 1) as f64;
                let phase = -PI * li * (li - 1.0) / l;
                for (s, v) in table.iter_mut().enumerate() {
                    *v += (2.0 * PI * (k * s % n) as f64 / n as f64 + phase).cos();
                }
            }
        }
        _ => {
            let (f1, f2) = (
                bins[0] as f64 * f0,
                *bins.last().unwrap_or(&k_hi) as f64 * f0,
            );
            let period_s = n as f64 / rate_hz;
            let r = (f2 / f1).ln();
            for (s, v) in table.iter_mut().enumerate() {
                let t = s as f64 / rate_hz;
                let phase = if r > 0.0 {
                    2.0 * PI * f1 * period_s / r * ((r * t / period_s).exp() - 1.0)
                } else {
                    2.0 * PI * f1 * t
                };
                *v = phase.sin();
            }
        }
    }
    scale_to_peak(&mut table, amplitude_m);
    Step {
        table_m: table,
        bins,
        settle_blocks: timing.settle_periods,
    }
}

fn stepped_sine(
    band_hz: (f64, f64),
    rate_hz: f64,
    lines: usize,
    amplitude_m: f64,
    timing: &Timing,
) -> Vec<Step> {
    let (lo, hi) = band_hz;
    let lines = lines.max(2);
    let mut steps: Vec<Step> = Vec::with_capacity(lines);
    let mut last_hz = 0.0;
    for l in 0..lines {
        let f = lo * (hi / lo).powf(l as f64 / (lines - 1) as f64);
        // Whole periods in at least MIN_BLOCK_SAMPLES samples, below the Nyquist frequency.
        let k = ((f * MIN_BLOCK_SAMPLES as f64 / rate_hz).ceil() as usize).max(1);
        let n = ((k as f64 * rate_hz / f).round() as usize).max(2 * k + 1);
        let f_line = k as f64 * rate_hz / n as f64;
        if f_line <= last_hz {
            continue;
        }
        last_hz = f_line;
        let mut table: Vec<f64> = (0..n)
            .map(|s| (2.0 * PI * (k * s % n) as f64 / n as f64).sin())
            .collect();
        scale_to_peak(&mut table, amplitude_m);
        let settle_s = (timing.settle_periods as f64 / f_line).max(timing.line_settle_s);
        let block_s = n as f64 / rate_hz;
        steps.push(Step {
            table_m: table,
            bins: vec![k],
            settle_blocks: (settle_s / block_s - 1e-9).ceil().max(0.0) as usize,
        });
    }
    steps
}

/// G_s and γ² at one line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// G_s (output / input).
    pub g: Complex<f64>,
    /// Coherence γ², 0 … 1.
    pub coherence: f64,
}

fn dft(x: &[f64], k: usize) -> Complex<f64> {
    let n = x.len();
    let mut acc = Complex::new(0.0, 0.0);
    for (s, &v) in x.iter().enumerate() {
        let a = -2.0 * PI * (k * s % n) as f64 / n as f64;
        acc += Complex::from_polar(v, a);
    }
    acc
}

/// Estimates G_s at the lines of step `s` of the design from `sent_m` (the readings of one
/// axis's segment of that step, excitation included), skipping its settling blocks and
/// averaging the rest (whole blocks only).
pub fn estimate(design: &Design, s: usize, sent_m: &[f64]) -> Vec<Line> {
    let step = &design.steps[s];
    let n = step.table_m.len();
    let periods = sent_m.len() / n;
    let used: Vec<&[f64]> = (step.settle_blocks..periods)
        .map(|p| &sent_m[p * n..(p + 1) * n])
        .collect();
    step.bins
        .iter()
        .map(|&k| {
            let d = dft(&step.table_m, k);
            let ys: Vec<Complex<f64>> = used.iter().map(|y| dft(y, k)).collect();
            let sum: Complex<f64> = ys.iter().sum();
            let power: f64 = ys.iter().map(|y| y.norm_sqr()).sum();
            let p = ys.len().max(1) as f64;
            Line {
                frequency_hz: design.frequency_hz(s, k),
                g: sum / (p * d),
                coherence: if power > 0.0 {
                    sum.norm_sqr() / (p * power)
                } else {
                    0.0
                },
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const TIMING: Timing = Timing {
        settle_periods: 1,
        blocks: 3,
        line_settle_s: 0.0,
    };

    /// A known linear system: y_s = d_s − 0.5·d_{s−3} (periodic in each step's block), so
    /// G(k) = 1 − 0.5·e^{−j2πk·3/N} at every line, exactly, with coherence 1.
    #[test]
    fn estimate_recovers_a_known_filter() {
        for kind in [
            ExcitationKind::Multisine,
            ExcitationKind::Chirp,
            ExcitationKind::SineSweep,
        ] {
            let d = design(kind, (10.0, 400.0), 1000.0, 20, 1e-5, &TIMING);
            for (s, step) in d.steps.iter().enumerate() {
                let n = step.table_m.len();
                let peak = step.table_m.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                assert!((peak - 1e-5).abs() < 1e-18);
                let t = &step.table_m;
                let y: Vec<f64> = (0..d.step_len(s))
                    .map(|i| t[i % n] - 0.5 * t[(i + 4 * n - 3) % n])
                    .collect();
                for line in estimate(&d, s, &y) {
                    let k = line.frequency_hz * n as f64 / 1000.0;
                    let expect = Complex::new(1.0, 0.0)
                        - Complex::from_polar(0.5, -2.0 * PI * k * 3.0 / n as f64);
                    assert!((line.g - expect).norm() < 1e-9, "{kind:?} {line:?}");
                    assert!(line.coherence > 1.0 - 1e-9);
                }
            }
        }
    }

    /// Uncorrelated noise in the output lowers the coherence below 1.
    #[test]
    fn noise_lowers_coherence() {
        let d = design(
            ExcitationKind::Multisine,
            (10.0, 400.0),
            1000.0,
            10,
            1e-5,
            &TIMING,
        );
        let n = d.steps[0].table_m.len();
        let mut state = 1u64;
        let y: Vec<f64> = (0..5 * n)
            .map(|s| {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1);
                d.steps[0].table_m[s % n]
                    + 2e-5 * ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
            })
            .collect();
        let lines = estimate(&d, 0, &y);
        assert!(lines.iter().all(|l| l.coherence < 0.9999));
    }

    /// The stepped sine's lines: log-spaced over the band within the block's rounding, each
    /// exactly k whole periods in a block of at least MIN_BLOCK_SAMPLES samples (so the
    /// block's DFT of the table is A·N/2 at bin k and 0 at every other bin: leakage-free),
    /// and settled for at least the periods and the time asked for, in whole blocks.
    #[test]
    fn stepped_sine_lines_fit_whole_periods_into_their_blocks() {
        let timing = Timing {
            settle_periods: 3,
            blocks: 4,
            line_settle_s: 0.25,
        };
        let rate = 5000.0;
        let d = design(
            ExcitationKind::SineSweep,
            (2.0, 2000.0),
            rate,
            30,
            1e-5,
            &timing,
        );
        assert_eq!(d.lines(), 30);
        let f = d.frequencies_hz();
        for (l, step) in d.steps.iter().enumerate() {
            let n = step.table_m.len();
            let k = step.bins[0];
            assert!(n >= MIN_BLOCK_SAMPLES, "{l}: {n} samples");
            let grid = 2.0 * 1000f64.powf(l as f64 / 29.0);
            assert!(
                (f[l] / grid - 1.0).abs() <= 0.5 / n as f64 + 1e-12,
                "{l}: {}",
                f[l]
            );
            assert!(f[l] < rate / 2.0);
            assert_eq!(f[l], k as f64 * rate / n as f64);
            let at_k = dft(&step.table_m, k).norm();
            let peak = step.table_m.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for other in [0, k + 1, k.saturating_sub(1), n / 2] {
                if other != k {
                    assert!(
                        dft(&step.table_m, other).norm() < 1e-12 * at_k,
                        "{l} bin {other}"
                    );
                }
            }
            assert!((peak - 1e-5).abs() < 1e-18);
            let settle_s = step.settle_blocks as f64 * n as f64 / rate;
            assert!(
                settle_s >= 0.25 - 1e-12 && settle_s * f[l] >= 3.0 - 1e-9,
                "{l}"
            );
            assert!(settle_s < (0.25f64).max(3.0 / f[l]) + n as f64 / rate);
        }
        let total: f64 = (0..d.steps.len()).map(|s| d.step_len(s)).sum::<usize>() as f64;
        assert!((d.duration_per_axis_s() - total / rate).abs() < 1e-12);
    }
}
