//! Determinism that cannot drift silently (rapier's way): a golden hash of the bit patterns
//! of a fixed run. The RSM rig with everything on — relay amplifiers, sensor noise, inner
//! damping, gyroscopics, the built-in controller with its delay — lifts off from rest and
//! runs up for 0.4 s; every step's sensor readings, coil currents, modal coordinates and rates
//! go into an FNV-1a hash of their `f64::to_bits`. The expected value is in
//! `tests/data/golden/rsm_lift_off.txt`. A numerics change shows here: when it is deliberate,
//! rerun with `AMB_HIL_BLESS=1 cargo test --test golden` and commit the new file with the
//! reason. (The hash depends on the platform's libm for sin/cos/exp: it is the reference of
//! this project's machines, x86-64 Debian.)

use std::path::Path;

use amb_rig::config::load_rig;
use amb_rig::scenario::Scenario;
use amb_studies::sim::Simulation;

struct Fnv(u64);

impl Fnv {
    fn add(&mut self, x: f64) {
        for b in x.to_bits().to_le_bytes() {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01B3);
        }
    }
}

fn run_hash() -> (u64, u64) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let rig = load_rig(&root.join("hil/rsm.toml"), &[]).unwrap();
    let mut sc = Scenario::constant("golden", 0.0, 0.4);
    sc.levitated = false;
    sc.segments = vec![amb_rig::scenario::SpeedSegment {
        to_hz: 5.0,
        rate_hz_per_s: Some(12.5),
        hold_s: 0.0,
    }];
    let mut sim = Simulation::new(&rig, &sc).unwrap();
    let mut h = Fnv(0xCBF2_9CE4_8422_2325);
    let steps = sim.total_steps();
    for _ in 0..steps {
        sim.step().unwrap();
        let p = &sim.plant;
        for r in p
            .outputs()
            .displacement
            .iter()
            .chain(p.outputs().coil_current.iter())
        {
            h.add(r.value);
        }
        let (c1, c2) = p.modal_coordinates();
        let (v1, v2) = p.modal_rates();
        for x in c1.iter().chain(c2).chain(v1).chain(v2) {
            h.add(*x);
        }
        h.add(p.speed_rad_s());
        h.add(p.angle_rad());
    }
    (h.0, steps)
}

#[test]
fn a_fixed_run_has_its_golden_hash() {
    let (hash, steps) = run_hash();
    assert_eq!(steps, 2000);
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/golden/rsm_lift_off.txt");
    let line = format!("{hash:016x}");
    if std::env::var_os("AMB_HIL_BLESS").is_some() {
        std::fs::write(&file, format!("{line}\n")).unwrap();
        return;
    }
    let expected = std::fs::read_to_string(&file)
        .unwrap_or_else(|e| panic!("{}: {e} (create it with AMB_HIL_BLESS=1)", file.display()));
    assert_eq!(
        line,
        expected.trim(),
        "the numerics changed: if that is deliberate, rerun with AMB_HIL_BLESS=1 and commit \
         tests/data/golden/rsm_lift_off.txt with the reason"
    );
    // And the same run again in this process gives the same bits.
    assert_eq!(run_hash().0, hash);
}
