//! The vector operations of a substep over the modal state: exact propagation under a held
//! force, the finiteness check, sums and the gyroscopic product. Each is generic over the
//! mode count N (0: read at run time) and called through `with_modes!`, so the loops unroll
//! and vectorize; every instance does the same operations in the same order.

/// Exact solution of x'' + ω²x = a (a constant) over a fixed interval Δt, per mode:
/// x₁ = cos·x₀ + (sin/ω)·v₀ + ((1 − cos)/ω²)·a, v₁ = −ω·sin·x₀ + cos·v₀ + (sin/ω)·a.
#[derive(Debug, Clone)]
pub(super) struct Propagator {
    cos: Box<[f64]>,
    sin_over_w: Box<[f64]>,
    w_sin: Box<[f64]>,
    one_minus_cos_over_w2: Box<[f64]>,
}

impl Propagator {
    pub(super) fn new(omega: &[f64], dt: f64) -> Self {
        Propagator {
            cos: omega.iter().map(|w| (w * dt).cos()).collect(),
            sin_over_w: omega.iter().map(|w| (w * dt).sin() / w).collect(),
            w_sin: omega.iter().map(|w| w * (w * dt).sin()).collect(),
            // 2·sin²(ωΔt/2)/ω² avoids the cancellation of 1 − cos for slow modes.
            one_minus_cos_over_w2: omega
                .iter()
                .map(|w| 2.0 * (0.5 * w * dt).sin().powi(2) / (w * w))
                .collect(),
        }
    }
}

/// The propagation of [`Plant::propagate`] for N modes (0: `n` read at run time): from the
/// start state (C₁, C₁', C₂, C₂')₀ under the force (f1, f2) into (C₁, C₁', C₂, C₂'). Every
/// slice a parameter of its own: the written ones are then known not to alias the read ones,
/// and the loop vectorizes.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn propagate_modes<const N: usize>(
    n: usize,
    p: &Propagator,
    x1_0: &[f64],
    v1_0: &[f64],
    x2_0: &[f64],
    v2_0: &[f64],
    f1: &[f64],
    f2: &[f64],
    x1: &mut [f64],
    v1: &mut [f64],
    x2: &mut [f64],
    v2: &mut [f64],
    inv_m: f64,
) {
    let n = if N > 0 { N } else { n };
    let (cos, sin_w, w_sin, omc) = (
        &p.cos[..n],
        &p.sin_over_w[..n],
        &p.w_sin[..n],
        &p.one_minus_cos_over_w2[..n],
    );
    let (x1_0, v1_0, x2_0, v2_0) = (&x1_0[..n], &v1_0[..n], &x2_0[..n], &v2_0[..n]);
    let (f1, f2) = (&f1[..n], &f2[..n]);
    let (x1, v1, x2, v2) = (&mut x1[..n], &mut v1[..n], &mut x2[..n], &mut v2[..n]);
    for k in 0..n {
        let (a1, a2) = (f1[k] * inv_m, f2[k] * inv_m);
        x1[k] = cos[k] * x1_0[k] + sin_w[k] * v1_0[k] + omc[k] * a1;
        v1[k] = -w_sin[k] * x1_0[k] + cos[k] * v1_0[k] + sin_w[k] * a1;
        x2[k] = cos[k] * x2_0[k] + sin_w[k] * v2_0[k] + omc[k] * a2;
        v2[k] = -w_sin[k] * x2_0[k] + cos[k] * v2_0[k] + sin_w[k] * a2;
    }
}

/// Σ (x − x) over the state, N modes (0: `n` read at run time): 0 when every value is
/// finite, NaN otherwise.
#[allow(clippy::eq_op)] // x − x on purpose: NaN exactly when x is not finite.
#[inline(never)]
pub(super) fn non_finite_sum<const N: usize>(
    n: usize,
    x1: &[f64],
    x2: &[f64],
    v1: &[f64],
    v2: &[f64],
) -> f64 {
    let n = if N > 0 { N } else { n };
    let (x1, x2, v1, v2) = (&x1[..n], &x2[..n], &v1[..n], &v2[..n]);
    let mut s = [0.0f64; 4];
    for k in 0..n {
        s[0] += x1[k] - x1[k];
        s[1] += x2[k] - x2[k];
        s[2] += v1[k] - v1[k];
        s[3] += v2[k] - v2[k];
    }
    s[0] + s[1] + s[2] + s[3]
}

