//! `mmuav-gateway`: the simulated MMUAV as a PX4-SITL-style MAVLink 2 vehicle.
//!
//! ```text
//! mmuav-gateway sitl [--scenario FILE] [--sensors FILE] [--speed X|max] [--gcs CONN] [--offboard CONN]
//!                    [--signing-key FILE] [--home LAT,LON,ALT] [--rate NAME=HZ]...
//!                    [--tlog FILE]
//! ```
//! See `docs/mavlink.md`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use clap::{Parser, Subcommand};
use mmuav_core::controller::Variant;
use mmuav_gateway::codec::parse_signing_key;
use mmuav_gateway::frames::Home;
use mmuav_gateway::gateway::{Envelope, Gateway, GatewayConfig};
use mmuav_gateway::link::{Link, LinkSpec};
use mmuav_gateway::runner::{self, Speed};
use mmuav_gateway::sim_vehicle::{SimVehicle, DEFAULT_CONTROLLER, DEFAULT_SCENARIO};
use mmuav_gateway::streams::{Scheduler, Stream};
use mmuav_gateway::tlog::Tlog;
use mmuav_sim::scenario::Scenario;
use mmuav_sim::sensors::{SensorModel, SensorsSpec};

#[derive(Parser, Debug)]
#[command(
    name = "mmuav-gateway",
    version,
    about = "PX4-SITL-style MAVLink 2 gateway for the simulated mmuav"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the closed loop (plant + controller + allocation) paced to the wall clock and speak
    /// MAVLink 2 over UDP.
    Sitl(SitlArgs),
}

#[derive(clap::Args, Debug)]
struct SitlArgs {
    /// Scenario TOML (default: the built-in on-the-ground scenario, scenarios/sitl.toml).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Sensors: a TOML file with a [sensors] section (host-sim/src/sensors/spec.rs; any other
    /// section is ignored, so a scenario file serves) replacing the scenario's, e.g.
    /// `[sensors.fix] source = "rtk_gnss"`, or `model = "true_state"` for the true state.
    #[arg(long, value_name = "FILE")]
    sensors: Option<PathBuf>,
    /// Controller: pt2fasmc (the default), pt2fasmc-type1, pt2fasmc-usd, csmc-dob, csmc,
    /// csmc-paper, adaptive-t2.
    #[arg(long, default_value = DEFAULT_CONTROLLER.name())]
    controller: String,
    /// Simulation speed: a factor of real time (0 < X <= 1000) or `max`.
    #[arg(long, default_value = "1")]
    speed: String,
    /// Ground-station link, rust-mavlink connection string.
    #[arg(long, default_value = "udpout:127.0.0.1:14550")]
    gcs: String,
    /// Offboard-API link (MAVSDK, ROS), rust-mavlink connection string.
    #[arg(long, default_value = "udpout:127.0.0.1:14540")]
    offboard: String,
    /// MAVLink 2 signing key: a file of 64 hex characters (or 32 raw bytes). Outgoing frames
    /// are signed; unsigned or replayed incoming frames are refused.
    #[arg(long)]
    signing_key: Option<PathBuf>,
    /// Home position LAT,LON,ALT (degrees, degrees, m AMSL).
    #[arg(long, default_value = "47.397742,8.545594,488.0")]
    home: String,
    /// Stream rate NAME=HZ (0 = off), repeatable; NAME as in docs/mavlink.md, e.g. attitude=20.
    #[arg(long = "rate", value_name = "NAME=HZ")]
    rates: Vec<String>,
    /// Largest |x|, |y| of a setpoint, m.
    #[arg(long, default_value_t = 100.0)]
    max_distance: f32,
    /// Highest setpoint altitude, m.
    #[arg(long, default_value_t = 50.0)]
    max_altitude: f32,
    /// Start at the scenario's initial state, armed and holding it, instead of disarmed on the
    /// ground.
    #[arg(long)]
    airborne: bool,
    /// Tell the controller which rotors failed (a perfect failure detector) so the allocation
    /// redistributes; by default only the plant knows.
    #[arg(long)]
    tell_controller: bool,
    /// Write every frame sent to FILE in the .tlog format (MAVProxy's and QGroundControl's
    /// telemetry log: pymavlink, MAVExplorer, PlotJuggler open it).
    #[arg(long, value_name = "FILE")]
    tlog: Option<PathBuf>,
    /// Stop after this much simulated time, s (default: run until Ctrl-C / SIGTERM).
    #[arg(long)]
    duration: Option<f64>,
    /// Processor in the loop: the PIL firmware under qemu-system-arm (mps2-an386, Cortex-M4F)
    /// computes every command (and, with real sensors, runs the estimator) over the link
    /// `--pil-link` names. The controller's parameters are fixed when it starts (PARAM_SET is refused). Build
    /// the firmware first: `cd benches/mcu && cargo build --release --bins`.
    #[arg(long)]
    pil: bool,
    /// The PIL firmware ELF (default: benches/mcu/target/thumbv7em-none-eabihf/release/pil).
    #[arg(long, requires = "pil")]
    pil_elf: Option<PathBuf>,
    /// The PIL link: uart or semihost (as `mmuav-sim run --pil-link`).
    #[arg(long, requires = "pil", default_value = "semihost")]
    pil_link: mmuav_sim::pil::PilLink,
}

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    let cli = Cli::parse();
    match cli.command {
        Command::Sitl(a) => match sitl(a) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("mmuav-gateway: {e}");
                ExitCode::from(2)
            }
        },
    }
}

