//! Displacement and coil-current sensors, sampled at the polling rate: gain, offset, seeded
//! Gaussian noise, ADC quantization and range saturation. Readings exist in SI units and in
//! raw ADC counts (what the CAN codec scales).

use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;

/// A measurement channel: value_out = gain·value + offset + noise, quantized and clipped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Channel {
    /// Gain (1 = ideal).
    pub gain: f64,
    /// Offset, in the measured unit (m or A).
    pub offset: f64,
    /// RMS of the white noise, in the measured unit.
    pub noise_rms: f64,
    /// Value of one ADC count (LSB), in the measured unit; > 0.
    pub resolution: f64,
    /// Readings saturate at ±range, in the measured unit.
    pub range: f64,
}

/// One sampled reading.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Reading {
    /// In SI units (m or A), after quantization.
    pub value: f64,
    /// Raw ADC counts.
    pub counts: i32,
    /// The reading hit ±range.
    pub saturated: bool,
}

impl Channel {
    /// An ideal channel with a fine resolution (1 nm or 1 µA) and a wide range.
    pub const fn ideal(resolution: f64, range: f64) -> Channel {
        Channel {
            gain: 1.0,
            offset: 0.0,
            noise_rms: 0.0,
            resolution,
            range,
        }
    }

    /// Samples a true value.
    #[inline]
    pub fn sample(&self, true_value: f64, rng: &mut Xoshiro256PlusPlus) -> Reading {
        let noise = if self.noise_rms > 0.0 {
            let z: f64 = StandardNormal.sample(rng);
            self.noise_rms * z
        } else {
            0.0
        };
        let v = self.gain * true_value + self.offset + noise;
        let max_counts = (self.range / self.resolution).floor();
        let raw = (v / self.resolution).round_ties_even();
        let saturated = raw.is_nan() || raw.abs() >= max_counts;
        let counts = if raw.is_nan() {
            0.0
        } else {
            raw.clamp(-max_counts, max_counts)
        };
        Reading {
            value: counts * self.resolution,
            counts: counts as i32,
            saturated,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;

    #[test]
    fn quantizes_and_saturates() {
        let ch = Channel::ideal(1e-7, 1e-4);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let r = ch.sample(1.234_56e-5, &mut rng);
        assert_eq!(r.counts, 123);
        assert!((r.value - 1.23e-5).abs() < 1e-18);
        let r = ch.sample(-5e-4, &mut rng);
        assert!(r.saturated && r.counts == -1000);
    }

    /// Noise with a seeded generator: RMS within 3% over 20 000 samples; same seed, same noise.
    #[test]
    fn noise_has_its_rms_and_is_deterministic() {
        let ch = Channel {
            noise_rms: 1e-6,
            ..Channel::ideal(1e-9, 1.0)
        };
        let mut a = Xoshiro256PlusPlus::seed_from_u64(7);
        let mut b = Xoshiro256PlusPlus::seed_from_u64(7);
        let n = 20_000;
        let mut sum2 = 0.0;
        for _ in 0..n {
            let (ra, rb) = (ch.sample(0.0, &mut a), ch.sample(0.0, &mut b));
            assert_eq!(ra, rb);
            sum2 += ra.value * ra.value;
        }
        let rms = (sum2 / n as f64).sqrt();
        assert!((rms - 1e-6).abs() < 3e-8, "{rms}");
    }
}
