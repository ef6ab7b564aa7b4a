//! `type-reduce` and `fis eval` subcommands (owned by the fuzzy-engine work).

/// Arguments of `mmuav-sim type-reduce`.
#[derive(Debug, clap::Args)]
pub struct TypeReduceArgs {}

/// `mmuav-sim fis ...` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum FisCommand {}

pub fn type_reduce(_a: TypeReduceArgs) -> Result<(), String> {
    Err("type-reduce is not built yet".into())
}

pub fn fis(c: FisCommand) -> Result<(), String> {
    match c {}
}
