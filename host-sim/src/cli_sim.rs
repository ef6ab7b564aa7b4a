//! `run`, `compare` and `plot` subcommands (owned by the simulator work).

/// Arguments of `mmuav-sim run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {}
/// Arguments of `mmuav-sim compare`.
#[derive(Debug, clap::Args)]
pub struct CompareArgs {}
/// Arguments of `mmuav-sim plot`.
#[derive(Debug, clap::Args)]
pub struct PlotArgs {}

pub fn run(_a: RunArgs) -> Result<(), String> {
    Err("run is not built yet".into())
}
pub fn compare(_a: CompareArgs) -> Result<(), String> {
    Err("compare is not built yet".into())
}
pub fn plot(_a: PlotArgs) -> Result<(), String> {
    Err("plot is not built yet".into())
}
