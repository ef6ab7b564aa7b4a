//! `rotor-out` subcommand: the rotor-loss campaign of [`mmuav_sim::rotor_out`] on a rotor-out
//! scenario, its table, its JSON and the plots of the rotor 1 runs.

use mmuav_core::controller::Variant;
use mmuav_sim::faults::RotorFault;
use mmuav_sim::metrics::{Accumulator, Summary};
use mmuav_sim::output::{self, TimeseriesWriter};
use mmuav_sim::rotor_out::{self, Bounds, Case, CaseResult, Knowledge};
use mmuav_sim::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Arguments of `mmuav-sim rotor-out`.
#[derive(Debug, clap::Args)]
pub struct RotorOutArgs {
    /// The rotor-out scenario (TOML), e.g. scenarios/rotor-out.toml.
    pub scenario: PathBuf,
    /// Output directory: table.md, results.json, and rotor1-off-detected/ with the time series
    /// and plots of rotor 1 off (every controller, detected).
    #[arg(long, short)]
    pub out: PathBuf,
    /// Only the six rotors off with PT2FASMC, detected (what the test covers).
    #[arg(long)]
    pub quick: bool,
    /// Worker threads (default: the available parallelism).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Do not draw the plots.
    #[arg(long)]
    pub no_plots: bool,
}

fn mkdir(p: &Path) -> Result<(), String> {
    std::fs::create_dir_all(p).map_err(|e| format!("cannot create {}: {e}", p.display()))
}

/// Runs one case; for the plotted cases also writes `plot_dir/<controller>/` files.
fn run_one(base: &Scenario, case: &Case, plot_dir: Option<&Path>) -> Result<CaseResult, String> {
    let Some(dir) = plot_dir else {
        return rotor_out::run_case(base, case, Bounds::default(), |_| {})
            .map(|r| r.0)
            .map_err(|e| e.to_string());
    };
    let sub = dir.join(case.variant.name());
    mkdir(&sub)?;
    let mut w = TimeseriesWriter::create(&sub.join("timeseries.csv")).map_err(|e| e.to_string())?;
    let every = base.timing.record_every as u64;
    let mut acc = Accumulator::new(
        base.dt(),
        base.total_steps(),
        base.metrics.chattering_samples as u64,
    );
    let mut err = None;
    let (res, sim) = rotor_out::run_case(base, case, Bounds::default(), |r| {
        acc.push(r);
        if r.step % every == 0 && err.is_none() {
            if let Err(e) = w.write(r) {
                err = Some(e.to_string());
            }
        }
    })
    .map_err(|e| e.to_string())?;
    if let Some(e) = err {
        return Err(e);
    }
    w.finish().map_err(|e| e.to_string())?;
    output::write_events(&sub.join("events.csv"), sim.events()).map_err(|e| e.to_string())?;
    let summary_path = dir.join("summary.json");
    let mut summary = output::read_summary(&summary_path).unwrap_or(Summary {
        scenario: base.name.clone(),
        duration_s: base.duration_s,
        controllers: Default::default(),
    });
    summary.controllers.insert(
        case.variant.name().into(),
        acc.finish(sim.diverged().is_some(), 0.0),
    );
    output::write_summary(&summary_path, &summary).map_err(|e| e.to_string())?;
    Ok(res)
}

pub fn rotor_out(a: RotorOutArgs) -> Result<(), String> {
    let base = Scenario::load(&a.scenario).map_err(|e| e.to_string())?;
    rotor_out::timeline(&base)?;
    mkdir(&a.out)?;
    let cases: Vec<Case> = if a.quick {
        (1..=6)
            .map(|rotor| Case {
                rotor,
                variant: Variant::Pt2fasmc,
                knowledge: Knowledge::Detected,
                fault: RotorFault::Off,
                grown_mass: false,
            })
            .collect()
    } else {
        rotor_out::campaign()
    };
    let plot_dir = a.out.join("rotor1-off-detected");
    let plotted = |c: &Case| {
        c.rotor == 1
            && c.knowledge == Knowledge::Detected
            && c.fault == RotorFault::Off
            && !c.grown_mass
    };
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<CaseResult, String>>>> =
        Mutex::new(vec![None; cases.len()]);
    // The plotted runs share summary.json: one worker writes them, in order.
    let summary_lock = Mutex::new(());
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(case) = cases.get(i) else { break };
                let r = if plotted(case) {
                    let _g = summary_lock.lock();
                    run_one(&base, case, Some(&plot_dir))
                } else {
                    run_one(&base, case, None)
                };
                if let Some(r) = &r.as_ref().ok() {
                    eprintln!(
                        "rotor {} {} {} {}{}: {}",
                        r.rotor,
                        r.fault,
                        r.controller,
                        r.knowledge,
                        if r.grown_mass { " grown mass" } else { "" },
                        if r.survived { "survived" } else { "lost" }
                    );
                }
                if let Ok(mut v) = results.lock() {
                    v[i] = Some(r);
                }
            });
        }
    });
    let results = results.into_inner().map_err(|_| "a worker panicked")?;
    let mut done = Vec::new();
    for r in results {
        done.push(r.ok_or("a case was not run")??);
    }
    let table = rotor_out::markdown_table(&done);
    let write = |name: &str, text: &str| {
        let p = a.out.join(name);
        std::fs::write(&p, text).map_err(|e| format!("cannot write {}: {e}", p.display()))
    };
    write("table.md", &table)?;
    write(
        "results.json",
        &serde_json::to_string_pretty(&done).map_err(|e| e.to_string())?,
    )?;
    print!("{table}");
    if !a.no_plots && plot_dir.is_dir() {
        let files = mmuav_sim::plots::draw_all(&plot_dir).map_err(|e| e.to_string())?;
        eprintln!(
            "{} plot files in {}",
            files.len(),
            plot_dir.join(mmuav_sim::plots::PLOT_DIR).display()
        );
    }
    let lost = done.iter().filter(|r| !r.survived).count();
    eprintln!(
        "{} cases, {} survived, {lost} lost",
        done.len(),
        done.len() - lost
    );
    Ok(())
}
