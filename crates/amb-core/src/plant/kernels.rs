//! The vector width of the plant's element-wise kernels, chosen once per plant at run time:
//! baseline x86-64 (SSE2, 2 lanes of f64), AVX2 (4 lanes) or AVX-512 (8 lanes) where the CPU
//! has them.
//!
//! Every path runs the same Rust kernels (`#[inline(always)]` bodies instantiated inside one
//! trampoline per instance, compiled with `#[target_feature(enable = …)]`). AVX2 and AVX-512
//! without FMA keep every bit: Rust never contracts `a * b + c` into a fused multiply-add and
//! never reorders a floating-point sum, so only element-wise loops (and independent sums held
//! side by side) widen; every value is computed by the same operations in the same order.
//! `tests/plant_dispatch.rs` runs plants on every path the CPU has and compares their states
//! with the baseline's bit for bit.
//!
//! Written by hand rather than with a multiversioning crate: three trampolines and a
//! detection are all it takes, and the instance must be held by the plant (chosen once, not
//! looked up per call) so the step has no indirect call and no lazy initialisation in it.

/// Which instance of the kernels a plant runs. Only [`Kernels::detect`] and
/// [`Kernels::available`] yield a wide path, and only when the CPU has it, so holding one is
/// the proof the path may run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Kernels(Path);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Path {
    Baseline,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Kernels {
    /// The baseline instance: the target's own features (SSE2 on x86-64), on any CPU.
    pub const BASELINE: Kernels = Kernels(Path::Baseline);

    /// The widest instance this CPU runs: AVX-512 (F and VL) or AVX2 when detected (x86-64
    /// only), else baseline.
    pub fn detect() -> Kernels {
        Kernels::available()
            .last()
            .copied()
            .unwrap_or(Kernels::BASELINE)
    }

    /// Every instance this CPU runs, narrowest first (baseline always).
    pub fn available() -> &'static [Kernels] {
        #[cfg(target_arch = "x86_64")]
        {
            const ALL: [Kernels; 3] = [
                Kernels::BASELINE,
                Kernels(Path::Avx2),
                Kernels(Path::Avx512),
            ];
            if !std::arch::is_x86_feature_detected!("avx2") {
                return &ALL[..1];
            }
            if !(std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512vl"))
            {
                return &ALL[..2];
            }
            &ALL
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            &[Kernels::BASELINE]
        }
    }

    /// Lanes of f64 per vector register in this instance: 2, 4 or 8.
    #[inline]
    pub fn lanes(self) -> usize {
        match self.0 {
            Path::Baseline => 2,
            #[cfg(target_arch = "x86_64")]
            Path::Avx2 => 4,
            #[cfg(target_arch = "x86_64")]
            Path::Avx512 => 8,
        }
    }

    /// The instance's name: `baseline`, `avx2` or `avx512`.
    pub fn name(self) -> &'static str {
        match self.0 {
            Path::Baseline => "baseline",
            #[cfg(target_arch = "x86_64")]
            Path::Avx2 => "avx2",
            #[cfg(target_arch = "x86_64")]
            Path::Avx512 => "avx512",
        }
    }

    /// Runs `f` (kernel calls, inlined into it) in the chosen instance.
    #[inline(always)]
    pub(crate) fn run<R>(self, f: impl FnOnce() -> R) -> R {
        match self.0 {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Path::Avx2` is only ever built by `Kernels::available` after
            // `is_x86_feature_detected!("avx2")` returned true on this CPU.
            Path::Avx2 => unsafe { avx2(f) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Path::Avx512` is only ever built by `Kernels::available` after
            // AVX2, AVX-512 F and AVX-512 VL were detected on this CPU.
            Path::Avx512 => unsafe { avx512(f) },
            Path::Baseline => baseline(f),
        }
    }
}

/// The baseline instance of the kernels in `f`.
#[inline(never)]
fn baseline<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// The AVX2 instance of the kernels in `f` (the closure and its `#[inline(always)]` kernels
/// are inlined here and compiled with AVX2; never FMA).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
unsafe fn avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// The AVX-512 instance of the kernels in `f`: 8 lanes of f64 and 32 vector registers
/// (AVX-512 F; VL for the 128/256-bit remainders in the same registers); never FMA.
///
/// # Safety
/// The CPU must support AVX2, AVX-512 F and AVX-512 VL.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx512f,avx512vl")]
#[inline(never)]
unsafe fn avx512<R>(f: impl FnOnce() -> R) -> R {
    f()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The widest detected instance is the last available one; baseline is always there.
    #[test]
    fn detect_is_the_widest_available() {
        let all = Kernels::available();
        assert_eq!(all[0], Kernels::BASELINE);
        assert_eq!(Kernels::detect(), *all.last().unwrap());
        let lanes: Vec<usize> = all.iter().map(|k| k.lanes()).collect();
        assert!(lanes.windows(2).all(|w| w[0] < w[1]), "{lanes:?}");
        assert_eq!(Kernels::BASELINE.name(), "baseline");
    }
}
