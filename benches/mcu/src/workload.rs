//! What is measured, the same on the Cortex-M4F and on the host: each item is a closure handed
//! to a [`Probe`], which the firmware times with SysTick and the host example counts with
//! callgrind or times with `Instant`.
//!
//! Realistic items replay the stored trajectory ([`crate::trajectory`]). Worst-case items drive
//! the same code with inputs chosen to maximise its work: every rule firing (grid bases of
//! Gaussian sets always fire every rule; the inputs are spread over the whole range), random
//! type-reduction problems searched for the largest Karnik–Mendel iteration count, allocation
//! demands beyond the rotors' range (desaturation) with and without a failed rotor, and steps
//! whose measurement is far from the reference (saturating every limit).
use core::hint::black_box;

use mmuav_core::allocation::RotorAllocator;
use mmuav_core::control::observer::DisturbanceObserver;
use mmuav_core::controller::{Controller, Variant};
use mmuav_core::fuzzy::{Firing, Fis, RuleBase, SortOrder, TypeReducer};
use mmuav_core::model::NominalModel;
use mmuav_core::params::ControllerConfig;
use mmuav_core::signals::{Command, Measurement, Reference, Status};

use crate::trajectory::{
    command_words, HostCommands, Trajectory, COMMAND_WORDS, MEASURED, STATUS_WORD, VARIANTS,
};

/// Everything measured, in output order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum Item {
    CsmcStep,
    AdaptiveT2Step,
    Pt2fasmcStep,
    Pt2fasmcType1Step,
    Pt2fasmcStepKm,
    Pt2fasmcStepEkm,
    CsmcStepWorst,
    AdaptiveT2StepWorst,
    Pt2fasmcStepWorst,
    Pt2fasmcType1StepWorst,
    FuzzyEstimates,
    Observer,
    FiringN9,
    FiringN81,
    ReduceKmN9,
    ReduceEkmN9,
    ReduceExactN9,
    ReduceKmN81,
    ReduceEkmN81,
    ReduceExactN81,
    ReduceKmN9Worst,
    ReduceEkmN9Worst,
    ReduceExactN9Worst,
    ReduceKmN81Worst,
    ReduceEkmN81Worst,
    ReduceExactN81Worst,
    ReducePropN9,
    ReducePropN81,
    ReducePropN9Worst,
    ReducePropN81Worst,
    TrigLibm,
    TrigKernel,
    TrigMicromath,
    Allocation,
    AllocationWorst,
    // last, so the other items' indices (and the seeds derived from them) stay
    Pt2fasmcMultirateStep,
    Pt2fasmcMultirateStepWorst,
    EstimatorStep,
    EstimatorStepWorst,
    CsmcDobStep,
    CsmcDobStepWorst,
    Pt2fasmcUsdStep,
    Pt2fasmcUsdStepWorst,
}

impl Item {
    /// Every item, in output order.
    pub const ALL: [Item; 43] = [
        Item::CsmcStep,
        Item::AdaptiveT2Step,
        Item::Pt2fasmcStep,
        Item::Pt2fasmcType1Step,
        Item::Pt2fasmcStepKm,
        Item::Pt2fasmcStepEkm,
        Item::CsmcStepWorst,
        Item::AdaptiveT2StepWorst,
        Item::Pt2fasmcStepWorst,
        Item::Pt2fasmcType1StepWorst,
        Item::FuzzyEstimates,
        Item::Observer,
        Item::FiringN9,
        Item::FiringN81,
        Item::ReduceKmN9,
        Item::ReduceEkmN9,
        Item::ReduceExactN9,
        Item::ReduceKmN81,
        Item::ReduceEkmN81,
        Item::ReduceExactN81,
        Item::ReduceKmN9Worst,
        Item::ReduceEkmN9Worst,
        Item::ReduceExactN9Worst,
        Item::ReduceKmN81Worst,
        Item::ReduceEkmN81Worst,
        Item::ReduceExactN81Worst,
        Item::ReducePropN9,
        Item::ReducePropN81,
        Item::ReducePropN9Worst,
        Item::ReducePropN81Worst,
        Item::TrigLibm,
        Item::TrigKernel,
        Item::TrigMicromath,
        Item::Allocation,
        Item::AllocationWorst,
        Item::Pt2fasmcMultirateStep,
        Item::Pt2fasmcMultirateStepWorst,
        Item::EstimatorStep,
        Item::EstimatorStepWorst,
        Item::CsmcDobStep,
        Item::CsmcDobStepWorst,
        Item::Pt2fasmcUsdStep,
        Item::Pt2fasmcUsdStepWorst,
    ];
    /// Number of items.
    pub const COUNT: usize = Self::ALL.len();

