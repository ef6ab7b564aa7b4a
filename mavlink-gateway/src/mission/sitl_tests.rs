//! Missions flown by the real closed loop (plant, controller, allocation) through the gateway.

use std::time::Duration;

use mavlink::dialects::common::*;

use mmuav_core::controller::Variant;
use mmuav_sim::scenario::Scenario;

use crate::codec::Codec;
use crate::frames::{self, Home};
use crate::gateway::{Gateway, Mode};
use crate::sim_vehicle::{SimVehicle, DEFAULT_SCENARIO};
use crate::vehicle::Vehicle;

struct Link {
    gcs: Codec,
    rx: Codec,
}

impl Link {
    fn send(
        &mut self,
        gw: &mut Gateway,
        v: &mut SimVehicle,
        m: MavMessage,
        now: Duration,
    ) -> Vec<MavMessage> {
        let out = gw.handle_datagram(v, &self.gcs.encode(&m), now);
        self.decode(out)
    }
    fn decode(&self, frames: Vec<Vec<u8>>) -> Vec<MavMessage> {
        frames
            .iter()
            .flat_map(|f| self.rx.decode_datagram(f).frames)
            .map(|d| d.msg)
            .collect()
    }
}

#[allow(deprecated)]
fn item(
    seq: u16,
    command: MavCmd,
    north: f64,
    east: f64,
    alt: f32,
    p1: f32,
) -> MISSION_ITEM_INT_DATA {
    let home = Home::default();
    let lat = home.lat + (north / frames::EARTH_RADIUS).to_degrees();
    let lon = home.lon + (east / (frames::EARTH_RADIUS * home.lat.to_radians().cos())).to_degrees();
    MISSION_ITEM_INT_DATA {
        param1: p1,
        param4: f32::NAN,
        x: (lat * 1e7).round() as i32,
        y: (lon * 1e7).round() as i32,
        z: alt,
        seq,
        command,
        target_system: 1,
        target_component: 1,
        frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        autocontinue: 1,
        ..Default::default()
    }
}

fn long(cmd: MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        command: cmd,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    })
}

struct Flight {
    reached: Vec<u16>,
    texts: Vec<String>,
    peak_speed_xy: f32,
    worst_tracking: f32,
    seconds: f64,
    /// Time, altitude and reason, if the simulation stopped (its envelope tripped).
    halted: Option<(f64, f32, String)>,
    /// Where the vehicle was when the fault was injected.
    at_fault: [f32; 3],
}

/// Uploads `items`, arms, starts, then runs up to `limit` s of simulation time (polling every
/// 5 ms, as the SITL at 5x does), injecting `fault` on rotor 1 at its time.
fn fly(
    items: &[MISSION_ITEM_INT_DATA],
    limit: f64,
    fault: Option<(f64, FailureType)>,
) -> (Flight, SimVehicle, Gateway) {
    let sc = Scenario::from_toml_str(DEFAULT_SCENARIO).expect("scenario");
    fly_on(
        &sc,
        crate::sim_vehicle::DEFAULT_CONTROLLER,
        items,
        limit,
        fault,
    )
}

