//! Running whole scenarios: one controller ([`run_controller`]) or all of them
//! ([`compare`]), writing the run output files of [`crate::output`] and the figures of
//! [`crate::metrics`].

use crate::metrics::{Accumulator, ControllerSummary, Summary};
use crate::output::{self, OutputError, TimeseriesWriter};
use crate::scenario::Scenario;
use crate::sim::{SimError, Simulation};
use mmuav_core::controller::Variant;
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::Path;
use std::time::{Duration, Instant};

/// Why a run could not be done.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Building the simulation failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// Writing output failed.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// Options of a run.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOptions {
    /// Show a progress bar on stderr (only drawn when stderr is a terminal and the run has
    /// lasted more than a second).
    pub progress: bool,
}

/// Run `variant` on `scenario` to the end (or until it diverges). With `dir`, write
/// `dir/<name>/timeseries.csv` and `events.csv`.
pub fn run_controller(
    scenario: &Scenario,
    variant: Variant,
    dir: Option<&Path>,
    opts: RunOptions,
) -> Result<ControllerSummary, RunError> {
    let mut sim = Simulation::new(scenario, variant)?;
    run_simulation(&mut sim, variant.name(), dir, opts)
}

/// Run `sim` to the end of its scenario (or until it diverges) as [`run_controller`] does, the
/// files under `dir/<name>/`: for a simulation set up beforehand (e.g. with an external
/// [`crate::sim::FlightComputer`]).
pub fn run_simulation(
    sim: &mut Simulation,
    name: &str,
    dir: Option<&Path>,
    opts: RunOptions,
) -> Result<ControllerSummary, RunError> {
    let scenario = sim.scenario().clone();
    let total = scenario.total_steps();
    let mut acc = Accumulator::new(
        scenario.dt(),
        total,
        scenario.metrics.chattering_samples as u64,
    )
    .with_transient(scenario.metrics.transient_s);
    let mut writer = match dir {
        Some(d) => {
            let sub = d.join(name);
            std::fs::create_dir_all(&sub).map_err(|source| OutputError::Io {
                path: sub.display().to_string(),
                source,
            })?;
            Some(TimeseriesWriter::create(&sub.join("timeseries.csv"))?)
        }
        None => None,
    };
    let every = scenario.timing.record_every as u64;
    let start = Instant::now();
    let bar = indicatif::ProgressBar::hidden();
    bar.set_length(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg:>15} [{bar:40}] {percent:>3}% {elapsed_precise} eta {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_message(name.to_string());
    let show = opts.progress && std::io::stderr().is_terminal();
    let mut shown = false;
    while !sim.finished() && sim.diverged().is_none() {
        let rec = *sim.step();
        acc.push(&rec);
        if let Some(w) = writer.as_mut() {
            if rec.step.is_multiple_of(every) {
                w.write(&rec)?;
            }
        }
        if show && rec.step.is_multiple_of(1000) {
            if !shown && start.elapsed() > Duration::from_secs(1) {
                bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
                shown = true;
            }
            bar.set_position(rec.step);
        }
    }
    if shown {
        bar.finish_and_clear();
    }
    let wall = start.elapsed().as_secs_f64();
    if let Some(w) = writer {
        w.finish()?;
    }
    if let Some(d) = dir {
        output::write_events(&d.join(name).join("events.csv"), sim.events())?;
    }
    Ok(acc.finish(sim.diverged().is_some(), wall))
}

/// Run `variants` on `scenario` in parallel (one rayon task per controller: the runs share
/// nothing but the scenario, and each writes its own sub-directory), write their files and
/// `dir/summary.json`. The results do not depend on the order or the thread count. With more
/// than one controller the per-run progress bars are off (they would overwrite each other);
/// `compare`'s tables give each run's wall time and real-time factor afterwards (each run is
/// timed on its own thread).
pub fn compare(
    scenario: &Scenario,
    variants: &[Variant],
    dir: Option<&Path>,
    opts: RunOptions,
) -> Result<Summary, RunError> {
    use rayon::prelude::*;
    let opts = RunOptions {
        progress: opts.progress && variants.len() == 1,
    };
    let runs: Vec<(Variant, Result<ControllerSummary, RunError>)> = variants
        .par_iter()
        .map(|&v| (v, run_controller(scenario, v, dir, opts)))
        .collect();
    let mut controllers = BTreeMap::new();
    for (v, s) in runs {
        controllers.insert(v.name().to_string(), s?);
    }
    let summary = Summary {
        scenario: scenario.name.clone(),
        duration_s: scenario.duration_s,
        controllers,
    };
    if let Some(d) = dir {
        output::write_summary(&d.join("summary.json"), &summary)?;
    }
    Ok(summary)
}
