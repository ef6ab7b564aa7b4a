//! The stored trajectory the firmware replays, and the host's commands on it: byte layouts,
//! checked readers, and the conversions between the core's signal types and flat `f32` words.
//!
//! Two tables, both little-endian, each a 16-byte header and fixed-size records:
//!
//! | table | magic | header (after the magic) | record |
//! |---|---|---|---|
//! | inputs (`data/trajectory.bin`, written by `mmuav-sim export-trajectory`) | `MMUAVTI1` | steps u32, 0 u32 | dt, [`Measurement`] (16 words), [`Reference`] (18 words): [`INPUT_WORDS`] f32 |
//! | host commands (`$OUT_DIR/host_commands.bin`, written by `build.rs`) | `MMUAVTC1` | steps u32, variants u32 | per variant in [`MEASURED`] order: [`COMMAND_WORDS`] f32 |
//!
//! `build.rs` computes the host commands at build time: it replays the inputs through a fresh
//! `Controller` of every variant (default configuration), compiled for the host from the same
//! `mmuav-core` source. So the expected commands always belong to the core being built.
//!
//! Included (`#[path]`) by the firmware, by `build.rs`, by host-sim/src/export.rs and by the host
//! example `examples/mcu_items.rs`; it needs neither `std` nor `alloc`.
use mmuav_core::controller::Variant;
use mmuav_core::signals::{Command, Measurement, Reference};

/// Magic of the inputs table.
pub const MAGIC_INPUTS: [u8; 8] = *b"MMUAVTI1";
/// Magic of the host-commands table.
pub const MAGIC_COMMANDS: [u8; 8] = *b"MMUAVTC1";
/// Bytes before the first record.
pub const HEADER_BYTES: usize = 16;
/// Words of a measurement.
pub const MEASUREMENT_WORDS: usize = 16;
/// Words of a reference.
pub const REFERENCE_WORDS: usize = 18;
/// Words of the inputs of one step: dt, measurement, reference.
pub const INPUT_WORDS: usize = 1 + MEASUREMENT_WORDS + REFERENCE_WORDS;
/// Words of one stored command.
pub const COMMAND_WORDS: usize = 15;
/// Controller variants per step in the host-commands table.
pub const VARIANTS: usize = 6;
/// The variants the MCU table measures, in table order: `Variant::ORIGINAL` (the four that
/// existed when the benchmark was written), CSMC-DOB (the SITL's default, flown in PIL) and
/// PT2FASMC-USD (the dearest step PIL found, with no item before).
pub const MEASURED: [Variant; VARIANTS] = [
    Variant::Csmc,
    Variant::AdaptiveT2,
    Variant::Pt2fasmc,
    Variant::Pt2fasmcType1,
    Variant::CsmcDob,
    Variant::Pt2fasmcUsd,
];
/// `FIS_DIV` of the multi-rate items and of the second host-commands table
/// (`$OUT_DIR/host_commands_multirate.bin`: the same variants with the multi-rate option on;
/// `mmuav_core::control::multirate`).
pub const MULTIRATE_DIV: f32 = 4.0;
/// Index of the status word in [`command_words`].
pub const STATUS_WORD: usize = COMMAND_WORDS - 1;

/// Why a byte string is not a table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableError {
    /// Shorter than the header, or the magic is wrong.
    BadHeader,
    /// The header's variant count is not [`VARIANTS`].
    VariantCount,
    /// The length does not match the header's step count.
    Length,
}

impl core::fmt::Display for TableError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            TableError::BadHeader => "not a trajectory table (bad magic or header)",
            TableError::VariantCount => "table stores a different number of variants",
            TableError::Length => "table length does not match its step count",
        })
    }
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    let w = b.get(at..at + 4)?;
    Some(u32::from_le_bytes([w[0], w[1], w[2], w[3]]))
}

