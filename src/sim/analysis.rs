//! Analysis of runs: displacement amplitude against rotation frequency (short windows),
//! amplitude-correct spectra (Hann window, FFT) and the tracking of a spectral peak.

/// Largest radius √(x² + y²) in each rotation-frequency bin of width `bin_hz`:
/// returns (bin centre Hz, amplitude m) for bins with samples.
pub fn amplitude_vs_speed(speed_hz: &[f64], x: &[f64], y: &[f64], bin_hz: f64) -> Vec<(f64, f64)> {
    let mut bins: Vec<(f64, f64)> = Vec::new();
    for ((s, x), y) in speed_hz.iter().zip(x).zip(y) {
        let b = (s / bin_hz).floor().max(0.0) as usize;
        if bins.len() <= b {
            bins.resize(b + 1, (f64::NAN, 0.0));
        }
        bins[b].0 = (b as f64 + 0.5) * bin_hz;
        bins[b].1 = bins[b].1.max(x.hypot(*y));
    }
    bins.into_iter().filter(|b| b.0.is_finite()).collect()
}

/// Single-sided amplitude spectrum of `signal` sampled at `rate_hz`, Hann-windowed and
/// scaled so that a sinusoid of amplitude A on a bin shows as A: (frequency Hz, amplitude).
pub fn spectrum(signal: &[f64], rate_hz: f64) -> Vec<(f64, f64)> {
    use rustfft::{num_complex::Complex, FftPlanner};
    let n = signal.len();
    if n < 2 {
        return vec![];
    }
    let mean = signal.iter().sum::<f64>() / n as f64;
    let window: Vec<f64> = (0..n)
        .map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos())
        .collect();
    let gain: f64 = window.iter().sum::<f64>() / n as f64;
    let mut buf: Vec<Complex<f64>> = signal
        .iter()
        .zip(&window)
        .map(|(s, w)| Complex::new((s - mean) * w, 0.0))
        .collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    (0..=n / 2)
        .map(|k| {
            let scale = if k == 0 || 2 * k == n { 1.0 } else { 2.0 };
            (
                k as f64 * rate_hz / n as f64,
                scale * buf[k].norm() / (n as f64 * gain),
            )
        })
        .collect()
}

/// The largest peak of a spectrum within `lo_hz … hi_hz`: (frequency, amplitude).
pub fn peak_in(spectrum: &[(f64, f64)], lo_hz: f64, hi_hz: f64) -> Option<(f64, f64)> {
    spectrum
        .iter()
        .filter(|(f, _)| *f >= lo_hz && *f <= hi_hz)
        .copied()
        .max_by(|a, b| a.1.total_cmp(&b.1))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sinusoid of amplitude 3 at 37 Hz on a bin (rate 1000 Hz, 1000 samples) reads 3
    /// within 1e-9 in the Hann-windowed, gain-corrected spectrum; off-bin within the Hann
    /// scalloping loss (1.42 dB: 0.849 at half a bin).
    #[test]
    fn spectrum_is_amplitude_correct() {
        let n = 1000;
        let s: Vec<f64> = (0..n)
            .map(|i| 3.0 * (std::f64::consts::TAU * 37.0 * i as f64 / 1000.0).sin())
            .collect();
        let sp = spectrum(&s, 1000.0);
        let (f, a) = peak_in(&sp, 10.0, 100.0).unwrap();
        assert_eq!(f, 37.0);
        assert!((a - 3.0).abs() < 1e-9, "{a}");
        let s: Vec<f64> = (0..n)
            .map(|i| 3.0 * (std::f64::consts::TAU * 37.5 * i as f64 / 1000.0).sin())
            .collect();
        let (_, a) = peak_in(&spectrum(&s, 1000.0), 10.0, 100.0).unwrap();
        assert!(a > 0.84 * 3.0 && a < 3.0, "{a}");
    }

    #[test]
    fn amplitude_bins_take_the_largest_radius() {
        let speed = [0.1, 0.2, 0.7, 1.2];
        let x = [1.0, 3.0, 0.0, 2.0];
        let y = [0.0, 4.0, 1.0, 0.0];
        let a = amplitude_vs_speed(&speed, &x, &y, 0.5);
        assert_eq!(a, vec![(0.25, 5.0), (0.75, 1.0), (1.25, 2.0)]);
    }
}
