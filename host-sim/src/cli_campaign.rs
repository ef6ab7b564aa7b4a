//! `campaign` and `merge` subcommands: Monte Carlo fault campaigns, sharded for Slurm job
//! arrays or Kubernetes Indexed Jobs (docs/cluster.md), and the merge of their shards.

use mmuav_sim::campaign::output::{self, shard_name, shard_range};
use mmuav_sim::campaign::run::{run_range, run_range_with, RangeOptions};
use mmuav_sim::campaign::spec::run_seed;
use mmuav_sim::campaign::Meta;
use mmuav_sim::campaign::{resolve_shard, Campaign};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `mmuav-sim campaign`.
#[derive(Debug, clap::Args)]
pub struct CampaignArgs {
    /// Campaign file (TOML), e.g. scenarios/campaign-paper-envelope.toml.
    pub campaign: PathBuf,
    /// Output directory: runs.csv, summary.json, campaign.json, plots/ (sharded: the directory
    /// that receives shard-IIIII-of-NNNNN/).
    #[arg(long, short)]
    pub out: PathBuf,
    /// Number of runs (default: the file's `runs`).
    #[arg(long)]
    pub runs: Option<u64>,
    /// Run only shard INDEX/COUNT (0-based), e.g. 3/16. Default: from SLURM_ARRAY_TASK_ID /
    /// SLURM_ARRAY_TASK_COUNT or JOB_COMPLETION_INDEX with --shards / MMUAV_SHARDS; else all.
    #[arg(long)]
    pub shard: Option<String>,
    /// Shard count for JOB_COMPLETION_INDEX (Kubernetes Indexed Jobs).
    #[arg(long)]
    pub shards: Option<u32>,
    /// Worker threads (default: every core, or RAYON_NUM_THREADS).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Repeat the single run with this seed (from runs.csv); also writes its scenario file.
    #[arg(long, conflicts_with = "shard")]
    pub seed: Option<u64>,
    /// Do not draw the plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Processor in the loop (`--pil`, `--pil-elf`): every run flown by the firmware under
    /// QEMU, one QEMU per run and at most one per worker (--jobs) at a time; also writes
    /// pil.csv (instructions per step, link counters, stack, wall time per run).
    #[command(flatten)]
    pub pil: crate::cli_sim::PilArgs,
}

/// Arguments of `mmuav-sim merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// Shard outputs, or directories holding shard-* outputs.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output directory (must not exist or be empty).
    #[arg(long, short)]
    pub out: PathBuf,
    /// Do not draw the plots.
    #[arg(long)]
    pub no_plots: bool,
}

fn report(meta: &Meta, out: &std::path::Path, rows: &[Vec<String>], header: &[String]) {
    let ci = header.iter().position(|h| h == "controller");
    let di = header.iter().position(|h| h == "diverged");
    let li = header.iter().position(|h| h == "lost_track");
    if let (Some(ci), Some(di), Some(li)) = (ci, di, li) {
        for c in &meta.controllers {
            let n = rows.iter().filter(|r| &r[ci] == c).count();
            let d = rows
                .iter()
                .filter(|r| &r[ci] == c && r[di] == "true")
                .count();
            let l = rows
                .iter()
                .filter(|r| &r[ci] == c && r[di] != "true" && r[li] == "true")
                .count();
            println!("  {c:<16} {d:>6} of {n} runs diverged, {l:>6} lost track");
        }
    }
    println!("wrote {}", out.display());
}

