//! `run`/`compare --tlog`: a run's `timeseries.csv` as a MAVLink telemetry log,
//! `DIR/<controller>/flight.tlog`, in the `.tlog` format MAVProxy and QGroundControl write (each
//! frame after a big-endian u64 of microseconds since the Unix epoch), so a simulated flight
//! opens in MAVExplorer, PlotJuggler or QGroundControl's log replay like a SITL flight.
//!
//! One row of the time series (every `record_every` control steps) gives ATTITUDE,
//! LOCAL_POSITION_NED, GLOBAL_POSITION_INT, ACTUATOR_OUTPUT_STATUS (rotor forces, N) and
//! NAMED_VALUE_FLOAT `q1`, `q2`, `status`; a HEARTBEAT goes out every simulated second. The
//! messages carry the same conventions as `mmuav-gateway`'s (NED from the z-up frame: x north,
//! y west; home 47.397742, 8.545594, 488 m, flat earth), except that ATTITUDE's rates are the
//! Euler-angle rates. Time stamps: the conversion's start time plus the simulation time.

use std::io::Write;
use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

use mavlink::dialects::common::*;
use mavlink::MavHeader;

/// Home of the log (the gateway's default `--home`): latitude, longitude (deg), altitude (m).
pub const HOME: (f64, f64, f64) = (47.397742, 8.545594, 488.0);
const EARTH_RADIUS: f64 = 6_371_000.0;

fn col(headers: &csv::StringRecord, name: &str) -> Result<usize, String> {
    headers
        .iter()
        .position(|h| h == name)
        .ok_or_else(|| format!("timeseries.csv has no column `{name}`"))
}

fn wrap_pi(a: f64) -> f64 {
    let t = (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI);
    t - std::f64::consts::PI
}

