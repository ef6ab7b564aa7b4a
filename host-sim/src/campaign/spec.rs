//! Campaign files: a base scenario and the ranges each run draws from, read from TOML with
//! unknown keys, wrong types and impossible ranges rejected by a message that names the key.
//!
//! Every run `i` of a campaign has the seed `run_seed(seed, i)`; its draws come from a ChaCha8
//! generator seeded with that seed alone, in a fixed order ([`CampaignSpec::draw`]), so a run is
//! reproduced from the file and its seed without the other runs.

use crate::actuators::ActuatorSpec;
use crate::faults::{ActuatorFault, Channel, FaultKind, RotorFault};
use crate::plant::PARAMETER_NAMES;
use crate::scenario::{ParameterChange, RotorFaultSpec, Scenario, ScenarioError};
use crate::sensors::{SensorModel, SensorsSpec};
use mmuav_core::controller::Variant;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{weighted::WeightedIndex, Distribution};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Largest run count of a campaign.
pub const MAX_RUNS: u64 = 100_000;

/// A closed interval `[lo, hi]` a value is drawn from uniformly (`lo == hi`: that value).
pub type Range = [f64; 2];

/// Why a campaign could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The path.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Malformed TOML, an unknown key or a wrong type.
    #[error("{0}")]
    Parse(String),
    /// An impossible value; the message names the key.
    #[error("invalid campaign: {0}")]
    Invalid(String),
    /// The base scenario could not be loaded.
    #[error("campaign base scenario: {0}")]
    Base(#[from] ScenarioError),
}

/// A whole campaign file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignSpec {
    /// Short name (in summary.json).
    pub name: String,
    /// What it is and why its ranges are what they are.
    #[serde(default)]
    pub description: String,
    /// Base scenario (trajectory, plant, timing, envelope), relative to the campaign file.
    pub base: String,
    /// Master seed: run `i` has the seed `run_seed(seed, i)`.
    pub seed: u64,
    /// Number of runs (`--runs` overrides it).
    pub runs: u64,
    /// Simulated time of each run, s (default: the base scenario's).
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// Controllers by name (empty: every variant of the core).
    #[serde(default)]
    pub controllers: Vec<String>,
    /// Actuator faults of Table 1 on `U1..U4, tau1, tau2`.
    #[serde(default)]
    pub actuator: Option<ActuatorDraws>,
    /// Rotor-level faults.
    #[serde(default)]
    pub rotor: Option<RotorDraws>,
    /// Changes of plant parameters (masses) at one drawn time.
    #[serde(default)]
    pub mass: Option<MassDraws>,
    /// Scale of the disturbances (103).
    #[serde(default)]
    pub disturbance: Option<DisturbanceDraws>,
    /// Sensor noise.
    #[serde(default)]
    pub noise: Option<NoiseDraws>,
    /// Offsets added to the base scenario's initial state.
    #[serde(default)]
    pub initial: Option<InitialDraws>,
    /// The actuators of every run (`crate::actuators`, the scenario file's `[actuators]`).
    /// Present: the base scenario's are replaced.
    #[serde(default)]
    pub actuators: Option<ActuatorSpec>,
    /// The sensors of every run (`crate::sensors::spec`, the scenario file's `[sensors]`).
    /// Present: the base scenario's are replaced. With real sensors (from the base or here) the
    /// sensors' seed of a run is its run seed, as the noise seed is.
    #[serde(default)]
    pub sensors: Option<SensorsSpec>,
}

/// Actuator faults: `count` faults on distinct channels, each from the `menu` by weight.
/// Present: the base scenario's faults are replaced.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorDraws {
    /// Number of faults per run, `[min, max]` (inclusive, at most 6).
    pub count: [u32; 2],
    /// Fault time, s.
    pub onset_s: Range,
    /// Loss-of-effectiveness ramp time, s.
    #[serde(default = "zero_range")]
    pub ramp_s: Range,
    /// Loss-of-accuracy decay time constant, s.
    #[serde(default = "decay_range")]
    pub decay_s: Range,
    /// What a fault can be.
    pub menu: Vec<ActuatorMenuEntry>,
}

/// One kind of actuator fault on some channels.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorMenuEntry {
    /// Table 1 kind.
    pub kind: FaultKind,
    /// Channels it may hit.
    pub channels: Vec<Channel>,
    /// Its size (see [`FaultKind`]); negative values allowed for bias, drift, accuracy.
    pub magnitude: Range,
    /// Relative weight of this entry.
    #[serde(default = "one")]
    pub weight: f64,
}