    /// Position in [`Item::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The name printed in the JSON output.
    pub fn name(self) -> &'static str {
        match self {
            Item::CsmcStep => "csmc_step",
            Item::AdaptiveT2Step => "adaptive_t2_step",
            Item::Pt2fasmcStep => "pt2fasmc_step",
            Item::Pt2fasmcType1Step => "pt2fasmc_type1_step",
            Item::Pt2fasmcStepKm => "pt2fasmc_step_km",
            Item::Pt2fasmcStepEkm => "pt2fasmc_step_ekm",
            Item::Pt2fasmcMultirateStep => "pt2fasmc_multirate_step",
            Item::CsmcStepWorst => "csmc_step_worst",
            Item::AdaptiveT2StepWorst => "adaptive_t2_step_worst",
            Item::Pt2fasmcStepWorst => "pt2fasmc_step_worst",
            Item::Pt2fasmcType1StepWorst => "pt2fasmc_type1_step_worst",
            Item::Pt2fasmcMultirateStepWorst => "pt2fasmc_multirate_step_worst",
            Item::FuzzyEstimates => "pt2fasmc_fuzzy",
            Item::Observer => "pt2fasmc_observer",
            Item::FiringN9 => "firing_n9",
            Item::FiringN81 => "firing_n81",
            Item::ReduceKmN9 => "reduce_km_n9",
            Item::ReduceEkmN9 => "reduce_ekm_n9",
            Item::ReduceExactN9 => "reduce_exact_n9",
            Item::ReduceKmN81 => "reduce_km_n81",
            Item::ReduceEkmN81 => "reduce_ekm_n81",
            Item::ReduceExactN81 => "reduce_exact_n81",
            Item::ReduceKmN9Worst => "reduce_km_n9_worst",
            Item::ReduceEkmN9Worst => "reduce_ekm_n9_worst",
            Item::ReduceExactN9Worst => "reduce_exact_n9_worst",
            Item::ReduceKmN81Worst => "reduce_km_n81_worst",
            Item::ReduceEkmN81Worst => "reduce_ekm_n81_worst",
            Item::ReduceExactN81Worst => "reduce_exact_n81_worst",
            Item::ReducePropN9 => "reduce_prop_n9",
            Item::ReducePropN81 => "reduce_prop_n81",
            Item::ReducePropN9Worst => "reduce_prop_n9_worst",
            Item::ReducePropN81Worst => "reduce_prop_n81_worst",
            Item::TrigLibm => "trig_libm_sincos",
            Item::TrigKernel => "trig_kernel_sincos",
            Item::TrigMicromath => "trig_micromath_sincos",
            Item::Allocation => "allocation",
            Item::AllocationWorst => "allocation_worst",
            Item::EstimatorStep => "estimator_step",
            Item::EstimatorStepWorst => "estimator_step_worst",
            Item::CsmcDobStep => "csmc_dob_step",
            Item::CsmcDobStepWorst => "csmc_dob_step_worst",
            Item::Pt2fasmcUsdStep => "pt2fasmc_usd_step",
            Item::Pt2fasmcUsdStepWorst => "pt2fasmc_usd_step_worst",
        }
    }

    /// The item named `s`.
    pub fn from_name(s: &str) -> Option<Item> {
        Self::ALL.iter().copied().find(|i| i.name() == s)
    }
}

/// Runs and accounts for measured calls.
pub trait Probe {
    /// Runs `f` once as one measured call of `item`.
    fn measure<R>(&mut self, item: Item, f: impl FnOnce() -> R) -> R;
    /// Whether `item` is to be run at all (the callgrind mode runs one item).
    fn wants(&self, _item: Item) -> bool {
        true
    }
    /// Records a per-item figure (e.g. the largest iteration count), combined over calls as
    /// `how` says.
    fn note(&mut self, _item: Item, _key: &'static str, _value: u32, _how: Keep) {}
}

/// Runs every call unmeasured and no item (only the host-equality comparisons run).
pub struct Unmeasured;

impl Probe for Unmeasured {
    fn measure<R>(&mut self, _item: Item, f: impl FnOnce() -> R) -> R {
        f()
    }
    fn wants(&self, _item: Item) -> bool {
        false
    }
}

/// How [`Probe::note`] combines the values of one figure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Keep {
    /// The largest value.
    Max,
    /// The bitwise or (status bits).
    Or,
    /// The sum (a count).
    Sum,
}

/// How far the target's commands are from the host's on the same inputs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Equality {
    /// Words compared.
    pub compared: u32,
    /// Words not bit-identical.
    pub differing: u32,
    /// Words outside the tolerance (see [`within_tolerance`]); statuses must match exactly.
    pub failed: u32,
    /// Largest |target - host|.
    pub max_abs_diff: f32,
    /// Largest |target - host| / max(1, |host|).
    pub max_rel_diff: f32,
    /// First step with a failed word (u32::MAX if none).
    pub first_failed_step: u32,
}

/// Relative tolerance of the host-equality check: |target - host| <= REL_TOL * max(1, |host|).
pub const REL_TOL: f32 = 1e-4;

/// The host-equality rule for one command word (index `k` in [`command_words`] order).
pub fn within_tolerance(k: usize, target: f32, host: f32) -> bool {
    if k == STATUS_WORD {
        return target.to_bits() == host.to_bits();
    }
    if !(target.is_finite() && host.is_finite()) {
        return false;
    }
    (target - host).abs() <= REL_TOL * host.abs().max(1.0)
}

