//! Real-time factor of `compare`: the whole of Scenario 2 (45 s simulated, 1 kHz control,
//! 2 RK4 sub-steps, faults, mass change and disturbances) per controller, through
//! `runner::run_controller` as `compare` runs it but without writing files.
//! Real-time factor = simulated time of the run / measured time per iteration; the simulated
//! time is 45 s, or less for a run that diverges and is stopped (printed before each group).
//!
//!     cargo bench --bench sim

use criterion::{criterion_group, criterion_main, Criterion};
use mmuav_core::controller::Variant;
use mmuav_sim::runner::{run_controller, RunOptions};
use mmuav_sim::scenario::Scenario;
use std::hint::black_box;
use std::time::Duration;

fn bench(c: &mut Criterion) {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let sc = Scenario::load(root.join("scenarios/scenario2.toml")).expect("scenario2.toml");
    let mut g = c.benchmark_group("compare_scenario2_45s");
    g.sample_size(10);
    g.warm_up_time(Duration::from_secs(1));
    g.measurement_time(Duration::from_secs(8));
    for v in Variant::ALL {
        let once = run_controller(&sc, v, None, RunOptions::default()).expect("run");
        eprintln!(
            "{}: {:.3} s simulated per iteration{}",
            v.name(),
            once.steps as f64 * sc.dt(),
            if once.diverged {
                " (diverged, stopped)"
            } else {
                ""
            }
        );
        g.bench_function(v.name(), |b| {
            b.iter(|| {
                let s = run_controller(&sc, v, None, RunOptions::default()).expect("run");
                black_box(s.j1)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
