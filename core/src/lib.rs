//! # mmuav-core: the flight controller of a hexacopter carrying a two-link arm
//!
//! This crate is the part of mmuav that runs on the flight microcontroller. It is `no_std`,
//! allocates nothing, computes in `f32` (the FPU precision of a Cortex-M4F/M7) and does the same
//! work at every step, so its cost can be budgeted. The simulator (`mmuav-sim`), the MAVLink
//! gateway (`mmuav-gateway`), the benchmarks and the MCU firmware all call this same code.
//!
//! It implements the adaptive interval type-2 fuzzy sliding-mode controller with a nonlinear
//! disturbance observer of the paper (PT2FASMC), its conventional sliding-mode baseline (CSMC),
//! and the rotor allocation of the hexacopter. The modules follow the paper:
//!
//! - [`fuzzy`]: interval type-2 fuzzy sets (46), grid rule bases and firing intervals (47)-(48),
//!   and type reduction (50)-(57): the paper's Karnik–Mendel listing, enhanced KM and an exact
//!   fixed-cost method, all to the same answer.
//! - [`signals`]: what goes in and out of one control step: the measured state (16), the reference,
//!   and the command ([`signals::Command`], [`signals::Status`], [`signals::Diagnostics`]).
//! - [`params`]: Table 3 ([`params::PhysicalParams`]), Table 4 ([`params::Gains`]) and every
//!   value the paper omits, in one place, each reachable by a short name ([`params::PARAMS`]).
//! - [`model`]: the nominal model (1)/(23) with (5), (7)-(14), typos fixed as the plant fixes them.
//! - [`allocation`]: `U1..U4 -> F1..F6`, the inverse of (6) with bounds, priorities and failed
//!   rotors.
//! - [`trig`]: `sin`/`cos` in `f32` arithmetic with a tested ulp bound (libm's f32 routines
//!   compute in f64, which a Cortex-M4F does in software).
//! - [`control`]: the laws' building blocks, one module per concept:
//!   [`control::sliding`] (28)-(31), [`control::virtual_control`] (20)-(22),
//!   [`control::csmc`] (37), [`control::adaptive`] (63)-(66) and (71),
//!   [`control::observer`] (88)-(93), [`control::multirate`] (ours: the fuzzy systems in
//!   staggered groups) and [`control::design`] (ours: the loop design from the vehicle's stated
//!   noise, lags and delay).
//! - [`fault`]: [`fault::rotor_monitor`], detection and isolation of a failed or badly degraded
//!   rotor from the residual of achieved against commanded accelerations (ours).
//! - [`controller`]: [`controller::Controller`], one `step(dt, &Measurement, &Reference) ->
//!   Command` for every [`variant::Variant`]: CSMC (37) with Theorem-1 or Table 4 gains, CSMC plus
//!   the observer, adaptive type-2 (70), PT2FASMC (94) and its type-1 and uncertain-std ablations;
//!   with its fault-tolerance hooks (a rotor out: allocation, relaxed yaw, thrust margin).
//! - [`variant`]: the variants by name.
//! - [`estimation`]: the state estimator (ours): IMU, position fixes and joint encoders in,
//!   the [`signals::Measurement`] of the controller out.
//!
//! The layers, lowest first: `math`, [`trig`], [`signals`], [`variant`]; [`fuzzy`];
//! [`params`]; [`model`], [`allocation`]; [`control`] and [`estimation`]; [`fault`] (its
//! residual is an observer of [`control`]'s kind); [`controller`] on top. A module uses only
//! modules below it: no import circles.
//!
//! ```
//! use mmuav_core::controller::{Controller, ControllerConfig, Variant};
//! use mmuav_core::signals::{Measurement, Reference};
//! let mut c = Controller::new(Variant::Pt2fasmc, &ControllerConfig::default())?;
//! let m = Measurement { position: [0.0, 0.0, 1.0], ..Measurement::default() };
//! let r = Reference { position: [0.0, 0.0, 1.0], ..Reference::default() };
//! let cmd = c.step(0.001, &m, &r);
//! assert!(cmd.status.is_ok());
//! assert!((cmd.u[3] - 3.62 * 9.81).abs() < 1e-3); // hover thrust
//! # Ok::<(), mmuav_core::controller::ConfigError>(())
//! ```
//!
//! Time is passed in, never read: every stateful item takes `dt` (seconds) as an argument.
//! Logging goes through the [`log`] facade only.
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod allocation;
pub mod control;
pub mod controller;
pub mod estimation;
pub mod fault;
pub mod fuzzy;
mod math;
pub mod model;
pub mod params;
pub mod signals;
pub mod trig;
pub mod variant;
