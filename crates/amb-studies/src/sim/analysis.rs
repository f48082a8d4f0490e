//! Analysis of runs: displacement amplitude against rotation frequency (short windows; the
//! largest radius and the synchronous 1× amplitude),
//! amplitude-correct spectra (Hann window, FFT), the tracking of a spectral peak and the
//! ISO 14839-2 vibration zone of a displacement.

/// Largest radius √(x² + y²) in each rotation-frequency bin of width `bin_hz`, the bins
/// centred on the multiples of `bin_hz` (a 22 Hz run is the 22 Hz bin, however the speed
/// dithers around it): returns (bin centre Hz, amplitude m) for bins with samples.
pub fn amplitude_vs_speed(speed_hz: &[f64], x: &[f64], y: &[f64], bin_hz: f64) -> Vec<(f64, f64)> {
    let mut bins: Vec<(f64, f64)> = Vec::new();
    for ((s, x), y) in speed_hz.iter().zip(x).zip(y) {
        let b = (s / bin_hz).round().max(0.0) as usize;
        if bins.len() <= b {
            bins.resize(b + 1, (f64::NAN, 0.0));
        }
        bins[b].0 = b as f64 * bin_hz;
        bins[b].1 = bins[b].1.max(x.hypot(*y));
    }
    bins.into_iter().filter(|b| b.0.is_finite()).collect()
}

/// The synchronous (1×) amplitude in each rotation-frequency bin of width `bin_hz` (bins
/// centred on the multiples of `bin_hz`, as [`amplitude_vs_speed`]), as a vibration engineer
/// reads a run-up: the static offset and every other frequency left out.
///
/// In each bin, its longest run of consecutive rows is cut to a whole number n of
/// revolutions of the rotation angle φ (integrated from the speed, trapezoidal; φ = 0 at the
/// run's first row), weighted by a Hann window in angle, w = ½ − ½·cos(φ/n) (the other
/// frequencies leak little into 1×; the offset and the harmonics not at all), x and y have
/// their weighted mean removed and are correlated with the rotation:
/// X = 2·Σ w_k·x_k·e^{−iφ_k} / Σ w_k, Y likewise. The amplitude is the largest radius of the 1×
/// orbit x + iy = ((X + iY)/2)·e^{iφ} + ((X̄ + iȲ)/2)·e^{−iφ}, i.e. (|X + iY| + |X̄ + iȲ|)/2
/// (for a circle its radius, for y = 0 the 1× amplitude of x). Bins of less than two
/// revolutions are left out. Returns (bin centre Hz, amplitude in the signal's unit).
pub fn synchronous_vs_speed(
    time_s: &[f64],
    speed_hz: &[f64],
    x: &[f64],
    y: &[f64],
    bin_hz: f64,
) -> Vec<(f64, f64)> {
    use rustfft::num_complex::Complex;
    let n = time_s.len().min(speed_hz.len()).min(x.len()).min(y.len());
    let bin = |s: f64| (s / bin_hz).round().max(0.0) as usize;
    // The longest run of consecutive rows of each bin.
    let mut runs: Vec<Option<std::ops::Range<usize>>> = Vec::new();
    let mut start = 0;
    for k in 1..=n {
        if k < n && bin(speed_hz[k]) == bin(speed_hz[start]) {
            continue;
        }
        let b = bin(speed_hz[start]);
        if runs.len() <= b {
            runs.resize(b + 1, None);
        }
        if runs[b].as_ref().is_none_or(|r| r.len() < k - start) {
            runs[b] = Some(start..k);
        }
        start = k;
    }
    let mut out = Vec::new();
    for (b, r) in runs.iter().enumerate() {
        let Some(r) = r.clone() else { continue };
        let mut phi = Vec::with_capacity(r.len());
        let mut a = 0.0;
        for k in r.clone() {
            if k > r.start {
                let dt = time_s[k] - time_s[k - 1];
                a += std::f64::consts::PI * (speed_hz[k] + speed_hz[k - 1]) * dt;
            }
            phi.push(a);
        }
        // Rows up to the last whole revolution: those with φ < 2π·revolutions.
        let revolutions = (a / std::f64::consts::TAU).floor();
        if revolutions < 2.0 {
            continue;
        }
        let m = phi.partition_point(|&p| p < revolutions * std::f64::consts::TAU);
        let rows = r.start..r.start + m;
        // A Hann window over the revolutions, in angle: 0.5 − 0.5·cos(φ/revolutions).
        let w: Vec<f64> = phi[..m]
            .iter()
            .map(|p| 0.5 - 0.5 * (p / revolutions).cos())
            .collect();
        let sum_w: f64 = w.iter().sum();
        let mean = |v: &[f64]| rows.clone().zip(&w).map(|(k, w)| w * v[k]).sum::<f64>() / sum_w;
        let (mx, my) = (mean(x), mean(y));
        let (mut cx, mut cy) = (Complex::new(0.0, 0.0), Complex::new(0.0, 0.0));
        for ((k, p), w) in rows.clone().zip(&phi).zip(&w) {
            let e = Complex::from_polar(2.0 * w / sum_w, -p);
            cx += e * (x[k] - mx);
            cy += e * (y[k] - my);
        }
        let i = Complex::new(0.0, 1.0);
        let amplitude = 0.5 * ((cx + i * cy).norm() + (cx.conj() + i * cy.conj()).norm());
        out.push((b as f64 * bin_hz, amplitude));
    }
    out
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

/// Time at which `speed_hz` (rows ascending in time) first reaches `target_hz`, linearly
/// interpolated between rows; None if it never does.
pub fn time_at_speed(time_s: &[f64], speed_hz: &[f64], target_hz: f64) -> Option<f64> {
    let i = speed_hz.iter().position(|&s| s >= target_hz)?;
    if i == 0 {
        return Some(time_s[0]);
    }
    let (s0, s1) = (speed_hz[i - 1], speed_hz[i]);
    let a = if s1 > s0 {
        (target_hz - s0) / (s1 - s0)
    } else {
        1.0
    };
    Some(time_s[i - 1] + a * (time_s[i] - time_s[i - 1]))
}

/// Rows with time in `[t0_s, t1_s)` (rows ascending in time).
pub fn time_window(time_s: &[f64], t0_s: f64, t1_s: f64) -> std::ops::Range<usize> {
    let a = time_s.partition_point(|&t| t < t0_s);
    let b = time_s.partition_point(|&t| t < t1_s);
    a..b.max(a)
}

/// One point of a tracked spectral peak.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TrackedPeak {
    /// Mean rotation frequency of the window, Hz.
    pub speed_hz: f64,
    /// Frequency of the peak, Hz.
    pub frequency_hz: f64,
    /// Its amplitude (Hann, amplitude-correct), signal units.
    pub amplitude: f64,
}

