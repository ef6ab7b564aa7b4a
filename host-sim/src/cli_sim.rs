//! `run`, `compare` and `plot` subcommands (owned by the simulator work; `PlotArgs` and `plot`
//! by the plots work).

use mmuav_core::controller::Variant;
use mmuav_sim::metrics::{ControllerSummary, PerOutput, Summary, OUTPUTS};
use mmuav_sim::output;
use mmuav_sim::pil::{self, PilOptions, PilReport};
use mmuav_sim::runner::{self, RunOptions};
use mmuav_sim::scenario::Scenario;
use std::path::{Path, PathBuf};

/// Arguments of `mmuav-sim run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Scenario file (TOML), e.g. scenarios/scenario2.toml.
    pub scenario: PathBuf,
    /// Controller: csmc, csmc-paper, csmc-dob, adaptive-t2, pt2fasmc, pt2fasmc-type1 or
    /// pt2fasmc-usd.
    #[arg(long, short, value_parser = parse_variant)]
    pub controller: Variant,
    /// Output directory (DIR/<controller>/timeseries.csv, events.csv, DIR/summary.json).
    #[arg(long, short)]
    pub out: PathBuf,
    /// Also write DIR/<controller>/flight.tlog, the run as a MAVLink telemetry log.
    #[arg(long)]
    pub tlog: bool,
    #[command(flatten)]
    pub pil: PilArgs,
}

/// Processor in the loop: the firmware under QEMU computes the commands.
#[derive(Debug, Clone, clap::Args)]
pub struct PilArgs {
    /// Processor in the loop: the PIL firmware under qemu-system-arm (mps2-an386, Cortex-M4F)
    /// computes every command over the link `--pil-link` names; also writes DIR/<controller>/pil.json and
    /// pil_instructions.{png,svg}. Build the firmware first: `cd benches/mcu && cargo build
    /// --release --bins`.
    #[arg(long)]
    pub pil: bool,
    /// The PIL firmware ELF (default: benches/mcu/target/thumbv7em-none-eabihf/release/pil).
    #[arg(long, requires = "pil")]
    pub pil_elf: Option<PathBuf>,
    /// The PIL link: uart (UART0, one byte per trip through QEMU's main loop) or semihost (the
    /// same frames over semihosting calls on QEMU's stdin and stdout, whole frames per call;
    /// docs/performance.md "Processor in the loop").
    #[arg(long, requires = "pil", default_value = "semihost")]
    pub pil_link: pil::PilLink,
}

impl PilArgs {
    /// The PIL options, if `--pil`.
    pub fn options(&self) -> Option<PilOptions> {
        self.pil.then(|| {
            let mut o = PilOptions::default();
            if let Some(e) = &self.pil_elf {
                o.elf = e.clone();
            }
            o.link = self.pil_link;
            o
        })
    }
}

/// Arguments of `mmuav-sim compare`.
#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// Scenario file (TOML), e.g. scenarios/scenario2.toml.
    pub scenario: PathBuf,
    /// Output directory (one sub-directory per controller, summary.json, plots/).
    #[arg(long, short)]
    pub out: PathBuf,
    /// Do not draw the plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Also write DIR/<controller>/flight.tlog for each controller (MAVLink telemetry logs).
    #[arg(long)]
    pub tlog: bool,
    #[command(flatten)]
    pub pil: PilArgs,
}

/// Arguments of `mmuav-sim plot`.
#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// Run directory of `run` or `compare` (holding `<controller>/timeseries.csv`); the figures
    /// are written to `DIR/plots/`.
    pub dir: std::path::PathBuf,
}

pub(crate) fn parse_variant(s: &str) -> Result<Variant, String> {
    Variant::ALL
        .into_iter()
        .find(|v| v.name() == s)
        .ok_or_else(|| {
            let names: Vec<&str> = Variant::ALL.iter().map(|v| v.name()).collect();
            format!("unknown controller `{s}` (one of {})", names.join(", "))
        })
}

fn mkdir(p: &Path) -> Result<(), String> {
    std::fs::create_dir_all(p).map_err(|e| format!("cannot create {}: {e}", p.display()))
}

