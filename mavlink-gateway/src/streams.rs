//! The streaming scheduler: which messages go out periodically, at what interval, and when each
//! is next due. Wall-clock time is passed in (`now`, since start); nothing here reads a clock.
//!
//! Rates are wall-clock rates, whatever the simulation speed, so a ground station sees the same
//! link load at `--speed 1` and `--speed 10`; time stamps inside the messages are simulation
//! time.

use std::time::Duration;

/// A periodic stream, named by the MAVLink message it sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stream {
    /// HEARTBEAT (0).
    Heartbeat,
    /// SYS_STATUS (1).
    SysStatus,
    /// ATTITUDE (30).
    Attitude,
    /// ATTITUDE_QUATERNION (31).
    AttitudeQuaternion,
    /// LOCAL_POSITION_NED (32).
    LocalPositionNed,
    /// GLOBAL_POSITION_INT (33).
    GlobalPositionInt,
    /// SERVO_OUTPUT_RAW (36).
    ServoOutputRaw,
    /// HOME_POSITION (242).
    HomePosition,
    /// EXTENDED_SYS_STATE (245).
    ExtendedSysState,
    /// NAMED_VALUE_FLOAT (251): the whole group of controller signals, one message per name.
    NamedValueFloat,
    /// ACTUATOR_OUTPUT_STATUS (375).
    ActuatorOutputStatus,
    /// MISSION_CURRENT (42), also sent when the current item changes.
    MissionCurrent,
    /// HIGHRES_IMU (105): the IMU sample, FRD body frame.
    HighresImu,
    /// ODOMETRY (331): the state estimate (pose in LOCAL_NED, velocity in BODY_FRD).
    Odometry,
    /// HIL_STATE_QUATERNION (115): the simulator's true state.
    HilStateQuaternion,
}

impl Stream {
    /// Every stream, in sending order.
    pub const ALL: [Stream; 15] = [
        Stream::Heartbeat,
        Stream::SysStatus,
        Stream::Attitude,
        Stream::AttitudeQuaternion,
        Stream::LocalPositionNed,
        Stream::GlobalPositionInt,
        Stream::ServoOutputRaw,
        Stream::HomePosition,
        Stream::ExtendedSysState,
        Stream::NamedValueFloat,
        Stream::ActuatorOutputStatus,
        Stream::MissionCurrent,
        Stream::HighresImu,
        Stream::Odometry,
        Stream::HilStateQuaternion,
    ];

    /// The MAVLink message id.
    pub fn message_id(self) -> u32 {
        match self {
            Self::Heartbeat => 0,
            Self::SysStatus => 1,
            Self::Attitude => 30,
            Self::AttitudeQuaternion => 31,
            Self::LocalPositionNed => 32,
            Self::GlobalPositionInt => 33,
            Self::ServoOutputRaw => 36,
            Self::HomePosition => 242,
            Self::ExtendedSysState => 245,
            Self::NamedValueFloat => 251,
            Self::ActuatorOutputStatus => 375,
            Self::MissionCurrent => 42,
            Self::HighresImu => 105,
            Self::Odometry => 331,
            Self::HilStateQuaternion => 115,
        }
    }

    /// The stream sending message `id`.
    pub fn from_message_id(id: u32) -> Option<Stream> {
        Self::ALL.into_iter().find(|s| s.message_id() == id)
    }

