//! Excitation signals of a sensitivity measurement and the estimate of G_s from what the
//! loop recorded.
//!
//! Periodic excitation: one period of N samples (f₀ = rate/N ≤ the band's lower end), the
//! measured lines on the DFT grid k·f₀, log-spaced over the band. `multisine`: equal
//! amplitudes on the lines, Schroeder phases φ_l = −π·l(l−1)/L (a low crest factor);
//! `chirp`: a logarithmic sweep over the band in one period, repeated. The table is scaled to
//! the peak amplitude asked for.
//!
//! Estimate per line after the settling periods, over P periods: Y_p(k) the DFT of the sent
//! reading in period p, D(k) of the excitation (the same every period):
//! G_s = mean_p Y_p / D (the H1 estimate with a noise-free input), coherence
//! γ² = |Σ Y_p|² / (P·Σ|Y_p|²) (1 for a noise-free periodic response; noise, drift or a
//! non-linearity lower it).

use std::f64::consts::PI;

use nalgebra::Complex;

/// The kind of excitation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExcitationKind {
    /// Equal-amplitude lines, Schroeder phases.
    Multisine,
    /// Logarithmic sweep over the band, once per period.
    Chirp,
}

/// A designed excitation: one period and its lines.
#[derive(Debug, Clone)]
pub struct Design {
    /// One period, m.
    pub table_m: Vec<f64>,
    /// DFT bins of the measured lines (frequency k·rate/N).
    pub bins: Vec<usize>,
    /// Sample rate, Hz.
    pub rate_hz: f64,
}

impl Design {
    /// Frequency of bin `k`, Hz.
    pub fn frequency_hz(&self, k: usize) -> f64 {
        k as f64 * self.rate_hz / self.table_m.len() as f64
    }
}

/// Designs `kind` over `band_hz` at `rate_hz` with about `lines` lines and peak `amplitude_m`.
/// The band must lie in (0, rate/2).
pub fn design(
    kind: ExcitationKind,
    band_hz: (f64, f64),
    rate_hz: f64,
    lines: usize,
    amplitude_m: f64,
) -> Design {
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
        ExcitationKind::Chirp => {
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
    let peak = table.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if peak > 0.0 {
        for v in &mut table {
            *v *= amplitude_m / peak;
        }
    }
    Design {
        table_m: table,
        bins,
        rate_hz,
    }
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

/// Estimates G_s at the design's lines from `sent_m` (the readings of one segment, excitation
/// included), skipping `settle` periods and averaging the rest (whole periods only).
pub fn estimate(design: &Design, sent_m: &[f64], settle: usize) -> Vec<Line> {
    let n = design.table_m.len();
    let periods = sent_m.len() / n;
    let used: Vec<&[f64]> = (settle..periods)
        .map(|p| &sent_m[p * n..(p + 1) * n])
        .collect();
    design
        .bins
        .iter()
        .map(|&k| {
            let d = dft(&design.table_m, k);
            let ys: Vec<Complex<f64>> = used.iter().map(|y| dft(y, k)).collect();
            let sum: Complex<f64> = ys.iter().sum();
            let power: f64 = ys.iter().map(|y| y.norm_sqr()).sum();
            let p = ys.len().max(1) as f64;
            Line {
                frequency_hz: design.frequency_hz(k),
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

    /// A known linear system: y_s = d_s − 0.5·d_{s−3} (periodic), so
    /// G(k) = 1 − 0.5·e^{−j2πk·3/N} at every line, exactly, with coherence 1.
    #[test]
    fn estimate_recovers_a_known_filter() {
        for kind in [ExcitationKind::Multisine, ExcitationKind::Chirp] {
            let d = design(kind, (10.0, 400.0), 1000.0, 20, 1e-5);
            let n = d.table_m.len();
            let peak = d.table_m.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!((peak - 1e-5).abs() < 1e-18);
            let y: Vec<f64> = (0..4 * n)
                .map(|s| d.table_m[s % n] - 0.5 * d.table_m[(s + 4 * n - 3) % n])
                .collect();
            for line in estimate(&d, &y, 1) {
                let k = line.frequency_hz * n as f64 / 1000.0;
                let expect = Complex::new(1.0, 0.0)
                    - Complex::from_polar(0.5, -2.0 * PI * k * 3.0 / n as f64);
                assert!((line.g - expect).norm() < 1e-9, "{kind:?} {line:?}");
                assert!(line.coherence > 1.0 - 1e-9);
            }
        }
    }

    /// Uncorrelated noise in the output lowers the coherence below 1.
    #[test]
    fn noise_lowers_coherence() {
        let d = design(ExcitationKind::Multisine, (10.0, 400.0), 1000.0, 10, 1e-5);
        let n = d.table_m.len();
        let mut state = 1u64;
        let y: Vec<f64> = (0..5 * n)
            .map(|s| {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1);
                d.table_m[s % n] + 2e-5 * ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
            })
            .collect();
        let lines = estimate(&d, &y, 1);
        assert!(lines.iter().all(|l| l.coherence < 0.9999));
    }
}