pub fn run(a: RunArgs) -> Result<(), String> {
    let sc = Scenario::load(&a.scenario).map_err(|e| e.to_string())?;
    mkdir(&a.out)?;
    let opts = RunOptions { progress: true };
    let (s, report) = match a.pil.options() {
        None => (
            runner::run_controller(&sc, a.controller, Some(&a.out), opts)
                .map_err(|e| e.to_string())?,
            None,
        ),
        Some(p) => {
            let r = pil::run_controller_pil(&sc, a.controller, Some(&a.out), opts, &p)
                .map_err(|e| e.to_string())?;
            (r.summary, Some(r.report))
        }
    };
    // Merge into an existing summary of the same scenario, so single runs add up.
    let path = a.out.join("summary.json");
    let mut summary = match output::read_summary(&path) {
        Ok(old) if old.scenario == sc.name && old.duration_s == sc.duration_s => old,
        _ => Summary {
            scenario: sc.name.clone(),
            duration_s: sc.duration_s,
            controllers: Default::default(),
        },
    };
    summary
        .controllers
        .insert(a.controller.name().to_string(), s.clone());
    output::write_summary(&path, &summary).map_err(|e| e.to_string())?;
    print_run(a.controller.name(), &s);
    if let Some(r) = &report {
        print_pil(r);
    }
    if a.tlog {
        write_tlog(&a.out.join(a.controller.name()))?;
    }
    if sc.sensors.model == mmuav_sim::sensors::SensorModel::Real {
        // the estimator was in the loop: truth against estimate (plots/estimation.png)
        let files = mmuav_sim::plots::draw_estimation(&a.out).map_err(|e| format!("plots: {e}"))?;
        for f in files
            .iter()
            .filter(|f| f.extension().is_some_and(|e| e == "png"))
        {
            println!("drew {}", f.display());
        }
    }
    println!("wrote {}", a.out.display());
    Ok(())
}

fn write_tlog(dir: &Path) -> Result<(), String> {
    let n = mmuav_sim::tlog::write_run(dir)?;
    println!("wrote {n} frames to {}", dir.join("flight.tlog").display());
    Ok(())
}

fn print_pil(r: &PilReport) {
    let i = &r.instructions;
    println!(
        "  PIL: {} steps on the Cortex-M4F in {:.2} s wall ({:.3} x real time); instructions per step min {} median {} max {} (step {}, t = {:.3} s)",
        i.count, r.wall_s, r.real_time_factor, i.min, i.median, i.max, r.max_step.step, r.max_step.t
    );
    println!(
        "  PIL: stack high-water mark {} bytes in flight ({} in the set-up); frame errors {}, held steps {}, resends {}",
        r.link
            .stack_high_water_bytes
            .map_or("beyond the painted area".to_string(), |b| b.to_string()),
        r.link
            .stack_setup_high_water_bytes
            .map_or("beyond the painted area".to_string(), |b| b.to_string()),
        r.link.frame_errors,
        r.link.held_steps.len(),
        r.link.resends
    );
}

fn print_run(name: &str, s: &ControllerSummary) {
    println!(
        "{name}: {} steps in {:.2} s wall{}",
        s.steps,
        s.wall_s,
        if s.diverged { ", DIVERGED" } else { "" }
    );
    println!(
        "  ISE  x {:.4} y {:.4} z {:.4} psi {:.4} q1 {:.4} q2 {:.4}",
        s.ise.x, s.ise.y, s.ise.z, s.ise.psi, s.ise.q1, s.ise.q2
    );
    println!("  J1 {:.4e}  J2 {:.4e}", s.j1, s.j2);
}

pub fn compare(a: CompareArgs) -> Result<(), String> {
    let sc = Scenario::load(&a.scenario).map_err(|e| e.to_string())?;
    mkdir(&a.out)?;
    let (summary, reports) = match a.pil.options() {
        None => (
            runner::compare(
                &sc,
                &Variant::ALL,
                Some(&a.out),
                RunOptions { progress: true },
            )
            .map_err(|e| e.to_string())?,
            Vec::new(),
        ),
        Some(p) => compare_pil(&sc, &a.out, &p)?,
    };
    print!("{}", tables(&summary, sc.dt()));
    for r in &reports {
        println!("{}:", r.controller);
        print_pil(r);
    }
    if !a.no_plots {
        draw_plots(&a.out)?;
    }
    if a.tlog {
        for v in Variant::ALL {
            write_tlog(&a.out.join(v.name()))?;
        }
    }
    println!("wrote {}", a.out.display());
    Ok(())
}