    /// Lower-case name, as used by `--rate NAME=HZ`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Heartbeat => "heartbeat",
            Self::SysStatus => "sys_status",
            Self::Attitude => "attitude",
            Self::AttitudeQuaternion => "attitude_quaternion",
            Self::LocalPositionNed => "local_position_ned",
            Self::GlobalPositionInt => "global_position_int",
            Self::ServoOutputRaw => "servo_output_raw",
            Self::HomePosition => "home_position",
            Self::ExtendedSysState => "extended_sys_state",
            Self::NamedValueFloat => "named_value_float",
            Self::ActuatorOutputStatus => "actuator_output_status",
            Self::MissionCurrent => "mission_current",
            Self::HighresImu => "highres_imu",
            Self::Odometry => "odometry",
            Self::HilStateQuaternion => "hil_state_quaternion",
        }
    }

    /// Default rate, Hz, like PX4 SITL's GCS link. The streams of the real vehicle as PX4's
    /// `Mavlink::configure_streams_to_default` (src/modules/mavlink/mavlink_main.cpp) sets them
    /// on its onboard link (MAVLINK_MODE_ONBOARD, the SITL's port 14540) and on USB
    /// (MAVLINK_MODE_CONFIG): HIGHRES_IMU 50 Hz, ODOMETRY 30 Hz. HIL_STATE_QUATERNION is off by
    /// default in PX4 (`mavlink stream -s HIL_STATE_QUATERNION -r N` turns it on); CHOICE: 50 Hz
    /// here, the rate of ATTITUDE, so that truth and estimate can be compared sample by sample.
    pub fn default_rate(self) -> f64 {
        match self {
            Self::Heartbeat | Self::SysStatus | Self::ExtendedSysState | Self::MissionCurrent => {
                1.0
            }
            Self::Attitude
            | Self::AttitudeQuaternion
            | Self::LocalPositionNed
            | Self::GlobalPositionInt => 50.0,
            Self::ServoOutputRaw | Self::ActuatorOutputStatus | Self::NamedValueFloat => 10.0,
            Self::HomePosition => 0.5,
            Self::HighresImu | Self::HilStateQuaternion => 50.0,
            Self::Odometry => 30.0,
        }
    }
}

/// Fastest rate any stream may be set to, Hz.
pub const MAX_RATE: f64 = 1000.0;

#[derive(Debug, Clone, Copy)]
struct Slot {
    interval: Option<Duration>,
    next: Duration,
}

/// Interval and next-due time of every stream.
#[derive(Debug, Clone)]
pub struct Scheduler {
    slots: [Slot; Stream::ALL.len()],
}

impl Default for Scheduler {
    fn default() -> Self {
        let mut s = Self {
            slots: [Slot {
                interval: None,
                next: Duration::ZERO,
            }; Stream::ALL.len()],
        };
        for st in Stream::ALL {
            s.set_rate(st, st.default_rate()).ok();
        }
        s
    }
}

fn index(s: Stream) -> usize {
    Stream::ALL.iter().position(|x| *x == s).unwrap_or(0)
}

impl Scheduler {
    /// Sets a stream's rate in Hz; 0 disables it. Refuses negative, non-finite and > [`MAX_RATE`].
    pub fn set_rate(&mut self, s: Stream, hz: f64) -> Result<(), String> {
        if !hz.is_finite() || !(0.0..=MAX_RATE).contains(&hz) {
            return Err(format!(
                "rate {hz} Hz for {} is outside [0, {MAX_RATE}]",
                s.name()
            ));
        }
        // A tiny positive rate (e.g. SET_MESSAGE_INTERVAL with interval_us = 3e38) has an
        // interval no Duration holds: refused, not a panic (found by the `gateway` fuzz target).
        let interval = if hz > 0.0 {
            Some(
                Duration::try_from_secs_f64(1.0 / hz)
                    .map_err(|_| format!("rate {hz} Hz for {}: interval too long", s.name()))?,
            )
        } else {
            None
        };
        self.slots[index(s)].interval = interval;
        Ok(())
    }

    /// MAV_CMD_SET_MESSAGE_INTERVAL semantics: `interval_us` -1 disables, 0 restores the
    /// default, > 0 sets the interval (at least 1 ms).
    pub fn set_interval_us(&mut self, s: Stream, interval_us: f32) -> Result<(), String> {
        if !interval_us.is_finite() {
            return Err("interval is not a number".into());
        }
        if interval_us == -1.0 {
            self.set_rate(s, 0.0)
        } else if interval_us == 0.0 {
            self.set_rate(s, s.default_rate())
        } else if interval_us >= 1000.0 {
            self.set_rate(s, 1e6 / f64::from(interval_us))
        } else {
            Err(format!(
                "interval {interval_us} us for {} (use -1, 0 or >= 1000)",
                s.name()
            ))
        }
    }

