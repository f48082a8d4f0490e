//! The README's "Commissioning rehearsal" design step: the figures it quotes and its
//! before/after Bode picture (`docs/design-bode.png`) are what the tool gives for the shipped
//! rigs — hil/rsm.toml (the damping-ratio design) before, hil/rsm-commissioned.toml (the
//! sensitivity design pasted in) after. Analytic, so they repeat bit for bit;
//! `AMB_HIL_BLESS=1` (`hil/readme-figures`) writes them.

mod common;

use std::fmt::Write as _;
use std::path::Path;

use amb_rig::config::load_rig;
use amb_studies::stability::sensitivity_design::{bode_chart, evaluate};

fn repo(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// The design block of the README (peak per AMB and zone, least ζ, the excitation's current,
/// the noise current, before and after, at 0 … 25 Hz spin) and `docs/design-bode.png`.
#[test]
fn the_readme_quotes_the_design() {
    let before = load_rig(&repo("hil/rsm.toml"), &[]).unwrap();
    let after = load_rig(&repo("hil/rsm-commissioned.toml"), &[]).unwrap();
    let band = (1.0, 2000.0);
    let speeds: Vec<f64> = (0..=5).map(|i| 5.0 * i as f64).collect();
    let mut want = String::from(
        "| rig | peak \\|G_s\\| per AMB (zone) | least ζ | excitation's current | noise current |\n\
         |---|---|---|---|---|\n",
    );
    for (label, rig) in [
        ("hil/rsm.toml", &before),
        ("hil/rsm-commissioned.toml", &after),
    ] {
        let (f, c) = evaluate(rig, &speeds, band).unwrap();
        let peaks: Vec<String> = f
            .peaks
            .iter()
            .map(|p| {
                format!(
                    "{} {:.2} at {:.1} Hz (zone {})",
                    p.bearing,
                    p.peak,
                    p.frequency_hz,
                    p.zone.letter()
                )
            })
            .collect();
        let _ = writeln!(
            want,
            "| `{label}` | {} | {:.4} (mode {}) | {:.2} A of {:.2} | {:.4} A of {:.3} |",
            peaks.join("; "),
            f.least_zeta.0,
            f.least_zeta.2,
            f.current_a,
            c.current_limit_a,
            f.noise_a,
            c.noise_limit_a
        );
    }
    common::readme::check_or_bless("design-figures", &want);

    let dir = std::env::temp_dir().join(format!("amb-hil-design-{}", std::process::id()));
    let chart = bode_chart(&before, &after, band).unwrap();
    let [png, _] = chart.write(&dir, "design-bode").unwrap();
    let made = std::fs::read(&png).unwrap();
    let shipped = repo("docs/design-bode.png");
    if std::env::var("AMB_HIL_BLESS").is_ok_and(|v| v == "1") {
        std::fs::write(&shipped, &made).unwrap();
    } else {
        let have = std::fs::read(&shipped).unwrap_or_default();
        assert!(
            have == made,
            "docs/design-bode.png is not what `amb-hil design --target sensitivity --plot` \
             draws for the shipped rigs; run hil/readme-figures"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `amb-hil design --target sensitivity` with a target outside 1.1 … 10 or a band beyond the
/// Nyquist frequency: one line on stderr naming the flag, exit 2, no panic and no search.
#[test]
fn bad_sensitivity_flags_are_one_line() {
    let bin = env!("CARGO_BIN_EXE_amb-hil");
    let rig = repo("hil/rsm.toml");
    for (flag, value) in [("--max-sensitivity", "0.5"), ("--band", "1-4000")] {
        let out = std::process::Command::new(bin)
            .args(["design", "--rig"])
            .arg(&rig)
            .args(["--target", "sensitivity", "--speeds", "0:0:1", flag, value])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flag} {value}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(flag), "{err}");
    }
}
