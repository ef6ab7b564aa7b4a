//! Faults (ours; the paper has no rotor-level fault): telling that a rotor failed.
//!
//! - [`rotor_monitor`]: detection and isolation of a failed or badly degraded rotor from the
//!   residual of achieved against commanded accelerations.
//!
//! What the controller does once it knows (the rotor's effectiveness in the allocation, relaxed
//! yaw, the thrust margin) are its own hooks around the channel laws, in
//! `controller::fault_tolerance` (a private module of [`crate::controller`], documented on
//! [`crate::controller::Controller`]'s fault methods): they change the controller's state,
//! so they live with it, and this layer stays below it.

pub mod rotor_monitor;
