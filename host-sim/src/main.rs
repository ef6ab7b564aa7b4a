//! `mmuav-sim`: command-line front end of the simulator.
//!
//! Each subcommand lives in its own module; `main` only parses and dispatches.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod cli_batch;
mod cli_campaign;
mod cli_fuzzy;
mod cli_margins;
mod cli_rotor_out;
mod cli_sim;
mod export;

/// Simulator of the mobile-manipulator hexacopter and its PT2FASMC flight controller.
#[derive(Debug, Parser)]
#[command(name = "mmuav-sim", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run one controller on a scenario: time series CSV and summary.json.
    Run(cli_sim::RunArgs),
    /// Run every controller on a scenario: tables beside the paper's, summary.json and plots.
    Compare(cli_sim::CompareArgs),
    /// Draw the paper's figures from the CSV files of earlier runs.
    Plot(cli_sim::PlotArgs),
    /// Interval type-2 type reduction of JSON-lines systems read from stdin.
    TypeReduce(cli_fuzzy::TypeReduceArgs),
    /// Interval type-2 fuzzy inference systems.
    #[command(subcommand)]
    Fis(cli_fuzzy::FisCommand),
    /// Monte Carlo fault campaign: seeded runs of every controller on the same draws.
    Campaign(cli_campaign::CampaignArgs),
    /// Merge the shards of a campaign (refuses a missing or duplicate shard).
    Merge(cli_campaign::MergeArgs),
    /// The rotor-loss campaign on a rotor-out scenario: each rotor, controller, told or
    /// detected; table, JSON and plots.
    RotorOut(cli_rotor_out::RotorOutArgs),
    /// Delay margins and gain ranges per controller and loop group, by simulation:
    /// margins.json and a plot.
    Margins(cli_margins::MarginsArgs),
    /// Record a closed-loop run as a measurement/reference/command table for the MCU firmware.
    ExportTrajectory(export::ExportArgs),
}

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(a) => cli_sim::run(a),
        Command::Compare(a) => cli_sim::compare(a),
        Command::Plot(a) => cli_sim::plot(a),
        Command::TypeReduce(a) => cli_fuzzy::type_reduce(a),
        Command::Fis(c) => cli_fuzzy::fis(c),
        Command::ExportTrajectory(a) => export::export(a),
        Command::Campaign(a) => cli_campaign::campaign(a),
        Command::Merge(a) => cli_campaign::merge(a),
        Command::RotorOut(a) => cli_rotor_out::rotor_out(a),
        Command::Margins(a) => cli_margins::margins(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("mmuav-sim: error: {e}");
            ExitCode::FAILURE
        }
    }
}
