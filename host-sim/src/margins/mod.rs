//! Stability margins by simulation (issue 18): per controller and per loop group
//! ([`LoopGroup`]), on the vehicle the scenario file describes,
//!
//! - the **delay margin**: the largest extra transport delay on that group's commands (on top
//!   of whatever delay the scenario's actuators have) with which the run still *flies and
//!   tracks*;
//! - the **gain range** `[lo, hi]`: the smallest and the largest scalar factor on that group's
//!   commands with which it still flies and tracks.
//!
//! The gain and the delay act between the controller's output and the actuators
//! ([`crate::loop_break`]), one group and one kind at a time, the other groups untouched.
//!
//! **Flies and tracks** ([`TRACKS`]): the run reaches the scenario's end without leaving its
//! envelope (no divergence), and at every step with `t >= 5 s` the altitude error
//! `|e_z| <= 0.3 m` and the horizontal error `sqrt(e_x^2 + e_y^2) <= 1 m` (issue 18's lost-track
//! rule, [`crate::metrics::LOST_TRACK`]), and the yaw error (wrapped) and each joint error
//! `<= 0.2 rad` (ours: about the +-12 deg swing of Scenario 2's joint references, so an error as
//! large as the motion the arm tracks; the lost-track rule says nothing on yaw and the arm, and
//! without a bound there the yaw and arm margins would only measure divergence).
//!
//! **Grid** ([`Grid`], defaults): delays `0..=50` control periods (50 ms at 1 kHz), the largest
//! passing one found by bisection; gains on the grid `2^(j/6)` (half-octave/3 = 1 dB steps,
//! which holds x0.5 = `2^-1` and x2 = `2^1` exactly), `j = -20..=20` (x0.099..x10.08), each side
//! by bisection from the unperturbed `j = 0` outward. Bisection assumes the passing settings form
//! an interval around the unperturbed one (a delay that passes means every shorter one does);
//! the far end of each range is tried first, so a group that passes the whole range costs one
//! run and is reported at the grid's end (listed in `at_grid_end`).
//!
//! **Budget** per variant: one unperturbed run, then per group at most
//! `1 + ceil(log2(max_delay))` delay runs and `1 + ceil(log2(gain_steps))` runs per gain side:
//! with the defaults at most 1 + 5 x (7 + 6 + 6) = 96 runs of the scenario, fewer when a run
//! stops early (it is stopped at the first step that breaks the rule).

pub mod plots;

use crate::loop_break::{LoopBreak, LoopGroup};
use crate::metrics::{Accumulator, TrackRule, LOST_TRACK};
use crate::scenario::Scenario;
use crate::sensors::SensorModel;
use crate::sim::{Simulation, StepRecord};
use mmuav_core::controller::Variant;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// What "flies and tracks" means for the margins (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackBounds {
    /// Issue 18's lost-track rule on z and x/y.
    pub position: TrackRule,
    /// Largest yaw error still tracking (after `position.after_s`), rad.
    pub yaw_rad: f64,
    /// Largest error of each joint still tracking (after `position.after_s`), rad.
    pub joint_rad: f64,
}

/// CHOICE: the lost-track rule of issue 18 on z and x/y; ours on yaw and the joints (0.2 rad,
/// about the 12 deg amplitude of Scenario 2's joint references).
pub const TRACKS: TrackBounds = TrackBounds {
    position: LOST_TRACK,
    yaw_rad: 0.2,
    joint_rad: 0.2,
};

impl TrackBounds {
    /// Why the record breaks the bounds, if it does.
    pub fn breaks(&self, r: &StepRecord) -> Option<String> {
        if r.t < self.position.after_s {
            return None;
        }
        let e = Accumulator::errors(r);
        let xy = e[0].hypot(e[1]);
        let psi = wrap(e[3]);
        let t = r.t;
        if !within(e[2].abs(), self.position.z_m) {
            Some(format!(
                "|e_z| = {:.3} m > {} m at {t:.3} s",
                e[2].abs(),
                self.position.z_m
            ))
        } else if !within(xy, self.position.xy_m) {
            Some(format!(
                "horizontal error {xy:.3} m > {} m at {t:.3} s",
                self.position.xy_m
            ))
        } else if !within(psi.abs(), self.yaw_rad) {
            Some(format!(
                "|e_psi| = {:.3} rad > {} rad at {t:.3} s",
                psi.abs(),
                self.yaw_rad
            ))
        } else if !(within(e[4].abs(), self.joint_rad) && within(e[5].abs(), self.joint_rad)) {
            Some(format!(
                "joint error {:.3} rad > {} rad at {t:.3} s",
                e[4].abs().max(e[5].abs()),
                self.joint_rad
            ))
        } else {
            None
        }
    }
}