/// [`fly`] on scenario `sc` with controller `variant`.
fn fly_on(
    sc: &Scenario,
    variant: Variant,
    items: &[MISSION_ITEM_INT_DATA],
    limit: f64,
    fault: Option<(f64, FailureType)>,
) -> (Flight, SimVehicle, Gateway) {
    let mut v = SimVehicle::new(sc, variant, false, false).expect("sim");
    let mut gw = Gateway::new(Default::default());
    let mut l = Link {
        gcs: Codec::new(255, 190, None),
        rx: Codec::new(254, 1, None),
    };
    let now = Duration::ZERO;
    l.send(
        &mut gw,
        &mut v,
        MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: items.len() as u16,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        }),
        now,
    );
    for it in items {
        l.send(
            &mut gw,
            &mut v,
            MavMessage::MISSION_ITEM_INT(it.clone()),
            now,
        );
    }
    assert_eq!(gw.counters().refused_mission, 0);
    l.send(
        &mut gw,
        &mut v,
        long(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0., 0., 0., 0., 0., 0.],
        ),
        now,
    );
    let out = l.send(
        &mut gw,
        &mut v,
        long(MavCmd::MAV_CMD_MISSION_START, [0.0; 7]),
        now,
    );
    assert!(out.iter().any(
        |m| matches!(m, MavMessage::COMMAND_ACK(a) if a.result == MavResult::MAV_RESULT_ACCEPTED)
    ));
    let mut f = Flight {
        reached: vec![],
        texts: vec![],
        peak_speed_xy: 0.0,
        worst_tracking: 0.0,
        seconds: 0.0,
        halted: None,
        at_fault: [0.0; 3],
    };
    let mut faulted = false;
    let steps_per_poll = 5;
    let mut wall = Duration::ZERO;
    while v.state().time < limit {
        for _ in 0..steps_per_poll {
            v.step();
        }
        wall += Duration::from_millis(1);
        let st = v.state();
        if let (Some((t, kind)), false) = (fault, faulted) {
            if st.time >= t {
                faulted = true;
                f.at_fault = st.position;
                let motor = FailureUnit::FAILURE_UNIT_SYSTEM_MOTOR as u32 as f32;
                let off = kind as u32 as f32;
                let out = l.send(
                    &mut gw,
                    &mut v,
                    long(
                        MavCmd::MAV_CMD_INJECT_FAILURE,
                        [motor, off, 1.0, 0., 0., 0., 0.],
                    ),
                    wall,
                );
                f.texts.extend(texts(&out));
            }
        }
        if let Some(why) = v.halted() {
            f.halted = Some((st.time, st.position[2], why));
            break;
        }
        f.peak_speed_xy = f.peak_speed_xy.max(st.velocity[0].hypot(st.velocity[1]));
        let r = v.sim().last_record().reference;
        let e = (0..3)
            .map(|i| (f64::from(st.position[i]) - r.position[i].v).powi(2))
            .sum::<f64>()
            .sqrt();
        f.worst_tracking = f.worst_tracking.max(e as f32);
        let out = l.decode(gw.poll(&mut v, wall));
        f.texts.extend(texts(&out));
        for m in &out {
            if let MavMessage::MISSION_ITEM_REACHED(r) = m {
                f.reached.push(r.seq);
            }
        }
        if !st.armed && st.time > 1.0 {
            // Disarmed at touchdown: let it settle on the ground plane.
            for _ in 0..500 {
                v.step();
            }
            break;
        }
    }
    f.seconds = v.state().time;
    (f, v, gw)
}

fn texts(out: &[MavMessage]) -> Vec<String> {
    out.iter()
        .filter_map(|m| match m {
            MavMessage::STATUSTEXT(t) => Some(t.text.to_str().unwrap_or("").to_owned()),
            _ => None,
        })
        .collect()
}

/// Take-off to 3 m, two waypoints (8 m north; 8 m north 6 m east, hold 2 s), land there (28 s).
fn mission() -> [MISSION_ITEM_INT_DATA; 4] {
    [
        item(0, MavCmd::MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 3.0, 0.0),
        item(1, MavCmd::MAV_CMD_NAV_WAYPOINT, 8.0, 0.0, 3.0, 0.0),
        item(2, MavCmd::MAV_CMD_NAV_WAYPOINT, 8.0, 6.0, 3.0, 2.0),
        item(3, MavCmd::MAV_CMD_NAV_LAND, 8.0, 6.0, 0.0, 0.0),
    ]
}

/// The [`mission`]: every item reached in order, landed and disarmed within the acceptance radius
/// of the landing point, the horizontal speed near the 2 m/s limit of the reference.
#[test]
fn the_closed_loop_flies_a_mission_and_lands() {
    let items = mission();
    let (f, v, gw) = fly(&items, 90.0, None);
    assert_eq!(f.halted, None);
    let st = v.state();
    eprintln!(
        "mission: {:.1} s, reached {:?}, peak horizontal speed {:.3} m/s, worst tracking error {:.3} m, landed at {:?}",
        f.seconds, f.reached, f.peak_speed_xy, f.worst_tracking, st.position
    );
    assert_eq!(f.reached, vec![0, 1, 2, 3], "{:?}", f.texts);
    assert!(!st.armed && st.on_ground, "{st:?}");
    // z-up frame: x north, y west.
    let miss = (st.position[0] - 8.0).hypot(st.position[1] + 6.0);
    assert!(miss < 0.5, "landed {miss} m from the landing point");
    assert_eq!(gw.mode(), Mode::Hold);
}

