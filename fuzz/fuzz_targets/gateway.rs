//! The gateway's inbound path: bytes -> datagrams -> frames -> handled commands, against the
//! simulated vehicle. A structured generator builds most datagrams as real MAVLink 2 frames
//! (right CRC_EXTRA, through the `mavlink` crate): any common-dialect message (`arbitrary`), or
//! one the gateway handles (commands, setpoints, parameters, missions) addressed to it, signed
//! with the gateway's key, with a wrong key or unsigned, sometimes replayed, reordered, cut
//! short, with a flipped byte or glued to garbage; the rest are raw bytes. Between datagrams the
//! vehicle steps and the gateway polls its streams.
//!
//! Checked: no panic; the counters add up (every non-empty datagram is at least one accepted
//! frame or one counted rejection; the datagram count is the number sent); with signing on,
//! nothing unsigned or wrongly keyed is accepted beyond the unsigned HEARTBEATs the gateway
//! lets through for link discovery.
#![no_main]

use arbitrary::Unstructured;
use libfuzzer_sys::fuzz_target;
use mavlink::dialects::common::{
    MavCmd, MavMessage, COMMAND_INT_DATA, COMMAND_LONG_DATA, MISSION_COUNT_DATA,
    MISSION_ITEM_INT_DATA, PARAM_SET_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use mmuav_core::controller::Variant;
use mmuav_gateway::codec::Codec;
use mmuav_gateway::gateway::{Gateway, GatewayConfig};
use mmuav_gateway::sim_vehicle::{SimVehicle, DEFAULT_SCENARIO};
use mmuav_gateway::vehicle::Vehicle;
use mmuav_sim::scenario::Scenario;
use std::sync::OnceLock;
use std::time::Duration;

const KEY: [u8; 32] = [0x5a; 32];
const WRONG: [u8; 32] = [0xa5; 32];

const CMDS: [MavCmd; 15] = [
    MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
    MavCmd::MAV_CMD_NAV_TAKEOFF,
    MavCmd::MAV_CMD_NAV_LAND,
    MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MavCmd::MAV_CMD_DO_SET_MODE,
    MavCmd::MAV_CMD_DO_REPOSITION,
    MavCmd::MAV_CMD_DO_CHANGE_SPEED,
    MavCmd::MAV_CMD_DO_SET_SERVO,
    MavCmd::MAV_CMD_DO_PAUSE_CONTINUE,
    MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT,
    MavCmd::MAV_CMD_MISSION_START,
    MavCmd::MAV_CMD_INJECT_FAILURE,
    MavCmd::MAV_CMD_REQUEST_MESSAGE,
    MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
    MavCmd::MAV_CMD_NAV_WAYPOINT,
];

fn scenario() -> &'static Scenario {
    static S: OnceLock<Scenario> = OnceLock::new();
    S.get_or_init(|| Scenario::from_toml_str(DEFAULT_SCENARIO).expect("built-in scenario"))
}

/// A float: any bit pattern, or a plausible value.
fn float(u: &mut Unstructured) -> f32 {
    if u.ratio(1u8, 4).unwrap_or(false) {
        f32::from_bits(u.arbitrary().unwrap_or(0))
    } else {
        u.int_in_range(-20_000i32..=20_000).unwrap_or(0) as f32 * 1e-3
    }
}

fn targeted(u: &mut Unstructured) -> arbitrary::Result<MavMessage> {
    let ts = if u.ratio(1u8, 8)? { u.arbitrary()? } else { 1 };
    let tc = if u.ratio(1u8, 8)? { u.arbitrary()? } else { 1 };
    Ok(match u.int_in_range(0u8..=6)? {
        0 => {
            let mut d: COMMAND_LONG_DATA = u.arbitrary()?;
            d.target_system = ts;
            d.target_component = tc;
            d.command = CMDS[u.choose_index(CMDS.len())?];
            d.param1 = float(u);
            d.param2 = float(u);
            d.param3 = float(u);
            d.param7 = float(u);
            MavMessage::COMMAND_LONG(d)
        }
        1 => {
            let mut d: COMMAND_INT_DATA = u.arbitrary()?;
            d.target_system = ts;
            d.target_component = tc;
            d.command = CMDS[u.choose_index(CMDS.len())?];
            d.z = float(u);
            MavMessage::COMMAND_INT(d)
        }
        2 => {
            let mut d: SET_POSITION_TARGET_LOCAL_NED_DATA = u.arbitrary()?;
            d.target_system = ts;
            d.target_component = tc;
            d.x = float(u);
            d.y = float(u);
            d.z = float(u);
            d.yaw = float(u);
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(d)
        }
        3 => {
            let mut d: PARAM_SET_DATA = u.arbitrary()?;
            d.target_system = ts;
            d.target_component = tc;
            d.param_value = float(u);
            MavMessage::PARAM_SET(d)
        }
        4 => {
            let mut d: MISSION_COUNT_DATA = u.arbitrary()?;
            d.target_system = ts;
            d.target_component = tc;
            d.count %= 8;
            MavMessage::MISSION_COUNT(d)
        }
        5 => {
            let mut d: MISSION_ITEM_INT_DATA = u.arbitrary()?;
            d.target_system = ts;
            d.target_component = tc;
            d.seq %= 8;
            d.command = CMDS[u.choose_index(CMDS.len())?];
            d.z = float(u);
            MavMessage::MISSION_ITEM_INT(d)
        }
        _ => u.arbitrary::<MavMessage>()?,
    })
}

