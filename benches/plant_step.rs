//! `cargo bench --bench plant_step`: ns per plant step for n = 5, 10, 20, 50 modes with all
//! forces on, ideal and relay amplifiers (each at the fewest substeps from the rig's that keep
//! its plant finite, named in the benchmark's id), and the RSM rig with inner damping on and off.
//! Separate criterion runs of on and off differ by tens of per cent on a shared machine, so
//! the on/off ratio is also measured in alternating blocks of one run and printed at the end
//! (the same measurement as `amb-hil bench`).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};

use amb_rig::config::Rig;
use amb_studies::bench::{inner_damping_ratio, targets, with_bounded_substeps, workload};

fn modes(c: &mut Criterion) {
    let rig = Rig::load("hil/rsm.toml".as_ref()).expect("hil/rsm.toml");
    let mut group = c.benchmark_group("plant_step");
    for relay in [false, true] {
        for n in [5, 10, 20, 50] {
            // The fewest substeps (from the rig's) that keep this plant finite: a plant that
            // diverges has no step time (with 50 modes the rig's 2 substeps do not).
            let r = with_bounded_substeps(&rig, n, relay, 1_000_000, 4 * rig.substeps)
                .expect("workload")
                .expect("a substep count that keeps the plant finite");
            let (mut plant, mut pd) = workload(&r, n, relay, true).expect("workload");
            let amp = if relay { "relay" } else { "ideal" };
            let id = format!("modes_{amp}_{}_substeps", r.substeps);
            group.bench_function(BenchmarkId::new(id, n), |b| {
                b.iter(|| assert!(pd.step(&mut plant), "the plant diverged"))
            });
        }
    }
    for (label, inner) in [("inner_damping_on", true), ("inner_damping_off", false)] {
        let (mut plant, mut pd) = workload(&rig, rig.modes, true, inner).expect("workload");
        group.bench_function(format!("rsm_{label}"), |b| {
            b.iter(|| assert!(pd.step(&mut plant), "the plant diverged"))
        });
    }
    group.finish();
    let p = inner_damping_ratio(&rig, true, 11, 50_000).expect("workload");
    let (on, off) = (p.on, p.off);
    println!(
        "plant_step/rsm inner damping on/off in alternating blocks of one run, both from one state each block: {} / {}, ratio {} (target {}); step target at the rig's rate {}",
        on.text(),
        off.text(),
        p.ratio_text(),
        targets::at_most(p.ratio(), targets::INNER_DAMPING_RATIO, ""),
        targets::at_most(on.us(), targets::RIG_STEP_US, "µs"),
    );
}

criterion_group!(benches, modes);
criterion_main!(benches);
