//! Frame conversions between the simulator and MAVLink.
//!
//! The simulator (and the paper's model (1)) uses an inertial frame with **z up** (gravity along
//! -z) and a body frame whose z axis is the thrust direction. MAVLink's local frame is **NED**
//! (x north, y east, z down) with an FRD body frame. We map one onto the other by a rotation of
//! pi about the x axis, the same on both frames:
//!
//! - position and velocity: `(N, E, D) = (x, -y, -z)`;
//! - Euler angles (ZYX, roll-pitch-yaw): `(roll, pitch, yaw)_NED = (phi, -theta, -psi)`, because
//!   `Rx(pi) Rz(psi) Ry(theta) Rx(phi) Rx(pi) = Rz(-psi) Ry(-theta) Rx(phi)`;
//! - Euler rates the same way, then to FRD body rates `p, q, r` by the usual kinematics.
//!
//! So a vehicle at `z = 2 m` reports `LOCAL_POSITION_NED.z = -2`, and a setpoint with
//! `z = -2` (NED) asks for 2 m of altitude.

/// Mean Earth radius used for the flat-Earth GLOBAL_POSITION_INT conversion, m.
pub const EARTH_RADIUS: f64 = 6_371_000.0;

/// z-up inertial vector to NED.
pub fn to_ned(v: [f32; 3]) -> [f32; 3] {
    [v[0], -v[1], -v[2]]
}

/// NED vector to the z-up inertial frame (the map is its own inverse).
pub fn from_ned(v: [f32; 3]) -> [f32; 3] {
    to_ned(v)
}

/// z-up Euler angles (or Euler-angle rates) to NED/FRD ones.
pub fn euler_to_ned(e: [f32; 3]) -> [f32; 3] {
    [e[0], -e[1], -e[2]]
}

/// A NED yaw to the simulator's `psi`.
pub fn yaw_from_ned(yaw: f32) -> f32 {
    -yaw
}

/// Body rates `[p, q, r]` from Euler angles and their rates (same frame).
pub fn body_rates(euler: [f32; 3], rates: [f32; 3]) -> [f32; 3] {
    let (sphi, cphi) = euler[0].sin_cos();
    let (sth, cth) = euler[1].sin_cos();
    let [dphi, dth, dpsi] = rates;
    [
        dphi - dpsi * sth,
        dth * cphi + dpsi * sphi * cth,
        -dth * sphi + dpsi * cphi * cth,
    ]
}

/// A body vector of the simulator's body frame (x forward, y left, z along the thrust) in FRD:
/// the same rotation of pi about x, `(x, -y, -z)`.
pub fn body_to_frd(v: [f32; 3]) -> [f32; 3] {
    [v[0], -v[1], -v[2]]
}

/// A vector of the local frame into the body frame of ZYX Euler angles `[roll, pitch, yaw]`
/// (same convention on both sides: NED to FRD with NED angles): `R^T v`, `R = Rz Ry Rx`.
pub fn to_body(euler: [f32; 3], v: [f32; 3]) -> [f32; 3] {
    let (sr, cr) = euler[0].sin_cos();
    let (sp, cp) = euler[1].sin_cos();
    let (sy, cy) = euler[2].sin_cos();
    let r = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ];
    [0, 1, 2].map(|j| r[0][j] * v[0] + r[1][j] * v[1] + r[2][j] * v[2])
}

/// Quaternion `[w, x, y, z]` of ZYX Euler angles `[roll, pitch, yaw]`.
pub fn quaternion(euler: [f32; 3]) -> [f32; 4] {
    let (sr, cr) = (euler[0] * 0.5).sin_cos();
    let (sp, cp) = (euler[1] * 0.5).sin_cos();
    let (sy, cy) = (euler[2] * 0.5).sin_cos();
    [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]
}

/// Wraps an angle to `(-pi, pi]`.
pub fn wrap_pi(a: f32) -> f32 {
    let two_pi = core::f32::consts::TAU;
    let mut w = a % two_pi;
    if w > core::f32::consts::PI {
        w -= two_pi;
    } else if w <= -core::f32::consts::PI {
        w += two_pi;
    }
    w
}

/// The home position: where local `(0, 0, 0)` is on the Earth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Home {
    /// Latitude, degrees.
    pub lat: f64,
    /// Longitude, degrees.
    pub lon: f64,
    /// Altitude above mean sea level, m.
    pub alt: f64,
}

impl Default for Home {
    /// PX4 SITL's default home (Zurich, 488 m AMSL).
    fn default() -> Self {
        Self {
            lat: 47.397742,
            lon: 8.545594,
            alt: 488.0,
        }
    }
}

