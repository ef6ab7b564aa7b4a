//! Failure injection: MAV_CMD_INJECT_FAILURE on a motor maps onto a rotor fault in the plant.

use mavlink::dialects::common::*;
use mavlink::MavHeader;

use super::Gateway;
use crate::vehicle::{RotorFailure, Vehicle, WRONG_EFFECTIVENESS};

impl Gateway {
    pub(super) fn inject_failure<V: Vehicle>(
        &mut self,
        v: &mut V,
        h: MavHeader,
        cmd: MavCmd,
        p: [f32; 7],
    ) {
        use MavResult::*;
        let unit = p[0] as i64;
        let kind = p[1] as i64;
        let instance = p[2];
        if unit != FailureUnit::FAILURE_UNIT_SYSTEM_MOTOR as i64 {
            return self.refuse(
                h,
                cmd,
                MAV_RESULT_UNSUPPORTED,
                format!("Failure unit {unit} unsupported"),
            );
        }
        let failure = match kind {
            k if k == FailureType::FAILURE_TYPE_OK as i64 => RotorFailure::Healthy,
            k if k == FailureType::FAILURE_TYPE_OFF as i64 => RotorFailure::Off,
            k if k == FailureType::FAILURE_TYPE_STUCK as i64 => RotorFailure::Stuck,
            k if k == FailureType::FAILURE_TYPE_WRONG as i64 => {
                RotorFailure::Scale(WRONG_EFFECTIVENESS)
            }
            _ => {
                return self.refuse(
                    h,
                    cmd,
                    MAV_RESULT_UNSUPPORTED,
                    format!("Motor failure type {kind} unsupported"),
                )
            }
        };
        if !((1.0..=6.0).contains(&instance) && instance.fract() == 0.0) {
            return self.refuse(
                h,
                cmd,
                MAV_RESULT_DENIED,
                format!("Failure: motor instance {instance} not in 1..6"),
            );
        }
        let rotor = instance as usize - 1;
        match v.inject_rotor_failure(rotor, failure) {
            Ok(()) => {
                self.ack(h, cmd, MAV_RESULT_ACCEPTED);
                self.text(
                    MavSeverity::MAV_SEVERITY_CRITICAL,
                    format!(
                        "Failure: motor {} {failure} t={:.3}s",
                        rotor + 1,
                        v.state().time
                    ),
                );
            }
            Err(e) => self.refuse(h, cmd, MAV_RESULT_FAILED, format!("Failure: {e}")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::testkit::*;
    use super::super::Gateway;
    use crate::vehicle::{RotorFailure, WRONG_EFFECTIVENESS};
    use mavlink::dialects::common::*;

    #[test]
    fn motor_failures_map_to_rotor_faults() {
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        let inj = MavCmd::MAV_CMD_INJECT_FAILURE;
        let motor = FailureUnit::FAILURE_UNIT_SYSTEM_MOTOR as u32 as f32;
        let cases = [
            (
                FailureType::FAILURE_TYPE_OFF,
                3.0,
                Some((2, RotorFailure::Off)),
            ),
            (
                FailureType::FAILURE_TYPE_STUCK,
                1.0,
                Some((0, RotorFailure::Stuck)),
            ),
            (
                FailureType::FAILURE_TYPE_WRONG,
                6.0,
                Some((5, RotorFailure::Scale(WRONG_EFFECTIVENESS))),
            ),
            (
                FailureType::FAILURE_TYPE_OK,
                3.0,
                Some((2, RotorFailure::Healthy)),
            ),
        ];
        for (kind, inst, want) in cases {
            let out = g.send(
                &mut gw,
                &mut v,
                long(inj, [motor, kind as u32 as f32, inst, 0., 0., 0., 0.]),
            );
            assert_eq!(acks(&out), vec![(inj, MavResult::MAV_RESULT_ACCEPTED)]);
            assert_eq!(v.failures.last().copied(), want);
            assert!(
                texts(&out)[0].starts_with("Failure: motor"),
                "{:?}",
                texts(&out)
            );
        }
        let n = v.failures.len();
        // Unsupported type, unsupported unit, bad instance: refused, nothing applied.
        for (p, want) in [
            (
                [motor, FailureType::FAILURE_TYPE_SLOW as u32 as f32, 1.0],
                MavResult::MAV_RESULT_UNSUPPORTED,
            ),
            ([0.0, 1.0, 1.0], MavResult::MAV_RESULT_UNSUPPORTED),
            ([motor, 1.0, 0.0], MavResult::MAV_RESULT_DENIED),
            ([motor, 1.0, 7.0], MavResult::MAV_RESULT_DENIED),
            ([motor, 1.0, f32::NAN], MavResult::MAV_RESULT_DENIED),
        ] {
            let out = g.send(
                &mut gw,
                &mut v,
                long(inj, [p[0], p[1], p[2], 0., 0., 0., 0.]),
            );
            assert_eq!(acks(&out), vec![(inj, want)]);
            assert_eq!(texts(&out).len(), 1);
        }
        assert_eq!(v.failures.len(), n);
        assert_eq!(gw.counters().refused_commands, 5);
    }
}
