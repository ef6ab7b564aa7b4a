//! The control laws' building blocks, in the paper's order: what the controller
//! ([`crate::controller`]) composes into one step.
//!
//! - [`sliding`]: tracking errors and sliding surfaces (28)-(31), switching functions, the
//!   boundary-layer distance of the adaptive laws.
//! - [`virtual_control`]: (20)-(22) with a tilt limit, and the command filter that gives
//!   `phi_d_dot`, `phi_d_ddot`.
//! - [`csmc`]: the law shape of (37), shared by (70) and (94).
//! - [`adaptive`]: the adaptive type-2 fuzzy estimates (63)-(66) and laws (71), with projection.
//! - [`observer`]: the nonlinear disturbance observer (88)-(93).
//! - [`multirate`]: the multi-rate option (ours, `FIS_DIV`, off by default): the fuzzy
//!   estimates and their laws in staggered groups, one group per step.
//! - [`actuator_model`]: the controller's copy of the stated actuators (ours): the applied
//!   input the observers and adaptive laws read.
//! - [`lag_surface`]: the stated actuators' lag taken out of the surfaces the adaptive laws
//!   read (ours).
//! - [`design`]: the loop design from the vehicle's stated noise, lags and delay (ours).
//!
//! Each module opens with its equations. None of them knows the controller: what they use is below them:
//! [`crate::fuzzy`], [`crate::model`], [`crate::params`] and [`crate::trig`].

pub mod actuator_model;
pub mod adaptive;
pub mod csmc;
pub mod design;
pub mod lag_surface;
pub mod multirate;
pub mod observer;
pub mod sliding;
pub mod virtual_control;
