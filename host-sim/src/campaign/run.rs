//! Running the runs of a campaign (every controller on the same draws, in parallel with rayon),
//! the rows of `runs.csv` and the `summary.json` computed from them.

use super::spec::{Campaign, CampaignError, Draw, CHANNELS};
use super::table::Table;
use crate::metrics::{Accumulator, TrackWatch, LOST_TRACK, OUTPUTS};
use crate::sim::Simulation;
use mmuav_core::controller::Variant;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::IsTerminal;

/// The figures of a run, in the column order of `runs.csv` (each an f64).
pub fn figure_names() -> Vec<String> {
    let mut v = Vec::new();
    for crit in ["ise", "iae", "itae"] {
        for o in OUTPUTS {
            v.push(format!("{crit}_{o}"));
        }
    }
    v.push("j1".into());
    v.push("j2".into());
    for o in OUTPUTS {
        v.push(format!("max_err_{o}"));
    }
    v
}

/// The header of `runs.csv` for a campaign: run, seed, controller, the drawn parameters, the
/// figures, diverged, why, when_s, steps, lost_track (the [`LOST_TRACK`] rule broke before the
/// run ended, diverged or not), lost_track_s (when first; empty while tracking).
pub fn header(c: &Campaign) -> Vec<String> {
    let mut h: Vec<String> = ["run", "seed", "controller"].map(String::from).to_vec();
    for ch in CHANNELS {
        for col in ["kind", "size", "onset_s"] {
            h.push(format!("{}_{col}", ch.name()));
        }
    }
    for r in 1..=6 {
        for col in ["kind", "value", "onset_s"] {
            h.push(format!("rotor{r}_{col}"));
        }
    }
    h.push("param_change_s".into());
    if let Some(m) = &c.spec.mass {
        for k in m.factors.keys() {
            h.push(format!("{k}_factor"));
        }
    }
    for k in [
        "disturbance_scale",
        "noise_scale",
        "x0_offset",
        "y0_offset",
        "z0_offset",
        "phi0_offset",
        "theta0_offset",
        "psi0_offset",
    ] {
        h.push(k.into());
    }
    h.extend(figure_names());
    for k in [
        "diverged",
        "why",
        "when_s",
        "steps",
        "lost_track",
        "lost_track_s",
    ] {
        h.push(k.into());
    }
    h
}

/// The outcome of one controller on one drawn scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The figures, [`figure_names`] order.
    pub figures: Vec<f64>,
    /// Why it was stopped, if it diverged.
    pub why: Option<String>,
    /// When it was stopped, s.
    pub when_s: f64,
    /// Control steps simulated.
    pub steps: u64,
    /// When the run first broke the [`LOST_TRACK`] rule, s (`None`: it tracked to its end).
    pub lost_track_s: Option<f64>,
}

/// Run one controller on one scenario to the end or to divergence.
pub fn run_one(sc: &crate::scenario::Scenario, v: Variant) -> Result<Outcome, String> {
    run_one_with(sc, v, None).map(|(o, _)| o)
}

/// What a PIL run of a campaign reports besides its figures (a row of `pil.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct PilOutcome {
    /// Steps the firmware computed.
    pub steps: u64,
    /// min / median / max instructions per `Controller::step`.
    pub instructions: [u32; 3],
    /// The step with the most.
    pub max_step: u64,
    /// Max instructions per `Estimator::step` (real sensors; 0 without).
    pub estimator_max: u32,
    /// Frame errors, held steps, firmware timeouts.
    pub link: [u32; 3],
    /// Stack high-water mark of the flight, bytes (0: not measured).
    pub stack_bytes: u32,
    /// Wall time of the run, s.
    pub wall_s: f64,
}

