//! The FMU in a tool nobody here wrote: `amb-hil fmu` writes `hil/rsm.toml`'s FMU (FMI 3.0,
//! and 2.0 with `--fmi 2`), FMPy
//! (PyPI, pinned in `hil/requirements.txt`, in the venv of `hil/setup`) validates it, and the
//! README's example `examples/fmu/pd_loop.py` closes the loop in FMPy with a PD law. The
//! result equals `amb-hil simulate` with the built-in `pid` law of the same gains (K_i = 0),
//! the same seed and the same step: every telemetry column of every step within 1e-12
//! relative (the same operations in the same order: in practice bit for bit).

mod common;

use std::path::Path;
use std::process::Command;

use common::cli::amb;

const KP_A_PER_M: &str = "8500.0";
const KD_A_S_PER_M: &str = "36.0";
const SEED: &str = "7";
const SPEED_HZ: &str = "10.0";
const DURATION_S: &str = "0.2";

/// The rows of a CSV with a header line, every cell a number.
fn rows(path: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|c| {
                    c.trim()
                        .parse()
                        .unwrap_or_else(|e| panic!("{}: `{c}`: {e}", path.display()))
                })
                .collect()
        })
        .collect()
}

fn run(cmd: &mut Command) -> (bool, String) {
    let out = cmd.output().unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), text)
}

#[test]
fn fmpy_validates_the_fmu_and_its_closed_loop_equals_simulate() {
    let Some(python) = common::tools::python_or_skip("fmu_fmpy") else {
        return;
    };
    let (ok, why) = run(Command::new(&python).args(["-c", "import fmpy"]));
    if !ok {
        assert!(
            !std::env::var("CI").is_ok_and(|v| v == "true"),
            "FMPy is missing from {}: run hil/setup ({why})",
            python.display()
        );
        eprintln!("SKIPPED: fmu_fmpy: FMPy is not in the venv; run hil/setup");
        return;
    }
    let dir = common::cli::fresh_dir("fmu-fmpy", "loop");
    let scenario = dir.join("pd.toml");
    std::fs::write(
        &scenario,
        format!(
            "[scenario]\nname = \"fmu-pd\"\nduration_s = {DURATION_S}\n[speed]\n\
             start_hz = {SPEED_HZ}\n[output]\ndecimation = 1\n"
        ),
    )
    .unwrap();
    let sim = dir.join("sim");
    let sets = [
        "controller.law=pid".to_string(),
        format!("controller.pid.proportional={KP_A_PER_M}"),
        format!("controller.pid.derivative={KD_A_S_PER_M}"),
        format!("model.seed={SEED}"),
    ];
    let mut args = vec![
        "simulate",
        "--rig",
        "hil/rsm.toml",
        "--scenario",
        scenario.to_str().unwrap(),
        "--out",
        sim.to_str().unwrap(),
        "--no-plots",
    ];
    for s in &sets {
        args.extend(["--set", s]);
    }
    let (code, _, err) = amb(&args);
    assert_eq!(code, 0, "amb-hil simulate: {err}");

    let a = rows(&sim.join("telemetry.csv"));
    assert_eq!(a.len(), 1000, "0.2 s at the rig's 5 kHz, every step");
    // The loop did something: the rotor moved (noise and unbalance under the PD law) and the
    // coils carry current.
    let peak = a.iter().map(|r| r[3].abs()).fold(0.0, f64::max);
    assert!(peak > 1e-6, "peak lower x {peak} m");
    assert!(
        a.last().unwrap()[7] > 1.0,
        "coil current {}",
        a.last().unwrap()[7]
    );

    for fmi in ["3", "2"] {
        let fmu = dir.join(format!("rsm-fmi{fmi}.fmu"));
        let fmu_s = fmu.to_str().unwrap();
        let (code, _, err) = amb(&["fmu", "--rig", "hil/rsm.toml", "--fmi", fmi, "--out", fmu_s]);
        assert_eq!(code, 0, "amb-hil fmu --fmi {fmi}: {err}");
        let (ok, text) = run(Command::new(&python).args(["-m", "fmpy", "validate", fmu_s]));
        assert!(
            ok && text.contains("No problems found"),
            "fmpy validate (FMI {fmi}): {text}"
        );
        let csv = dir.join(format!("fmu{fmi}.csv"));
        let (ok, text) = run(Command::new(&python)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["examples/fmu/pd_loop.py", fmu_s])
            .args(["--kp", KP_A_PER_M, "--kd", KD_A_S_PER_M, "--seed", SEED])
            .args(["--speed-hz", SPEED_HZ, "--duration", DURATION_S, "--out"])
            .arg(&csv));
        assert!(ok, "examples/fmu/pd_loop.py (FMI {fmi}): {text}");
        compare(&a, &rows(&csv), fmi);
    }
}

/// Every cell of `a` (simulate) and `b` (the FMU loop) within 1e-12 relative.
fn compare(a: &[Vec<f64>], b: &[Vec<f64>], fmi: &str) {
    assert_eq!(
        a.len(),
        b.len(),
        "rows of simulate and of the FMU {fmi} loop"
    );
    let (mut worst, mut same, mut cells) = (0.0f64, 0, 0);
    for (k, (ra, rb)) in a.iter().zip(b).enumerate() {
        assert_eq!(ra.len(), rb.len(), "columns in row {k}");
        for (&x, &y) in ra.iter().zip(rb) {
            cells += 1;
            if x.to_bits() == y.to_bits() {
                same += 1;
                continue;
            }
            let rel = (x - y).abs() / x.abs().max(y.abs());
            assert!(
                rel <= 1e-12,
                "FMI {fmi}, row {k} (t = {} s): simulate {x}, FMU {y}",
                ra[0]
            );
            worst = worst.max(rel);
        }
    }
    eprintln!(
        "FMI {fmi} FMU vs simulate: {same} of {cells} cells bit for bit, worst relative {worst:e}"
    );
}
