//! Whirl direction of a rotor orbit relative to its spin, for the drop onto the touchdown
//! bearings (backward whirl — the rotor rolling round its catcher against the spin — is the
//! dangerous one).
//!
//! The orbit (x(t), y(t)) at a sensor, its mean removed, sweeps the signed area
//! A = ½·Σ (x_i·y_{i+1} − x_{i+1}·y_i) (the shoelace sum over the samples): positive when it
//! turns from x toward y. The model's sense of rotation is that of a positive speed: the
//! cross-coupling force k_xy·(−y, x) that drives forward whirl turns from x toward y
//! (crates/amb-core/src/plant/cross_coupling.rs). So A·sign(speed) > 0 is forward whirl,
//! < 0 backward. Normalised by π·r²_rms (r²_rms = mean of x² + y²), A is the number of net
//! turns: exactly N for N turns of a circle, N·2ab/(a² + b²) for an ellipse of half-axes a, b
//! (< N when it is flat: a line has none).

/// Whirl direction of an orbit relative to the spin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum OrbitWhirl {
    /// In the sense of the spin.
    Forward,
    /// Against the spin.
    Backward,
    /// No net turning (|net turns| below [`MIN_TURNS`]), or no spin to compare with.
    None,
}

/// Net turns below which an orbit has no whirl direction.
pub const MIN_TURNS: f64 = 0.5;

/// Signed area of the orbit about its mean, m² (positive: from x toward y).
pub fn signed_area_m2(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len().min(y.len());
    if n < 2 {
        return 0.0;
    }
    let mx = x[..n].iter().sum::<f64>() / n as f64;
    let my = y[..n].iter().sum::<f64>() / n as f64;
    0.5 * (0..n - 1)
        .map(|i| (x[i] - mx) * (y[i + 1] - my) - (x[i + 1] - mx) * (y[i] - my))
        .sum::<f64>()
}

/// Net turns of the orbit in the sense of the spin (positive forward), see the module doc.
pub fn net_turns(x: &[f64], y: &[f64], speed_hz: f64) -> f64 {
    let n = x.len().min(y.len());
    if n < 2 || speed_hz == 0.0 {
        return 0.0;
    }
    let mx = x[..n].iter().sum::<f64>() / n as f64;
    let my = y[..n].iter().sum::<f64>() / n as f64;
    let r2 = (0..n)
        .map(|i| (x[i] - mx).powi(2) + (y[i] - my).powi(2))
        .sum::<f64>()
        / n as f64;
    if r2 == 0.0 {
        return 0.0;
    }
    signed_area_m2(x, y) / (std::f64::consts::PI * r2) * speed_hz.signum()
}

/// The whirl direction of the orbit (see [`net_turns`] and [`MIN_TURNS`]).
pub fn direction(x: &[f64], y: &[f64], speed_hz: f64) -> OrbitWhirl {
    let t = net_turns(x, y, speed_hz);
    if t >= MIN_TURNS {
        OrbitWhirl::Forward
    } else if t <= -MIN_TURNS {
        OrbitWhirl::Backward
    } else {
        OrbitWhirl::None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    /// `turns` turns of an ellipse (half-axes a along x, b along y) about (cx, cy), sampled
    /// 200 times a turn; positive turns go from x toward y.
    fn orbit(turns: f64, a: f64, b: f64, cx: f64, cy: f64) -> (Vec<f64>, Vec<f64>) {
        let n = (200.0 * turns.abs()).round() as usize;
        let th = |i: usize| TAU * turns * i as f64 / n as f64;
        (
            (0..=n).map(|i| cx + a * th(i).cos()).collect(),
            (0..=n).map(|i| cy + b * th(i).sin()).collect(),
        )
    }

    /// Five turns of a circle: 5 net turns (to the sampling's 1 − sin(2π/200)/(2π/200) =
    /// 1.6e-4 and the mean of the closing sample); forward with a positive speed, backward
    /// against it and with the speed reversed; about an offset centre (a rotor lying at its
    /// catcher) the same.
    #[test]
    fn circles_forward_and_backward() {
        let (x, y) = orbit(5.0, 1e-4, 1e-4, 2e-4, -1e-4);
        let t = net_turns(&x, &y, 50.0);
        assert!((t - 5.0).abs() < 5e-3, "{t}");
        assert_eq!(direction(&x, &y, 50.0), OrbitWhirl::Forward);
        assert_eq!(direction(&x, &y, -50.0), OrbitWhirl::Backward);
        let (x, y) = orbit(-5.0, 1e-4, 1e-4, 0.0, 0.0);
        assert!((net_turns(&x, &y, 50.0) + 5.0).abs() < 5e-3);
        assert_eq!(direction(&x, &y, 50.0), OrbitWhirl::Backward);
        assert_eq!(direction(&x, &y, 0.0), OrbitWhirl::None);
    }

    /// An ellipse 1:0.2: N·2ab/(a² + b²) = 3·0.4/1.04 = 1.154 turns, forward; a straight-line
    /// oscillation has none.
    #[test]
    fn flat_orbits() {
        let (x, y) = orbit(3.0, 1e-4, 2e-5, 0.0, 0.0);
        let t = net_turns(&x, &y, 10.0);
        assert!((t - 3.0 * 0.4 / 1.04).abs() < 5e-3, "{t}");
        assert_eq!(direction(&x, &y, 10.0), OrbitWhirl::Forward);
        let x: Vec<f64> = (0..1000).map(|i| (TAU * i as f64 / 100.0).sin()).collect();
        let y = vec![0.0; 1000];
        assert_eq!(net_turns(&x, &y, 10.0), 0.0);
        assert_eq!(direction(&x, &y, 10.0), OrbitWhirl::None);
    }
}