/// Converts `dir/timeseries.csv` into `dir/flight.tlog`; returns the number of frames.
pub fn write_run(dir: &Path) -> Result<u64, String> {
    let csv_path = dir.join("timeseries.csv");
    let out_path = dir.join("flight.tlog");
    let start = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64);
    let mut rd =
        csv::Reader::from_path(&csv_path).map_err(|e| format!("{}: {e}", csv_path.display()))?;
    let h = rd
        .headers()
        .map_err(|e| format!("{}: {e}", csv_path.display()))?
        .clone();
    let names = [
        "t",
        "x",
        "y",
        "z",
        "phi",
        "theta",
        "psi",
        "vx",
        "vy",
        "vz",
        "phi_dot",
        "theta_dot",
        "psi_dot",
        "q1",
        "q2",
        "f1",
        "f2",
        "f3",
        "f4",
        "f5",
        "f6",
        "status",
    ];
    let idx: Vec<usize> = names.iter().map(|n| col(&h, n)).collect::<Result<_, _>>()?;
    let file =
        std::fs::File::create(&out_path).map_err(|e| format!("{}: {e}", out_path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    let mut header = MavHeader {
        system_id: 1,
        component_id: 1,
        sequence: 0,
    };
    let mut frames = 0u64;
    let mut next_heartbeat = 0.0;
    let cos_lat = HOME.0.to_radians().cos();
    for (line, rec) in rd.records().enumerate() {
        let rec = rec.map_err(|e| format!("{}: {e}", csv_path.display()))?;
        let mut v = [0.0f64; 22];
        for (k, &i) in idx.iter().enumerate() {
            let s = rec.get(i).unwrap_or("");
            v[k] = s.parse().map_err(|_| {
                format!(
                    "{} row {}: `{}` = `{s}` is not a number",
                    csv_path.display(),
                    line + 2,
                    names[k]
                )
            })?;
        }
        let [t, x, y, z, phi, theta, psi, vx, vy, vz, dphi, dtheta, dpsi, q1, q2, f1, f2, f3, f4, f5, f6, status] =
            v;
        let ms = (t * 1000.0).round() as u32;
        let stamp = start + (t * 1e6).round() as u64;
        let (n, e, d) = (x, -y, -z);
        let mut msgs = Vec::with_capacity(8);
        if t >= next_heartbeat {
            next_heartbeat += 1.0;
            msgs.push(MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                custom_mode: 6 << 16, // PX4 OFFBOARD: the scenario's trajectory
                mavtype: MavType::MAV_TYPE_HEXAROTOR,
                autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
                base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                    | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
                system_status: MavState::MAV_STATE_ACTIVE,
                mavlink_version: 3,
            }));
        }
        msgs.push(MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: ms,
            roll: phi as f32,
            pitch: -theta as f32,
            yaw: wrap_pi(-psi) as f32,
            rollspeed: dphi as f32,
            pitchspeed: -dtheta as f32,
            yawspeed: -dpsi as f32,
        }));
        msgs.push(MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: ms,
            x: n as f32,
            y: e as f32,
            z: d as f32,
            vx: vx as f32,
            vy: -vy as f32,
            vz: -vz as f32,
        }));
        let lat = HOME.0 + (n / EARTH_RADIUS).to_degrees();
        let lon = HOME.1 + (e / (EARTH_RADIUS * cos_lat)).to_degrees();
        let cms = |v: f64| (v * 100.0).clamp(-32767.0, 32767.0) as i16;
        msgs.push(MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: ms,
            lat: (lat * 1e7).round() as i32,
            lon: (lon * 1e7).round() as i32,
            alt: ((HOME.2 - d) * 1000.0).round() as i32,
            relative_alt: (-d * 1000.0).round() as i32,
            vx: cms(vx),
            vy: cms(-vy),
            vz: cms(-vz),
            hdg: ((wrap_pi(-psi).to_degrees() + 360.0) % 360.0 * 100.0).min(35999.0) as u16,
        }));
        let mut actuator = [0.0f32; 32];
        for (a, f) in actuator.iter_mut().zip([f1, f2, f3, f4, f5, f6]) {
            *a = f as f32;
        }
        msgs.push(MavMessage::ACTUATOR_OUTPUT_STATUS(
            ACTUATOR_OUTPUT_STATUS_DATA {
                time_usec: (t * 1e6).round() as u64,
                active: 6,
                actuator,
            },
        ));
        for (name, value) in [("q1", q1), ("q2", q2), ("status", status)] {
            msgs.push(MavMessage::NAMED_VALUE_FLOAT(NAMED_VALUE_FLOAT_DATA {
                time_boot_ms: ms,
                value: value as f32,
                name: name.into(),
            }));
        }
        for m in &msgs {
            w.write_all(&stamp.to_be_bytes())
                .and_then(|()| {
                    mavlink::write_v2_msg(&mut w, header, m)
                        .map(|_| ())
                        .map_err(std::io::Error::other)
                })
                .map_err(|e| format!("{}: {e}", out_path.display()))?;
            header.sequence = header.sequence.wrapping_add(1);
            frames += 1;
        }
    }
    w.flush()
        .map_err(|e| format!("{}: {e}", out_path.display()))?;
    Ok(frames)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two rows in, frames out: timestamp, then a MAVLink 2 frame that decodes to the row.
    #[test]
    fn rows_become_timestamped_frames() {
        let dir = std::env::temp_dir().join(format!("mmuav-sim-tlog-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cols = crate::output::TIMESERIES_HEADER;
        let mut text = cols.join(",") + "\n";
        for t in [0.0, 0.01] {
            let row: Vec<String> = cols
                .iter()
                .map(|c| match *c {
                    "t" => format!("{t}"),
                    "x" => "1.5".into(),
                    "y" => "2.0".into(),
                    "status" => "0".into(),
                    _ => "0.25".into(),
                })
                .collect();
            text += &(row.join(",") + "\n");
        }
        std::fs::write(dir.join("timeseries.csv"), text).unwrap();
        // 2 rows x 7 messages + 1 heartbeat.
        assert_eq!(write_run(&dir), Ok(15));
        let bytes = std::fs::read(dir.join("flight.tlog")).unwrap();
        let (first, n) = frame(&bytes[8..]);
        assert!(matches!(first, MavMessage::HEARTBEAT(_)), "{first:?}");
        let (att, _) = frame(&bytes[8 + n + 8..]);
        let MavMessage::ATTITUDE(a) = att else {
            panic!("{att:?}")
        };
        assert_eq!((a.roll, a.pitch, a.yawspeed), (0.25, -0.25, -0.25));
        // A bad cell is named.
        std::fs::write(
            dir.join("timeseries.csv"),
            cols.join(",") + "\n" + &"x,".repeat(cols.len() - 1) + "0\n",
        )
        .unwrap();
        let e = write_run(&dir).unwrap_err();
        assert!(e.contains("row 2") && e.contains("`t`"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// The MAVLink 2 frame at the start of `b` (header 10, payload, CRC 2) and its length.
    fn frame(b: &[u8]) -> (MavMessage, usize) {
        use mavlink::Message;
        assert_eq!(b[0], 0xFD);
        let len = usize::from(b[1]);
        let id = u32::from_le_bytes([b[7], b[8], b[9], 0]);
        let m = MavMessage::parse(mavlink::MavlinkVersion::V2, id, &b[10..10 + len]).unwrap();
        (m, 10 + len + 2)
    }
}