fn fault_plan() -> [MISSION_ITEM_INT_DATA; 3] {
    [
        item(0, MavCmd::MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 3.0, 0.0),
        item(1, MavCmd::MAV_CMD_NAV_WAYPOINT, 10.0, 0.0, 3.0, 0.0),
        item(2, MavCmd::MAV_CMD_NAV_LAND, 10.0, 0.0, 0.0, 0.0),
    ]
}

/// Rotor 1 at half effectiveness (FAILURE_TYPE_WRONG) half way along the first leg: the
/// controller absorbs it, so the mission goes on to the end.
#[test]
fn a_weak_rotor_mid_mission_flies_on() {
    let (f, v, _gw) = fly(
        &fault_plan(),
        90.0,
        Some((13.0, FailureType::FAILURE_TYPE_WRONG)),
    );
    let st = v.state();
    eprintln!(
        "rotor 1 at 50% at 13 s: {:.1} s, reached {:?}, worst tracking error {:.3} m, landed at {:?}",
        f.seconds, f.reached, f.worst_tracking, st.position
    );
    assert_eq!(f.halted, None);
    assert_eq!(f.reached, vec![0, 1, 2], "{:?}", f.texts);
    assert!(!st.armed && st.on_ground && (st.position[0] - 10.0).abs() < 0.5);
}

/// Rotor 1 off half way along the first leg (the controller not told): the gateway stops the
/// mission and lands where the vehicle is (the core gives no feasibility verdict), and the
/// controller brings it down and the gateway disarms it on the ground.
#[test]
fn a_rotor_off_mid_mission_lands() {
    let (f, v, gw) = fly(
        &fault_plan(),
        90.0,
        Some((13.0, FailureType::FAILURE_TYPE_OFF)),
    );
    let st = v.state();
    eprintln!(
        "rotor 1 off at 13 s: ran to {:.2} s, reached {:?}, halted {:?}, position {:?}, armed {}",
        f.seconds, f.reached, f.halted, st.position, st.armed
    );
    assert!(
        f.texts
            .iter()
            .any(|t| t == "Mission: motor 1 failed, landing"),
        "{:?}",
        f.texts
    );
    assert_eq!(f.reached, vec![0], "the mission stopped at the fault");
    assert!(st.target.position[2] < 3.0, "descending: {:?}", st.target);
    let off = (st.target.position[0] - f.at_fault[0]).hypot(st.target.position[1] - f.at_fault[1]);
    assert!(off < 0.5, "landing {off} m from where the fault happened");
    assert_eq!(f.halted, None);
    assert!(!st.armed && st.on_ground, "landed and disarmed: {st:?}");
    assert_eq!(gw.mode(), Mode::Hold);
}

/// The whole real vehicle (motion-capture sensors and the estimator, real actuators: rotor lag,
/// arm lag, one period of delay; `scenarios/scenario2-mocap.toml`'s vehicle) flies the mission
/// of [`the_closed_loop_flies_a_mission_and_lands`] with csmc-paper, one of the two variants
/// that do with every sensor seed tried (with csmc; docs/mavlink.md, "The real vehicle"): every
/// item reached, landed within 0.5 m.
#[test]
fn csmc_paper_flies_the_mission_on_the_whole_real_vehicle() {
    let text = sitl_as(MOCAP_SCENARIO, false, false);
    let sc = Scenario::from_toml_str(&text).expect("scenario");
    assert!(!sc.actuators.ideal);
    let items = mission();
    let (f, v, _) = fly_on(&sc, Variant::CsmcPaper, &items, 90.0, None);
    let st = v.state();
    eprintln!(
        "csmc-paper, mocap + real actuators: {:.1} s, reached {:?}, worst tracking error {:.3} m, landed at {:?} (true)",
        f.seconds, f.reached, f.worst_tracking, st.truth.position
    );
    assert_eq!(f.halted, None);
    assert_eq!(f.reached, vec![0, 1, 2, 3], "{:?}", f.texts);
    assert!(!st.armed && st.on_ground, "{st:?}");
    let miss = (st.truth.position[0] - 8.0).hypot(st.truth.position[1] + 6.0);
    assert!(miss < 0.5, "landed {miss} m from the landing point");
}

