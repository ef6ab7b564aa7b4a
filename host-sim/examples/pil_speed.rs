//! Where a PIL run's wall time goes: flies the first seconds of Scenario 2 with PT2FASMC in PIL
//! and prints the wall time, the real-time factor and the split of each step's exchange (to the
//! first reply frame, the rest of the reply, the host's own work), for a QEMU `-icount` option.
//! A measurement, not a test (it asserts nothing about time).
//!
//! ```text
//! cargo run --profile ci -p mmuav-sim --example pil_speed -- [SECONDS] [ICOUNT] [--no-timeout] [--semihost]
//! cargo run --profile ci -p mmuav-sim --example pil_speed -- 2 shift=0,sleep=off --no-timeout
//! cargo run --profile ci -p mmuav-sim --example pil_speed -- 2 shift=0 --semihost
//! ```
//! (`sleep=off` lets QEMU warp its clock to the next timer deadline while the firmware sleeps,
//! so the firmware's own timeout would fire at once: `--no-timeout` turns it off.)

use mmuav_core::controller::Variant;
use mmuav_sim::pil::{PilComputer, PilOptions};
use mmuav_sim::scenario::Scenario;
use mmuav_sim::sim::Simulation;
use std::time::{Duration, Instant};

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let pos: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    let seconds: f64 = pos
        .first()
        .map_or(Ok(2.0), |s| s.parse())
        .map_err(|e| format!("SECONDS: {e}"))?;
    let mut opts = PilOptions::default();
    if let Some(i) = pos.get(1) {
        opts.icount = (*i).clone();
    }
    if args.iter().any(|a| a == "--no-timeout") {
        opts.firmware_timeout = Duration::ZERO;
    }
    if args.iter().any(|a| a == "--semihost") {
        opts.link = mmuav_sim::pil::PilLink::Semihost;
    }
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/scenario2.toml");
    let mut sc = Scenario::load(path).map_err(|e| e.to_string())?;
    sc.duration_s = seconds;
    let mut sim = Simulation::new(&sc, Variant::Pt2fasmc).map_err(|e| e.to_string())?;
    let t0 = Instant::now();
    let fc = PilComputer::start_for(&sim, &opts).map_err(|e| e.to_string())?;
    sim.set_flight_computer(Box::new(fc.clone()));
    let t1 = Instant::now();
    while !sim.finished() {
        sim.step();
        if let Some(d) = sim.diverged() {
            return Err(d.to_string());
        }
    }
    let flight = t1.elapsed().as_secs_f64();
    let st = fc.finish().map_err(|e| e.to_string())?;
    let n = f64::from(st.firmware_steps.max(1));
    let first = st.wall_to_first_reply_s / n * 1e6;
    let rest = st.wall_reply_rest_s / n * 1e6;
    let per_step = flight / n * 1e6;
    println!(
        "link {}, icount {}: {} steps, set-up {:.2} s, flight {:.2} s wall, real-time factor {:.3}; per step {:.0} us: \
         to the first reply frame {:.0} us, rest of the reply {:.0} us, host {:.0} us; {:.0} bytes out per step",
        opts.link.name(),
        opts.icount,
        st.firmware_steps,
        (t1 - t0).as_secs_f64(),
        flight,
        seconds / flight,
        per_step,
        first,
        rest,
        per_step - first - rest,
        st.step_bytes_out as f64 / n
    );
    Ok(())
}
