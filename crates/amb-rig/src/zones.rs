//! ISO 14839 evaluation zones of an AMB machine — the one place of their numbers and of the
//! sentence the reports print about where the numbers come from.
//!
//! * Stability margin, ISO 14839-3:2006, first edition 2006-09-15, "Mechanical vibration —
//!   Vibration of rotating machinery equipped with active magnetic bearings — Part 3:
//!   Evaluation of stability margin": the peak of the sensitivity function |G_s| of each
//!   control axis, zone limits A/B = 3 (9.5 dB), B/C = 4 (12 dB), C/D = 5 (14 dB). Zone A:
//!   newly commissioned machines; B: unrestricted long-term operation; C: limited operation;
//!   D: damage possible.
//! * Vibration, ISO 14839-2:2004, "… Part 2: Evaluation of vibration": the largest radial
//!   displacement D_max = max √(x² + y²) relative to the minimum radial clearance C_min of the
//!   touchdown bearings, A/B = 0.3·C_min, B/C = 0.4·C_min, C/D = 0.5·C_min.
//!
//! What was checked against what (2026-12-22, the stored public copies the project can
//! search; no copy of either standard's text beyond its first pages):
//!
//! * ISO 14839-3: a preview of ISO 14839-3:2006(E) (mydoc123.com, d-1251156) gives the
//!   edition, date and title above and the start of the contents list (Foreword,
//!   Introduction, 1 Scope, 2 Normative references, 3 "Preceding investigati[ons]" …) and
//!   stops there: the clause and table holding the zone limits, and the limits themselves,
//!   could not be read. The BSI adoption (BS ISO 14839-3:2006, published 2007-02-28) and the
//!   Bureau of Indian Standards' synopsis (identical adoption) give the scope: the stability
//!   requirements of industrial rotating machines on AMBs above 15 kW, rigid and flexible
//!   rotors, "a particular index to evaluate the stability margin", measured during normal
//!   steady-state operation. An ASME IDETC 2005 abstract by the working group's members says
//!   the index is the maximum gain of the sensitivity function, each control axis treated as
//!   its own single-input single-output loop ("ISO/DIS 14839-3 will employ this concept"),
//!   measured by exciting the loop with swept signals, at standstill and at speed. The
//!   values 3/4/5 are therefore those of the AMB literature (the WG7 members' papers and
//!   the reports built on them), not read in the standard; no clause or table number is
//!   cited because none could be read.
//! * ISO 14839-2: a preview of GOST R ISO 14839-2-2011 (an identical, IDT, Russian adoption
//!   of ISO 14839-2:2004; mydoc123.com, p-781218, its Cyrillic text lost in the stored copy)
//!   shows the structure: D_max = max √(x(t)² + y(t)²) (its eq. (1)), its ratio to
//!   C_min,radial (eq. (4)) and the axial one to C_min,axial (eq. (5)) in a clause 3, and
//!   zones A to D after ISO 7919-1 in a clause 4; the limit values and the speed range they
//!   hold for were not legible. So: the limits are fractions of C_min (seen), the values
//!   0.3/0.4/0.5 are the literature's (not seen), the speed range is not known here.
//!
//! No value in the code was found to disagree with a text that could be read; none was
//! changed. [`SENSITIVITY_SOURCE`] and [`VIBRATION_SOURCE`] say this in the reports.
//!
//! Sources read (stored copies, 2026-12-22):
//! * ISO 14839-3:2006(E) preview: <http://www.mydoc123.com/d-1251156.html>; BS ISO
//!   14839-3:2006: <http://www.mydoc123.com/p-584548.html>; BIS synopsis (PGD 13 (24938),
//!   identical to ISO 14839-3:2006):
//!   <https://www.services.bis.gov.in/php/BIS_2.0/StandardsFormulationV2/doc_details_outside.php?ID=MjQ5Mzg%3D>.
//! * The working group's concept: ASME IDETC/CIE 2005, paper 47381 (abstract),
//!   <https://asmedigitalcollection.asme.org/IDETC-CIE/proceedings-abstract/IDETC-CIE2005/47381/1153/316686>;
//!   O. Matsushita et al., "ISO Standardization for Active Magnetic Bearing Technology"
//!   (NEDO report of the WG7 members: part 2 published 2004, part 3 at FDIS then),
//!   <https://vi.scribd.com/document/47704217/ISO-AMB-standardization> — only its first page
//!   was readable.
//! * GOST R ISO 14839-2-2011 preview: <http://m.mydoc123.com/p-781218.html>.
//! * A paper on implementing the ISO 14839 criteria together (only its abstract readable):
//!   <https://sage.cnpereading.com/doi/10.1177/1687814020987347>.