/// Scenario 2 on the real vehicle with motion capture and with RTK GNSS: their `[noise]`
/// sections state those estimators' output errors to the loop design, and their `[actuators]`
/// are the real ones.
const MOCAP_SCENARIO: &str = include_str!("../../../scenarios/scenario2-mocap.toml");
const GNSS_SCENARIO: &str = include_str!("../../../scenarios/scenario2-gnss.toml");

/// The section `[name]` of a scenario text, with its sub-tables (`[sensors.fix]`): from its
/// header to the next other top-level header ("" when there is none).
fn section<'a>(text: &'a str, name: &str) -> &'a str {
    let Some(a) = text.find(&format!("\n[{name}]\n")).map(|a| a + 1) else {
        return "";
    };
    let sub = format!("[{name}.");
    let mut e = a + 1;
    while let Some(x) = text[e..].find("\n[") {
        e += x + 1;
        if !text[e..].starts_with(&sub) {
            return &text[a..e];
        }
    }
    &text[a..]
}

/// The SITL's scenario as a row of the table of docs/mavlink.md, "The real vehicle", has it:
/// `other`'s `[actuators]` (the real ones; the paper's instant ones when `ideal`) and, when
/// `stated`, `other`'s `[noise]` (the estimator's errors stated to the loop design), in place of
/// the SITL's own sections. The SITL's default is `sitl_as(MOCAP_SCENARIO, false, true)`.
fn sitl_as(other: &str, ideal: bool, stated: bool) -> String {
    let own = section(DEFAULT_SCENARIO, "noise");
    assert!(!own.is_empty(), "no [noise] section");
    let text = DEFAULT_SCENARIO.replacen(own, "", 1);
    let actuators = section(&text, "actuators");
    assert!(!actuators.is_empty(), "no [actuators] section");
    let mut real = if ideal {
        "[actuators]\nideal = true\n\n".to_string()
    } else {
        section(other, "actuators").to_string()
    };
    if stated {
        real = format!("{}{real}", section(other, "noise"));
    }
    text.replacen(actuators, &real, 1)
}

/// The SITL's default is the whole real vehicle of `scenarios/scenario2-mocap.toml`: its
/// actuators and its `[noise]`, section for section (issue 17's "Done when").
#[test]
fn the_default_is_scenario2_mocaps_real_vehicle() {
    let default = Scenario::from_toml_str(DEFAULT_SCENARIO).expect("default");
    let mocap = Scenario::from_toml_str(MOCAP_SCENARIO).expect("scenario2-mocap");
    let built = Scenario::from_toml_str(&sitl_as(MOCAP_SCENARIO, false, true)).expect("built");
    assert_eq!(default, built);
    assert!(!default.actuators.ideal);
    assert_eq!(default.actuators, mocap.actuators);
    assert_eq!(default.noise, mocap.noise);
    // scenario2-mocap writes out the motion-capture preset's values the SITL's file leaves to it
    let (d, m) = (&default.sensors, &mocap.sensors);
    assert_eq!(
        (d.model, d.seed, &d.imu, &d.encoders),
        (m.model, m.seed, &m.imu, &m.encoders)
    );
    assert_eq!(d.fix.params(), m.fix.params());
    assert_eq!(d.estimator_config(9.81), m.estimator_config(9.81));
}

