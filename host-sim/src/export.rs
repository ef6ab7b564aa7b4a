//! `export-trajectory` subcommand (owned by the MCU work).

/// Arguments of `mmuav-sim export-trajectory`.
#[derive(Debug, clap::Args)]
pub struct ExportArgs {}

pub fn export(_a: ExportArgs) -> Result<(), String> {
    Err("export-trajectory is not built yet".into())
}