/// `v <= bound`, false for a NaN `v` (a non-finite error breaks the bounds).
fn within(v: f64, bound: f64) -> bool {
    v <= bound
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    a - t * ((a + 0.5 * t) / t).floor()
}

/// The search grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Grid {
    /// Largest extra delay tried, control periods.
    pub max_delay_periods: usize,
    /// Gain grid steps per octave (the grid is `2^(j / steps_per_octave)`).
    pub gain_steps_per_octave: u32,
    /// Gain grid steps each side of 1 (the grid ends at `2^(+-gain_steps / steps_per_octave)`).
    pub gain_steps: u32,
}

impl Default for Grid {
    /// CHOICE: 0..50 ms at 1 kHz (5x the 10 ms target; the measured margins were
    /// 5 and 9 ms), 6 steps per octave over x0.099..x10.08 (the 0.1..10).
    fn default() -> Self {
        Grid {
            max_delay_periods: 50,
            gain_steps_per_octave: 6,
            gain_steps: 20,
        }
    }
}

impl Grid {
    /// Check the grid; the error names the bad value.
    pub fn validate(&self) -> Result<(), String> {
        if self.max_delay_periods > crate::loop_break::MAX_DELAY_PERIODS {
            return Err(format!(
                "max delay of {} control periods > {}",
                self.max_delay_periods,
                crate::loop_break::MAX_DELAY_PERIODS
            ));
        }
        if self.gain_steps_per_octave == 0 || self.gain_steps_per_octave > 1000 {
            return Err(format!(
                "gain steps per octave must be 1..=1000 (got {})",
                self.gain_steps_per_octave
            ));
        }
        if self.gain_steps > 100 * self.gain_steps_per_octave {
            return Err(format!(
                "{} gain steps of {} per octave reach beyond 2^100",
                self.gain_steps, self.gain_steps_per_octave
            ));
        }
        Ok(())
    }

    /// The gain of grid index `j`.
    pub fn gain(&self, j: i64) -> f64 {
        2f64.powf(j as f64 / self.gain_steps_per_octave as f64)
    }
}

/// The outcome of one run.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Flew and tracked to the end.
    Tracks,
    /// Diverged (left the envelope) or broke the tracking bounds: why.
    Fails(String),
}

impl Verdict {
    /// True for [`Verdict::Tracks`].
    pub fn tracks(&self) -> bool {
        matches!(self, Verdict::Tracks)
    }
}

/// Run `v` on `sc` with `group` broken by `gain` and `delay_periods` (`None`: unbroken), stopped
/// at the first step that diverges or breaks [`TRACKS`].
pub fn run(
    sc: &Scenario,
    v: Variant,
    brk: Option<(LoopGroup, f64, usize)>,
) -> Result<Verdict, String> {
    let mut sim = Simulation::new(sc, v).map_err(|e| e.to_string())?;
    if let Some((g, gain, delay)) = brk {
        let mut b = LoopBreak::new(&sc.plant)?;
        b.set(g, gain, delay)?;
        sim.set_loop_break(Some(b));
    }
    while !sim.finished() {
        let rec = *sim.step();
        if let Some(why) = sim.diverged() {
            return Ok(Verdict::Fails(format!(
                "diverged at {:.3} s: {why}",
                sim.time()
            )));
        }
        if let Some(why) = TRACKS.breaks(&rec) {
            return Ok(Verdict::Fails(why));
        }
    }
    Ok(Verdict::Tracks)
}

