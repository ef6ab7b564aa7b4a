//! Gateway settings: home, the setpoint envelope, signing, stream rates.

use crate::frames::Home;
use crate::streams::Scheduler;
use crate::vehicle::Target;

/// Where setpoints are allowed to go (z-up frame, around home).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope {
    /// Largest |x| and |y|, m.
    pub horizontal: f32,
    /// Highest altitude above home, m (the lowest is 0, the ground).
    pub max_altitude: f32,
    /// Largest |q1| and |q2|, rad.
    pub joint: f32,
}

impl Default for Envelope {
    fn default() -> Self {
        Self {
            horizontal: 100.0,
            max_altitude: 50.0,
            joint: core::f32::consts::FRAC_PI_2,
        }
    }
}

impl Envelope {
    pub(crate) fn check(&self, t: &Target) -> Result<(), String> {
        let [x, y, z] = t.position;
        let finite = t.position.iter().chain(&t.joint).all(|v| v.is_finite()) && t.yaw.is_finite();
        if !finite {
            return Err("setpoint is not finite".into());
        }
        if x.abs() > self.horizontal || y.abs() > self.horizontal {
            return Err(format!(
                "setpoint {x:.0},{y:.0} m beyond {:.0} m",
                self.horizontal
            ));
        }
        if !(0.0..=self.max_altitude).contains(&z) {
            return Err(format!(
                "altitude {z:.1} m outside 0..{:.0}",
                self.max_altitude
            ));
        }
        if t.joint.iter().any(|q| q.abs() > self.joint) {
            return Err(format!("joint target beyond {:.2} rad", self.joint));
        }
        Ok(())
    }
}

/// Gateway settings.
#[derive(Debug, Clone, Default)]
pub struct GatewayConfig {
    /// Where local (0, 0, 0) is.
    pub home: Home,
    /// Setpoint limits.
    pub envelope: Envelope,
    /// MAVLink 2 signing key.
    pub signing_key: Option<[u8; 32]>,
    /// Stream rates.
    pub scheduler: Scheduler,
}