fn scheduler(rates: &[String]) -> Result<Scheduler, String> {
    let mut s = Scheduler::default();
    for r in rates {
        let (name, hz) = r
            .split_once('=')
            .ok_or_else(|| format!("--rate `{r}`: expected NAME=HZ"))?;
        let stream = Stream::ALL
            .into_iter()
            .find(|st| st.name() == name)
            .ok_or_else(|| {
                let names: Vec<_> = Stream::ALL.iter().map(|s| s.name()).collect();
                format!(
                    "--rate `{r}`: unknown stream `{name}` (one of {})",
                    names.join(", ")
                )
            })?;
        let hz: f64 = hz
            .parse()
            .map_err(|_| format!("--rate `{r}`: `{hz}` is not a number"))?;
        s.set_rate(stream, hz)
            .map_err(|e| format!("--rate `{r}`: {e}"))?;
    }
    Ok(s)
}

fn sitl(a: SitlArgs) -> Result<(), String> {
    let mut scenario = match &a.scenario {
        Some(p) => Scenario::load(p).map_err(|e| format!("{}: {e}", p.display()))?,
        None => Scenario::from_toml_str(DEFAULT_SCENARIO)
            .map_err(|e| format!("built-in scenario: {e}"))?,
    };
    if let Some(p) = &a.sensors {
        let text =
            std::fs::read_to_string(p).map_err(|e| format!("--sensors {}: {e}", p.display()))?;
        scenario.sensors = SensorsSpec::from_toml_section(&text, scenario.timing.control_hz)
            .map_err(|e| format!("--sensors {}: {e}", p.display()))?;
    }
    let variant: Variant = a.controller.parse().map_err(|_| {
        let names: Vec<_> = Variant::ALL.iter().map(|v| v.name()).collect();
        format!(
            "--controller `{}`: unknown controller (one of {})",
            a.controller,
            names.join(", ")
        )
    })?;
    let speed = Speed::parse(&a.speed)?;
    let home = Home::parse(&a.home)?;
    let signing_key = match &a.signing_key {
        Some(p) => {
            let bytes = std::fs::read(p).map_err(|e| format!("{}: {e}", p.display()))?;
            Some(parse_signing_key(&bytes).map_err(|e| format!("{}: {e}", p.display()))?)
        }
        None => None,
    };
    let positive = |v: f32| v.is_finite() && v > 0.0;
    if !(positive(a.max_distance) && positive(a.max_altitude)) {
        return Err("--max-distance and --max-altitude must be positive".into());
    }
    let cfg = GatewayConfig {
        home,
        envelope: Envelope {
            horizontal: a.max_distance,
            max_altitude: a.max_altitude,
            ..Envelope::default()
        },
        signing_key,
        scheduler: scheduler(&a.rates)?,
    };
    let mut links = Vec::new();
    for (what, s) in [("--gcs", &a.gcs), ("--offboard", &a.offboard)] {
        let spec = LinkSpec::parse(s).map_err(|e| format!("{what}: {e}"))?;
        links.push(Link::open(spec).map_err(|e| format!("{what}: {e}"))?);
    }
    let mut vehicle = SimVehicle::new(&scenario, variant, a.airborne, a.tell_controller)?;
    let pil = if a.pil {
        let mut o = mmuav_sim::pil::PilOptions::default();
        if let Some(e) = &a.pil_elf {
            o.elf = e.clone();
        }
        o.link = a.pil_link;
        Some(vehicle.start_pil(&o)?)
    } else {
        None
    };
    let mut gw = Gateway::new(cfg);

    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .map_err(|e| format!("cannot install the Ctrl-C/SIGTERM handler: {e}"))?;
    }
    let link_list: Vec<String> = links
        .iter()
        .map(|l| {
            let local = l.local_addr().map_or("?".into(), |a| a.to_string());
            format!("{} (local {local})", l.spec())
        })
        .collect();
    let sensors = match scenario.sensors.model {
        SensorModel::TrueState => "true state".to_string(),
        SensorModel::Real => format!("real ({:?} fixes, estimator)", scenario.sensors.fix.source),
    };
    eprintln!(
        "mmuav-gateway: {} on scenario `{}`, sensors {sensors}, speed {}, signing {}, links: {}",
        variant.name(),
        scenario.name,
        a.speed,
        if a.signing_key.is_some() { "on" } else { "off" },
        link_list.join(", ")
    );
    let mut tlog = match &a.tlog {
        Some(p) => Some(Tlog::create(p).map_err(|e| format!("--tlog: {e}"))?),
        None => None,
    };
    let report = runner::run_logged(
        &mut vehicle,
        &mut gw,
        &mut links,
        speed,
        a.duration,
        &stop,
        tlog.as_mut(),
    );
    let c = gw.counters();
    eprintln!(
        "mmuav-gateway: stopped at t_sim = {:.3} s after {:.3} s wall ({} steps, {} deadline misses (> {} periods late, latest {:.1} ms), {} lag resets, {} datagrams sent, {} send errors)",
        report.sim_time,
        report.wall_time,
        report.steps,
        report.deadline_misses,
        runner::DEADLINE_PERIODS,
        report.max_lateness_s * 1e3,
        report.lag_resets,
        report.sent,
        links.iter().map(|l| l.send_errors).sum::<u64>()
    );
    eprintln!("mmuav-gateway: counters {c:?}");
    if let Some(fc) = pil {
        let st = fc.finish().map_err(|e| format!("PIL: {e}"))?;
        let max = st.instructions.iter().copied().max().unwrap_or(0);
        eprintln!(
            "mmuav-gateway: PIL: {} steps computed by the firmware (max {max} instructions), real-time factor {:.3}, frame errors {}, held {}, timeouts {}",
            st.firmware_steps,
            report.sim_time / report.wall_time.max(1e-9),
            st.frame_errors,
            st.held_steps.len(),
            st.firmware_timeouts
        );
    }
    if let (Some(log), Some(p)) = (tlog, &a.tlog) {
        let n = log.finish().map_err(|e| format!("--tlog: {e}"))?;
        eprintln!("mmuav-gateway: wrote {n} frames to {}", p.display());
    }
    Ok(())
}
