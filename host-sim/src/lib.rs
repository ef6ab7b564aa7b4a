//! # mmuav-sim: the host simulator of the mobile-manipulator hexacopter
//!
//! Closes the loop between the flight core (`mmuav-core`, f32, exactly as on the MCU) and an f64
//! model of the hexacopter with its two-link arm.

pub mod plots;