/// The table of docs/mavlink.md, "The real vehicle": the mission of
/// [`the_closed_loop_flies_a_mission_and_lands`] with sensor seeds 0..10, per fix source,
/// actuators and controller (flew = no divergence, every item reached, disarmed within 0.5 m of
/// the landing point, true position). Actuators ([`sitl_as`]): the paper's instant ones (ideal),
/// the real ones of `scenarios/scenario2-mocap.toml` / `scenario2-gnss.toml` (real), and those
/// with that file's `[noise]` too, the estimator's errors stated to the loop design (real,
/// [noise] stated: with motion capture, the SITL's default). Asserts the choice of the SITL's
/// default: its controller flies its scenario with every seed.
/// 60 s in the ci profile:
/// `cargo test -p mmuav-gateway --profile ci measure_real_vehicle_missions -- --ignored --nocapture`
#[test]
#[ignore = "a measurement (60 s): docs/mavlink.md, The real vehicle"]
fn measure_real_vehicle_missions() {
    let items = mission();
    let mut default_flew = 0;
    for src in ["mocap", "rtk_gnss"] {
        for (actuators, ideal, stated) in [
            ("ideal", true, false),
            ("real", false, false),
            ("real, [noise] stated", false, true),
        ] {
            for variant in [
                Variant::CsmcDob,
                Variant::Pt2fasmc,
                Variant::CsmcPaper,
                Variant::Csmc,
                Variant::AdaptiveT2,
            ] {
                let (mut flew, mut worst, mut failed) = (0, 0.0f32, vec![]);
                for seed in 0..10 {
                    let text = real_vehicle(src, ideal, stated, seed);
                    let sc = Scenario::from_toml_str(&text).expect("scenario");
                    assert_eq!(sc.actuators.ideal, ideal);
                    assert_eq!(sc.noise.position > 0.0, stated);
                    let (f, v, _) = fly_on(&sc, variant, &items, 90.0, None);
                    if flew_the_mission(&f, &v) {
                        flew += 1;
                        worst = worst.max(f.worst_tracking);
                    } else {
                        failed.push(f.halted.map_or(-1.0, |h| (h.0 * 10.0).round() / 10.0));
                    }
                }
                eprintln!(
                    "| {src} | {} | {} | {flew}/10 | {worst:.3} | {failed:?} |",
                    actuators,
                    variant.name()
                );
                if src == "mocap" && stated && variant == crate::sim_vehicle::DEFAULT_CONTROLLER {
                    default_flew = flew;
                }
            }
        }
    }
    assert_eq!(
        default_flew, 10,
        "the SITL's default controller on its default scenario"
    );
}

/// The SITL's vehicle with fix source `src` (`"mocap"`, `"rtk_gnss"`) and sensor seed `seed`:
/// [`sitl_as`] of `scenarios/scenario2-mocap.toml` or `scenario2-gnss.toml`.
fn real_vehicle(src: &str, ideal: bool, stated: bool, seed: u64) -> String {
    let real = if src == "mocap" {
        MOCAP_SCENARIO
    } else {
        GNSS_SCENARIO
    };
    let text = sitl_as(real, ideal, stated).replacen(
        "model = \"real\"\nseed = 1",
        &format!("model = \"real\"\nseed = {seed}\n[sensors.fix]\nsource = \"{src}\""),
        1,
    );
    assert!(text.contains(&format!("seed = {seed}\n[sensors.fix]")));
    text
}

/// The mission of [`measure_real_vehicle_missions`] flown: no halt, every item reached, disarmed
/// within 0.5 m of the landing point (8 m north, 6 m east; true position).
fn flew_the_mission(f: &Flight, v: &SimVehicle) -> bool {
    let st = v.state();
    let miss = (st.truth.position[0] - 8.0).hypot(st.truth.position[1] + 6.0);
    f.halted.is_none() && f.reached == [0, 1, 2, 3] && !st.armed && miss < 0.5
}

