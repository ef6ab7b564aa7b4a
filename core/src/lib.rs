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
//!   and the command.
//!
//! Time is passed in, never read: every stateful item takes `dt` (seconds) as an argument.
//! Logging goes through the [`log`] facade only.
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod adaptive;
pub mod allocation;
pub mod controller;
pub mod csmc;
pub mod fuzzy;
pub mod model;
pub mod observer;
pub mod params;
pub mod signals;
pub mod sliding;
pub mod virtual_control;
