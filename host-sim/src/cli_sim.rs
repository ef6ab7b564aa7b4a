//! `run`, `compare` and `plot` subcommands (owned by the simulator work).

/// Arguments of `mmuav-sim run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {}
/// Arguments of `mmuav-sim compare`.
#[derive(Debug, clap::Args)]
pub struct CompareArgs {}
/// Arguments of `mmuav-sim plot`.
#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// Run directory of `run` or `compare` (holding `<controller>/timeseries.csv`); the figures
    /// are written to `DIR/plots/`.
    pub dir: std::path::PathBuf,
}

pub fn run(_a: RunArgs) -> Result<(), String> {
    Err("run is not built yet".into())
}
pub fn compare(_a: CompareArgs) -> Result<(), String> {
    Err("compare is not built yet".into())
}
/// `mmuav-sim plot DIR`: redraws the paper's figures from the files of an earlier run.
pub fn plot(a: PlotArgs) -> Result<(), String> {
    let files = mmuav_sim::plots::draw_all(&a.dir).map_err(|e| e.to_string())?;
    for f in &files {
        println!("{}", f.display());
    }
    Ok(())
}
