//! Criterion benchmarks of the fuzzy engine (`mmuav_core::fuzzy`): each type reducer at N = 9
//! and N = 81, the firing intervals, a whole rule-base evaluation (MFs + firing + reduction +
//! basis), and what keeping the sort order between steps saves.
//!
//! `cargo bench --bench fuzzy -- --warm-up-time 1 --measurement-time 2`
//!
//! Benchmarks report; nothing here asserts a timing.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mmuav_core::fuzzy::{Firing, Fis, RuleBase, SortOrder, TypeReducer};
use std::hint::black_box;

/// Deterministic consequents in [-1, 1] (a fixed pseudo-random sequence).
fn theta<const N: usize>(seed: u32) -> [f32; N] {
    let mut s = seed.wrapping_mul(2_654_435_761).max(1);
    core::array::from_fn(|_| {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        (s as f32 / u32::MAX as f32) * 2.0 - 1.0
    })
}

fn rules2() -> RuleBase<2, 3, 9> {
    RuleBase::uniform([(-1.0, 1.0), (-2.0, 2.0)], 0.8).unwrap()
}

fn rules4() -> RuleBase<4, 3, 81> {
    RuleBase::uniform([(-1.0, 1.0), (-2.0, 2.0), (-0.5, 0.5), (-3.0, 3.0)], 0.8).unwrap()
}

fn reducers<const N: usize>(c: &mut Criterion, f: &Firing<N>, label: &str) {
    let th = theta::<N>(7);
    let mut g = c.benchmark_group(format!("type_reduction/{label}"));
    for m in TypeReducer::ALL {
        let mut order = SortOrder::new();
        order.repair(&th);
        g.bench_function(BenchmarkId::new(m.name(), N), |b| {
            b.iter(|| m.reduce(black_box(&th), black_box(f), &mut order).unwrap())
        });
    }
    g.finish();
}

fn bench_reducers(c: &mut Criterion) {
    let f9 = rules2().firing(&[0.3, -0.7]).unwrap();
    let f81 = rules4().firing(&[0.3, -0.7, 0.1, 1.2]).unwrap();
    reducers(c, &f9, "sorted");
    reducers(c, &f81, "sorted");
}

fn bench_firing(c: &mut Criterion) {
    let r2 = rules2();
    let r4 = rules4();
    let mut g = c.benchmark_group("firing");
    g.bench_function(BenchmarkId::new("literal", 9), |b| {
        b.iter(|| r2.firing(black_box(&[0.3, -0.7])).unwrap())
    });
    g.bench_function(BenchmarkId::new("scaled", 9), |b| {
        b.iter(|| r2.firing_scaled(black_box(&[0.3, -0.7])).unwrap())
    });
    let x4 = [0.3, -0.7, 0.1, 1.2];
    g.bench_function(BenchmarkId::new("literal", 81), |b| {
        b.iter(|| r4.firing(black_box(&x4)).unwrap())
    });
    g.bench_function(BenchmarkId::new("scaled", 81), |b| {
        b.iter(|| r4.firing_scaled(black_box(&x4)).unwrap())
    });
    g.finish();
}

/// A whole evaluation per control step: the input moves along a trajectory and `theta` drifts
/// a little each step (as under an adaptive law), so the sort order needs small repairs.
fn eval_steps<const I: usize, const N: usize>(c: &mut Criterion, rules: RuleBase<I, 3, N>) {
    let mut g = c.benchmark_group("fis_eval");
    for m in TypeReducer::ALL {
        let mut fis = Fis::new(rules, theta::<N>(11), m).unwrap();
        let drift = theta::<N>(23);
        let mut step = 0u32;
        g.bench_function(BenchmarkId::new(m.name(), N), |b| {
            b.iter(|| {
                step = step.wrapping_add(1);
                let t = step as f32 * 0.01;
                let x: [f32; I] = core::array::from_fn(|p| (t * (p as f32 + 1.0)).sin());
                for (th, d) in fis.theta.iter_mut().zip(&drift) {
                    *th += 1e-3 * d * t.cos();
                }
                fis.eval(black_box(&x)).unwrap()
            })
        });
    }
    g.finish();
}

fn bench_eval(c: &mut Criterion) {
    eval_steps(c, rules2());
    eval_steps(c, rules4());
}

/// The sort-repair effect: the same exact reduction with (a) the order kept and already right,
/// (b) the order kept while theta drifts slowly, (c) the order thrown away every call (sorting
/// from the identity, as without a kept order).
fn sort_repair<const N: usize>(c: &mut Criterion, f: &Firing<N>) {
    let th = theta::<N>(7);
    let drift = theta::<N>(29);
    let mut g = c.benchmark_group(format!("sort_repair/{N}"));
    let m = TypeReducer::Exact;
    let mut kept = SortOrder::new();
    kept.repair(&th);
    g.bench_function("kept_sorted", |b| {
        b.iter(|| m.reduce(black_box(&th), f, &mut kept).unwrap())
    });
    let mut moving = th;
    let mut order = SortOrder::new();
    let mut step = 0u32;
    let mut moves = 0u64;
    let mut calls = 0u64;
    g.bench_function("kept_drifting", |b| {
        b.iter(|| {
            step = step.wrapping_add(1);
            let s = (step as f32 * 0.01).sin();
            for (t, d) in moving.iter_mut().zip(&drift) {
                *t += 1e-3 * d * s;
            }
            let r = m.reduce(black_box(&moving), f, &mut order).unwrap();
            moves += order.last_moves() as u64;
            calls += 1;
            r
        })
    });
    g.bench_function("fresh_every_call", |b| {
        b.iter(|| m.reduce(black_box(&th), f, &mut SortOrder::new()).unwrap())
    });
    g.finish();
    let mut fresh = SortOrder::new();
    fresh.repair(&th);
    eprintln!(
        "sort_repair/{N}: drifting theta: {:.3} insertion moves per step over {calls} steps; \
         sorting from the identity: {} moves",
        moves as f64 / calls.max(1) as f64,
        fresh.last_moves()
    );
}

fn bench_sort(c: &mut Criterion) {
    let f9 = rules2().firing(&[0.3, -0.7]).unwrap();
    let f81 = rules4().firing(&[0.3, -0.7, 0.1, 1.2]).unwrap();
    sort_repair(c, &f9);
    sort_repair(c, &f81);
}

criterion_group!(
    benches,
    bench_reducers,
    bench_firing,
    bench_eval,
    bench_sort
);
criterion_main!(benches);