pub fn campaign(a: CampaignArgs) -> Result<(), String> {
    crate::cli_batch::batch_setup(a.jobs)?;
    let c = Campaign::load(&a.campaign, a.runs).map_err(|e| e.to_string())?;
    let fingerprint = format!("{:016x}", c.fingerprint);
    let controllers: Vec<String> = c.controllers.iter().map(|v| v.name().to_string()).collect();
    let start = Instant::now();
    if let Some(seed) = a.seed {
        let i = (0..c.runs)
            .find(|&i| run_seed(c.spec.seed, i) == seed)
            .ok_or_else(|| {
                format!(
                    "--seed {seed}: not the seed of any of the {} runs of {}",
                    c.runs,
                    a.campaign.display()
                )
            })?;
        let opts = RangeOptions {
            progress: true,
            pil: a.pil.options(),
        };
        let t = run_range(&c, i, i + 1, opts).map_err(|e| e.to_string())?;
        let sc = c.scenario(&c.spec.draw(i)).map_err(|e| e.to_string())?;
        let toml = toml::to_string(&sc).map_err(|e| format!("scenario of seed {seed}: {e}"))?;
        let meta = Meta {
            campaign: c.spec.name.clone(),
            fingerprint,
            runs: c.runs,
            shard: 0,
            shards: 1,
            first_run: i,
            end_run: i + 1,
            controllers,
        };
        let name = format!("scenario-seed-{seed}.toml");
        let head = format!(
            "# Run {i} (seed {seed}) of {}: `mmuav-sim compare` replays it with time series.\n",
            a.campaign.display()
        );
        output::write_dir(&a.out, &meta, &t, false, &[(&name, head + &toml)])?;
        report(&meta, &a.out, &t.rows, &t.header);
        return Ok(());
    }
    let shard = resolve_shard(a.shard.as_deref(), a.shards, |k| std::env::var(k).ok())?;
    let (i, n) = shard.unwrap_or((0, 1));
    let (first, end) = shard_range(c.runs, i, n);
    let meta = Meta {
        campaign: c.spec.name.clone(),
        fingerprint: fingerprint.clone(),
        runs: c.runs,
        shard: i,
        shards: n,
        first_run: first,
        end_run: end,
        controllers,
    };
    let out = if shard.is_some() {
        let d = a.out.join(shard_name(i, n));
        if d.join("campaign.json").is_file() {
            let old = output::read_meta(&d)?;
            if old == meta {
                println!("{}: already complete, nothing to do", d.display());
                return Ok(());
            }
            return Err(format!(
                "{}: holds a shard of another campaign or split (fingerprint {} vs {fingerprint}); remove it or choose another --out",
                d.display(),
                old.fingerprint
            ));
        }
        d
    } else {
        a.out.clone()
    };
    if !output::is_free(&out) {
        return Err(format!(
            "{}: exists and is not empty; remove it or choose another --out",
            out.display()
        ));
    }
    let opts = RangeOptions {
        progress: true,
        pil: a.pil.options(),
    };
    let (t, pil_csv) = run_range_with(&c, first, end, opts).map_err(|e| e.to_string())?;
    let wall = start.elapsed().as_secs_f64();
    let extra: Vec<(&str, String)> = pil_csv.into_iter().map(|s| ("pil.csv", s)).collect();
    output::write_dir(&out, &meta, &t, shard.is_none() && !a.no_plots, &extra)?;
    println!(
        "campaign {}: runs {first}..{end} of {} x {} controllers in {wall:.1} s wall on {} threads",
        c.spec.name,
        c.runs,
        meta.controllers.len(),
        rayon::current_num_threads()
    );
    report(&meta, &out, &t.rows, &t.header);
    Ok(())
}

pub fn merge(a: MergeArgs) -> Result<(), String> {
    let found = output::collect_shards(&a.dirs)?;
    let (meta, t) = output::merge(&found)?;
    // `campaign --pil` shards: their pil.csv, joined in run order.
    let pil = output::merge_csv(&found, "pil.csv")?;
    let extra: Vec<(&str, String)> = pil.into_iter().map(|s| ("pil.csv", s)).collect();
    output::write_dir(&a.out, &meta, &t, !a.no_plots, &extra)?;
    println!(
        "merged {} shards of campaign {}: {} runs",
        found.len(),
        meta.campaign,
        meta.runs
    );
    report(&meta, &a.out, &t.rows, &t.header);
    Ok(())
}