/// Largest `k` in `0..=max` with `pass(k)`, given `pass(0)` (bisection; tries `max` first).
fn largest_passing(
    max: i64,
    mut pass: impl FnMut(i64) -> Result<bool, String>,
) -> Result<i64, String> {
    if max == 0 || pass(max)? {
        return Ok(max);
    }
    let (mut lo, mut hi) = (0, max);
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if pass(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(lo)
}

/// The margins of one variant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VariantMargins {
    /// Delay margin per group, s.
    pub delay_margin_s: BTreeMap<String, f64>,
    /// `[lo, hi]` gain per group.
    pub gain_range: BTreeMap<String, [f64; 2]>,
}

/// What one search found, with its bookkeeping.
#[derive(Debug, Clone, PartialEq)]
struct Found {
    variant: Variant,
    group: LoopGroup,
    kind: Kind,
    /// Delay in periods, or the gain grid index.
    index: i64,
    at_end: bool,
    runs: u32,
    /// Why the first failing setting beyond the margin failed.
    why: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Delay,
    GainLow,
    GainHigh,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Delay => "delay",
            Kind::GainLow => "gain_low",
            Kind::GainHigh => "gain_high",
        }
    }
}

/// `margins.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MarginsReport {
    /// Scenario name.
    pub scenario: String,
    /// By variant name: the margins of the variants that fly the scenario unperturbed.
    pub variants: BTreeMap<String, VariantMargins>,
    /// The variants that do not fly and track the scenario unperturbed, and why (no margins).
    pub unperturbed_fails: BTreeMap<String, String>,
    /// Definitions, grid and budget.
    pub method: Method,
    /// `variant/group/kind` whose margin is the grid's end (the true margin is at least that).
    pub at_grid_end: Vec<String>,
    /// Why the setting just beyond each margin failed, `variant/group/kind` -> reason.
    pub first_failure: BTreeMap<String, String>,
    /// Scenario runs used, by variant (the unperturbed one included).
    pub runs: BTreeMap<String, u32>,
    /// The sensor seeds measured ([`measure_seeds`]); empty: the scenario's own seed only.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub seeds: Vec<u64>,
    /// With several seeds, each seed's margins by variant; `variants` then holds the worst
    /// over the seeds (the smallest delay margin, the narrowest gain range).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub per_seed: BTreeMap<u64, BTreeMap<String, VariantMargins>>,
}

/// The `method` object of `margins.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Method {
    /// In words.
    pub definition: String,
    /// The tracking bounds.
    pub tracks: TrackBounds,
    /// The grid.
    pub grid: Grid,
    /// Control period, s.
    pub dt_s: f64,
    /// The scenario's own actuator delay is not counted in the margin.
    pub note: String,
}