/// [`run_one`], with `pil`: the firmware under QEMU computes every command (one QEMU for this
/// run, stopped by its pid when the run ends, also on error).
pub fn run_one_with(
    sc: &crate::scenario::Scenario,
    v: Variant,
    pil: Option<&crate::pil::PilOptions>,
) -> Result<(Outcome, Option<PilOutcome>), String> {
    let start = std::time::Instant::now();
    let mut sim = Simulation::new(sc, v).map_err(|e| e.to_string())?;
    let fc = match pil {
        Some(p) => {
            let fc = crate::pil::PilComputer::start_for(&sim, p).map_err(|e| e.to_string())?;
            sim.set_flight_computer(Box::new(fc.clone()));
            Some(fc)
        }
        None => None,
    };
    let mut acc = Accumulator::new(
        sc.dt(),
        sc.total_steps(),
        sc.metrics.chattering_samples as u64,
    );
    let mut watch = TrackWatch::new(LOST_TRACK);
    while !sim.finished() && sim.diverged().is_none() {
        let rec = *sim.step();
        acc.push(&rec);
        watch.push(&rec);
    }
    let s = acc.finish(sim.diverged().is_some(), 0.0);
    let mut figures = Vec::with_capacity(26);
    for p in [s.ise, s.iae, s.itae] {
        figures.extend(p.to_array());
    }
    figures.push(s.j1);
    figures.push(s.j2);
    figures.extend(s.max_abs_error.to_array());
    let pil_out = match fc {
        Some(fc) => {
            if let Some(e) = fc.error() {
                return Err(format!("PIL: {e}"));
            }
            let st = fc.finish().map_err(|e| format!("PIL: {e}"))?;
            let mut sorted = st.instructions.clone();
            sorted.sort_unstable();
            let max_i = st
                .instructions
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(&a.0)))
                .map_or(0, |(i, _)| i);
            Some(PilOutcome {
                steps: u64::from(st.firmware_steps),
                instructions: [
                    sorted.first().copied().unwrap_or(0),
                    sorted.get(sorted.len() / 2).copied().unwrap_or(0),
                    sorted.last().copied().unwrap_or(0),
                ],
                max_step: st.instruction_steps.get(max_i).copied().unwrap_or(0),
                estimator_max: st.estimator_instructions.iter().copied().max().unwrap_or(0),
                link: [
                    st.frame_errors,
                    st.held_steps.len() as u32,
                    st.firmware_timeouts,
                ],
                stack_bytes: st.stack_high_water_bytes.unwrap_or(0),
                wall_s: start.elapsed().as_secs_f64(),
            })
        }
        None => None,
    };
    Ok((
        Outcome {
            figures,
            why: sim.diverged().map(str::to_string),
            when_s: sim.time(),
            steps: s.steps,
            lost_track_s: watch.lost_at(),
        },
        pil_out,
    ))
}

/// The header of `pil.csv` (`campaign --pil`).
pub const PIL_HEADER: &str = "run,seed,controller,steps,instructions_min,instructions_median,instructions_max,max_step,estimator_max,frame_errors,held,timeouts,stack_bytes,wall_s";

fn num(v: f64) -> String {
    // Rust's shortest round-trip form: the CSV reads back to the same bits.
    format!("{v}")
}

fn opt(v: Option<f64>) -> String {
    v.map(num).unwrap_or_default()
}

/// One row of `runs.csv`.
pub fn row(c: &Campaign, d: &Draw, v: Variant, o: &Outcome) -> Vec<String> {
    let mut r = vec![d.run.to_string(), d.seed.to_string(), v.name().to_string()];
    for f in &d.actuator {
        match f {
            Some(f) => {
                r.push(f.kind.name().into());
                r.push(num(f.magnitude));
                r.push(num(f.onset_s));
            }
            None => r.extend([String::new(), String::new(), String::new()]),
        }
    }
    for f in &d.rotor {
        match f {
            Some((k, val, t)) => {
                r.push(k.name().into());
                r.push(num(*val));
                r.push(num(*t));
            }
            None => r.extend([String::new(), String::new(), String::new()]),
        }
    }
    r.push(opt(d.mass.as_ref().map(|m| m.0)));
    if c.spec.mass.is_some() {
        if let Some((_, f)) = &d.mass {
            r.extend(f.iter().map(|(_, v)| num(*v)));
        }
    }
    r.push(opt(d.disturbance.map(|x| x.0)));
    r.push(opt(d.noise_scale));
    r.extend(d.initial_offset.iter().map(|v| num(*v)));
    r.extend(o.figures.iter().map(|v| num(*v)));
    r.push(o.why.is_some().to_string());
    r.push(o.why.clone().unwrap_or_default());
    r.push(if o.why.is_some() {
        num(o.when_s)
    } else {
        String::new()
    });
    r.push(o.steps.to_string());
    r.push(o.lost_track_s.is_some().to_string());
    r.push(opt(o.lost_track_s));
    r
}

/// Runs whose scenarios are built and run together.
const CHUNK: u64 = 256;

/// Options of [`run_range`].
#[derive(Debug, Clone, Default)]
pub struct RangeOptions {
    /// Draw a progress bar with ETA on stderr when it is a terminal.
    pub progress: bool,
    /// Processor in the loop: every run flown by the PIL firmware, one QEMU per run (so at
    /// most one per worker thread at a time).
    pub pil: Option<crate::pil::PilOptions>,
}

