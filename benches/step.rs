//! Host benchmark of one full controller step (`Controller::step`) per variant.
//!
//! `cargo bench --bench step` runs the criterion groups, then a per-step timing pass that
//! prints the median, 99th percentile and maximum of 200 000 single steps per variant (what
//! `docs/performance.md` reports: criterion gives means and medians, not the worst step a
//! flight loop has to budget for).

use criterion::{criterion_group, criterion_main, Criterion};
use mmuav_core::controller::{Controller, ControllerConfig, Variant};
use mmuav_core::signals::{Measurement, Reference};
use std::hint::black_box;
use std::time::Instant;

/// A measurement/reference pair along a Scenario-2-like trajectory at step `k` (1 kHz), with
/// the vehicle slightly off the reference so every law and adaptive update does work.
fn inputs(k: u64) -> (Measurement, Reference) {
    let t = k as f32 * 1e-3;
    let w = core::f32::consts::PI / 20.0;
    let r = Reference {
        position: [
            0.5 * (w * t).cos(),
            0.5 * (w * t).sin(),
            3.0 - 2.0 * (w * t).cos(),
        ],
        velocity: [
            -0.5 * w * (w * t).sin(),
            0.5 * w * (w * t).cos(),
            2.0 * w * (w * t).sin(),
        ],
        acceleration: [
            -0.5 * w * w * (w * t).cos(),
            -0.5 * w * w * (w * t).sin(),
            2.0 * w * w * (w * t).cos(),
        ],
        yaw: 0.5,
        joint: [0.2 * (t / 3.0).cos() + 0.13, 0.2 * (t / 3.0).sin() + 0.13],
        joint_rate: [-0.2 / 3.0 * (t / 3.0).sin(), 0.2 / 3.0 * (t / 3.0).cos()],
        ..Reference::default()
    };
    let wobble = (7.0 * t).sin();
    let m = Measurement {
        attitude: [0.02 * wobble, -0.015 * wobble, 0.48],
        attitude_rate: [0.1 * wobble, 0.05 * wobble, 0.01],
        position: [
            r.position[0] + 0.05,
            r.position[1] - 0.03,
            r.position[2] - 0.1 * wobble,
        ],
        velocity: [r.velocity[0], r.velocity[1] + 0.02, r.velocity[2]],
        joint: [r.joint[0] - 0.02, r.joint[1] + 0.03 * wobble],
        joint_rate: [r.joint_rate[0], r.joint_rate[1] + 0.1 * wobble],
    };
    (m, r)
}

fn controller(v: Variant) -> Controller {
    let mut c = Controller::new(v, &ControllerConfig::default()).expect("default config is valid");
    for k in 0..1000 {
        let (m, r) = inputs(k);
        c.step(1e-3, &m, &r);
    }
    c
}

fn bench_step(cr: &mut Criterion) {
    let mut group = cr.benchmark_group("controller_step");
    for v in Variant::ALL {
        let mut c = controller(v);
        let mut k = 1000u64;
        group.bench_function(v.name(), |b| {
            b.iter(|| {
                k += 1;
                let (m, r) = inputs(k % 45_000);
                black_box(c.step(black_box(1e-3), black_box(&m), black_box(&r)))
            })
        });
    }
    group.finish();
}

fn per_step_extremes(_cr: &mut Criterion) {
    const N: usize = 200_000;
    println!("\nper-step timing, {N} steps per variant (ns): median / p99 / max");
    for v in Variant::ALL {
        let mut c = controller(v);
        let mut ns = Vec::with_capacity(N);
        for k in 0..N as u64 {
            let (m, r) = inputs(1000 + k % 45_000);
            let t0 = Instant::now();
            black_box(c.step(black_box(1e-3), black_box(&m), black_box(&r)));
            ns.push(t0.elapsed().as_nanos() as u64);
        }
        ns.sort_unstable();
        println!(
            "  {:<15} {:>8} / {:>8} / {:>8}   (state {} bytes)",
            v.name(),
            ns[N / 2],
            ns[N * 99 / 100],
            ns[N - 1],
            Controller::STATE_BYTES
        );
    }
}

criterion_group!(benches, bench_step, per_step_extremes);
criterion_main!(benches);