/// `compare --pil`: every variant in PIL, one QEMU per variant (in parallel as `compare`'s host
/// runs are), then `summary.json` as `compare` writes it.
fn compare_pil(
    sc: &Scenario,
    out: &Path,
    p: &PilOptions,
) -> Result<(Summary, Vec<PilReport>), String> {
    use rayon::prelude::*;
    let runs: Vec<Result<pil::PilRun, String>> = Variant::ALL
        .par_iter()
        .map(|&v| {
            pil::run_controller_pil(sc, v, Some(out), RunOptions { progress: false }, p)
                .map_err(|e| format!("{}: {e}", v.name()))
        })
        .collect();
    let mut summary = Summary {
        scenario: sc.name.clone(),
        duration_s: sc.duration_s,
        controllers: Default::default(),
    };
    let mut reports = Vec::new();
    for r in runs {
        let r = r?;
        summary
            .controllers
            .insert(r.report.controller.clone(), r.summary);
        reports.push(r.report);
    }
    output::write_summary(&out.join("summary.json"), &summary).map_err(|e| e.to_string())?;
    Ok((summary, reports))
}

fn draw_plots(dir: &Path) -> Result<(), String> {
    let files = mmuav_sim::plots::draw_all(dir).map_err(|e| format!("plots: {e}"))?;
    println!(
        "drew {} plot files in {}",
        files.len(),
        dir.join("plots").display()
    );
    Ok(())
}

/// Table 6 of the paper (faulty operation): ISE, IAE, ITAE on x, y, z.
const PAPER_TABLE6: [(&str, [[f64; 3]; 3]); 4] = [
    (
        "[45]",
        [[1.37, 1.26, 1.08], [4.63, 3.8, 0.708], [29.36, 22.7, 9.38]],
    ),
    (
        "[46]",
        [[1.25, 1.14, 0.95], [3.85, 2.25, 0.910], [25.12, 18.5, 8.15]],
    ),
    (
        "[55]",
        [
            [1.13, 1.05, 0.86],
            [3.23, 2.05, 0.805],
            [21.32, 11.05, 6.43],
        ],
    ),
    (
        "proposed",
        [[0.12, 0.11, 0.012], [1.34, 1.02, 0.12], [10.24, 7.21, 1.32]],
    ),
];

/// Table 5 of the paper: J1, J2 with p = 4500.
const PAPER_TABLE5: [(&str, f64, f64); 2] = [("CSMC", 6.13e4, 5.73e4), ("PT2ASMC", 1.03e4, 2.28e4)];

/// The controllers of a summary in `Variant::ALL` order, then any others.
fn ordered(s: &Summary) -> Vec<(&str, &ControllerSummary)> {
    let mut v: Vec<(&str, &ControllerSummary)> = Variant::ALL
        .iter()
        .filter_map(|x| s.controllers.get_key_value(x.name()))
        .map(|(k, c)| (k.as_str(), c))
        .collect();
    for (k, c) in &s.controllers {
        if !v.iter().any(|(n, _)| n == k) {
            v.push((k.as_str(), c));
        }
    }
    v
}

/// A number in 10 columns: fixed point down to 1e-3, scientific below.
fn num(v: f64) -> String {
    if v != 0.0 && v.abs() < 1e-3 {
        format!("{v:>10.2e}")
    } else {
        format!("{v:>10.4}")
    }
}