/// Rotor-level faults: `count` faults on distinct rotors.
/// Present: the base scenario's rotor faults are replaced.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotorDraws {
    /// Number of rotor faults per run, `[min, max]` (inclusive, at most 6).
    pub count: [u32; 2],
    /// Fault time, s.
    pub onset_s: Range,
    /// What a fault can be.
    pub menu: Vec<RotorMenuEntry>,
}

/// A rotor fault kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RotorKind {
    /// Produces nothing.
    Off,
    /// Keeps the force it had at fault time.
    Stuck,
    /// Produces `value` times the command.
    Scale,
    /// Produces the command plus `value` N.
    Bias,
}

impl RotorKind {
    /// The name in files.
    pub fn name(self) -> &'static str {
        match self {
            RotorKind::Off => "off",
            RotorKind::Stuck => "stuck",
            RotorKind::Scale => "scale",
            RotorKind::Bias => "bias",
        }
    }
}

/// One kind of rotor fault.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotorMenuEntry {
    /// Kind.
    pub kind: RotorKind,
    /// Rotors 1..6 it may hit (empty: any).
    #[serde(default)]
    pub rotors: Vec<u32>,
    /// Factor (scale) or N (bias); required for those two, not allowed for off and stuck.
    #[serde(default)]
    pub value: Option<Range>,
    /// Relative weight.
    #[serde(default = "one")]
    pub weight: f64,
}

/// Parameter changes, all at one drawn time. Present: the base scenario's are replaced.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MassDraws {
    /// When, s.
    pub onset_s: Range,
    /// Factor on the nominal value, by plant parameter name (e.g. `m`, `m1`, `m2`).
    pub factors: BTreeMap<String, Range>,
}

/// The disturbances (103), scaled.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceDraws {
    /// Factor on all of (103).
    pub scale: Range,
    /// From when, s (default: the base scenario's start).
    #[serde(default)]
    pub start_s: Option<Range>,
}

/// Gaussian sensor noise: the standard deviations, times a drawn `scale`; the noise seed of a
/// run is its run seed. Present: the base scenario's noise is replaced.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseDraws {
    /// Factor on every standard deviation.
    #[serde(default = "one_range")]
    pub scale: Range,
    /// Position, m.
    #[serde(default)]
    pub position: f64,
    /// Velocity, m/s.
    #[serde(default)]
    pub velocity: f64,
    /// Attitude, rad.
    #[serde(default)]
    pub attitude: f64,
    /// Attitude rate, rad/s.
    #[serde(default)]
    pub attitude_rate: f64,
    /// Joint angle, rad.
    #[serde(default)]
    pub joint: f64,
    /// Joint rate, rad/s.
    #[serde(default)]
    pub joint_rate: f64,
}

/// Offsets added to the base initial state.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialDraws {
    /// `[x, y, z]` offsets, m.
    #[serde(default = "zero_ranges")]
    pub position: [Range; 3],
    /// `[phi, theta, psi]` offsets, rad.
    #[serde(default = "zero_ranges")]
    pub attitude: [Range; 3],
}

fn one() -> f64 {
    1.0
}
fn zero_range() -> Range {
    [0.0, 0.0]
}
fn one_range() -> Range {
    [1.0, 1.0]
}
fn decay_range() -> Range {
    [5.0, 5.0]
}
fn zero_ranges() -> [Range; 3] {
    [[0.0; 2]; 3]
}

/// The seed of run `i` of a campaign with master seed `seed` (SplitMix64 of both).
pub fn run_seed(seed: u64, i: u64) -> u64 {
    splitmix64(seed ^ splitmix64(i.wrapping_add(0x6d6d_7561_7600_0000)))
}

fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// FNV-1a, 64 bit: the fingerprint of a campaign (its file, base and run count), so shards of
/// different campaigns are never merged.
pub fn fnv1a(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for &b in *p {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        // separator, so ("ab", "c") and ("a", "bc") differ
        h ^= 0xff;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

fn invalid(m: String) -> CampaignError {
    CampaignError::Invalid(m)
}

fn check_range(key: &str, r: Range) -> Result<(), CampaignError> {
    if !(r[0].is_finite() && r[1].is_finite()) {
        return Err(invalid(format!(
            "{key}: both ends must be finite (got [{}, {}])",
            r[0], r[1]
        )));
    }
    if r[0] > r[1] {
        return Err(invalid(format!(
            "{key}: lower end above upper end (got [{}, {}])",
            r[0], r[1]
        )));
    }
    Ok(())
}

fn check_nonneg(key: &str, r: Range) -> Result<(), CampaignError> {
    check_range(key, r)?;
    if r[0] < 0.0 {
        return Err(invalid(format!(
            "{key}: must be >= 0 (got [{}, {}])",
            r[0], r[1]
        )));
    }
    Ok(())
}

fn check_count(key: &str, c: [u32; 2], menu_len: usize) -> Result<(), CampaignError> {
    if c[0] > c[1] || c[1] > 6 {
        return Err(invalid(format!(
            "{key}: must be [min, max] with min <= max <= 6 (got [{}, {}])",
            c[0], c[1]
        )));
    }
    if c[1] > 0 && menu_len == 0 {
        return Err(invalid(format!(
            "{key}: faults are drawn but the menu is empty"
        )));
    }
    Ok(())
}

fn check_weight(key: &str, w: f64) -> Result<(), CampaignError> {
    if !(w.is_finite() && w > 0.0) {
        return Err(invalid(format!("{key}: must be finite and > 0 (got {w})")));
    }
    Ok(())
}

/// A uniform draw from `r` (`lo == hi`: no number is consumed).
fn uniform(rng: &mut ChaCha8Rng, r: Range) -> f64 {
    if r[0] == r[1] {
        r[0]
    } else {
        rng.random_range(r[0]..=r[1])
    }
}

/// What one run drew.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Draw {
    /// Run index.
    pub run: u64,
    /// Run seed.
    pub seed: u64,
    /// Actuator fault per channel `U1..U4, tau1, tau2`.
    pub actuator: [Option<DrawnFault>; 6],
    /// Rotor fault per rotor 1..6 (kind, value, onset).
    pub rotor: [Option<(RotorKind, f64, f64)>; 6],
    /// Time of the parameter changes and the factor of each (by name, file order).
    pub mass: Option<(f64, Vec<(String, f64)>)>,
    /// Disturbance scale and start (None: the base's).
    pub disturbance: Option<(f64, Option<f64>)>,
    /// Noise scale (None: the base's noise).
    pub noise_scale: Option<f64>,
    /// Initial offsets `[x, y, z, phi, theta, psi]`.
    pub initial_offset: [f64; 6],
}

/// One drawn actuator fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrawnFault {
    /// Table 1 kind.
    pub kind: FaultKind,
    /// Size.
    pub magnitude: f64,
    /// Fault time, s.
    pub onset_s: f64,
    /// Loss-of-effectiveness ramp, s.
    pub ramp_s: f64,
    /// Loss-of-accuracy decay, s.
    pub decay_s: f64,
}

/// A loaded campaign: the file, its base scenario and the controllers.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// The file.
    pub spec: CampaignSpec,
    /// The base scenario (with `duration_s` applied).
    pub base: Scenario,
    /// The controllers, in the core's order.
    pub controllers: Vec<Variant>,
    /// Number of runs (file or `--runs`).
    pub runs: u64,
    /// Fingerprint of the file, the base scenario and the run count.
    pub fingerprint: u64,
}

impl CampaignSpec {
    /// Parse TOML text (without validation).
    pub fn from_toml_str(text: &str) -> Result<CampaignSpec, CampaignError> {
        toml::from_str(text).map_err(|e| CampaignError::Parse(e.to_string()))
    }

