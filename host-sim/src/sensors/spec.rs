//! The `[sensors]` section of a scenario file: which sensors the controller's estimator reads,
//! their error models and their seed. Every default names its source (`CHOICE:`).
//!
//! ```toml
//! [sensors]
//! model = "real"          # or "true_state": the controller reads the true state plus [noise]
//! seed = 1
//! [sensors.imu]           # PX4's Gazebo Classic iris IMU unless set
//! gyro_noise_density = 1.8665e-4
//! [sensors.fix]
//! source = "mocap"        # or "rtk_gnss"; any field below overrides the source's value
//! latency_s = 0.005
//! outages = [[20.0, 22.0]]
//! [sensors.encoders]
//! bits = 14
//! ```

use mmuav_core::estimation::EstimatorConfig;
use serde::{Deserialize, Serialize};

/// What the controller reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorModel {
    /// The real vehicle: IMU, position fixes and encoders ([`super::Sensors`]) into the core's
    /// estimator (`mmuav_core::estimation`). The default of every file without `[sensors]`.
    #[default]
    Real,
    /// The true state with the scenario's `[noise]` white noise added (the paper's setting and
    /// the project's figures before issue 17): not a sensor model, an idealisation.
    TrueState,
}

/// The IMU's error model (per axis; white noise, bias random walk, turn-on bias), sampled at
/// the control rate. Discrete white-noise sigma = density * sqrt(rate).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuSpec {
    /// Gyro white-noise density, rad/s/sqrt(Hz).
    pub gyro_noise_density: f64,
    /// Gyro bias random walk, rad/s^2/sqrt(Hz) (rad/s per sqrt(s)).
    pub gyro_bias_random_walk: f64,
    /// Gyro turn-on bias, standard deviation per axis, rad/s.
    pub gyro_turn_on_bias: f64,
    /// Accelerometer white-noise density, m/s^2/sqrt(Hz).
    pub accel_noise_density: f64,
    /// Accelerometer bias random walk, m/s^3/sqrt(Hz).
    pub accel_bias_random_walk: f64,
    /// Accelerometer turn-on bias, standard deviation per axis, m/s^2.
    pub accel_turn_on_bias: f64,
}

impl Default for ImuSpec {
    /// CHOICE: PX4's Gazebo Classic iris IMU (PX4-SITL_gazebo-classic, models/iris/iris.sdf.jinja,
    /// `gazebo_imu_plugin`): gyroscopeNoiseDensity 1.8665e-4, gyroscopeRandomWalk 3.8785e-5,
    /// gyroscopeTurnOnBiasSigma 0.0087; accelerometerNoiseDensity 1.86e-3,
    /// accelerometerRandomWalk 6.0e-3, accelerometerTurnOnBiasSigma 0.196.
    fn default() -> Self {
        Self {
            gyro_noise_density: 1.8665e-4,
            gyro_bias_random_walk: 3.8785e-5,
            gyro_turn_on_bias: 0.0087,
            accel_noise_density: 1.86e-3,
            accel_bias_random_walk: 6.0e-3,
            accel_turn_on_bias: 0.196,
        }
    }
}

/// A named position-and-heading source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FixSource {
    /// Indoor motion capture (the setting of aerial-manipulation experiments).
    #[default]
    Mocap,
    /// Outdoor RTK GNSS with a dual-antenna heading.
    RtkGnss,
}

/// The resolved parameters of the fix source.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FixParams {
    /// Fixes per second, Hz.
    pub rate_hz: f64,
    /// A fix measured at `t` arrives at `t + latency_s`, s.
    pub latency_s: f64,
    /// Horizontal position noise, standard deviation per axis, m.
    pub position_std_m: f64,
    /// Vertical position noise, standard deviation, m.
    pub vertical_std_m: f64,
    /// Heading noise, standard deviation, rad; `None`: the source gives no heading.
    pub yaw_std_rad: Option<f64>,
}