/// The peak of a mode in a run-up: spectra of consecutive windows of `window_s` (hop
/// `hop_s`) of `signal` (rows at `rate_hz`), and in each the largest line within
/// `band(speed)` = (lo, hi) Hz that is more than `exclude_hz` away from the window's rotation
/// frequency (so the unbalance response at 1× is not taken for the mode).
pub fn track_peak(
    time_s: &[f64],
    speed_hz: &[f64],
    signal: &[f64],
    rate_hz: f64,
    (window_s, hop_s): (f64, f64),
    band: impl Fn(f64) -> (f64, f64),
    exclude_hz: f64,
) -> Vec<TrackedPeak> {
    let mut out = Vec::new();
    let (Some(&t_first), Some(&t_last)) = (time_s.first(), time_s.last()) else {
        return out;
    };
    let mut t0 = t_first;
    // A window may end up to one row after the last (it then has one row less).
    while t0 + window_s <= t_last + 1.5 / rate_hz {
        let r = time_window(time_s, t0, t0 + window_s);
        t0 += hop_s;
        if r.len() < 16 {
            continue;
        }
        let speed = speed_hz[r.clone()].iter().sum::<f64>() / r.len() as f64;
        let (lo, hi) = band(speed);
        let sp = spectrum(&signal[r], rate_hz);
        let peak = sp
            .iter()
            .filter(|(f, _)| *f >= lo && *f <= hi && (f - speed).abs() > exclude_hz)
            .copied()
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((f, a)) = peak {
            out.push(TrackedPeak {
                speed_hz: speed,
                frequency_hz: f,
                amplitude: a,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_and_speed_crossings() {
        let t: Vec<f64> = (0..100).map(|i| i as f64 * 0.1).collect();
        let v: Vec<f64> = t.iter().map(|t| 2.0 * t).collect();
        let c = time_at_speed(&t, &v, 5.05).unwrap();
        assert!((c - 2.525).abs() < 1e-12, "{c}");
        assert_eq!(time_at_speed(&t, &v, 100.0), None);
        assert_eq!(time_window(&t, 1.0, 2.0), 10..20);
        assert_eq!(time_window(&t, 20.0, 30.0), 100..100);
    }

    /// A 15 Hz line of amplitude 2 (on bins of the 2 s windows) plus a 4× larger line at
    /// the rotation frequency 16 Hz inside the band: the tracker reports the 15 Hz line,
    /// within the Hann leakage of the neighbouring 1× line (< 1 %).
    #[test]
    fn tracked_peak_skips_the_rotation_frequency() {
        let rate = 200.0;
        let t: Vec<f64> = (0..2000).map(|i| i as f64 / rate).collect();
        let speed = vec![16.0; t.len()];
        let x: Vec<f64> = t
            .iter()
            .map(|t| {
                2.0 * (std::f64::consts::TAU * 15.0 * t).sin()
                    + 8.0 * (std::f64::consts::TAU * 16.0 * t).sin()
            })
            .collect();
        let p = track_peak(&t, &speed, &x, rate, (2.0, 2.0), |_| (13.0, 18.0), 0.6);
        assert_eq!(p.len(), 5);
        for q in p {
            assert_eq!(q.frequency_hz, 15.0);
            assert!((q.amplitude - 2.0).abs() < 0.02, "{}", q.amplitude);
        }
    }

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
        assert_eq!(a, vec![(0.0, 5.0), (0.5, 1.0), (1.0, 2.0)]);
    }

    /// Regression: a constant 22 Hz run (speed a hair either side of 22) was binned at
    /// 21.75 Hz; its bin is 22 Hz.
    #[test]
    fn a_constant_speed_is_its_own_bin() {
        let speed = [21.999_999, 22.0, 22.000_001];
        let a = amplitude_vs_speed(&speed, &[1.0; 3], &[0.0; 3], 0.5);
        assert_eq!(a, vec![(22.0, 1.0)]);
    }

    /// A synthetic run-up 4.75 → 15.25 Hz at 0.5 Hz/s (1 kHz rows, each 0.5 Hz bin whole):
    /// x = 30 µm offset + the 1× response A(ν)·cos φ + 6 µm at a fixed 23.7 Hz (a mode), y = −20 µm + B(ν)·sin φ with
    /// B = A/2 (an elliptic orbit, largest radius A), φ the rotation angle. Every 0.5 Hz bin's
    /// 1× amplitude is A at the bin's speed within 1 %: the offsets and the other frequency
    /// are left out. With y = 0 it is the 1× amplitude of x alone, and with B = 1.5·A it is
    /// B. The largest radius of the same signal is dominated by the offsets (≥ 36 µm).
    #[test]
    fn synchronous_amplitude_of_a_synthetic_run_up() {
        use std::f64::consts::TAU;
        let rate = 1000.0;
        let n = 21_000;
        let t: Vec<f64> = (0..n).map(|k| k as f64 / rate).collect();
        let speed: Vec<f64> = t.iter().map(|t| 4.75 + 0.5 * t).collect();
        let phi: Vec<f64> = t
            .iter()
            .map(|t| TAU * (4.75 * t + 0.25 * t * t) + 0.3)
            .collect();
        let amp = |s: f64| 1e-6 * (8.0 + 4.0 * (s - 5.0) / 10.0);
        let x: Vec<f64> = (0..n)
            .map(|k| 30e-6 + amp(speed[k]) * phi[k].cos() + 6e-6 * (TAU * 23.7 * t[k]).sin())
            .collect();
        for (b_over_a, expect_over_a) in [(0.5, 1.0), (0.0, 1.0), (1.5, 1.5)] {
            let y: Vec<f64> = (0..n)
                .map(|k| -20e-6 + b_over_a * amp(speed[k]) * phi[k].sin())
                .collect();
            let sync = synchronous_vs_speed(&t, &speed, &x, &y, 0.5);
            assert_eq!(sync.len(), 21, "bins 5 … 15 Hz");
            for (f, a) in &sync {
                // At the bin's centre, its mean speed (A is linear in the speed).
                let want = expect_over_a * amp(*f);
                assert!(
                    (a / want - 1.0).abs() < 0.01,
                    "B/A {b_over_a}: {f} Hz: {a} vs {want}"
                );
            }
            let peak = amplitude_vs_speed(&speed, &x, &y, 0.5);
            assert!(peak.iter().all(|p| p.1 > 36e-6), "{peak:?}");
        }
    }

    /// A bin of less than two revolutions has no 1× amplitude (0.99 s at 2 Hz).
    #[test]
    fn synchronous_needs_two_revolutions() {
        let t: Vec<f64> = (0..100).map(|k| k as f64 * 1e-2).collect();
        let speed = vec![2.0; 100];
        let sync = synchronous_vs_speed(&t, &speed, &[1.0; 100], &[0.0; 100], 0.5);
        assert!(sync.is_empty(), "{sync:?}");
    }
}