    /// Current rate of a stream, Hz (0 = off).
    pub fn rate(&self, s: Stream) -> f64 {
        self.slots[index(s)]
            .interval
            .map_or(0.0, |i| 1.0 / i.as_secs_f64())
    }

    /// The streams due at `now`, each advanced to its next slot. A stream that fell behind by
    /// more than one interval (a stall) skips the missed slots instead of bursting.
    pub fn due(&mut self, now: Duration) -> Vec<Stream> {
        let mut out = Vec::new();
        for (i, slot) in self.slots.iter_mut().enumerate() {
            let Some(interval) = slot.interval else {
                continue;
            };
            if now >= slot.next {
                out.push(Stream::ALL[i]);
                slot.next += interval;
                if slot.next <= now {
                    slot.next = now + interval;
                }
            }
        }
        out
    }

    /// When the next stream is due (for sleeping).
    pub fn next_due(&self) -> Option<Duration> {
        self.slots
            .iter()
            .filter(|s| s.interval.is_some())
            .map(|s| s.next)
            .min()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Streams of kind `st` sent over `ms` milliseconds, polled every millisecond.
    fn count(s: &mut Scheduler, st: Stream, ms: u64) -> usize {
        (0..ms)
            .map(|t| {
                s.due(Duration::from_millis(t))
                    .iter()
                    .filter(|x| **x == st)
                    .count()
            })
            .sum()
    }

    #[test]
    fn default_rates_hold_over_ten_seconds() {
        let mut s = Scheduler::default();
        assert_eq!(count(&mut s, Stream::Attitude, 10_000), 500);
        let mut s = Scheduler::default();
        assert_eq!(count(&mut s, Stream::Heartbeat, 10_000), 10);
    }

    #[test]
    fn message_interval_semantics() {
        let mut s = Scheduler::default();
        s.set_interval_us(Stream::Attitude, 100_000.0).unwrap();
        assert!((s.rate(Stream::Attitude) - 10.0).abs() < 1e-9);
        s.set_interval_us(Stream::Attitude, -1.0).unwrap();
        assert_eq!(s.rate(Stream::Attitude), 0.0);
        s.set_interval_us(Stream::Attitude, 0.0).unwrap();
        assert!((s.rate(Stream::Attitude) - 50.0).abs() < 1e-9);
        assert!(s.set_interval_us(Stream::Attitude, 10.0).is_err());
        assert!(s.set_interval_us(Stream::Attitude, f32::NAN).is_err());
        assert!(s.set_rate(Stream::Attitude, -3.0).is_err());
        assert!(s.set_rate(Stream::Attitude, 1e9).is_err());
        // regression (fuzz/gateway): an interval longer than any Duration is refused, the old
        // rate kept, no panic
        s.set_interval_us(Stream::Attitude, 100_000.0).unwrap();
        assert!(s.set_interval_us(Stream::Attitude, f32::MAX).is_err());
        assert!(s.set_rate(Stream::Attitude, 1e-300).is_err());
        assert!((s.rate(Stream::Attitude) - 10.0).abs() < 1e-9);
    }

    #[test]
    fn a_stall_does_not_burst() {
        let mut s = Scheduler::default();
        s.due(Duration::ZERO);
        let after = s.due(Duration::from_secs(5));
        assert_eq!(after.iter().filter(|x| **x == Stream::Attitude).count(), 1);
        assert!(s.next_due().unwrap() > Duration::from_secs(5));
    }

    #[test]
    fn ids_round_trip() {
        for st in Stream::ALL {
            assert_eq!(Stream::from_message_id(st.message_id()), Some(st));
        }
        assert_eq!(Stream::from_message_id(148), None);
    }
}
