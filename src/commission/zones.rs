//! ISO 14839 evaluation zones of an AMB machine.
//!
//! * Stability margin, ISO 14839-3:2006 ("Evaluation of stability margin"), its evaluation
//!   criteria: the peak of the sensitivity function |G_s| of each control axis, zone limits A/B = 3
//!   (9.5 dB), B/C = 4 (12 dB), C/D = 5 (14 dB). Zone A: newly commissioned machines; B:
//!   unrestricted long-term operation; C: limited operation; D: damage possible.
//! * Vibration, ISO 14839-2:2004 ("Evaluation of vibration"): displacement relative to the
//!   minimum radial clearance C_min of the touchdown bearings, A/B = 0.3·C_min,
//!   B/C = 0.4·C_min, C/D = 0.5·C_min.
//!
//! The limits are the ones the standards' tables give as the AMB literature quotes them
//! (e.g. the ISO TC108/SC2/WG7 reports on the standardisation); no copy of the standards'
//! text was at hand to check them or the clause numbers against, and the reports say so.

/// ISO 14839-3 peak sensitivity limits A/B, B/C, C/D (ratio, not dB).
pub const SENSITIVITY_LIMITS: [f64; 3] = [3.0, 4.0, 5.0];
/// ISO 14839-2 vibration limits A/B, B/C, C/D as fractions of C_min.
pub const VIBRATION_LIMITS: [f64; 3] = [0.3, 0.4, 0.5];
/// ISO 14839-2 A/B limit, fraction of C_min.
pub const VIBRATION_AB: f64 = VIBRATION_LIMITS[0];

/// An ISO 14839 zone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, clap::ValueEnum)]
pub enum Zone {
    /// Newly commissioned.
    A,
    /// Unrestricted long-term operation.
    B,
    /// Limited operation.
    C,
    /// Damage possible.
    D,
}

impl Zone {
    /// The zone of `value` against ascending `limits` (A below the first).
    pub fn of(value: f64, limits: &[f64; 3]) -> Zone {
        match limits.iter().position(|&l| value < l) {
            Some(0) => Zone::A,
            Some(1) => Zone::B,
            Some(2) => Zone::C,
            _ => Zone::D,
        }
    }

    /// One letter.
    pub fn letter(self) -> &'static str {
        match self {
            Zone::A => "A",
            Zone::B => "B",
            Zone::C => "C",
            Zone::D => "D",
        }
    }
}

/// Ratio → dB (20·log10).
pub fn db(ratio: f64) -> f64 {
    20.0 * ratio.log10()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 3, 4, 5 are 9.54, 12.04, 13.98 dB (the standard rounds them to 9.5, 12, 14); a value
    /// on a limit belongs to the zone above it.
    #[test]
    fn limits_and_boundaries() {
        let d: Vec<f64> = SENSITIVITY_LIMITS.iter().map(|&l| db(l)).collect();
        assert!((d[0] - 9.54).abs() < 0.01 && (d[1] - 12.04).abs() < 0.01);
        assert!((d[2] - 13.98).abs() < 0.01);
        let l = &SENSITIVITY_LIMITS;
        assert_eq!(Zone::of(2.99, l), Zone::A);
        assert_eq!(Zone::of(3.0, l), Zone::B);
        assert_eq!(Zone::of(4.5, l), Zone::C);
        assert_eq!(Zone::of(5.0, l), Zone::D);
        assert_eq!(Zone::of(0.29, &VIBRATION_LIMITS), Zone::A);
    }
}