/// Scenario 2's 25 % loss of effectiveness of U2 at 10 s (scenarios/scenario2-mocap.toml's
/// `[[faults]]`), and with `payload` its mass change at 5 s as well (m x 1.9, m1 and m2 x 1.7),
/// appended to a scenario text (whose last section is not an array of tables).
fn with_u2_loss(text: &str, payload: bool) -> String {
    let mut t = format!(
        "{text}\n[[faults]]\nchannel = \"U2\"\nkind = \"loss_of_effectiveness\"\n\
         start_s = 10.0\nmagnitude = 0.75\n"
    );
    if payload {
        for (p, k) in [("m", 1.9), ("m1", 1.7), ("m2", 1.7)] {
            t += &format!(
                "\n[[parameter_changes]]\nstart_s = 5.0\nparameter = \"{p}\"\nfactor = {k}\n"
            );
        }
    }
    t
}

/// The case that separates csmc-dob from PT2FASMC on the real actuators with the delay budget
/// (docs/results.md, "Why csmc-dob, csmc and adaptive-t2 have no real-actuator margins"):
/// Scenario 2's 25 % loss of U2 at 10 s, during the mission of
/// [`measure_real_vehicle_missions`] (about the end of its first leg), on the SITL's vehicle
/// (real actuators, `[noise]` stated) with either fix source, alone and after Scenario 2's
/// payload at 5 s, sensor seeds 0 to 9. Criteria, stated before the first run: the mission's
/// ([`flew_the_mission`]). Prints a table row per case and controller; asserts nothing:
/// `cargo test -p mmuav-gateway --profile ci measure_u2_loss_in_flight -- --ignored --nocapture`
#[test]
#[ignore = "a measurement (80 flights): docs/mavlink.md, The real vehicle"]
fn measure_u2_loss_in_flight() {
    let items = mission();
    for src in ["mocap", "rtk_gnss"] {
        for (case, payload) in [
            ("U2 -25 % at 10 s", false),
            ("payload at 5 s, U2 -25 % at 10 s", true),
        ] {
            for variant in [Variant::CsmcDob, Variant::Pt2fasmc] {
                let (mut flew, mut worst, mut failed) = (0, 0.0f32, vec![]);
                for seed in 0..10 {
                    let text = with_u2_loss(&real_vehicle(src, false, true, seed), payload);
                    let sc = Scenario::from_toml_str(&text).expect("scenario");
                    assert_eq!(sc.faults.len(), 1);
                    let (f, v, _) = fly_on(&sc, variant, &items, 90.0, None);
                    worst = worst.max(f.worst_tracking);
                    if flew_the_mission(&f, &v) {
                        flew += 1;
                    } else {
                        let st = v.state();
                        failed.push(format!(
                            "seed {seed}: halted {:?}, reached {:?}, armed {}, at {:?}",
                            f.halted, f.reached, st.armed, st.truth.position
                        ));
                    }
                }
                eprintln!(
                    "| {src} | {case} | {} | {flew}/10 | {worst:.3} | {failed:?} |",
                    variant.name()
                );
            }
        }
    }
}

/// The SITL's default (controller and vehicle) flies the mission of
/// [`measure_real_vehicle_missions`] through Scenario 2's payload at 5 s and 25 % loss of U2 at
/// 10 s and lands: the mission's criteria ([`flew_the_mission`]), on the default scenario (motion
/// capture, sensor seed 1) and on RTK GNSS with sensor seed 2, the flight csmc-dob, the default
/// before PT2FASMC, lands 1.5 m from the landing point (`measure_u2_loss_in_flight`).
#[test]
fn the_default_flies_a_mission_through_u2s_loss_and_lands() {
    let items = mission();
    for (name, text) in [
        ("default", with_u2_loss(DEFAULT_SCENARIO, true)),
        (
            "rtk_gnss seed 2",
            with_u2_loss(&real_vehicle("rtk_gnss", false, true, 2), true),
        ),
    ] {
        let sc = Scenario::from_toml_str(&text).expect("scenario");
        let (f, v, _) = fly_on(
            &sc,
            crate::sim_vehicle::DEFAULT_CONTROLLER,
            &items,
            90.0,
            None,
        );
        let st = v.state();
        eprintln!(
            "{name}: {:.1} s, reached {:?}, worst tracking {:.3} m, landed at {:?} (true)",
            f.seconds, f.reached, f.worst_tracking, st.truth.position
        );
        assert!(
            f.texts
                .iter()
                .any(|t| t.ends_with("loss_of_effectiveness on U2")),
            "{name}: U2's fault not reported: {:?}",
            f.texts
        );
        assert!(
            flew_the_mission(&f, &v),
            "{name}: halted {:?}, reached {:?}, armed {}, at {:?}: {:?}",
            f.halted,
            f.reached,
            st.armed,
            st.truth.position,
            f.texts
        );
    }
}