impl FixSource {
    /// The source's parameters.
    pub fn params(self) -> FixParams {
        match self {
            // CHOICE: motion capture (Vicon / OptiTrack class) streamed at 100 Hz, the rate of
            // PX4's motion-capture guide (ROS vrpn/mocap at 100 Hz); a few ms of latency (5 ms);
            // 1 mm and 2 mrad, the values of scenarios/scenario2-noise-mocap.toml (sub-mm
            // marker precision rounded up, marker-based attitude).
            FixSource::Mocap => FixParams {
                rate_hz: 100.0,
                latency_s: 0.005,
                position_std_m: 0.001,
                vertical_std_m: 0.001,
                yaw_std_rad: Some(0.002),
            },
            // CHOICE: RTK GNSS at 10 Hz (u-blox ZED-F9P RTK navigation rate, issue 17: 5-10 Hz);
            // 0.12 s latency (the Gazebo Classic GPS plugin's delay, PX4 EKF2_GPS_DELAY default
            // 110 ms); 0.01 m horizontal / 0.02 m vertical (ZED-F9P RTK: 0.01 m + 1 ppm CEP
            // horizontal, about twice that vertical); heading from a dual-antenna moving base,
            // 0.4 deg at a 1 m baseline (u-blox ZED-F9P moving-base data sheet) = 7 mrad.
            FixSource::RtkGnss => FixParams {
                rate_hz: 10.0,
                latency_s: 0.12,
                position_std_m: 0.01,
                vertical_std_m: 0.02,
                yaw_std_rad: Some(0.007),
            },
        }
    }
}

/// The `[sensors.fix]` table: a source and optional overrides of its parameters.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FixSpec {
    /// The source whose parameters are the defaults.
    pub source: FixSource,
    /// Overrides [`FixParams::rate_hz`].
    pub rate_hz: Option<f64>,
    /// Overrides [`FixParams::latency_s`].
    pub latency_s: Option<f64>,
    /// Overrides [`FixParams::position_std_m`].
    pub position_std_m: Option<f64>,
    /// Overrides [`FixParams::vertical_std_m`].
    pub vertical_std_m: Option<f64>,
    /// Overrides [`FixParams::yaw_std_rad`]; a negative value: no heading.
    pub yaw_std_rad: Option<f64>,
    /// Intervals `[start_s, end_s]` without fixes (the source lost), s.
    pub outages: Vec<[f64; 2]>,
}

impl FixSpec {
    /// The source's parameters with the overrides applied.
    pub fn params(&self) -> FixParams {
        let mut p = self.source.params();
        if let Some(v) = self.rate_hz {
            p.rate_hz = v;
        }
        if let Some(v) = self.latency_s {
            p.latency_s = v;
        }
        if let Some(v) = self.position_std_m {
            p.position_std_m = v;
        }
        if let Some(v) = self.vertical_std_m {
            p.vertical_std_m = v;
        }
        if let Some(v) = self.yaw_std_rad {
            p.yaw_std_rad = if v < 0.0 { None } else { Some(v) };
        }
        p
    }
}

/// The joint encoders.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EncoderSpec {
    /// Resolution, bits per turn: readings are quantised to `2 pi / 2^bits`.
    pub bits: u32,
    /// White noise added before quantisation, standard deviation, rad.
    pub noise_rad: f64,
}

impl Default for EncoderSpec {
    /// CHOICE: 14 bits, the ams AS5047P absolute magnetic encoder (0.022 deg per count), a
    /// usual joint encoder of small arms; no noise beyond the quantisation.
    fn default() -> Self {
        Self {
            bits: 14,
            noise_rad: 0.0,
        }
    }
}

/// The `[sensors]` section.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorsSpec {
    /// Real sensors, or the true state with `[noise]`.
    pub model: SensorModel,
    /// Seed of the sensors' ChaCha8 generator (independent of `[noise] seed`).
    pub seed: u64,
    /// The IMU.
    pub imu: ImuSpec,
    /// The position-and-heading source.
    pub fix: FixSpec,
    /// The joint encoders.
    pub encoders: EncoderSpec,
}

fn non_negative(key: &str, v: f64) -> Result<(), String> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(format!("{key}: must be finite and >= 0 (got {v})"))
    }
}

fn positive(key: &str, v: f64) -> Result<(), String> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(format!("{key}: must be finite and > 0 (got {v})"))
    }
}

impl SensorsSpec {
    /// The `[sensors]` section of a TOML document (`mmuav-gateway sitl --sensors FILE`, a
    /// campaign's override): other sections are ignored, so a whole scenario file serves too.
    /// A document without `[sensors]`, a misspelt key or a bad value (checked against the
    /// control rate `control_hz`) is an error naming it.
    pub fn from_toml_section(text: &str, control_hz: f64) -> Result<SensorsSpec, String> {
        let doc: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
        let section = doc
            .get("sensors")
            .ok_or_else(|| "no [sensors] section".to_string())?
            .clone();
        let spec: SensorsSpec = section
            .try_into()
            .map_err(|e: toml::de::Error| format!("[sensors]: {}", e.message()))?;
        spec.validate(control_hz)?;
        Ok(spec)
    }