/// F₁ += a₁, F₂ += a₂ over N modes (0: `n` read at run time).
#[inline(always)]
pub(super) fn add_into<const N: usize>(
    n: usize,
    a1: &[f64],
    a2: &[f64],
    f1: &mut [f64],
    f2: &mut [f64],
) {
    let n = if N > 0 { N } else { n };
    let (a1, a2, f1, f2) = (&a1[..n], &a2[..n], &mut f1[..n], &mut f2[..n]);
    for k in 0..n {
        f1[k] += a1[k];
        f2[k] += a2[k];
    }
}

/// The start of every force evaluation, N modes (0: `n` read at run time): external damping
/// and gravity, F₁ = −d·C₁', F₂ = g − d·C₂'.
#[inline(always)]
pub(super) fn damping_and_gravity<const N: usize>(
    n: usize,
    damping: &[f64],
    gravity: &[f64],
    v1: &[f64],
    v2: &[f64],
    f1: &mut [f64],
    f2: &mut [f64],
) {
    let n = if N > 0 { N } else { n };
    let (damping, gravity, v1, v2) = (&damping[..n], &gravity[..n], &v1[..n], &v2[..n]);
    let (f1, f2) = (&mut f1[..n], &mut f2[..n]);
    for k in 0..n {
        f1[k] = -damping[k] * v1[k];
        f2[k] = gravity[k] - damping[k] * v2[k];
    }
}

/// Gyroscopic forces, N modes (0: `n` read at run time): F₁ −= G·u₂, F₂ += G·u₁ with
/// u = φ'·C' + φ''·C (into the scratch `u1`, `u2`); G column-major. Rows in blocks of 32
/// (`lanes` 8: AVX-512), 16 (`lanes` ≥ 4: AVX2 and up), 8, 4, 2, 1 with their sums in
/// registers over all columns; each sum from +0.0 over the columns in order, whatever the
/// blocks.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn gyroscopic<const N: usize>(
    n: usize,
    g: &[f64],
    (c1, c2, v1, v2): (&[f64], &[f64], &[f64], &[f64]),
    (w, a): (f64, f64),
    lanes: usize,
    u1: &mut [f64],
    u2: &mut [f64],
    f1: &mut [f64],
    f2: &mut [f64],
) {
    let n = if N > 0 { N } else { n };
    let (c1, c2, v1, v2) = (&c1[..n], &c2[..n], &v1[..n], &v2[..n]);
    let (u1, u2, f1, f2) = (&mut u1[..n], &mut u2[..n], &mut f1[..n], &mut f2[..n]);
    let g = &g[..n * n];
    for k in 0..n {
        u2[k] = w * v2[k] + a * c2[k];
        u1[k] = w * v1[k] + a * c1[k];
    }
    let mut r0 = 0;
    // 32 rows (8 accumulators of 8 lanes) take a quarter of AVX-512's 32 registers; 16 rows
    // (8 accumulators of 4 lanes) fill AVX2's 16 registers half, not SSE2's all.
    if lanes >= 8 {
        while r0 + 32 <= n {
            gyroscopic_rows::<32>(n, g, r0, u1, u2, f1, f2);
            r0 += 32;
        }
    }
    if lanes >= 4 {
        while r0 + 16 <= n {
            gyroscopic_rows::<16>(n, g, r0, u1, u2, f1, f2);
            r0 += 16;
        }
    }
    while r0 + 8 <= n {
        gyroscopic_rows::<8>(n, g, r0, u1, u2, f1, f2);
        r0 += 8;
    }
    if r0 + 4 <= n {
        gyroscopic_rows::<4>(n, g, r0, u1, u2, f1, f2);
        r0 += 4;
    }
    if r0 + 2 <= n {
        gyroscopic_rows::<2>(n, g, r0, u1, u2, f1, f2);
        r0 += 2;
    }
    if r0 < n {
        gyroscopic_rows::<1>(n, g, r0, u1, u2, f1, f2);
    }
}

/// Rows r0 … r0 + B of [`gyroscopic`].
#[inline(always)]
pub(super) fn gyroscopic_rows<const B: usize>(
    n: usize,
    g: &[f64],
    r0: usize,
    u1: &[f64],
    u2: &[f64],
    f1: &mut [f64],
    f2: &mut [f64],
) {
    let (mut s1, mut s2) = ([0.0f64; B], [0.0f64; B]);
    for ((col, &u1), &u2) in g.chunks_exact(n).zip(u1).zip(u2) {
        let col: &[f64; B] = col[r0..r0 + B].try_into().expect("B rows");
        for i in 0..B {
            s1[i] += col[i] * u2;
            s2[i] += col[i] * u1;
        }
    }
    let (f1, f2) = (&mut f1[r0..r0 + B], &mut f2[r0..r0 + B]);
    for i in 0..B {
        f1[i] -= s1[i];
        f2[i] += s2[i];
    }
}