/// The commands of one `test_rotor_out.py` run (arm, take-off to 5 m, motor 1 off, land) at the
/// simulation times the gateway logged them (`RUST_LOG=mmuav_gateway=debug`).
fn rotor_out_commands(arm: f64, takeoff: f64, fault: f64, land: f64) -> Vec<(f64, MavMessage)> {
    let mut to = long(MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0; 7]);
    if let MavMessage::COMMAND_LONG(c) = &mut to {
        (c.param4, c.param5, c.param6) = (f32::NAN, f32::NAN, f32::NAN);
        c.param7 = Home::default().alt as f32 + 5.0;
    }
    let motor = FailureUnit::FAILURE_UNIT_SYSTEM_MOTOR as u32 as f32;
    let off = FailureType::FAILURE_TYPE_OFF as u32 as f32;
    vec![
        (
            arm,
            long(
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                [1.0, 0., 0., 0., 0., 0., 0.],
            ),
        ),
        (takeoff, to),
        (
            fault,
            long(
                MavCmd::MAV_CMD_INJECT_FAILURE,
                [motor, off, 1.0, 0., 0., 0., 0.],
            ),
        ),
        (land, long(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7])),
    ]
}

/// Steps `sc` with controller `variant`, each command handled when the simulation time reaches
/// its time (as the paced loop handles a datagram between steps), until `until` s, a halt, or a
/// disarm after the last command. Returns the vehicle, every STATUSTEXT and the true position
/// at each command.
fn replay(
    sc: &Scenario,
    variant: Variant,
    cmds: &[(f64, MavMessage)],
    until: f64,
) -> (SimVehicle, Vec<String>, Vec<[f32; 3]>) {
    let mut v = SimVehicle::new(sc, variant, false, false).expect("sim");
    let mut gw = Gateway::new(Default::default());
    let mut l = Link {
        gcs: Codec::new(255, 190, None),
        rx: Codec::new(254, 1, None),
    };
    let (mut next, mut seen, mut at) = (0, vec![], vec![]);
    let mut wall = Duration::ZERO;
    let half = 0.5 * v.dt();
    while v.state().time < until && v.halted().is_none() {
        while next < cmds.len() && v.state().time + half >= cmds[next].0 {
            at.push(v.state().truth.position);
            let out = l.send(&mut gw, &mut v, cmds[next].1.clone(), wall);
            seen.extend(texts(&out));
            next += 1;
        }
        if next == cmds.len() && !v.state().armed {
            break;
        }
        v.step();
        wall += Duration::from_micros(200);
        seen.extend(texts(&l.decode(gw.poll(&mut v, wall))));
    }
    (v, seen, at)
}

/// What a replayed rotor-out run ended in: `Ok(landing distance from the hold point, m)` when it
/// landed and disarmed without a halt, with rotor 1 detected, and the estimated height stayed
/// within the Python test's 5 cm of the ground over the second after the disarm; else what went
/// wrong.
fn rotor_out_outcome(
    sc: &Scenario,
    variant: Variant,
    arm: f64,
    takeoff: f64,
    fault: f64,
    land: f64,
) -> Result<f32, String> {
    let cmds = rotor_out_commands(arm, takeoff, fault, land);
    let (mut v, seen, at) = replay(sc, variant, &cmds, land + 60.0);
    let st = v.state();
    if let Some(h) = v.halted() {
        return Err(format!("halted at t={:.3}: {h}", st.time));
    }
    if !seen
        .iter()
        .any(|t| t.starts_with("Rotor 1 failed: detected"))
    {
        return Err(format!("rotor 1 not detected: {seen:?}"));
    }
    if st.armed || !st.on_ground {
        return Err(format!("not landed by t={:.3}: {:?}", st.time, st.truth));
    }
    let mut drift = 0.0f32;
    for _ in 0..1000 {
        v.step();
        drift = drift.max(v.state().position[2].abs());
    }
    if drift >= 0.05 {
        return Err(format!("estimated height {drift} m after the disarm"));
    }
    let hold = at[2];
    let p = st.truth.position;
    Ok((p[0] - hold[0]).hypot(p[1] - hold[1]))
}