    /// Checks every value against the control rate `control_hz`; the error names the key
    /// (`sensors.fix.latency_s: ...`).
    pub fn validate(&self, control_hz: f64) -> Result<(), String> {
        let i = &self.imu;
        non_negative("sensors.imu.gyro_noise_density", i.gyro_noise_density)?;
        non_negative("sensors.imu.gyro_bias_random_walk", i.gyro_bias_random_walk)?;
        non_negative("sensors.imu.gyro_turn_on_bias", i.gyro_turn_on_bias)?;
        non_negative("sensors.imu.accel_noise_density", i.accel_noise_density)?;
        non_negative(
            "sensors.imu.accel_bias_random_walk",
            i.accel_bias_random_walk,
        )?;
        non_negative("sensors.imu.accel_turn_on_bias", i.accel_turn_on_bias)?;
        let f = self.fix.params();
        positive("sensors.fix.rate_hz", f.rate_hz)?;
        if f.rate_hz > control_hz {
            return Err(format!(
                "sensors.fix.rate_hz: at most the control rate {control_hz} Hz (got {})",
                f.rate_hz
            ));
        }
        non_negative("sensors.fix.latency_s", f.latency_s)?;
        let max = f64::from(mmuav_core::estimation::MAX_FUSION_DELAY_S);
        if f.latency_s > max {
            return Err(format!(
                "sensors.fix.latency_s: at most {max} s, the estimator's fusion buffer (got {})",
                f.latency_s
            ));
        }
        positive("sensors.fix.position_std_m", f.position_std_m)?;
        positive("sensors.fix.vertical_std_m", f.vertical_std_m)?;
        // the estimator (f32) must be able to hold what these values give it: the fix noise,
        // the fix timeout 5 / rate_hz
        for (key, v) in [
            ("sensors.fix.position_std_m", f.position_std_m),
            ("sensors.fix.vertical_std_m", f.vertical_std_m),
            ("sensors.fix.rate_hz", 5.0 / f.rate_hz),
        ] {
            let x = v as f32;
            if !(x.is_finite() && x > 0.0) {
                return Err(format!(
                    "{key}: outside what the estimator's f32 settings hold (got {}, giving {v:e})",
                    if key.ends_with("rate_hz") {
                        f.rate_hz
                    } else {
                        v
                    }
                ));
            }
        }
        if let Some(y) = self.fix.yaw_std_rad {
            if !y.is_finite() {
                return Err(format!("sensors.fix.yaw_std_rad: must be finite (got {y})"));
            }
        }
        if let Some(y) = f.yaw_std_rad {
            positive("sensors.fix.yaw_std_rad", y)?;
        }
        for (k, o) in self.fix.outages.iter().enumerate() {
            let key = format!("sensors.fix.outages[{k}]");
            if !(o[0].is_finite() && o[1].is_finite() && o[0] >= 0.0 && o[1] > o[0]) {
                return Err(format!(
                    "{key}: must be [start_s, end_s] with 0 <= start < end (got {o:?})"
                ));
            }
        }
        if !(4..=24).contains(&self.encoders.bits) {
            return Err(format!(
                "sensors.encoders.bits: must be in 4..=24 (got {})",
                self.encoders.bits
            ));
        }
        non_negative("sensors.encoders.noise_rad", self.encoders.noise_rad)?;
        Ok(())
    }

    /// The estimator's settings for these sensors: the core's defaults with the fix source's
    /// noise, latency (the fusion horizon), timeout and heading gain, and the gravity `g`.
    ///
    /// - `fix_position_std_m`: the larger of the horizontal and vertical standard deviations;
    /// - `fusion_delay_s`: the source's latency;
    /// - `fix_timeout_s`: 0.5 s or five fix periods, whichever is longer;
    /// - `heading_gain`: the steady-state Kalman gain `N / (sigma_psi sqrt(T))` of a heading
    ///   driven by the gyro's white noise `N` and observed every `T = 1 / rate_hz` with
    ///   `sigma_psi` (see `EstimatorConfig::heading_gain`), limited to `[0.05, 5]` rad/s;
    /// - `gyro_noise_density`: at least the IMU's.
    pub fn estimator_config(&self, g: f64) -> EstimatorConfig {
        let f = self.fix.params();
        let mut c = EstimatorConfig {
            gravity: g as f32,
            ..EstimatorConfig::default()
        };
        c.fix_position_std_m = f.position_std_m.max(f.vertical_std_m) as f32;
        c.fusion_delay_s = f.latency_s as f32;
        c.fix_timeout_s = (0.5f64).max(5.0 / f.rate_hz) as f32;
        if let Some(sy) = f.yaw_std_rad {
            let k = self.imu.gyro_noise_density / (sy * (1.0 / f.rate_hz).sqrt());
            c.heading_gain = k.clamp(0.05, 5.0) as f32;
        }
        c.gyro_noise_density = c.gyro_noise_density.max(self.imu.gyro_noise_density as f32);
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<SensorsSpec, String> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct W {
            sensors: SensorsSpec,
        }
        toml::from_str::<W>(text)
            .map(|w| w.sensors)
            .map_err(|e| e.to_string())
    }