/// Measure the margins of `variants` on `sc` (rayon-parallel over variants, groups and kinds).
pub fn measure(sc: &Scenario, variants: &[Variant], grid: Grid) -> Result<MarginsReport, String> {
    grid.validate()?;
    sc.validate().map_err(|e| e.to_string())?;
    let base: Vec<(Variant, Verdict)> = variants
        .par_iter()
        .map(|&v| run(sc, v, None).map(|r| (v, r)))
        .collect::<Result<_, _>>()?;
    let mut unperturbed_fails = BTreeMap::new();
    let mut runs = BTreeMap::new();
    let mut flying = Vec::new();
    for (v, r) in base {
        match r {
            Verdict::Tracks => flying.push(v),
            Verdict::Fails(why) => {
                log::warn!(
                    "{}: does not fly and track {} unperturbed: {why}",
                    v.name(),
                    sc.name
                );
                unperturbed_fails.insert(v.name().to_string(), why);
                runs.insert(v.name().to_string(), 1);
            }
        }
    }
    let jobs: Vec<(Variant, LoopGroup, Kind)> = flying
        .iter()
        .flat_map(|&v| {
            LoopGroup::ALL.into_iter().flat_map(move |g| {
                [Kind::Delay, Kind::GainLow, Kind::GainHigh].map(move |k| (v, g, k))
            })
        })
        .collect();
    let found: Vec<Found> = jobs
        .par_iter()
        .map(|&(v, g, k)| search(sc, v, g, k, grid))
        .collect::<Result<_, _>>()?;
    let dt = sc.dt();
    let mut variants_out = BTreeMap::new();
    let mut at_grid_end = Vec::new();
    let mut first_failure = BTreeMap::new();
    for &v in &flying {
        let mut vm = VariantMargins {
            delay_margin_s: BTreeMap::new(),
            gain_range: BTreeMap::new(),
        };
        let mut n = 1;
        for g in LoopGroup::ALL {
            let mut range = [1.0, 1.0];
            for f in found.iter().filter(|f| f.variant == v && f.group == g) {
                n += f.runs;
                let key = format!("{}/{}/{}", v.name(), g.name(), f.kind.name());
                if f.at_end {
                    at_grid_end.push(key.clone());
                }
                if let Some(w) = &f.why {
                    first_failure.insert(key, w.clone());
                }
                match f.kind {
                    Kind::Delay => {
                        vm.delay_margin_s
                            .insert(g.name().into(), f.index as f64 * dt);
                    }
                    Kind::GainLow => range[0] = grid.gain(-f.index),
                    Kind::GainHigh => range[1] = grid.gain(f.index),
                }
            }
            vm.gain_range.insert(g.name().into(), range);
        }
        runs.insert(v.name().to_string(), n);
        variants_out.insert(v.name().to_string(), vm);
    }
    Ok(MarginsReport {
        scenario: sc.name.clone(),
        variants: variants_out,
        unperturbed_fails,
        method: Method {
            definition:
                "delay_margin_s: the largest extra transport delay on the group's commands \
                 (whole control periods) that still flies and tracks; gain_range: the smallest and \
                 the largest factor on the group's commands (grid 2^(j/steps_per_octave)) that \
                 still flies and tracks; one group and one kind at a time; flies and tracks = no \
                 divergence and, from after_s on, every step inside the tracks bounds"
                    .into(),
            tracks: TRACKS,
            grid,
            dt_s: dt,
            note:
                "the margin is extra: the scenario's own actuator delay and lags are always there"
                    .into(),
        },
        at_grid_end,
        first_failure,
        runs,
        seeds: Vec::new(),
        per_seed: BTreeMap::new(),
    })
}

/// `sc` with its sensors seeded by `seed`: the real sensors' `[sensors] seed`, or the `[noise]`
/// seed of a true-state file (its white noise).
pub fn with_sensor_seed(sc: &Scenario, seed: u64) -> Scenario {
    let mut s = sc.clone();
    match s.sensors.model {
        SensorModel::Real => s.sensors.seed = seed,
        SensorModel::TrueState => s.noise.seed = seed,
    }
    s
}

