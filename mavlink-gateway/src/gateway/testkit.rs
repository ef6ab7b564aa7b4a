//! Test support: a mock vehicle and a ground station that speaks through the codec.

#![allow(missing_docs)]

use std::time::Duration;

use mavlink::dialects::common::*;

use super::Gateway;
use crate::codec::Codec;
use crate::mission::reference::Leg;
use crate::vehicle::{ParamInfo, RotorFailure, Target, Vehicle, VehicleError, VehicleState};

/// A vehicle that records what it is asked and moves instantly to its target.
#[derive(Debug, Default)]
pub(crate) struct Mock {
    pub(crate) st: VehicleState,
    pub(crate) gain: f32,
    pub(crate) failures: Vec<(usize, RotorFailure)>,
    pub(crate) events: Vec<String>,
}

pub(crate) const PARAMS: [ParamInfo; 2] = [
    ParamInfo {
        name: "SMC_LAM_X",
        min: 0.0,
        max: 10.0,
    },
    ParamInfo {
        name: "NDO_L",
        min: 0.0,
        max: 100.0,
    },
];

impl Vehicle for Mock {
    fn dt(&self) -> f64 {
        0.01
    }
    fn step(&mut self) {
        self.st.time += 0.01;
        if self.st.armed {
            self.st.position = self.st.target.position;
            // the ground holds it (a landing's reference ends below it)
            self.st.position[2] = self.st.position[2].max(0.0);
            self.st.on_ground = self.st.position[2] <= 0.0;
            self.st.touched_down = self.st.on_ground;
        }
    }
    fn state(&self) -> VehicleState {
        self.st
    }
    fn set_armed(&mut self, armed: bool) -> Result<(), VehicleError> {
        self.st.armed = armed;
        Ok(())
    }
    fn inject_rotor_failure(
        &mut self,
        rotor: usize,
        failure: RotorFailure,
    ) -> Result<(), VehicleError> {
        self.failures.push((rotor, failure));
        self.st.rotor_failure[rotor] = failure;
        Ok(())
    }
    fn set_target(&mut self, target: Target) -> Result<(), VehicleError> {
        self.st.target = target;
        Ok(())
    }
    fn follow(&mut self, target: Target, leg: Leg) -> Result<(), VehicleError> {
        self.st.target = Target {
            position: leg.end(),
            ..target
        };
        Ok(())
    }
    fn params(&self) -> &[ParamInfo] {
        &PARAMS
    }
    fn get_param(&self, name: &str) -> Option<f32> {
        match name {
            "SMC_LAM_X" => Some(self.gain),
            "NDO_L" => Some(5.0),
            _ => None,
        }
    }
    fn set_param(&mut self, name: &str, value: f32) -> Result<(), VehicleError> {
        if name == "SMC_LAM_X" {
            self.gain = value;
            Ok(())
        } else {
            Err(VehicleError("read-only".into()))
        }
    }
    fn take_events(&mut self) -> Vec<String> {
        std::mem::take(&mut self.events)
    }
}

pub(crate) fn mock() -> Mock {
    let mut m = Mock {
        gain: 1.5,
        ..Default::default()
    };
    m.st.on_ground = true;
    m.st.touched_down = true;
    m.st.f_max = 10.0;
    m
}

/// A ground station: encodes requests, decodes what the gateway sends.
pub(crate) struct Gcs {
    pub(crate) codec: Codec,
    pub(crate) vehicle: Codec,
}

impl Gcs {
    pub(crate) fn new(key: Option<[u8; 32]>) -> Self {
        Self {
            codec: Codec::new(255, 190, key),
            vehicle: Codec::new(254, 1, key),
        }
    }
    pub(crate) fn send(
        &mut self,
        gw: &mut Gateway,
        v: &mut Mock,
        msg: MavMessage,
    ) -> Vec<MavMessage> {
        self.send_at(gw, v, msg, Duration::ZERO)
    }
    pub(crate) fn send_at(
        &mut self,
        gw: &mut Gateway,
        v: &mut Mock,
        msg: MavMessage,
        now: Duration,
    ) -> Vec<MavMessage> {
        let bytes = self.codec.encode(&msg);
        let out = gw.handle_datagram(v, &bytes, now);
        self.decode(out)
    }
    pub(crate) fn decode(&self, frames: Vec<Vec<u8>>) -> Vec<MavMessage> {
        frames
            .iter()
            .flat_map(|f| self.vehicle.decode_datagram(f).frames)
            .map(|d| d.msg)
            .collect()
    }
}

pub(crate) fn long(cmd: MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command: cmd,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    })
}

pub(crate) fn acks(out: &[MavMessage]) -> Vec<(MavCmd, MavResult)> {
    out.iter()
        .filter_map(|m| match m {
            MavMessage::COMMAND_ACK(a) => Some((a.command, a.result)),
            _ => None,
        })
        .collect()
}

pub(crate) fn texts(out: &[MavMessage]) -> Vec<String> {
    out.iter()
        .filter_map(|m| match m {
            MavMessage::STATUSTEXT(t) => Some(t.text.to_str().unwrap_or("").to_owned()),
            _ => None,
        })
        .collect()
}

pub(crate) const ARM: MavCmd = MavCmd::MAV_CMD_COMPONENT_ARM_DISARM;