    /// Check every value (the base scenario is checked by [`Campaign::load`]).
    pub fn validate(&self) -> Result<(), CampaignError> {
        if self.name.trim().is_empty() {
            return Err(invalid("name: must not be empty".into()));
        }
        // The rows of a shard and of a merge are held in memory: ~15 kB per run of 4 controllers.
        if self.runs == 0 || self.runs > MAX_RUNS {
            return Err(invalid(format!(
                "runs: must be in 1..={MAX_RUNS} (got {})",
                self.runs
            )));
        }
        if let Some(d) = self.duration_s {
            if !(d.is_finite() && d > 0.0 && d <= 1e5) {
                return Err(invalid(format!(
                    "duration_s: must be in (0, 1e5] s (got {d})"
                )));
            }
        }
        for (i, c) in self.controllers.iter().enumerate() {
            if c.parse::<Variant>().is_err() {
                let names: Vec<&str> = Variant::ALL.iter().map(|v| v.name()).collect();
                return Err(invalid(format!(
                    "controllers[{i}]: unknown controller `{c}` (one of {})",
                    names.join(", ")
                )));
            }
        }
        if let Some(a) = &self.actuator {
            check_count("actuator.count", a.count, a.menu.len())?;
            check_nonneg("actuator.onset_s", a.onset_s)?;
            check_nonneg("actuator.ramp_s", a.ramp_s)?;
            check_range("actuator.decay_s", a.decay_s)?;
            if a.decay_s[0] <= 0.0 {
                return Err(invalid(format!(
                    "actuator.decay_s: must be > 0 (got [{}, {}])",
                    a.decay_s[0], a.decay_s[1]
                )));
            }
            for (i, e) in a.menu.iter().enumerate() {
                let key = format!("actuator.menu[{i}]");
                check_range(&format!("{key}.magnitude"), e.magnitude)?;
                check_weight(&format!("{key}.weight"), e.weight)?;
                if e.channels.is_empty() {
                    return Err(invalid(format!("{key}.channels: must not be empty")));
                }
                if e.kind == FaultKind::LossOfEffectiveness
                    && !(e.magnitude[0] > 0.0 && e.magnitude[1] <= 1.0)
                {
                    return Err(invalid(format!(
                        "{key}.magnitude: loss of effectiveness k must lie in (0, 1] (got [{}, {}])",
                        e.magnitude[0], e.magnitude[1]
                    )));
                }
            }
        }
        if let Some(r) = &self.rotor {
            check_count("rotor.count", r.count, r.menu.len())?;
            check_nonneg("rotor.onset_s", r.onset_s)?;
            for (i, e) in r.menu.iter().enumerate() {
                let key = format!("rotor.menu[{i}]");
                check_weight(&format!("{key}.weight"), e.weight)?;
                for (j, &n) in e.rotors.iter().enumerate() {
                    if !(1..=6).contains(&n) {
                        return Err(invalid(format!(
                            "{key}.rotors[{j}]: must be 1..=6 (got {n})"
                        )));
                    }
                }
                match (e.kind, e.value) {
                    (RotorKind::Scale, Some(v)) => check_nonneg(&format!("{key}.value"), v)?,
                    (RotorKind::Bias, Some(v)) => check_range(&format!("{key}.value"), v)?,
                    (RotorKind::Scale | RotorKind::Bias, None) => {
                        return Err(invalid(format!(
                            "{key}.value: required for `{}`",
                            e.kind.name()
                        )))
                    }
                    (RotorKind::Off | RotorKind::Stuck, Some(_)) => {
                        return Err(invalid(format!(
                            "{key}.value: not allowed for `{}`",
                            e.kind.name()
                        )))
                    }
                    _ => {}
                }
            }
        }
        if let Some(m) = &self.mass {
            check_nonneg("mass.onset_s", m.onset_s)?;
            for (k, r) in &m.factors {
                let key = format!("mass.factors.{k}");
                if !PARAMETER_NAMES.contains(&k.as_str()) {
                    return Err(invalid(format!(
                        "{key}: unknown plant parameter `{k}` (one of {})",
                        PARAMETER_NAMES.join(", ")
                    )));
                }
                check_range(&key, *r)?;
                if r[0] <= 0.0 {
                    return Err(invalid(format!(
                        "{key}: factors must be > 0 (got [{}, {}])",
                        r[0], r[1]
                    )));
                }
            }
        }
        if let Some(d) = &self.disturbance {
            check_nonneg("disturbance.scale", d.scale)?;
            if let Some(s) = d.start_s {
                check_nonneg("disturbance.start_s", s)?;
            }
        }
        if let Some(n) = &self.noise {
            check_nonneg("noise.scale", n.scale)?;
            for (k, v) in [
                ("position", n.position),
                ("velocity", n.velocity),
                ("attitude", n.attitude),
                ("attitude_rate", n.attitude_rate),
                ("joint", n.joint),
                ("joint_rate", n.joint_rate),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(invalid(format!(
                        "noise.{k}: must be finite and >= 0 (got {v})"
                    )));
                }
            }
        }
        if let Some(i) = &self.initial {
            for (k, r) in ["x", "y", "z"].iter().zip(i.position) {
                check_range(&format!("initial.position ({k})"), r)?;
            }
            for (k, r) in ["phi", "theta", "psi"].iter().zip(i.attitude) {
                check_range(&format!("initial.attitude ({k})"), r)?;
            }
        }
        Ok(())
    }

    /// The draws of run `run` (seed `run_seed(self.seed, run)`), in a fixed order: actuator
    /// faults, rotor faults, parameter changes, disturbance, noise, initial offsets.
    pub fn draw(&self, run: u64) -> Draw {
        let seed = run_seed(self.seed, run);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut d = Draw {
            run,
            seed,
            ..Draw::default()
        };
        if let Some(a) = &self.actuator {
            let n = rng.random_range(a.count[0]..=a.count[1]);
            let w = WeightedIndex::new(a.menu.iter().map(|e| e.weight)).ok();
            for _ in 0..n {
                // An entry whose channels are all taken is drawn again (a few times at most).
                for _attempt in 0..8 {
                    let Some(w) = &w else { break };
                    let e = &a.menu[w.sample(&mut rng)];
                    let free: Vec<Channel> = e
                        .channels
                        .iter()
                        .copied()
                        .filter(|c| d.actuator[c.index()].is_none())
                        .collect();
                    if free.is_empty() {
                        continue;
                    }
                    let c = free[rng.random_range(0..free.len())];
                    d.actuator[c.index()] = Some(DrawnFault {
                        kind: e.kind,
                        magnitude: uniform(&mut rng, e.magnitude),
                        onset_s: uniform(&mut rng, a.onset_s),
                        ramp_s: uniform(&mut rng, a.ramp_s),
                        decay_s: uniform(&mut rng, a.decay_s),
                    });
                    break;
                }
            }
        }
        if let Some(r) = &self.rotor {
            let n = rng.random_range(r.count[0]..=r.count[1]);
            let w = WeightedIndex::new(r.menu.iter().map(|e| e.weight)).ok();
            for _ in 0..n {
                for _attempt in 0..8 {
                    let Some(w) = &w else { break };
                    let e = &r.menu[w.sample(&mut rng)];
                    let allowed: Vec<u32> = if e.rotors.is_empty() {
                        (1..=6).collect()
                    } else {
                        e.rotors.clone()
                    };
                    let free: Vec<u32> = allowed
                        .into_iter()
                        .filter(|&k| d.rotor[k as usize - 1].is_none())
                        .collect();
                    if free.is_empty() {
                        continue;
                    }
                    let k = free[rng.random_range(0..free.len())];
                    let v = e.value.map_or(0.0, |v| uniform(&mut rng, v));
                    let onset = uniform(&mut rng, r.onset_s);
                    d.rotor[k as usize - 1] = Some((e.kind, v, onset));
                    break;
                }
            }
        }
        if let Some(m) = &self.mass {
            let t = uniform(&mut rng, m.onset_s);
            let f = m
                .factors
                .iter()
                .map(|(k, r)| (k.clone(), uniform(&mut rng, *r)))
                .collect();
            d.mass = Some((t, f));
        }
        if let Some(x) = &self.disturbance {
            let scale = uniform(&mut rng, x.scale);
            let start = x.start_s.map(|s| uniform(&mut rng, s));
            d.disturbance = Some((scale, start));
        }
        if let Some(n) = &self.noise {
            d.noise_scale = Some(uniform(&mut rng, n.scale));
        }
        if let Some(i) = &self.initial {
            for (k, r) in i.position.iter().chain(i.attitude.iter()).enumerate() {
                d.initial_offset[k] = uniform(&mut rng, *r);
            }
        }
        d
    }
}