/// Run runs `first..end` of a campaign, every controller on each draw, in parallel (rayon's
/// pool: all cores unless `RAYON_NUM_THREADS` or `--jobs` says otherwise). The rows come back in
/// run order, controllers in the core's order.
pub fn run_range(
    c: &Campaign,
    first: u64,
    end: u64,
    opts: RangeOptions,
) -> Result<Table, CampaignError> {
    run_range_with(c, first, end, opts).map(|(t, _)| t)
}

/// [`run_range`], and with [`RangeOptions::pil`] the text of `pil.csv` ([`PIL_HEADER`], one
/// row per run and controller, in the order of the table's rows).
pub fn run_range_with(
    c: &Campaign,
    first: u64,
    end: u64,
    opts: RangeOptions,
) -> Result<(Table, Option<String>), CampaignError> {
    let mut pil_csv = opts.pil.as_ref().map(|_| format!("{PIL_HEADER}\n"));
    let total = (end - first) * c.controllers.len() as u64;
    let bar = if opts.progress && std::io::stderr().is_terminal() {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{msg} [{bar:40}] {pos}/{len} runs x controllers, {elapsed_precise}, eta {eta}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        b.set_message(c.spec.name.clone());
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let mut rows = Vec::with_capacity(total as usize);
    // In chunks, so only a chunk's scenarios are held at once.
    let mut start = first;
    while start < end {
        let stop = end.min(start + CHUNK);
        let draws: Vec<Draw> = (start..stop).map(|i| c.spec.draw(i)).collect();
        let scenarios = draws
            .iter()
            .map(|d| c.scenario(d))
            .collect::<Result<Vec<_>, _>>()?;
        let jobs: Vec<(usize, Variant)> = (0..draws.len())
            .flat_map(|i| c.controllers.iter().map(move |&v| (i, v)))
            .collect();
        let outcomes: Vec<Result<(Outcome, Option<PilOutcome>), String>> = jobs
            .par_iter()
            .map(|&(i, v)| {
                let o = run_one_with(&scenarios[i], v, opts.pil.as_ref());
                bar.inc(1);
                o
            })
            .collect();
        for (&(i, v), o) in jobs.iter().zip(outcomes) {
            let o = o.map_err(|e| {
                CampaignError::Invalid(format!(
                    "run {} (seed {}), {}: {e}",
                    draws[i].run,
                    draws[i].seed,
                    v.name()
                ))
            })?;
            let (o, p) = o;
            if let (Some(csv), Some(p)) = (pil_csv.as_mut(), p) {
                use std::fmt::Write;
                let _ = writeln!(
                    csv,
                    "{},{},{},{},{},{},{},{},{},{},{},{},{},{:.3}",
                    draws[i].run,
                    draws[i].seed,
                    v.name(),
                    p.steps,
                    p.instructions[0],
                    p.instructions[1],
                    p.instructions[2],
                    p.max_step,
                    p.estimator_max,
                    p.link[0],
                    p.link[1],
                    p.link[2],
                    p.stack_bytes,
                    p.wall_s
                );
            }
            rows.push(row(c, &draws[i], v, &o));
        }
        start = stop;
    }
    bar.finish_and_clear();
    Ok((
        Table {
            header: header(c),
            rows,
        },
        pil_csv,
    ))
}

/// Percentiles of one figure (nearest rank).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

/// One controller in `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ControllerStats {
    /// Runs.
    pub runs: u64,
    /// Runs that diverged.
    pub diverged: u64,
    /// Runs that did not diverge but lost track (the [`LOST_TRACK`] rule: after 5 s, `|e_z|`
    /// above 0.3 m or the horizontal error above 1 m at some step). Disjoint from `diverged`:
    /// `runs - diverged - lost_track` runs flew and tracked.
    pub lost_track: u64,
    /// Percentiles of each figure over the runs that did not diverge (a diverged run's sums stop
    /// at the divergence and would read as small); empty when every run diverged.
    pub percentiles: BTreeMap<String, Percentiles>,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct CampaignSummary {
    /// Campaign name.
    pub campaign: String,
    /// By controller name.
    pub controllers: BTreeMap<String, ControllerStats>,
}

/// The nearest-rank percentile `p` (0 < p <= 1) of sorted values.
pub fn nearest_rank(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    let k = ((p * n as f64).ceil() as usize).clamp(1, n);
    sorted[k - 1]
}

/// The summary of a table of runs (what `campaign` and `merge` both write).
pub fn summarize(name: &str, t: &Table) -> Result<CampaignSummary, String> {
    let col = |n: &str| {
        t.header
            .iter()
            .position(|h| h == n)
            .ok_or_else(|| format!("runs.csv: no column `{n}`"))
    };
    let ci = col("controller")?;
    let di = col("diverged")?;
    let li = col("lost_track")?;
    let figs = figure_names();
    let fi = figs.iter().map(|f| col(f)).collect::<Result<Vec<_>, _>>()?;
    // runs, diverged, lost track, the figures of the runs that did not diverge
    type Counts = (u64, u64, u64, Vec<Vec<f64>>);
    let mut per: BTreeMap<String, Counts> = BTreeMap::new();
    for (k, r) in t.rows.iter().enumerate() {
        let e = per
            .entry(r[ci].clone())
            .or_insert_with(|| (0, 0, 0, vec![Vec::new(); figs.len()]));
        e.0 += 1;
        if r[di] == "true" {
            e.1 += 1;
            continue;
        }
        if r[li] == "true" {
            e.2 += 1;
        }
        for (j, &c) in fi.iter().enumerate() {
            let v: f64 = r[c]
                .parse()
                .map_err(|_| format!("runs.csv row {}: `{}` is not a number", k + 1, r[c]))?;
            e.3[j].push(v);
        }
    }
    let mut controllers = BTreeMap::new();
    for (name, (runs, diverged, lost_track, mut vals)) in per {
        let mut percentiles = BTreeMap::new();
        for (j, f) in figs.iter().enumerate() {
            let v = &mut vals[j];
            if v.is_empty() {
                continue;
            }
            v.sort_by(f64::total_cmp);
            percentiles.insert(
                f.clone(),
                Percentiles {
                    p50: nearest_rank(v, 0.5),
                    p90: nearest_rank(v, 0.9),
                    p99: nearest_rank(v, 0.99),
                    max: v[v.len() - 1],
                },
            );
        }
        controllers.insert(
            name,
            ControllerStats {
                runs,
                diverged,
                lost_track,
                percentiles,
            },
        );
    }
    Ok(CampaignSummary {
        campaign: name.to_string(),
        controllers,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(nearest_rank(&v, 0.5), 50.0);
        assert_eq!(nearest_rank(&v, 0.9), 90.0);
        assert_eq!(nearest_rank(&v, 0.99), 99.0);
        assert_eq!(nearest_rank(&[3.0], 0.99), 3.0);
    }

    fn scenario2(duration_s: f64) -> crate::scenario::Scenario {
        let mut sc = crate::scenario::Scenario::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/scenario2.toml"
        ))
        .unwrap();
        sc.duration_s = duration_s;
        sc
    }

    #[test]
    fn a_run_that_sinks_loses_track_and_one_that_tracks_does_not() {
        // Scenario 2 to 7 s: CSMC + observer tracks it (the x offset of 0.5 m is gone by 5 s).
        let sc = scenario2(7.0);
        let o = run_one(&sc, Variant::CsmcDob).unwrap();
        assert!(o.why.is_none() && o.lost_track_s.is_none(), "{o:?}");
        // Rotors limited to 8 N (48 N in all): the hover holds the 3.6 kg vehicle but not the
        // 6.8 kg after the mass change at 5 s, so it sinks at ~2.7 m/s^2 without leaving the
        // 20 m envelope by 7 s: lost track, not diverged.
        let mut weak = sc.clone();
        weak.plant.rotor_force_max = 8.0;
        let o = run_one(&weak, Variant::CsmcDob).unwrap();
        assert!(o.why.is_none(), "{o:?}");
        let t = o.lost_track_s.expect("lost track");
        assert!((5.0..6.0).contains(&t), "lost track at {t} s");
        let z = figure_names()
            .iter()
            .position(|f| f == "max_err_z")
            .unwrap();
        assert!(o.figures[z] > 0.3, "{o:?}");
    }

    #[test]
    fn summary_counts_lost_track_among_the_runs_that_did_not_diverge() {
        let header: Vec<String> = ["controller", "diverged", "lost_track"]
            .into_iter()
            .map(String::from)
            .chain(figure_names())
            .collect();
        let row = |c: &str, d: bool, l: bool| -> Vec<String> {
            let mut r = vec![c.to_string(), d.to_string(), l.to_string()];
            r.extend(figure_names().iter().map(|_| "1".to_string()));
            r
        };
        let t = Table {
            header,
            rows: vec![
                row("a", false, false),
                row("a", false, true),
                row("a", true, true),
                row("b", true, false),
                row("b", false, true),
            ],
        };
        let s = summarize("t", &t).unwrap();
        let (a, b) = (&s.controllers["a"], &s.controllers["b"]);
        assert_eq!((a.runs, a.diverged, a.lost_track), (3, 1, 1));
        assert_eq!((b.runs, b.diverged, b.lost_track), (2, 1, 1));
        let j = serde_json::to_value(&s).unwrap();
        assert_eq!(j["controllers"]["a"]["lost_track"], 1);
    }
}