pub fn variant_items(v: Variant) -> (Item, Item) {
    match v {
        Variant::Csmc => (Item::CsmcStep, Item::CsmcStepWorst),
        Variant::AdaptiveT2 => (Item::AdaptiveT2Step, Item::AdaptiveT2StepWorst),
        Variant::Pt2fasmc => (Item::Pt2fasmcStep, Item::Pt2fasmcStepWorst),
        Variant::Pt2fasmcType1 => (Item::Pt2fasmcType1Step, Item::Pt2fasmcType1StepWorst),
        Variant::CsmcDob => (Item::CsmcDobStep, Item::CsmcDobStepWorst),
        Variant::Pt2fasmcUsd => (Item::Pt2fasmcUsdStep, Item::Pt2fasmcUsdStepWorst),
        // Not measured on the MCU (only `MEASURED` is replayed): the item of the variant with
        // the same code path.
        Variant::CsmcPaper => (Item::CsmcStep, Item::CsmcStepWorst),
    }
}

/// A fresh controller of `variant` with the default (paper) configuration.
pub fn controller(variant: Variant) -> Option<Controller> {
    Controller::new(variant, &ControllerConfig::default()).ok()
}

/// Replays the trajectory through a fresh controller of each variant, measuring every step and,
/// when `host` is given, comparing each command with the host's.
pub fn replay<P: Probe>(
    p: &mut P,
    traj: &Trajectory,
    host: Option<&HostCommands>,
) -> [Equality; VARIANTS] {
    replay_config(p, traj, host, &ControllerConfig::default())
}

/// [`replay`] with every variant built from `cfg`.
pub fn replay_config<P: Probe>(
    p: &mut P,
    traj: &Trajectory,
    host: Option<&HostCommands>,
    cfg: &ControllerConfig,
) -> [Equality; VARIANTS] {
    let mut eq = [Equality {
        first_failed_step: u32::MAX,
        ..Equality::default()
    }; VARIANTS];
    for (vi, v) in MEASURED.iter().copied().enumerate() {
        let (item, _) = variant_items(v);
        let Some(e) = eq.get_mut(vi) else { break };
        let Ok(mut c) = Controller::new(v, cfg) else {
            e.failed += 1;
            continue;
        };
        if !p.wants(item) && host.is_none() {
            continue;
        }
        for i in 0..traj.len() {
            let Some(s) = traj.step(i) else { break };
            let cmd: Command = if p.wants(item) {
                p.measure(item, || c.step(s.dt, &s.measurement, &s.reference))
            } else {
                c.step(s.dt, &s.measurement, &s.reference)
            };
            let Some(want) = host.and_then(|h| h.get(i, vi)) else {
                continue;
            };
            compare(e, i, &command_words(&cmd), &want);
        }
        if host.is_some_and(|h| h.len() != traj.len()) {
            e.failed += 1;
        }
    }
    eq
}

fn compare(e: &mut Equality, step: usize, got: &[f32; COMMAND_WORDS], want: &[f32; COMMAND_WORDS]) {
    for (k, (&t, &h)) in got.iter().zip(want.iter()).enumerate() {
        e.compared += 1;
        if t.to_bits() != h.to_bits() {
            e.differing += 1;
        }
        let d = (t - h).abs();
        if d.is_finite() {
            e.max_abs_diff = e.max_abs_diff.max(d);
            e.max_rel_diff = e.max_rel_diff.max(d / h.abs().max(1.0));
        }
        if !within_tolerance(k, t, h) {
            e.failed += 1;
            if e.first_failed_step == u32::MAX {
                e.first_failed_step = step as u32;
            }
        }
    }
}

/// PT2FASMC's full step with the iterative reducers in every fuzzy system instead of the
/// default (`Exact`): the same trajectory, no host comparison (the reducers agree to rounding,
/// not bit for bit).
pub fn reducer_steps<P: Probe>(p: &mut P, traj: &Trajectory) {
    for (item, red) in [
        (Item::Pt2fasmcStepKm, TypeReducer::KarnikMendel),
        (Item::Pt2fasmcStepEkm, TypeReducer::EnhancedKarnikMendel),
    ] {
        if !p.wants(item) {
            continue;
        }
        let cfg = ControllerConfig {
            reducer: red,
            ..ControllerConfig::default()
        };
        let Ok(mut c) = Controller::new(Variant::Pt2fasmc, &cfg) else {
            continue;
        };
        for i in 0..traj.len() {
            let Some(s) = traj.step(i) else { break };
            p.measure(item, || c.step(s.dt, &s.measurement, &s.reference));
        }
    }
}

/// Groups of the multi-rate items (`FIS_DIV`, `mmuav_core::control::multirate`): the two 81-rule arm
/// systems, four channels, the other two channels with the arm's `B` systems, one per step.
pub use crate::trajectory::MULTIRATE_DIV;

/// The default configuration with the multi-rate option at [`MULTIRATE_DIV`] groups.
pub fn multirate_config() -> Option<ControllerConfig> {
    let mut cfg = ControllerConfig::default();
    cfg.set_param("FIS_DIV", MULTIRATE_DIV).ok()?;
    Some(cfg)
}

/// A fresh PT2FASMC with the multi-rate option at [`MULTIRATE_DIV`] groups.
pub fn multirate_controller() -> Option<Controller> {
    Controller::new(Variant::Pt2fasmc, &multirate_config()?).ok()
}

