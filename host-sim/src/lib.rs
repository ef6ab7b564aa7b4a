//! # mmuav-sim: the host simulator of the mobile-manipulator hexacopter
//!
//! Closes the loop between the flight core (`mmuav-core`, f32, exactly as on the MCU) and an f64
//! model of the hexacopter with its two-link arm.
//!
//! - [`plant`]: the f64 model (1), (5)-(14) with the typos fixed, RK4 with a held input.
//! - [`actuators`]: the command delay and the rotor and arm lags between the core and the plant.
//! - [`faults`]: the actuator faults of Table 1, rotor faults and the disturbances (103).
//! - [`scenario`]: scenario files (TOML) and the reference generator.
//! - [`sensors`]: the IMU, the position-and-heading source and the joint encoders (`[sensors]`)
//!   that the core's estimator reads.
//! - [`sim`]: the closed loop [`sim::Simulation`] (controller f32, plant f64, faults, noise).
//! - [`metrics`]: ISE/IAE/ITAE, J1/J2 (104)-(105) and `summary.json`.
//! - [`output`]: the run output files (`timeseries.csv`, `events.csv`, `summary.json`).
//! - [`plots`]: the paper's figures (PNG, SVG) drawn from the run output files.
//! - [`runner`]: whole runs of one controller or all of them.
//! - [`pil`]: processor in the loop: the firmware under QEMU computes the commands.
//! - [`loop_break`]: a gain and an extra delay per loop group between the controller and the
//!   actuators; [`margins`]: delay margins and gain ranges measured with them.
//! - [`tlog`]: a run as a MAVLink telemetry log (`--tlog`).
//! - [`campaign`]: Monte Carlo fault campaigns, their shards and merge.
//! - [`rotor_out`]: the rotor-loss campaign (each rotor off, told or detected) and its survival
//!   figures.

pub mod actuators;
pub mod campaign;
pub mod faults;
pub mod loop_break;
pub mod margins;
pub mod metrics;
pub mod output;
pub mod pil;
pub mod plant;
mod plot_style;
pub mod plots;
pub mod rotor_out;
pub mod runner;
pub mod scenario;
pub mod sensors;
pub mod sim;
pub mod tlog;
