//! `mmuav`: the workspace facade. It owns the end-to-end tests in `tests/` and the host
//! benchmarks in `benches/`, and re-exports the flight core and the simulator so both can be
//! reached from one place.
//!
//! - [`core`] (`mmuav-core`): the `no_std` flight controller (fuzzy engine, controllers,
//!   disturbance observer, rotor allocation).
//! - [`sim`] (`mmuav-sim`): the host simulator of the hexacopter with its two-link arm.

pub use mmuav_core as core;
pub use mmuav_sim as sim;