/// PT2FASMC's full step with the multi-rate option ([`MULTIRATE_DIV`] groups) on the stored
/// trajectory, then on the stressed inputs of [`worst_steps`] (the same seed as
/// `pt2fasmc_step_worst`, so the same inputs) and its rotor-loss episodes.
pub fn multirate_steps<P: Probe>(p: &mut P, traj: &Trajectory) {
    if p.wants(Item::Pt2fasmcMultirateStep) {
        if let Some(mut c) = multirate_controller() {
            for i in 0..traj.len() {
                let Some(s) = traj.step(i) else { break };
                let cmd = p.measure(Item::Pt2fasmcMultirateStep, || {
                    c.step(s.dt, &s.measurement, &s.reference)
                });
                p.note(
                    Item::Pt2fasmcMultirateStep,
                    "status_bits",
                    u32::from(cmd.status.0),
                    Keep::Or,
                );
            }
        }
    }
    let item = Item::Pt2fasmcMultirateStepWorst;
    if !p.wants(item) {
        return;
    }
    let (Some(mut c), Some(cfg)) = (multirate_controller(), multirate_config()) else {
        return;
    };
    // the same stressed inputs as the single-rate worst case, then the same rotor-loss episodes
    stressed_steps(p, traj, item, Item::Pt2fasmcStepWorst, &mut c);
    let _ = rotor_loss_episodes(p, item, Variant::Pt2fasmc, &cfg, traj);
}

/// xorshift32: a deterministic source of stress inputs.
#[derive(Debug, Clone, Copy)]
pub struct Rng(u32);

impl Rng {
    /// Seeded generator (a zero seed is replaced).
    pub fn new(seed: u32) -> Self {
        Rng(if seed == 0 { 0x9E37_79B9 } else { seed })
    }
    /// Next raw value.
    pub fn next_u32(&mut self) -> u32 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        self.0 = x;
        x
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }
    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }
}

/// Steps of each worst-case full-step run.
pub const WORST_STEPS: usize = 400;

/// A measurement far from `r`: position errors up to 4 m, tilts up to 0.6 rad, rates up to
/// 3 rad/s, joint errors up to 1 rad. Drives every limit of the controller (tilt limiting,
/// allocation saturation, the adaptive laws' guards).
fn stressed(rng: &mut Rng, m: &Measurement, r: &Reference) -> (Measurement, Reference) {
    let mut m = *m;
    for (i, p) in m.position.iter_mut().enumerate() {
        *p = r.position[i] + rng.range(-4.0, 4.0);
    }
    for v in m.velocity.iter_mut() {
        *v = rng.range(-5.0, 5.0);
    }
    for a in m.attitude.iter_mut() {
        *a = rng.range(-0.6, 0.6);
    }
    for w in m.attitude_rate.iter_mut() {
        *w = rng.range(-3.0, 3.0);
    }
    for (i, q) in m.joint.iter_mut().enumerate() {
        *q = r.joint[i] + rng.range(-1.0, 1.0);
    }
    for w in m.joint_rate.iter_mut() {
        *w = rng.range(-3.0, 3.0);
    }
    (m, *r)
}

/// Full steps of each variant on stressed inputs (see [`stressed`]), along the trajectory's
/// references, then the rotor-loss episodes of [`rotor_loss_episodes`] (the monitor's decision
/// step and the steps after it, which the random inputs never reach).
pub fn worst_steps<P: Probe>(p: &mut P, traj: &Trajectory) {
    for v in MEASURED {
        let (_, item) = variant_items(v);
        if !p.wants(item) {
            continue;
        }
        let Some(mut c) = controller(v) else { continue };
        stressed_steps(p, traj, item, item, &mut c);
        let _ = rotor_loss_episodes(p, item, v, &ControllerConfig::default(), traj);
    }
}

/// Control period of the rotor-loss episodes, s: the scenarios' 1 kHz (the stored trajectory's
/// 10 ms would put the monitor's 20 ms persistence window at two steps).
pub const EPISODE_DT: f32 = 1e-3;
/// Healthy steps of an episode before the rotor stops.
pub const EPISODE_HEALTHY: usize = 50;
/// Steps of an episode (the decision comes about 30 ms after the stop at the defaults, so
/// about 20 steps after it are measured too).
pub const EPISODE_STEPS: usize = 100;

/// What one variant's [`rotor_loss_episodes`] gave.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decisions {
    /// Episodes in which the monitor decided (one per rotor when it finds every rotor).
    pub decided: u32,
    /// The steps of the decisions, after the stop, summed over the episodes.
    pub steps_after_stop: u32,
    /// FNV-1a hash of every command word's bits of every episode.
    pub hash: u32,
}

/// FNV-1a over the bits of `w`, continuing from `h`.
pub fn fnv1a(mut h: u32, w: &[f32]) -> u32 {
    for v in w {
        for b in v.to_bits().to_le_bytes() {
            h ^= u32::from(b);
            h = h.wrapping_mul(0x0100_0193);
        }
    }
    h
}

/// Bytes of one variant's [`Decisions`] in the host's table: decided, steps_after_stop, hash,
/// each u32 little-endian.
pub const DECISION_RECORD: usize = 12;

/// `d` as the host's table stores it.
pub fn decision_record(d: &Decisions) -> [u8; DECISION_RECORD] {
    let mut b = [0u8; DECISION_RECORD];
    for (dst, w) in b
        .chunks_exact_mut(4)
        .zip([d.decided, d.steps_after_stop, d.hash])
    {
        dst.copy_from_slice(&w.to_le_bytes());
    }
    b
}