/// Checks a header and the length; returns the step count.
fn check(
    bytes: &[u8],
    magic: &[u8; 8],
    variants: u32,
    record_words: usize,
) -> Result<usize, TableError> {
    if bytes.get(..8) != Some(&magic[..]) {
        return Err(TableError::BadHeader);
    }
    let steps = u32_at(bytes, 8).ok_or(TableError::BadHeader)? as usize;
    if u32_at(bytes, 12) != Some(variants) {
        return Err(TableError::VariantCount);
    }
    let want = steps
        .checked_mul(record_words * 4)
        .and_then(|n| n.checked_add(HEADER_BYTES));
    if want != Some(bytes.len()) {
        return Err(TableError::Length);
    }
    Ok(steps)
}

fn words<const W: usize>(bytes: &[u8], at: usize) -> Option<[f32; W]> {
    let rec = bytes.get(at..at + W * 4)?;
    let mut w = [0.0f32; W];
    for (dst, c) in w.iter_mut().zip(rec.chunks_exact(4)) {
        *dst = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
    }
    Some(w)
}

/// The header of a table.
pub fn header(magic: &[u8; 8], steps: u32, variants: u32) -> [u8; HEADER_BYTES] {
    let mut h = [0u8; HEADER_BYTES];
    h[..8].copy_from_slice(magic);
    h[8..12].copy_from_slice(&steps.to_le_bytes());
    h[12..16].copy_from_slice(&variants.to_le_bytes());
    h
}

/// Little-endian bytes of `W` words.
pub fn word_bytes<const W: usize, const B: usize>(w: &[f32; W]) -> [u8; B] {
    let mut b = [0u8; B];
    for (dst, v) in b.chunks_exact_mut(4).zip(w.iter()) {
        dst.copy_from_slice(&v.to_le_bytes());
    }
    b
}

/// One stored input step.
#[derive(Debug, Clone, Copy)]
pub struct Input {
    /// Control period, s.
    pub dt: f32,
    /// What the controller measured.
    pub measurement: Measurement,
    /// What it tracked.
    pub reference: Reference,
}

/// An input record's words.
pub fn input_words(i: &Input) -> [f32; INPUT_WORDS] {
    let mut w = [0.0; INPUT_WORDS];
    w[0] = i.dt;
    w[1..1 + MEASUREMENT_WORDS].copy_from_slice(&measurement_words(&i.measurement));
    w[1 + MEASUREMENT_WORDS..].copy_from_slice(&reference_words(&i.reference));
    w
}

/// A checked view over the inputs table.
#[derive(Debug, Clone, Copy)]
pub struct Trajectory<'a> {
    bytes: &'a [u8],
    steps: usize,
}

impl<'a> Trajectory<'a> {
    /// Checks the header and the length.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, TableError> {
        let steps = check(bytes, &MAGIC_INPUTS, 0, INPUT_WORDS)?;
        Ok(Trajectory { bytes, steps })
    }

    /// Number of steps.
    pub fn len(&self) -> usize {
        self.steps
    }

    /// True when there is no step.
    pub fn is_empty(&self) -> bool {
        self.steps == 0
    }

    /// Step `i`, or `None` past the end.
    pub fn step(&self, i: usize) -> Option<Input> {
        if i >= self.steps {
            return None;
        }
        let w: [f32; INPUT_WORDS] = words(self.bytes, HEADER_BYTES + i * INPUT_WORDS * 4)?;
        let mut mw = [0.0; MEASUREMENT_WORDS];
        mw.copy_from_slice(&w[1..1 + MEASUREMENT_WORDS]);
        let mut rw = [0.0; REFERENCE_WORDS];
        rw.copy_from_slice(&w[1 + MEASUREMENT_WORDS..]);
        Some(Input {
            dt: w[0],
            measurement: measurement_from_words(&mw),
            reference: reference_from_words(&rw),
        })
    }
}

/// A checked view over the host-commands table.
#[derive(Debug, Clone, Copy)]
pub struct HostCommands<'a> {
    bytes: &'a [u8],
    steps: usize,
}