impl Home {
    /// Parses `LAT,LON,ALT` (degrees, degrees, m).
    pub fn parse(s: &str) -> Result<Self, String> {
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        if parts.len() != 3 {
            return Err(format!("home `{s}`: expected LAT,LON,ALT"));
        }
        let num = |i: usize, what: &str| -> Result<f64, String> {
            parts[i]
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("home `{s}`: {what} `{}` is not a number", parts[i]))
        };
        let home = Self {
            lat: num(0, "latitude")?,
            lon: num(1, "longitude")?,
            alt: num(2, "altitude")?,
        };
        if !(-89.0..=89.0).contains(&home.lat) || !(-180.0..=180.0).contains(&home.lon) {
            return Err(format!(
                "home `{s}`: latitude must be in [-89, 89] and longitude in [-180, 180] degrees"
            ));
        }
        Ok(home)
    }

    /// North and east offsets from home of a latitude and longitude (degrees), m, flat Earth
    /// (the inverse of [`Home::global`] in the horizontal).
    pub fn local(&self, lat: f64, lon: f64) -> [f32; 2] {
        let n = (lat - self.lat).to_radians() * EARTH_RADIUS;
        let e = (lon - self.lon).to_radians() * EARTH_RADIUS * self.lat.to_radians().cos();
        [n as f32, e as f32]
    }

    /// Latitude and longitude (degE7) and AMSL altitude (mm) of a NED offset from home.
    pub fn global(&self, ned: [f32; 3]) -> (i32, i32, i32) {
        let dlat = f64::from(ned[0]) / EARTH_RADIUS;
        let dlon = f64::from(ned[1]) / (EARTH_RADIUS * self.lat.to_radians().cos());
        let lat = self.lat + dlat.to_degrees();
        let lon = self.lon + dlon.to_degrees();
        let alt = self.alt - f64::from(ned[2]);
        (
            (lat * 1e7).round() as i32,
            (lon * 1e7).round() as i32,
            (alt * 1e3).round() as i32,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rotation matrix of ZYX Euler angles, rows.
    fn rot(e: [f32; 3]) -> [[f32; 3]; 3] {
        let (sr, cr) = e[0].sin_cos();
        let (sp, cp) = e[1].sin_cos();
        let (sy, cy) = e[2].sin_cos();
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    }

    #[test]
    fn euler_map_is_the_pi_rotation_about_x() {
        // Rx(pi) R(e) Rx(pi) must equal R(euler_to_ned(e)).
        let e = [0.3, -0.2, 1.1];
        let r = rot(e);
        let flip = [1.0f32, -1.0, -1.0];
        let n = rot(euler_to_ned(e));
        for i in 0..3 {
            for j in 0..3 {
                assert!((flip[i] * r[i][j] * flip[j] - n[i][j]).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn altitude_is_minus_ned_z() {
        assert_eq!(to_ned([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0]);
        assert_eq!(from_ned(to_ned([1.0, 2.0, 3.0])), [1.0, 2.0, 3.0]);
        let home = Home::default();
        let (_, _, alt) = home.global([0.0, 0.0, -2.0]);
        assert_eq!(alt, 490_000);
    }

    #[test]
    fn quaternion_is_unit_and_matches_yaw() {
        let q = quaternion([0.0, 0.0, 1.0]);
        assert!((q[0] - 0.5f32.cos()).abs() < 1e-6 && (q[3] - 0.5f32.sin()).abs() < 1e-6);
        let q = quaternion([0.4, -0.3, 2.0]);
        let n: f32 = q.iter().map(|v| v * v).sum();
        assert!((n - 1.0).abs() < 1e-6);
    }

    #[test]
    fn body_vectors_map_like_the_local_ones() {
        // R_ned(e_ned) body_to_frd(b) = to_ned(R(e) b): the same vector seen in both frames.
        let e = [0.3f32, -0.2, 1.1];
        let b = [0.5f32, -1.0, 9.0];
        let r = rot(e);
        let local: [f32; 3] = [0, 1, 2].map(|i| (0..3).map(|j| r[i][j] * b[j]).sum());
        let rn = rot(euler_to_ned(e));
        let f = body_to_frd(b);
        let ned: [f32; 3] = [0, 1, 2].map(|i| (0..3).map(|j| rn[i][j] * f[j]).sum());
        let want = to_ned(local);
        for i in 0..3 {
            assert!((ned[i] - want[i]).abs() < 1e-5, "{ned:?} {want:?}");
        }
        // to_body inverts R.
        let back = to_body(euler_to_ned(e), ned);
        for i in 0..3 {
            assert!((back[i] - f[i]).abs() < 1e-5, "{back:?} {f:?}");
        }
    }

    #[test]
    fn body_rates_level_equal_euler_rates() {
        assert_eq!(body_rates([0.0; 3], [0.1, 0.2, 0.3]), [0.1, 0.2, 0.3]);
    }

    #[test]
    fn wrap_and_home_parse() {
        assert!((wrap_pi(3.0 * core::f32::consts::PI) - core::f32::consts::PI).abs() < 1e-5);
        assert!(Home::parse("47.1,8.2,400").is_ok());
        assert!(Home::parse("47.1,8.2").is_err());
        assert!(Home::parse("nan,8,1").is_err());
        assert!(Home::parse("95,8,1").is_err());
    }
}
