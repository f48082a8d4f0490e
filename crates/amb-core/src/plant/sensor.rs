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
        Sampler::new(*self).sample(true_value, rng)
    }
}

/// A [`Channel`] with its saturation count ⌊range/resolution⌋ computed once (the plant keeps
/// one per channel): the same readings as [`Channel::sample`], bit for bit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sampler {
    channel: Channel,
    /// ⌊range/resolution⌋, counts.
    max_counts: f64,
}

impl Sampler {
    /// The sampler of `channel`.
    pub fn new(channel: Channel) -> Self {
        Sampler {
            channel,
            max_counts: (channel.range / channel.resolution).floor(),
        }
    }

    /// Samples a true value: [`Sampler::noise`] then [`Sampler::reading`].
    #[inline(always)]
    pub fn sample(&self, true_value: f64, rng: &mut Xoshiro256PlusPlus) -> Reading {
        let noise = self.noise(rng);
        self.reading(true_value, noise)
    }

    /// The noise of one reading, in the measured unit: noise_rms·z with z standard normal
    /// from `rng`; 0 without a draw when the channel has no noise.
    #[inline(always)]
    pub fn noise(&self, rng: &mut Xoshiro256PlusPlus) -> f64 {
        if self.channel.noise_rms > 0.0 {
            let z: f64 = StandardNormal.sample(rng);
            self.channel.noise_rms * z
        } else {
            0.0
        }
    }

    /// The reading of a true value with `noise` (from [`Sampler::noise`]) added: gain,
    /// offset, quantization, saturation. No generator: readings of one channel can be formed
    /// side by side once their noise is drawn.
    #[inline(always)]
    pub fn reading(&self, true_value: f64, noise: f64) -> Reading {
        let ch = &self.channel;
        let v = ch.gain * true_value + ch.offset + noise;
        let max_counts = self.max_counts;
        let raw = round_ties_even(v / ch.resolution);
        let saturated = raw.is_nan() || raw.abs() >= max_counts;
        let counts = if raw.is_nan() {
            0.0
        } else {
            raw.clamp(-max_counts, max_counts)
        };
        Reading {
            value: counts * ch.resolution,
            counts: counts as i32,
            saturated,
        }
    }
}

/// `f64::round_ties_even` without the libm call (baseline x86-64 has no rounding
/// instruction): below 2⁵² adding and subtracting 2⁵² rounds to the nearest integer, ties to
/// even, in the default rounding mode; the sign is put back (−0.3 → −0.0, as rint does);
/// from 2⁵² on (and for ±∞, NaN) x is its own rounding. Bit-identical to the library call.
#[inline(always)]
fn round_ties_even(x: f64) -> f64 {
    const TWO_52: f64 = 4_503_599_627_370_496.0;
    let a = x.abs();
    if a < TWO_52 {
        ((a + TWO_52) - TWO_52).copysign(x)
    } else {
        x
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

    /// Noise drawn first and the reading formed from it later is the sampled reading; a
    /// channel without noise draws nothing, so batching the draws keeps the generator's order.
    #[test]
    fn noise_then_reading_is_sample() {
        let noisy = Sampler::new(Channel {
            noise_rms: 2e-7,
            ..Channel::ideal(1e-8, 1e-3)
        });
        let quiet = Sampler::new(Channel::ideal(1e-8, 1e-3));
        let mut a = Xoshiro256PlusPlus::seed_from_u64(11);
        let mut b = a.clone();
        for k in 0..1000 {
            let x = 1e-6 * f64::from(k) - 3e-4;
            let (n0, n1) = (noisy.noise(&mut b), quiet.noise(&mut b));
            assert_eq!(n1, 0.0);
            assert_eq!(noisy.sample(x, &mut a), noisy.reading(x, n0));
            assert_eq!(quiet.sample(x, &mut a), quiet.reading(x, n1));
        }
        assert_eq!(a, b, "the generators drew the same numbers");
    }

    /// The inline rounding equals the library's bit for bit: ties both ways, signed zeros,
    /// values near and beyond 2⁵², infinities and NaN.
    #[test]
    fn inline_rounding_is_the_library_one() {
        let two_52 = 4_503_599_627_370_496.0f64;
        let mut xs = vec![
            0.0,
            -0.0,
            0.3,
            -0.3,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.49999999999999994,
            two_52 - 0.5,
            two_52 - 1.5,
            two_52,
            two_52 + 1.0,
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN_POSITIVE,
            5e-324,
        ];
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        for _ in 0..10_000 {
            let z: f64 = StandardNormal.sample(&mut rng);
            xs.push(z * 1e3);
            xs.push((z * 4.0).round() + 0.5);
        }
        for x in xs {
            assert_eq!(
                round_ties_even(x).to_bits(),
                x.round_ties_even().to_bits(),
                "{x}"
            );
        }
        assert!(round_ties_even(f64::NAN).is_nan());
    }
}