impl<'a> HostCommands<'a> {
    /// Checks the header and the length.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, TableError> {
        let steps = check(
            bytes,
            &MAGIC_COMMANDS,
            VARIANTS as u32,
            VARIANTS * COMMAND_WORDS,
        )?;
        Ok(HostCommands { bytes, steps })
    }

    /// Number of steps.
    pub fn len(&self) -> usize {
        self.steps
    }

    /// True when there is no step.
    pub fn is_empty(&self) -> bool {
        self.steps == 0
    }

    /// The host's command words of variant index `v` at step `i`.
    pub fn get(&self, i: usize, v: usize) -> Option<[f32; COMMAND_WORDS]> {
        if i >= self.steps || v >= VARIANTS {
            return None;
        }
        words(
            self.bytes,
            HEADER_BYTES + (i * VARIANTS + v) * COMMAND_WORDS * 4,
        )
    }
}

/// Measurement as words: attitude, attitude_rate, position, velocity, joint, joint_rate.
pub fn measurement_words(m: &Measurement) -> [f32; MEASUREMENT_WORDS] {
    let mut w = [0.0; MEASUREMENT_WORDS];
    let parts: [&[f32]; 6] = [
        &m.attitude,
        &m.attitude_rate,
        &m.position,
        &m.velocity,
        &m.joint,
        &m.joint_rate,
    ];
    for (d, s) in w.iter_mut().zip(parts.iter().flat_map(|p| p.iter())) {
        *d = *s;
    }
    w
}

/// Inverse of [`measurement_words`].
pub fn measurement_from_words(w: &[f32; MEASUREMENT_WORDS]) -> Measurement {
    Measurement {
        attitude: [w[0], w[1], w[2]],
        attitude_rate: [w[3], w[4], w[5]],
        position: [w[6], w[7], w[8]],
        velocity: [w[9], w[10], w[11]],
        joint: [w[12], w[13]],
        joint_rate: [w[14], w[15]],
    }
}

/// Reference as words: position, velocity, acceleration, yaw, yaw_rate, yaw_acceleration,
/// joint, joint_rate, joint_acceleration.
pub fn reference_words(r: &Reference) -> [f32; REFERENCE_WORDS] {
    let mut w = [0.0; REFERENCE_WORDS];
    let yaw = [r.yaw, r.yaw_rate, r.yaw_acceleration];
    let parts: [&[f32]; 7] = [
        &r.position,
        &r.velocity,
        &r.acceleration,
        &yaw,
        &r.joint,
        &r.joint_rate,
        &r.joint_acceleration,
    ];
    for (d, s) in w.iter_mut().zip(parts.iter().flat_map(|p| p.iter())) {
        *d = *s;
    }
    w
}

/// Inverse of [`reference_words`].
pub fn reference_from_words(w: &[f32; REFERENCE_WORDS]) -> Reference {
    Reference {
        position: [w[0], w[1], w[2]],
        velocity: [w[3], w[4], w[5]],
        acceleration: [w[6], w[7], w[8]],
        yaw: w[9],
        yaw_rate: w[10],
        yaw_acceleration: w[11],
        joint: [w[12], w[13]],
        joint_rate: [w[14], w[15]],
        joint_acceleration: [w[16], w[17]],
    }
}

/// Command as words: u[4], u_virtual[2], tau[2], rotor_forces[6], status (as an exact f32).
pub fn command_words(c: &Command) -> [f32; COMMAND_WORDS] {
    let mut w = [0.0; COMMAND_WORDS];
    let status = [f32::from(c.status.0)];
    let parts: [&[f32]; 5] = [&c.u, &c.u_virtual, &c.tau, &c.rotor_forces, &status];
    for (d, s) in w.iter_mut().zip(parts.iter().flat_map(|p| p.iter())) {
        *d = *s;
    }
    w
}