    #[test]
    fn defaults_are_the_real_vehicle_with_mocap() {
        let s = SensorsSpec::default();
        assert_eq!(s.model, SensorModel::Real);
        assert_eq!(s.fix.params(), FixSource::Mocap.params());
        assert_eq!(s.validate(1000.0), Ok(()));
        let c = s.estimator_config(9.81);
        assert_eq!(c.validate(), Ok(()));
        assert!((c.heading_gain - 0.933).abs() < 0.01, "{}", c.heading_gain);
    }

    #[test]
    fn presets_and_overrides() {
        let s = parse("[sensors]\nseed = 3\n[sensors.fix]\nsource = \"rtk_gnss\"\nrate_hz = 5.0\n")
            .unwrap();
        let p = s.fix.params();
        assert_eq!((p.rate_hz, p.latency_s), (5.0, 0.12));
        assert_eq!(s.validate(1000.0), Ok(()));
        let c = s.estimator_config(9.81);
        assert_eq!(c.fusion_delay_s, 0.12);
        assert_eq!(c.fix_timeout_s, 1.0);
        let s = parse("[sensors]\nmodel = \"true_state\"\n").unwrap();
        assert_eq!(s.model, SensorModel::TrueState);
    }

    #[test]
    fn bad_values_are_named() {
        let e = parse("[sensors]\nsede = 3\n").unwrap_err();
        assert!(e.contains("sede"), "{e}");
        let e = parse("[sensors.imu]\ngyro_noise = 1.0\n").unwrap_err();
        assert!(e.contains("gyro_noise"), "{e}");
        let e = parse("[sensors.fix]\nsource = \"sonar\"\n").unwrap_err();
        assert!(e.contains("sonar") || e.contains("source"), "{e}");
        let bad = |t: &str, key: &str| {
            let e = parse(t).unwrap().validate(1000.0).unwrap_err();
            assert!(e.starts_with(key), "{e}");
        };
        bad(
            "[sensors.imu]\ngyro_noise_density = -1.0\n",
            "sensors.imu.gyro_noise_density",
        );
        bad("[sensors.fix]\nlatency_s = 1.0\n", "sensors.fix.latency_s");
        bad("[sensors.fix]\nrate_hz = 2000.0\n", "sensors.fix.rate_hz");
        // values the estimator's f32 settings cannot hold are named by their key
        bad("[sensors.fix]\nrate_hz = 5e-324\n", "sensors.fix.rate_hz");
        bad(
            "[sensors.fix]\nvertical_std_m = 1e308\n",
            "sensors.fix.vertical_std_m",
        );
        bad(
            "[sensors.fix]\nposition_std_m = 1e-50\n",
            "sensors.fix.position_std_m",
        );
        bad(
            "[sensors.fix]\noutages = [[3.0, 2.0]]\n",
            "sensors.fix.outages[0]",
        );
        bad("[sensors.encoders]\nbits = 40\n", "sensors.encoders.bits");
    }

    #[test]
    fn a_sensors_section_from_any_document() {
        let text = "name = \"x\"\n[plant]\nm = 1.0\n[sensors.fix]\nsource = \"rtk_gnss\"\n";
        let s = SensorsSpec::from_toml_section(text, 1000.0).unwrap();
        assert_eq!(s.fix.params(), FixSource::RtkGnss.params());
        let e = SensorsSpec::from_toml_section("[plant]\nm = 1.0\n", 1000.0).unwrap_err();
        assert!(e.contains("no [sensors]"), "{e}");
        let e = SensorsSpec::from_toml_section("[sensors]\nsede = 1\n", 1000.0).unwrap_err();
        assert!(e.contains("sede"), "{e}");
        let e = SensorsSpec::from_toml_section("[sensors.fix]\nlatency_s = -1.0\n", 1000.0)
            .unwrap_err();
        assert!(e.contains("sensors.fix.latency_s"), "{e}");
        assert!(SensorsSpec::from_toml_section("[sensors", 1000.0).is_err());
    }
}