/// `tests/python/test_rotor_out.py` (arm, take-off to 5 m, motor 1 off at the hover, 20 s of
/// hold, LAND) as four paced Python runs on the whole real vehicle (sitl.toml with
/// scenario2-mocap's `[actuators]` and `[noise]`, today's default) sent it at a09628a, replayed step by step at
/// the simulation times the gateway logged (`RUST_LOG=mmuav_gateway=debug`). The replay
/// reproduced each of them (the same detection times; runs 1 and 4 halted at t = 29.334 and
/// 29.332 s, tilt 1.4 rad, 0.42 s into the landing, as the paced runs did): the link and the
/// pacing play no part. The landing's step target through the hold filter started the descent
/// at -5 m/s^2, cutting the five rotors' thrust by half at once; it now descends at the
/// reference limits, and every run lands within the Python test's 1 m of the hold point. The
/// fifth run (`MMUAV_GW_SPEED=2`, on the real default) disarmed 2 cm above the ground, dropped,
/// and the estimate's height walked 0.2 m below the ground within the second after it: see
/// `sim_vehicle::TOUCHDOWN_EPS`.
#[test]
fn logged_python_rotor_out_runs_land() {
    let sc = Scenario::from_toml_str(DEFAULT_SCENARIO).expect("scenario");
    for (arm, to, fault, land) in [
        (0.0, 0.006, 8.802, 28.909),
        (0.003, 0.023, 8.9, 29.007),
        (0.0, 0.025, 8.9, 29.003),
        (0.0, 0.024, 8.8, 28.915),
        (0.0, 0.014, 8.721, 28.767),
    ] {
        let d = rotor_out_outcome(
            &sc,
            crate::sim_vehicle::DEFAULT_CONTROLLER,
            arm,
            to,
            fault,
            land,
        )
        .unwrap_or_else(|e| panic!("run ({arm}, {to}, {fault}, {land}): {e}"));
        assert!(
            d <= 1.0,
            "run ({arm}, {to}, {fault}, {land}) landed {d} m off"
        );
    }
}

/// The sequence of [`logged_python_rotor_out_runs_land`] with the fault at 60 steps 4 ms apart
/// (8.70-8.936 s: about two periods of csmc-dob's hover oscillation on the real actuators) and
/// LAND 20.1 s after it, for csmc-dob and PT2FASMC (the two the SITL's default was chosen
/// between). Prints each run and the counts; asserts nothing (a measurement):
/// `cargo test -p mmuav-gateway --profile ci measure_rotor_off_at_hover -- --ignored --nocapture`
#[test]
#[ignore = "a measurement (2 x 60 runs): docs/mavlink.md, The real vehicle"]
fn measure_rotor_off_at_hover() {
    let sc = Scenario::from_toml_str(DEFAULT_SCENARIO).expect("scenario");
    for variant in [Variant::CsmcDob, Variant::Pt2fasmc] {
        let (mut ok, mut worst, runs) = (0, 0.0f32, 60);
        for k in 0..runs {
            let fault = 8.7 + 0.004 * k as f64;
            let r = rotor_out_outcome(&sc, variant, 0.0, 0.02, fault, fault + 20.1);
            if let Ok(d) = r {
                ok += usize::from(d <= 1.0);
                worst = worst.max(d);
            }
            eprintln!("{}: fault at {fault:.3} s: {r:?}", variant.name());
        }
        eprintln!(
            "{}: {ok} of {runs} landed within 1 m of the hold point (worst {worst:.3} m)",
            variant.name()
        );
    }
}