/// [`measure`] on each of `seeds` ([`with_sensor_seed`]), one seed after the other. A margin
/// must hold on every seed, so `variants` is the worst over the seeds: per group the smallest
/// delay margin and the range `[max lo, min hi]`; a variant that does not fly and track one
/// seed unperturbed has no margins (`unperturbed_fails` names the seed). `at_grid_end` keeps
/// the searches at the grid's end on every seed; `first_failure` the reason of the seed that
/// set the worst value. `per_seed` holds each seed's own margins.
pub fn measure_seeds(
    sc: &Scenario,
    variants: &[Variant],
    grid: Grid,
    seeds: &[u64],
) -> Result<MarginsReport, String> {
    let Some((&first, rest)) = seeds.split_first() else {
        return measure(sc, variants, grid);
    };
    let tag = |seed: u64, r: &mut MarginsReport| {
        for w in r
            .unperturbed_fails
            .values_mut()
            .chain(r.first_failure.values_mut())
        {
            *w = format!("seed {seed}: {w}");
        }
    };
    let mut worst = measure(&with_sensor_seed(sc, first), variants, grid)?;
    tag(first, &mut worst);
    worst.per_seed.insert(first, worst.variants.clone());
    for &seed in rest {
        let mut r = measure(&with_sensor_seed(sc, seed), variants, grid)?;
        tag(seed, &mut r);
        worst.per_seed.insert(seed, r.variants.clone());
        for (v, why) in r.unperturbed_fails {
            worst.variants.remove(&v);
            worst.unperturbed_fails.entry(v).or_insert(why);
        }
        worst.variants.retain(|v, _| r.variants.contains_key(v));
        for (v, w) in worst.variants.iter_mut() {
            let m = &r.variants[v];
            for (g, d) in w.delay_margin_s.iter_mut() {
                let key = format!("{v}/{g}/{}", Kind::Delay.name());
                if let Some(&x) = m.delay_margin_s.get(g) {
                    if x < *d {
                        *d = x;
                        worst.first_failure.remove(&key);
                        if let Some(why) = r.first_failure.get(&key) {
                            worst.first_failure.insert(key, why.clone());
                        }
                    }
                }
            }
            for (g, range) in w.gain_range.iter_mut() {
                let Some(&theirs) = m.gain_range.get(g) else {
                    continue;
                };
                // the low end is worse when higher, the high end when lower
                for (i, kind) in [(0, Kind::GainLow), (1, Kind::GainHigh)] {
                    let worse = if i == 0 {
                        theirs[0] > range[0]
                    } else {
                        theirs[1] < range[1]
                    };
                    if worse {
                        range[i] = theirs[i];
                        let key = format!("{v}/{g}/{}", kind.name());
                        worst.first_failure.remove(&key);
                        if let Some(why) = r.first_failure.get(&key) {
                            worst.first_failure.insert(key, why.clone());
                        }
                    }
                }
            }
        }
        worst.at_grid_end.retain(|k| r.at_grid_end.contains(k));
        for (v, n) in r.runs {
            *worst.runs.entry(v).or_insert(0) += n;
        }
    }
    worst.seeds = seeds.to_vec();
    Ok(worst)
}

fn search(sc: &Scenario, v: Variant, g: LoopGroup, k: Kind, grid: Grid) -> Result<Found, String> {
    let mut runs = 0;
    let mut fails: BTreeMap<i64, String> = BTreeMap::new();
    let mut pass = |i: i64| -> Result<bool, String> {
        runs += 1;
        let brk = match k {
            Kind::Delay => (g, 1.0, i as usize),
            Kind::GainLow => (g, grid.gain(-i), 0),
            Kind::GainHigh => (g, grid.gain(i), 0),
        };
        let r = run(sc, v, Some(brk))?;
        log::info!("{} {} {} {i}: {r:?}", v.name(), g.name(), k.name());
        if let Verdict::Fails(why) = &r {
            fails.insert(i, why.clone());
        }
        Ok(r.tracks())
    };
    let max = match k {
        Kind::Delay => grid.max_delay_periods as i64,
        _ => grid.gain_steps as i64,
    };
    let index = largest_passing(max, &mut pass)?;
    Ok(Found {
        variant: v,
        group: g,
        kind: k,
        index,
        at_end: index == max,
        runs,
        why: fails.get(&(index + 1)).cloned(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bisection_finds_the_edge_of_a_monotone_predicate() {
        for edge in 0..=50 {
            let mut n = 0;
            let got = largest_passing(50, |k| {
                n += 1;
                Ok(k <= edge)
            })
            .unwrap();
            assert_eq!(got, edge);
            assert!(n <= 7, "{edge}: {n} runs");
        }
    }

    #[test]
    fn grid_holds_half_and_double_and_bad_grids_are_named() {
        let g = Grid::default();
        assert_eq!(g.gain(6), 2.0);
        assert_eq!(g.gain(-6), 0.5);
        assert!(g.gain(-20) < 0.1 && g.gain(20) > 10.0);
        let bad = Grid {
            gain_steps_per_octave: 0,
            ..g
        };
        assert!(bad.validate().unwrap_err().contains("per octave"));
    }

    #[test]
    fn yaw_error_is_wrapped() {
        assert!((wrap(2.0 * std::f64::consts::PI + 0.1) - 0.1).abs() < 1e-12);
        assert!((wrap(-0.1) + 0.1).abs() < 1e-12);
    }
}
