//! What the batch subcommands (`campaign`, `margins`) set up before their runs.

/// Many runs are expected to diverge in a batch (they land in its table): the simulator's
/// warning for each would drown the progress output, so only errors are logged unless
/// `RUST_LOG` says otherwise. `jobs` sizes rayon's pool (default: every core, or
/// `RAYON_NUM_THREADS`).
pub fn batch_setup(jobs: Option<usize>) -> Result<(), String> {
    if std::env::var_os("RUST_LOG").is_none() {
        log::set_max_level(log::LevelFilter::Error);
    }
    if let Some(j) = jobs {
        rayon::ThreadPoolBuilder::new()
            .num_threads(j.max(1))
            .build_global()
            .map_err(|e| format!("--jobs: {e}"))?;
    }
    Ok(())
}
