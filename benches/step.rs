//! Host benchmark of one full controller step (`Controller::step`) per variant.
//!
//! `cargo bench --bench step` runs the criterion groups (the controller in a closed loop on
//! its own nominal model, the step alone timed; the allocator alone), then a per-step timing pass that
//! prints the median, 99th percentile and maximum of 200 000 single steps per variant (what
//! `docs/performance.md` reports: criterion gives means and medians, not the worst step a
//! flight loop has to budget for).

// Index loops over the channels read like the model; keep them.
#![allow(clippy::needless_range_loop)]

use criterion::{criterion_group, criterion_main, Criterion};
use mmuav_core::allocation::RotorAllocator;
use mmuav_core::control::virtual_control::virtual_from_attitude;
use mmuav_core::controller::{Controller, ControllerConfig, Variant};
use mmuav_core::model::NominalModel;
use mmuav_core::signals::{Command, Measurement, Reference};
use std::hint::black_box;
use std::time::Instant;

/// The reference along a Scenario-2-like trajectory at step `k` (1 kHz).
fn reference(k: u64) -> Reference {
    let t = k as f32 * 1e-3;
    let w = core::f32::consts::PI / 20.0;
    let (s, c) = ((w * t).sin(), (w * t).cos());
    Reference {
        position: [0.5 * c, 0.5 * s, 3.0 - 2.0 * c],
        velocity: [-0.5 * w * s, 0.5 * w * c, 2.0 * w * s],
        acceleration: [-0.5 * w * w * c, -0.5 * w * w * s, 2.0 * w * w * c],
        yaw: 0.5,
        joint: [0.2 * (t / 3.0).cos() + 0.13, 0.2 * (t / 3.0).sin() + 0.13],
        joint_rate: [-0.2 / 3.0 * (t / 3.0).sin(), 0.2 / 3.0 * (t / 3.0).cos()],
        ..Reference::default()
    }
}

/// A closed loop on the core's own nominal model (Euler, 1 ms) plus a constant disturbance on
/// every channel, so the observer and the adaptive laws see consistent dynamics and do the
/// work they do in flight.
struct Loop {
    c: Controller,
    m: Measurement,
    k: u64,
}

impl Loop {
    fn new(v: Variant) -> Loop {
        let c = Controller::new(v, &ControllerConfig::default()).expect("default config is valid");
        let m = Measurement {
            position: [0.5, 0.0, 1.0],
            ..Measurement::default()
        };
        let mut l = Loop { c, m, k: 0 };
        for _ in 0..2000 {
            l.step();
        }
        l
    }

    fn step(&mut self) {
        let r = reference(self.k % 45_000);
        let cmd = self.c.step(1e-3, &self.m, &r);
        self.advance(&cmd);
    }

    /// The plant over one period under `cmd`.
    fn advance(&mut self, cmd: &Command) {
        let dt = 1e-3;
        self.k += 1;
        let p = self.c.config().physical;
        let mut nom = NominalModel::at(&p, &self.m, cmd.tau);
        nom.set_thrust(&p, cmd.u[3]);
        let [phi, theta, psi] = self.m.attitude;
        let uv = virtual_from_attitude(phi, theta, psi);
        let u = [cmd.u[0], cmd.u[1], cmd.u[2], cmd.u[3], uv[0], uv[1]];
        let acc: [f32; 6] = core::array::from_fn(|i| nom.f[i] + nom.g[i] * u[i] + 0.3);
        let bt = [
            nom.b[0][0] * cmd.tau[0] + nom.b[0][1] * cmd.tau[1],
            nom.b[1][0] * cmd.tau[0] + nom.b[1][1] * cmd.tau[1],
        ];
        let m = &mut self.m;
        for i in 0..3 {
            m.attitude_rate[i] += dt * acc[i];
            m.attitude[i] += dt * m.attitude_rate[i];
        }
        // channel order z, x, y -> position index 2, 0, 1
        for (ch, ax) in [(3usize, 2usize), (4, 0), (5, 1)] {
            m.velocity[ax] += dt * acc[ch];
            m.position[ax] += dt * m.velocity[ax];
        }
        for j in 0..2 {
            m.joint_rate[j] += dt * (nom.f7[j] + bt[j] + 0.3);
            m.joint[j] += dt * m.joint_rate[j];
        }
    }
}

fn bench_step(cr: &mut Criterion) {
    let mut group = cr.benchmark_group("controller_step");
    for v in Variant::ALL {
        let mut l = Loop::new(v);
        // time the controller step only: the loop's plant update runs outside the timing
        group.bench_function(v.name(), |b| {
            b.iter_custom(|iters| {
                let mut total = std::time::Duration::ZERO;
                for _ in 0..iters {
                    let r = reference(l.k % 45_000);
                    let t0 = Instant::now();
                    let cmd = black_box(l.c.step(black_box(1e-3), black_box(&l.m), black_box(&r)));
                    total += t0.elapsed();
                    l.advance(&cmd);
                }
                total
            })
        });
    }
    group.finish();
    // the allocation alone: a feasible request and one far outside the rotor limits (the
    // desaturation searches run in full)
    let alloc = RotorAllocator::new(&ControllerConfig::default().physical);
    let mut g = cr.benchmark_group("allocation");
    g.bench_function("feasible", |b| {
        b.iter(|| black_box(alloc.allocate(black_box(&[0.3, -0.2, 0.05, 40.0]))))
    });
    g.bench_function("saturated", |b| {
        b.iter(|| black_box(alloc.allocate(black_box(&[9.0, 7.0, 20.0, 120.0]))))
    });
    g.finish();
}

fn per_step_extremes(_cr: &mut Criterion) {
    const N: usize = 200_000;
    println!("\nper-step timing, {N} steps per variant (ns): median / p99 / max");
    for v in Variant::ALL {
        let mut l = Loop::new(v);
        let mut ns = Vec::with_capacity(N);
        for _ in 0..N {
            // the timed call is the controller step; the plant update follows untimed
            let r = reference(l.k % 45_000);
            let t0 = Instant::now();
            let cmd = black_box(l.c.step(black_box(1e-3), black_box(&l.m), black_box(&r)));
            ns.push(t0.elapsed().as_nanos() as u64);
            l.advance(&cmd);
        }
        ns.sort_unstable();
        let st = l.c.step(1e-3, &l.m, &reference(l.k)).status;
        assert!(
            !st.is_safe_command() && l.m.is_finite(),
            "{v}: loop left the envelope: {st}"
        );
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