/// Where the ISO 14839-3 limits come from, as the reports print it.
pub const SENSITIVITY_SOURCE: &str = "ISO 14839-3:2006 (first edition, 2006-09-15, \
    Evaluation of stability margin): peak of the sensitivity function of each control axis. \
    The limits are those the AMB literature quotes (the ISO TC108/SC2/WG7 members' papers); \
    only the standard's first pages (title, scope, the start of its contents) could be \
    consulted, so the values are not checked against its text and no clause or table is cited \
    (src/commission/zones.rs lists what was found).";

/// Where the ISO 14839-2 limits come from, as the reports print it.
pub const VIBRATION_SOURCE: &str = "ISO 14839-2:2004 (Evaluation of vibration): the largest \
    radial displacement relative to the minimum touchdown clearance C_min (seen in a preview \
    of its identical Russian adoption, GOST R ISO 14839-2-2011, eq. (4)); the limit values \
    0.3, 0.4, 0.5 × C_min and the speed range they hold for are those the AMB literature \
    quotes, not read in the standard's text, and no clause or table is cited \
    (src/commission/zones.rs lists what was found).";

/// ISO 14839-3 peak sensitivity limits A/B, B/C, C/D (ratio, not dB).
pub const SENSITIVITY_LIMITS: [f64; 3] = [3.0, 4.0, 5.0];
/// ISO 14839-2 vibration limits A/B, B/C, C/D as fractions of C_min.
pub const VIBRATION_LIMITS: [f64; 3] = [0.3, 0.4, 0.5];
/// ISO 14839-2 A/B limit, fraction of C_min.
pub const VIBRATION_AB: f64 = VIBRATION_LIMITS[0];

/// An ISO 14839 zone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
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

impl std::str::FromStr for Zone {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "A" | "a" => Ok(Zone::A),
            "B" | "b" => Ok(Zone::B),
            "C" | "c" => Ok(Zone::C),
            "D" | "d" => Ok(Zone::D),
            _ => Err(format!("`{s}` is not an ISO 14839 zone (A, B, C, D)")),
        }
    }
}

/// Ratio → dB (20·log10).
pub fn db(ratio: f64) -> f64 {
    20.0 * ratio.log10()
}

/// A sensor's largest displacement judged by ISO 14839-2 (zone limits A/B, B/C, C/D at
/// 0.3, 0.4, 0.5 × the minimum radial clearance C_min of the touchdown bearings).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct VibrationVerdict {
    /// Largest radius √(x² + y²) at the sensor, m.
    pub peak_m: f64,
    /// peak / C_min.
    pub fraction_of_clearance: f64,
    /// The zone.
    pub zone: Zone,
    /// Below the A/B, B/C, C/D limits (pass per limit).
    pub below_ab: bool,
    /// Below the B/C limit.
    pub below_bc: bool,
    /// Below the C/D limit.
    pub below_cd: bool,
}

/// The ISO 14839-2 verdict of `peak_m` against the clearance `clearance_m` (> 0).
pub fn vibration_zone(peak_m: f64, clearance_m: f64) -> VibrationVerdict {
    let f = peak_m / clearance_m;
    VibrationVerdict {
        peak_m,
        fraction_of_clearance: f,
        zone: Zone::of(f, &VIBRATION_LIMITS),
        below_ab: f < VIBRATION_LIMITS[0],
        below_bc: f < VIBRATION_LIMITS[1],
        below_cd: f < VIBRATION_LIMITS[2],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 0.25, 0.35, 0.45 and 0.55 × C_min fall in A, B, C, D; a value on a limit belongs to
    /// the zone above it (0.3·C_min is B).
    #[test]
    fn vibration_zones_at_their_limits() {
        let c = 2.5e-4;
        let z = |f: f64| vibration_zone(f * c, c);
        assert_eq!(z(0.25).zone, Zone::A);
        assert_eq!(z(0.35).zone, Zone::B);
        assert_eq!(z(0.45).zone, Zone::C);
        assert_eq!(z(0.55).zone, Zone::D);
        assert_eq!(vibration_zone(0.3 * 4.0, 4.0).zone, Zone::B);
        let v = z(0.35);
        assert!(!v.below_ab && v.below_bc && v.below_cd);
    }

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