/// Rotor-loss runs in the host's table ([`decision_run`]).
pub const DECISION_RUNS: usize = VARIANTS + 1;

/// The `k`-th rotor-loss run of the host's table: the variant, its configuration and the item
/// that measures its episodes. First every variant of `MEASURED` at the default configuration
/// (its `*_step_worst`), then PT2FASMC with the multi-rate option
/// (`pt2fasmc_multirate_step_worst`).
pub fn decision_run(k: usize) -> Option<(Variant, ControllerConfig, Item)> {
    match MEASURED.get(k) {
        Some(&v) => Some((v, ControllerConfig::default(), variant_items(v).1)),
        None if k == VARIANTS => Some((
            Variant::Pt2fasmc,
            multirate_config()?,
            Item::Pt2fasmcMultirateStepWorst,
        )),
        None => None,
    }
}

/// Run `vi`'s record ([`decision_run`] order) from the host's table.
pub fn decision_at(table: &[u8], vi: usize) -> Option<Decisions> {
    let rec = table.get(vi * DECISION_RECORD..(vi + 1) * DECISION_RECORD)?;
    let w = |k: usize| -> Option<u32> {
        let b: [u8; 4] = rec.get(4 * k..4 * k + 4)?.try_into().ok()?;
        Some(u32::from_le_bytes(b))
    };
    Some(Decisions {
        decided: w(0)?,
        steps_after_stop: w(1)?,
        hash: w(2)?,
    })
}

/// FNV-1a's offset basis.
pub const FNV_BASIS: u32 = 0x811C_9DC5;

/// The rotor monitor's decision in closed loop, without the simulator: for each rotor, a fresh
/// controller of `v` holds hover at the stored trajectory's first reference (position, yaw and
/// joints; every rate and acceleration 0) over the controller's own nominal model
/// (`NominalModel::at`: the channels `phi, theta, psi, z` integrate `f + g U` with `U` what the
/// commanded forces give through the rotor map (6), semi-implicit Euler at [`EPISODE_DT`]; x, y
/// and the joints stay at the reference), and after [`EPISODE_HEALTHY`] steps the rotor gives no
/// force. The monitor's residual then sees the lost rotor's column and decides (the allocation
/// rebuilt for five rotors, yaw relaxed): the step the MCU table's random stressed inputs never
/// contain, CSMC's most expensive one in PIL (docs/performance.md). The steps from the stop on
/// are measured as `item` (the healthy ones are not: they would only dilute the stressed
/// median); the decisions are noted (`rotor_decisions`). Deterministic `f32`: the firmware
/// compares the hash with the host's (build.rs).
pub fn rotor_loss_episodes<P: Probe>(
    p: &mut P,
    item: Item,
    v: Variant,
    cfg: &ControllerConfig,
    traj: &Trajectory,
) -> Option<Decisions> {
    let phys = cfg.physical;
    let rotors = RotorAllocator::new(&phys);
    let r0 = traj.step(0)?.reference;
    let r = Reference {
        position: r0.position,
        yaw: r0.yaw,
        joint: r0.joint,
        ..Reference::default()
    };
    let mut out = Decisions {
        decided: 0,
        steps_after_stop: 0,
        hash: FNV_BASIS,
    };
    for rotor in 0..6 {
        let mut c = Controller::new(v, cfg).ok()?;
        let mut m = Measurement {
            attitude: [0.0, 0.0, r.yaw],
            position: r.position,
            joint: r.joint,
            ..Measurement::default()
        };
        let mut tau = [0.0f32; 2];
        let mut decided = false;
        for k in 0..EPISODE_STEPS {
            let cmd = if p.wants(item) && k >= EPISODE_HEALTHY {
                p.measure(item, || c.step(EPISODE_DT, black_box(&m), &r))
            } else {
                c.step(EPISODE_DT, &m, &r)
            };
            if k >= EPISODE_HEALTHY {
                p.note(item, "status_bits", u32::from(cmd.status.0), Keep::Or);
            }
            out.hash = fnv1a(out.hash, &command_words(&cmd));
            if !decided && cmd.status.contains(Status::ROTOR_FAULT_DETECTED) {
                decided = true;
                out.decided += 1;
                out.steps_after_stop += k.saturating_sub(EPISODE_HEALTHY) as u32;
                p.note(item, "rotor_decisions", 1, Keep::Sum);
            }
            let mut forces = cmd.rotor_forces;
            if k >= EPISODE_HEALTHY {
                if let Some(f) = forces.get_mut(rotor) {
                    *f = 0.0;
                }
            }
            let u = rotors.forward(&forces);
            let nom = NominalModel::at(&phys, &m, tau);
            let acc: [f32; 4] = core::array::from_fn(|ch| nom.f[ch] + nom.g[ch] * u[ch]);
            for ((w, a), acc) in m.attitude_rate.iter_mut().zip(&mut m.attitude).zip(acc) {
                *w += EPISODE_DT * acc;
                *a += EPISODE_DT * *w;
            }
            m.velocity[2] += EPISODE_DT * acc[3];
            m.position[2] += EPISODE_DT * m.velocity[2];
            tau = cmd.tau;
        }
    }
    Some(out)
}