impl Campaign {
    /// Read and check a campaign file and its base scenario; `runs` overrides the file's count.
    pub fn load(path: &Path, runs: Option<u64>) -> Result<Campaign, CampaignError> {
        let text = std::fs::read_to_string(path).map_err(|source| CampaignError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let named = |e: CampaignError| match e {
            CampaignError::Parse(m) => CampaignError::Parse(format!("{}: {m}", path.display())),
            CampaignError::Invalid(m) => CampaignError::Invalid(format!("{}: {m}", path.display())),
            other => other,
        };
        let mut spec = CampaignSpec::from_toml_str(&text).map_err(named)?;
        if let Some(n) = runs {
            spec.runs = n;
        }
        spec.validate().map_err(named)?;
        let base_path: PathBuf = path
            .parent()
            .unwrap_or_else(|| Path::new("."))
            .join(&spec.base);
        let base_text =
            std::fs::read_to_string(&base_path).map_err(|source| CampaignError::Io {
                path: format!("{} (key `base`)", base_path.display()),
                source,
            })?;
        let mut base = Scenario::from_toml_str(&base_text).map_err(|e| {
            CampaignError::Parse(format!("{} (key `base`): {e}", base_path.display()))
        })?;
        if let Some(d) = spec.duration_s {
            base.duration_s = d;
            base.validate()
                .map_err(|e| named(CampaignError::Invalid(format!("duration_s: {e}"))))?;
        }
        if let Some(a) = spec.actuators {
            base.actuators = a;
        }
        if let Some(sn) = &spec.sensors {
            base.sensors = sn.clone();
        }
        if spec.actuators.is_some() || spec.sensors.is_some() {
            // the error names the key (`actuators.arm_tau_s: ...`, `sensors.fix.latency_s: ...`)
            base.validate()
                .map_err(|e| named(CampaignError::Invalid(e.to_string())))?;
        }
        let controllers = if spec.controllers.is_empty() {
            Variant::ALL.to_vec()
        } else {
            // the core's order, whatever the file's
            Variant::ALL
                .into_iter()
                .filter(|v| spec.controllers.iter().any(|c| c == v.name()))
                .collect()
        };
        let fingerprint = fnv1a(&[
            text.as_bytes(),
            base_text.as_bytes(),
            &spec.runs.to_le_bytes(),
        ]);
        Ok(Campaign {
            runs: spec.runs,
            spec,
            base,
            controllers,
            fingerprint,
        })
    }

    /// The scenario of a draw: the base with the drawn faults, changes, disturbance, noise and
    /// offsets. The error names the run's seed and the scenario key.
    pub fn scenario(&self, d: &Draw) -> Result<Scenario, CampaignError> {
        let mut s = self.base.clone();
        s.name = format!("{}-seed-{}", self.spec.name, d.seed);
        if self.spec.actuator.is_some() {
            s.faults = d
                .actuator
                .iter()
                .zip(CHANNELS)
                .filter_map(|(f, channel)| {
                    f.map(|f| ActuatorFault {
                        channel,
                        kind: f.kind,
                        start_s: f.onset_s,
                        magnitude: f.magnitude,
                        ramp_s: f.ramp_s,
                        decay_s: f.decay_s,
                    })
                })
                .collect();
        }
        if self.spec.rotor.is_some() {
            s.rotor_faults.clear();
            for (i, f) in d.rotor.iter().enumerate() {
                if let Some((kind, v, start_s)) = *f {
                    s.rotor_faults.push(RotorFaultSpec {
                        rotor: i as u32 + 1,
                        start_s,
                        fault: match kind {
                            RotorKind::Off => RotorFault::Off,
                            RotorKind::Stuck => RotorFault::Stuck,
                            RotorKind::Scale => RotorFault::Scale(v),
                            RotorKind::Bias => RotorFault::Bias(v),
                        },
                        tell_controller: false,
                    });
                }
            }
        }
        if let Some((t, factors)) = &d.mass {
            s.parameter_changes = factors
                .iter()
                .map(|(k, f)| ParameterChange {
                    start_s: *t,
                    parameter: k.clone(),
                    factor: Some(*f),
                    value: None,
                })
                .collect();
        }
        if let Some((scale, start)) = d.disturbance {
            s.disturbance.enabled = scale > 0.0;
            s.disturbance.scale = scale;
            if let Some(st) = start {
                s.disturbance.start_s = st;
            }
        }
        if let (Some(n), Some(k)) = (&self.spec.noise, d.noise_scale) {
            s.noise.seed = d.seed;
            s.noise.position = n.position * k;
            s.noise.velocity = n.velocity * k;
            s.noise.attitude = n.attitude * k;
            s.noise.attitude_rate = n.attitude_rate * k;
            s.noise.joint = n.joint * k;
            s.noise.joint_rate = n.joint_rate * k;
        }
        if s.sensors.model == SensorModel::Real {
            s.sensors.seed = d.seed;
        }
        for k in 0..3 {
            s.initial.position[k] += d.initial_offset[k];
            s.initial.attitude[k] += d.initial_offset[3 + k];
        }
        s.validate().map_err(|e| {
            CampaignError::Invalid(format!(
                "run {} (seed {}) gives an impossible scenario: {e}",
                d.run, d.seed
            ))
        })?;
        Ok(s)
    }
}

/// The six channels in index order.
pub const CHANNELS: [Channel; 6] = [
    Channel::U1,
    Channel::U2,
    Channel::U3,
    Channel::U4,
    Channel::Tau1,
    Channel::Tau2,
];
