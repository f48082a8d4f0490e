//! `cargo bench --bench plant_step`: ns per plant step for n = 5, 10, 20, 50 modes with all
//! forces on, ideal and relay amplifiers, and the RSM rig with inner damping on and off.
//! Separate criterion runs of on and off differ by tens of per cent on a shared machine, so
//! the on/off ratio is also measured in alternating blocks of one run and printed at the end
//! (the same measurement as `amb-hil bench`).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};

use amb_hil::bench::{inner_damping_ratio, targets, workload};
use amb_hil::config::Rig;

fn modes(c: &mut Criterion) {
    let rig = Rig::load("hil/rsm.toml".as_ref()).expect("hil/rsm.toml");
    let mut group = c.benchmark_group("plant_step");
    for relay in [false, true] {
        for n in [5, 10, 20, 50] {
            let (mut plant, mut pd) = workload(&rig, n, relay, true).expect("workload");
            let amp = if relay { "relay" } else { "ideal" };
            group.bench_function(BenchmarkId::new(format!("modes_{amp}"), n), |b| {
                b.iter(|| pd.step(&mut plant))
            });
        }
    }
    for (label, inner) in [("inner_damping_on", true), ("inner_damping_off", false)] {
        let (mut plant, mut pd) = workload(&rig, rig.modes, true, inner).expect("workload");
        group.bench_function(format!("rsm_{label}"), |b| b.iter(|| pd.step(&mut plant)));
    }
    group.finish();
    let (on, off, _) = inner_damping_ratio(&rig, true, 11, 50_000).expect("workload");
    println!(
        "plant_step/rsm inner damping on/off in alternating blocks of one run: {on:.0} / {off:.0} ns, ratio {:.3} (target {}); step target at the rig's rate {}",
        on / off,
        targets::at_most(on / off, targets::INNER_DAMPING_RATIO),
        targets::at_most(on / 1e3, targets::RIG_STEP_US),
    );
}

criterion_group!(benches, modes);
criterion_main!(benches);