/// [`WORST_STEPS`] steps of `c` measured as `item`, spread along the trajectory, on the
/// stressed inputs of the seed of `seed` (see [`stressed`]).
fn stressed_steps<P: Probe>(
    p: &mut P,
    traj: &Trajectory,
    item: Item,
    seed: Item,
    c: &mut Controller,
) {
    let mut rng = Rng::new(0x5EED_0000 ^ seed.index() as u32);
    let stride = (traj.len() / WORST_STEPS).max(1);
    for i in 0..WORST_STEPS {
        let Some(s) = traj.step((i * stride).min(traj.len().saturating_sub(1))) else {
            break;
        };
        let (m, r) = stressed(&mut rng, &s.measurement, &s.reference);
        let cmd = p.measure(item, || c.step(s.dt, &m, &r));
        p.note(item, "status_bits", u32::from(cmd.status.0), Keep::Or);
    }
}

/// Lower/upper ratio of the rule bases measured here (the controller's own systems use theirs).
const LOWER_SCALE: f32 = 0.6;

fn fuzzy_items(n: usize) -> (Item, [Item; 4], [Item; 4]) {
    if n == 9 {
        (
            Item::FiringN9,
            [
                Item::ReduceKmN9,
                Item::ReduceEkmN9,
                Item::ReduceExactN9,
                Item::ReducePropN9,
            ],
            [
                Item::ReduceKmN9Worst,
                Item::ReduceEkmN9Worst,
                Item::ReduceExactN9Worst,
                Item::ReducePropN9Worst,
            ],
        )
    } else {
        (
            Item::FiringN81,
            [
                Item::ReduceKmN81,
                Item::ReduceEkmN81,
                Item::ReduceExactN81,
                Item::ReducePropN81,
            ],
            [
                Item::ReduceKmN81Worst,
                Item::ReduceEkmN81Worst,
                Item::ReduceExactN81Worst,
                Item::ReducePropN81Worst,
            ],
        )
    }
}

const REDUCERS: [TypeReducer; 3] = [
    TypeReducer::KarnikMendel,
    TypeReducer::EnhancedKarnikMendel,
    TypeReducer::Exact,
];

/// The fuzzy inputs of step `s`: position and yaw errors and their rates (each clamped to the
/// rule base's range [-1, 1]), the first `INPUTS` of them.
fn fuzzy_inputs<const INPUTS: usize>(m: &Measurement, r: &Reference) -> [f32; INPUTS] {
    let e = [
        m.position[2] - r.position[2],
        m.velocity[2] - r.velocity[2],
        m.position[0] - r.position[0],
        m.position[1] - r.position[1],
    ];
    let mut x = [0.0; INPUTS];
    for (d, s) in x.iter_mut().zip(e.iter()) {
        *d = s.clamp(-1.0, 1.0);
    }
    x
}

fn theta<const N: usize>(rng: &mut Rng) -> [f32; N] {
    let mut t = [0.0; N];
    for v in t.iter_mut() {
        *v = rng.range(-2.0, 2.0);
    }
    t
}

/// Firing intervals and every type reducer on the trajectory's inputs (a persistent sort
/// order, fixed consequents), then on random problems (fresh order, random consequents and
/// intervals) searched for the most work. The proportional fast path (`reduce_prop_*`) runs
/// through `Fis::eval_firing` on the rule base's own (proportional) firing: warm-started along
/// the trajectory, cold (a fresh system) on the random problems, whose upper firings are the
/// random ones and lower = `c` upper.
pub fn fuzzy<P: Probe, const INPUTS: usize, const N: usize>(p: &mut P, traj: &Trajectory) {
    let (firing_item, items, worst) = fuzzy_items(N);
    let Ok(rb) = RuleBase::<INPUTS, 3, N>::uniform([(-1.0, 1.0); INPUTS], LOWER_SCALE) else {
        return;
    };
    let mut rng = Rng::new(0xF022_0000 ^ N as u32);
    let th: [f32; N] = theta(&mut rng);
    let Ok(mut fis) = Fis::<INPUTS, 3, N>::new(rb, th, TypeReducer::Exact) else {
        return;
    };
    let mut orders = [
        SortOrder::<N>::new(),
        SortOrder::<N>::new(),
        SortOrder::<N>::new(),
    ];
    for i in 0..traj.len() {
        let Some(s) = traj.step(i) else { break };
        let x: [f32; INPUTS] = fuzzy_inputs(&s.measurement, &s.reference);
        let f = if p.wants(firing_item) {
            p.measure(firing_item, || rb.firing(black_box(&x)))
        } else {
            rb.firing(&x)
        };
        let Ok(f) = f else { continue };
        for (k, red) in REDUCERS.iter().enumerate() {
            if !p.wants(items[k]) {
                continue;
            }
            let order = &mut orders[k];
            if let Ok(out) = p.measure(items[k], || red.reduce(black_box(&th), &f, order)) {
                p.note(items[k], "iterations_max", out.iterations, Keep::Max);
            }
        }
        let fs = rb.firing_scaled(&x);
        if let (true, Ok(fs)) = (p.wants(items[3]), fs) {
            if let Ok(out) = p.measure(items[3], || fis.eval_firing(black_box(&fs))) {
                p.note(items[3], "passes_max", out.iterations, Keep::Max);
            }
        }
    }
    if p.wants(worst[3]) {
        let c = rb.lower_ratio();
        let mut rng = Rng::new(0xBAD0_0000 ^ (N as u32) ^ (3 << 8));
        for draw in 0..WORST_DRAWS {
            let th: [f32; N] = theta(&mut rng);
            let mut f = random_firing::<N>(&mut rng, draw);
            for (l, &u) in f.lower.iter_mut().zip(&f.upper) {
                *l = c * u;
            }
            let Ok(mut fresh) = Fis::<INPUTS, 3, N>::new(rb, th, TypeReducer::Exact) else {
                continue;
            };
            if let Ok(out) = p.measure(worst[3], || fresh.eval_firing(black_box(&f))) {
                p.note(worst[3], "passes_max", out.iterations, Keep::Max);
            }
        }
    }
    for (k, red) in REDUCERS.iter().enumerate() {
        if !p.wants(worst[k]) {
            continue;
        }
        let mut rng = Rng::new(0xBAD0_0000 ^ (N as u32) ^ ((k as u32) << 8));
        for draw in 0..WORST_DRAWS {
            let th: [f32; N] = theta(&mut rng);
            let f = random_firing::<N>(&mut rng, draw);
            let mut order = SortOrder::<N>::new();
            if let Ok(out) = p.measure(worst[k], || red.reduce(black_box(&th), &f, &mut order)) {
                p.note(worst[k], "iterations_max", out.iterations, Keep::Max);
            }
        }
    }
}