/// The printed comparison in the layout of Tables 5 and 6, the paper's numbers beside ours.
pub fn tables(s: &Summary, dt: f64) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    let ctrls = ordered(s);
    let _ = writeln!(o, "\nScenario {} ({} s)\n", s.scenario, s.duration_s);
    let _ = writeln!(
        o,
        "Table 5: paper J1/J2 (104)-(105), p = 4500 samples (J1 is mostly U4's trim thrust)"
    );
    let _ = writeln!(o, "{:<24} {:>12} {:>12}", "Controller", "J1", "J2");
    for (name, j1, j2) in PAPER_TABLE5 {
        let _ = writeln!(
            o,
            "{:<24} {:>12.3e} {:>12.3e}",
            format!("paper {name}"),
            j1,
            j2
        );
    }
    for &(name, c) in &ctrls {
        let _ = writeln!(
            o,
            "{:<24} {:>12.3e} {:>12.3e}{}",
            format!("ours {name}"),
            c.j1,
            c.j2,
            if c.diverged {
                "  (diverged: sums up to the stop)"
            } else {
                ""
            }
        );
    }
    for base in ["csmc-paper", "csmc"] {
        if let (Some(c), Some(p)) = (s.controllers.get(base), s.controllers.get("pt2fasmc")) {
            let _ = writeln!(
                o,
                "{:<24} {:>12.2} {:>12.2}   (paper CSMC/PT2ASMC: {:.2}, {:.2})",
                format!("ratio {base}/pt2fasmc"),
                c.j1 / p.j1,
                c.j2 / p.j2,
                6.13 / 1.03,
                5.73 / 2.28
            );
        }
    }
    let _ = writeln!(
        o,
        "\nTable 6 layout: ISE, IAE, ITAE of x, y, z (paper rows: its faulty-operation run)"
    );
    let _ = writeln!(
        o,
        "{:<6} {:<24} {:>10} {:>10} {:>10}",
        "", "Control method", "x", "y", "z"
    );
    for (ci, crit) in ["ISE", "IAE", "ITAE"].iter().enumerate() {
        for (name, vals) in PAPER_TABLE6 {
            let v = vals[ci];
            let _ = writeln!(
                o,
                "{:<6} {:<24} {:>10.4} {:>10.4} {:>10.4}",
                crit,
                format!("paper {name}"),
                v[0],
                v[1],
                v[2]
            );
        }
        for &(name, c) in &ctrls {
            let p = [c.ise, c.iae, c.itae][ci];
            let _ = writeln!(
                o,
                "{:<6} {:<24} {} {} {}{}",
                crit,
                format!("ours {name}"),
                num(p.x),
                num(p.y),
                num(p.z),
                if c.diverged { "  (diverged)" } else { "" }
            );
        }
    }
    let from = ctrls.first().map_or(0.0, |(_, c)| c.after_transient.from_s);
    for (title, pick) in [
        (
            "ISE, whole run".to_string(),
            (|c: &ControllerSummary| c.ise) as fn(&ControllerSummary) -> PerOutput,
        ),
        (
            format!("ISE after the initial transient (t >= {from} s)"),
            |c: &ControllerSummary| c.after_transient.ise,
        ),
        (
            format!("IAE after the initial transient (t >= {from} s)"),
            |c: &ControllerSummary| c.after_transient.iae,
        ),
        (
            format!("ITAE after the initial transient (t >= {from} s)"),
            |c: &ControllerSummary| c.after_transient.itae,
        ),
    ] {
        let _ = writeln!(o, "\n{title}");
        let _ = write!(o, "{:<24}", "Controller");
        for n in OUTPUTS {
            let _ = write!(o, " {n:>10}");
        }
        let _ = writeln!(o);
        for &(name, c) in &ctrls {
            let _ = write!(o, "{name:<24}");
            for v in pick(c).to_array() {
                let _ = write!(o, " {}", num(v));
            }
            let _ = writeln!(o, "{}", if c.diverged { "  (diverged)" } else { "" });
        }
    }
    let _ = writeln!(
        o,
        "\nChattering at the control rate: increment energy 1/2 sum |dv|^2 and total variation \
         sum |dv|_1"
    );
    let _ = writeln!(
        o,
        "{:<24} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "Controller", "IE U1..U3", "IE tau", "IE rotors", "TV U1..U3", "TV tau", "TV rotors"
    );
    for &(name, c) in &ctrls {
        let (e, t) = (c.chattering.increment_energy, c.chattering.total_variation);
        let _ = writeln!(
            o,
            "{name:<24} {} {} {} {} {} {}{}",
            num(e.u1_u3),
            num(e.tau),
            num(e.rotors),
            num(t.u1_u3),
            num(t.tau),
            num(t.rotors),
            if c.diverged { "  (diverged)" } else { "" }
        );
    }
    let _ = writeln!(o, "\nFraction of steps with a status flag");
    let _ = writeln!(
        o,
        "{:<24} {:>12} {:>12} {:>12}",
        "Controller", "tilt-limited", "alloc-sat", "gain-guarded"
    );
    for &(name, c) in &ctrls {
        let f = c.status_fraction;
        let _ = writeln!(
            o,
            "{name:<24} {:>12.4} {:>12.4} {:>12.4}",
            f.tilt_limited, f.allocation_saturated, f.gain_guarded
        );
    }
    let _ = writeln!(o, "\nWall time (real-time factor = simulated s / wall s)");
    for &(name, c) in &ctrls {
        let sim_s = c.steps as f64 * dt;
        let _ = writeln!(
            o,
            "  {name:<16} {sim_s:>7.2} s simulated in {:>7.2} s: {:>7.1} x real time",
            c.wall_s,
            sim_s / c.wall_s.max(1e-9)
        );
    }
    o
}

/// `mmuav-sim plot DIR`: redraws the paper's figures from the files of an earlier run.
pub fn plot(a: PlotArgs) -> Result<(), String> {
    let files = mmuav_sim::plots::draw_all(&a.dir).map_err(|e| e.to_string())?;
    for f in &files {
        println!("{}", f.display());
    }
    Ok(())
}
