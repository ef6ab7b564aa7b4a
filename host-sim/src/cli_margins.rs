//! `margins` subcommand: delay margins and gain ranges per controller and loop group, by
//! simulation (`mmuav_sim::margins`), into `DIR/margins.json` and `DIR/margins.{png,svg}`.

use mmuav_core::controller::Variant;
use mmuav_sim::margins::{self, Grid};
use mmuav_sim::scenario::Scenario;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `mmuav-sim margins`.
#[derive(Debug, clap::Args)]
pub struct MarginsArgs {
    /// Scenario file (TOML), e.g. scenarios/scenario2.toml.
    pub scenario: PathBuf,
    /// Output directory: margins.json, margins.png, margins.svg.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Controllers, comma-separated (default: every variant).
    #[arg(long, value_delimiter = ',', value_parser = crate::cli_sim::parse_variant)]
    pub controllers: Vec<Variant>,
    /// Largest extra delay tried, ms (rounded to whole control periods).
    #[arg(long, default_value_t = 50.0)]
    pub max_delay_ms: f64,
    /// Gain grid steps per octave (the grid is 2^(j/STEPS)).
    #[arg(long, default_value_t = 6)]
    pub gain_steps_per_octave: u32,
    /// Gain grid steps each side of 1.
    #[arg(long, default_value_t = 20)]
    pub gain_steps: u32,
    /// Worker threads (default: every core, or RAYON_NUM_THREADS).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Sensor seeds, comma-separated (e.g. 1,2,3): the margins on each (the real sensors'
    /// `[sensors] seed`, or a true-state file's `[noise]` seed), and in `variants` the worst
    /// over them. Default: the scenario's own seed.
    #[arg(long, value_delimiter = ',')]
    pub sensor_seeds: Vec<u64>,
}

pub fn margins(a: MarginsArgs) -> Result<(), String> {
    crate::cli_batch::batch_setup(a.jobs)?;
    let sc = Scenario::load(&a.scenario).map_err(|e| e.to_string())?;
    if !(a.max_delay_ms.is_finite() && a.max_delay_ms >= 0.0) {
        return Err(format!(
            "--max-delay-ms: must be finite and >= 0 (got {})",
            a.max_delay_ms
        ));
    }
    let periods = (a.max_delay_ms * 1e-3 / sc.dt()).round();
    if periods > mmuav_sim::loop_break::MAX_DELAY_PERIODS as f64 {
        return Err(format!(
            "--max-delay-ms: {} ms is more than {} control periods",
            a.max_delay_ms,
            mmuav_sim::loop_break::MAX_DELAY_PERIODS
        ));
    }
    let grid = Grid {
        max_delay_periods: periods as usize,
        gain_steps_per_octave: a.gain_steps_per_octave,
        gain_steps: a.gain_steps,
    };
    grid.validate().map_err(|e| format!("grid: {e}"))?;
    let variants = if a.controllers.is_empty() {
        Variant::ALL.to_vec()
    } else {
        a.controllers.clone()
    };
    if !margins::plots::out_is_free(&a.out) {
        return Err(format!(
            "{}: holds a margins.json already; remove it or choose another --out",
            a.out.display()
        ));
    }
    let start = Instant::now();
    let r = margins::measure_seeds(&sc, &variants, grid, &a.sensor_seeds)?;
    std::fs::create_dir_all(&a.out)
        .map_err(|e| format!("cannot create {}: {e}", a.out.display()))?;
    let p = a.out.join("margins.json");
    let text = serde_json::to_string_pretty(&r).map_err(|e| format!("{}: {e}", p.display()))?;
    std::fs::write(&p, text + "\n").map_err(|e| format!("{}: {e}", p.display()))?;
    for (v, why) in &r.unperturbed_fails {
        println!("  {v:<16} does not fly and track unperturbed: {why}");
    }
    for (v, m) in &r.variants {
        let d: Vec<String> = m
            .delay_margin_s
            .iter()
            .map(|(g, s)| format!("{g} {:.0} ms", s * 1e3))
            .collect();
        let k: Vec<String> = m
            .gain_range
            .iter()
            .map(|(g, [lo, hi])| format!("{g} x{lo:.3}..x{hi:.3}"))
            .collect();
        println!("  {v:<16} delay: {}", d.join(", "));
        println!("  {:<16} gain:  {}", "", k.join(", "));
    }
    if !r.seeds.is_empty() {
        println!(
            "  (the worst over sensor seeds {:?}; each seed's in per_seed)",
            r.seeds
        );
    }
    let total: u32 = r.runs.values().sum();
    println!(
        "{total} runs in {:.1} s; wrote {}",
        start.elapsed().as_secs_f64(),
        p.display()
    );
    margins::plots::draw(&a.out, &r)?;
    println!("wrote {}", a.out.join("margins.png").display());
    Ok(())
}