/// Random type-reduction problems per worst-case reducer item.
pub const WORST_DRAWS: usize = 300;

/// A random firing interval of one of three families: independent bounds, nested bounds with
/// wide intervals, and geometrically spread strengths (a few rules dominate).
fn random_firing<const N: usize>(rng: &mut Rng, draw: usize) -> Firing<N> {
    let mut f = Firing::<N>::zero();
    for l in 0..N {
        let (lo, up) = match draw % 3 {
            0 => {
                let a = rng.unit();
                let b = rng.unit();
                (a.min(b), a.max(b))
            }
            1 => {
                let u = rng.range(0.5, 1.0);
                (u * rng.range(0.0, 0.1), u)
            }
            _ => {
                // strengths skewed towards 0: a few rules dominate
                let a = rng.unit();
                let u = a * a * a * a * a * a;
                (u * rng.range(0.1, 1.0), u)
            }
        };
        f.lower[l] = lo.max(1e-6);
        f.upper[l] = up.max(f.lower[l]);
    }
    f
}

/// Rotor allocation of PT2FASMC's demands along the trajectory (from an unmeasured PT2FASMC
/// replay), then of demands beyond the rotors' range (desaturation), half of them with rotor 0
/// failed.
pub fn allocation<P: Probe>(p: &mut P, traj: &Trajectory) {
    let cfg = ControllerConfig::default();
    let alloc = RotorAllocator::new(&cfg.physical);
    if p.wants(Item::Allocation) {
        let Some(mut c) = controller(Variant::Pt2fasmc) else {
            return;
        };
        for i in 0..traj.len() {
            let Some(s) = traj.step(i) else { break };
            let u = c.step(s.dt, &s.measurement, &s.reference).u;
            let a = p.measure(Item::Allocation, || alloc.allocate(black_box(&u)));
            p.note(
                Item::Allocation,
                "saturated",
                u32::from(a.saturated),
                Keep::Sum,
            );
        }
    }
    if p.wants(Item::AllocationWorst) {
        let f_max = cfg.physical.f_max;
        let mut rng = Rng::new(0xA110_C000);
        let mut failed = RotorAllocator::new(&cfg.physical);
        failed.set_effectiveness([0.0, 1.0, 1.0, 1.0, 1.0, 1.0]);
        for draw in 0..WORST_DRAWS {
            let u = [
                rng.range(-3.0, 3.0) * f_max,
                rng.range(-3.0, 3.0) * f_max,
                rng.range(-1.0, 1.0) * f_max,
                rng.range(0.0, 8.0) * f_max,
            ];
            let al = if draw % 2 == 0 { &alloc } else { &failed };
            let a = p.measure(Item::AllocationWorst, || al.allocate(black_box(&u)));
            p.note(
                Item::AllocationWorst,
                "saturated",
                u32::from(a.saturated),
                Keep::Sum,
            );
        }
    }
}

/// The fuzzy part of PT2FASMC's step alone: the 18 systems of its `AdaptiveModel` (6 channels
/// x (F, g) with 9 rules, the arm's two 81-rule and four 9-rule systems), evaluated at each
/// step's measurement with the parameters the controller has adapted to by then (a copy of its
/// model, so the measured call does not change the controller).
pub fn fuzzy_estimates<P: Probe>(p: &mut P, traj: &Trajectory) {
    if !p.wants(Item::FuzzyEstimates) {
        return;
    }
    let Some(mut c) = controller(Variant::Pt2fasmc) else {
        return;
    };
    for i in 0..traj.len() {
        let Some(s) = traj.step(i) else { break };
        let m = &s.measurement;
        let pos = [
            m.attitude[0],
            m.attitude[1],
            m.attitude[2],
            m.position[2],
            m.position[0],
            m.position[1],
        ];
        let vel = [
            m.attitude_rate[0],
            m.attitude_rate[1],
            m.attitude_rate[2],
            m.velocity[2],
            m.velocity[0],
            m.velocity[1],
        ];
        let mut am = *c.adaptive_model();
        let ok = p.measure(Item::FuzzyEstimates, || {
            let mut ok = true;
            for ch in 0..6 {
                ok &= black_box(am.channel(ch, pos[ch], vel[ch])).ok;
            }
            ok & black_box(am.arm(m.joint, m.joint_rate)).ok
        });
        p.note(
            Item::FuzzyEstimates,
            "degenerate",
            u32::from(!ok),
            Keep::Sum,
        );
        let _ = c.step(s.dt, &s.measurement, &s.reference);
    }
}