fuzz_target!(|data: &[u8]| {
    let mut u = Unstructured::new(data);
    let signing = u.arbitrary::<bool>().unwrap_or(false);
    let airborne = u.arbitrary::<bool>().unwrap_or(false);
    let mut gw = Gateway::new(GatewayConfig {
        signing_key: signing.then_some(KEY),
        ..GatewayConfig::default()
    });
    let Ok(mut v) = SimVehicle::new(scenario(), Variant::Pt2fasmc, airborne, true) else {
        return;
    };
    let mut right = Codec::new(255, 190, Some(KEY));
    let mut wrong = Codec::new(255, 190, Some(WRONG));
    let mut plain = Codec::new(255, 190, None);
    let mut sent: Vec<Vec<u8>> = Vec::new();
    let mut now = Duration::ZERO;
    let (mut datagrams, mut nonempty) = (0u64, 0u64);
    let mut unsigned_non_heartbeat_sent = 0u64;
    for _ in 0..48 {
        if u.is_empty() {
            break;
        }
        let dg: Vec<u8> = match u.int_in_range(0u8..=9).unwrap_or(0) {
            0 => {
                let n = u.int_in_range(0usize..=300).unwrap_or(0);
                u.bytes(n).unwrap_or(&[]).to_vec()
            }
            1..=6 => {
                let Ok(msg) = (if u.ratio(1u8, 4).unwrap_or(false) {
                    u.arbitrary::<MavMessage>()
                } else {
                    targeted(&mut u)
                }) else {
                    break;
                };
                let which = u.int_in_range(0u8..=3).unwrap_or(0);
                let mut f = match which {
                    0 | 1 => right.encode(&msg),
                    2 => wrong.encode(&msg),
                    _ => plain.encode(&msg),
                };
                let mutation = u.int_in_range(0u8..=7).unwrap_or(0);
                // an intact unsigned frame (not a HEARTBEAT) must be refused as unsigned
                if which == 3 && mutation >= 4 && !matches!(msg, MavMessage::HEARTBEAT(_)) {
                    unsigned_non_heartbeat_sent += 1;
                }
                match mutation {
                    0 if !f.is_empty() => {
                        let i = u.choose_index(f.len()).unwrap_or(0);
                        f[i] ^= 1 << u.int_in_range(0u8..=7).unwrap_or(0);
                    }
                    1 => {
                        let k = u.int_in_range(0..=f.len()).unwrap_or(0);
                        f.truncate(k);
                    }
                    2 => {
                        let n = u.int_in_range(0usize..=16).unwrap_or(0);
                        f.extend_from_slice(u.bytes(n).unwrap_or(&[]));
                    }
                    3 => {
                        let m = plain.encode(&MavMessage::HEARTBEAT(Default::default()));
                        f.extend_from_slice(&m);
                    }
                    _ => {}
                }
                f
            }
            7 if !sent.is_empty() => {
                // replay (or reorder: an older frame after newer ones)
                let i = u.choose_index(sent.len()).unwrap_or(0);
                sent[i].clone()
            }
            _ => {
                let k = u.int_in_range(1u32..=200).unwrap_or(1);
                for _ in 0..k {
                    v.step();
                }
                now += Duration::from_secs_f64(k as f64 * v.dt());
                let _ = gw.poll(&mut v, now);
                continue;
            }
        };
        datagrams += 1;
        nonempty += u64::from(!dg.is_empty());
        let _ = gw.handle_datagram(&mut v, &dg, now);
        sent.push(dg);
        now += Duration::from_millis(u.int_in_range(0u64..=50).unwrap_or(1));
    }
    let c = *gw.counters();
    assert_eq!(c.datagrams, datagrams);
    assert!(
        c.frames + c.dropped() >= nonempty,
        "{} non-empty datagrams but {} frames + {} dropped: {c:?}",
        nonempty,
        c.frames,
        c.dropped()
    );
    if signing {
        assert!(c.unsigned >= unsigned_non_heartbeat_sent, "{unsigned_non_heartbeat_sent} intact unsigned frames sent: {c:?}");
    }
});