/// PT2FASMC's disturbance observers (88)-(89) alone: estimate and update of the 6-channel and
/// the 2-joint observer at each step's velocities.
pub fn observer<P: Probe>(p: &mut P, traj: &Trajectory) {
    if !p.wants(Item::Observer) {
        return;
    }
    let g = ControllerConfig::default().gains;
    let mut obs = DisturbanceObserver::<6>::new();
    let mut obs_arm = DisturbanceObserver::<2>::new();
    for i in 0..traj.len() {
        let Some(s) = traj.step(i) else { break };
        let m = &s.measurement;
        let vel = [
            m.attitude_rate[0],
            m.attitude_rate[1],
            m.attitude_rate[2],
            m.velocity[2],
            m.velocity[0],
            m.velocity[1],
        ];
        p.measure(Item::Observer, || {
            let a = obs.estimate(s.dt, &g.kappa, black_box(&vel));
            let b = obs_arm.estimate(s.dt, &g.kappa_arm, black_box(&m.joint_rate));
            obs.update(s.dt, &g.kappa, &vel, &a);
            obs_arm.update(s.dt, &g.kappa_arm, &m.joint_rate, &b);
            (a, b)
        });
    }
}

/// Angles whose `sin` and `cos` one trig item computes per call: the trajectory's attitude and
/// joint angles.
pub const TRIG_ANGLES: usize = 5;

/// The step's angles for the trig items.
pub fn trig_angles(m: &Measurement) -> [f32; TRIG_ANGLES] {
    [
        m.attitude[0],
        m.attitude[1],
        m.attitude[2],
        m.joint[0],
        m.joint[1],
    ]
}

/// `sin` and `cos` of each step's five angles: `libm::sinf` + `libm::cosf`, and the core's
/// `f32` kernel `mmuav_core::trig::sin_cos` (one reduction for both). The firmware adds
/// `micromath` (`trig_micromath_sincos`, firmware only).
pub fn trig<P: Probe>(p: &mut P, traj: &Trajectory) {
    for i in 0..traj.len() {
        let Some(s) = traj.step(i) else { break };
        let a = trig_angles(&s.measurement);
        if p.wants(Item::TrigLibm) {
            p.measure(Item::TrigLibm, || {
                black_box(&a).map(|x| (libm::sinf(x), libm::cosf(x)))
            });
        }
        if p.wants(Item::TrigKernel) {
            p.measure(Item::TrigKernel, || {
                black_box(&a).map(mmuav_core::trig::sin_cos)
            });
        }
    }
}

/// Everything, in [`Item::ALL`] order where the data allow.
pub fn run_all<P: Probe>(
    p: &mut P,
    traj: &Trajectory,
    host: Option<&HostCommands>,
) -> [Equality; VARIANTS] {
    let eq = replay(p, traj, host);
    reducer_steps(p, traj);
    worst_steps(p, traj);
    multirate_steps(p, traj);
    fuzzy_estimates(p, traj);
    observer(p, traj);
    fuzzy::<P, 2, 9>(p, traj);
    fuzzy::<P, 4, 81>(p, traj);
    trig(p, traj);
    allocation(p, traj);
    estimator(p, traj);
    eq
}

/// `Estimator::step` at 1 kHz along the trajectory, then on the stressed stream (every fix
/// arriving, bursts falling due together, gates hit; `crate::estimator_load`).
pub fn estimator<P: Probe>(p: &mut P, traj: &Trajectory) {
    use crate::estimator_load as el;
    if p.wants(Item::EstimatorStep) {
        if let Some(mut est) = el::estimator(traj) {
            for k in 0..el::steps(traj) {
                let Some((dt, f)) = el::frame(traj, k) else {
                    break;
                };
                let e = p.measure(Item::EstimatorStep, || est.step(dt, black_box(&f)));
                p.note(Item::EstimatorStep, "status_bits", e.status.0, Keep::Or);
            }
        }
    }
    if p.wants(Item::EstimatorStepWorst) {
        if let Some(mut est) = el::estimator_stressed(traj) {
            let mut rng = el::Rng::new(el::WORST_SEED);
            for n in 0..el::WORST_STEPS {
                let Some((dt, f)) = el::stress(traj, &mut rng, n) else {
                    break;
                };
                let e = p.measure(Item::EstimatorStepWorst, || est.step(dt, black_box(&f)));
                p.note(
                    Item::EstimatorStepWorst,
                    "status_bits",
                    e.status.0,
                    Keep::Or,
                );
            }
        }
    }
}
