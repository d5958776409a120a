//! The `gonio` command line: argument parsing and output; the work happens in the library crates.

mod cmd;
mod plot;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// gonio: measured BRDF tables (Zemax/Radiant, gonio native), evaluated fast, and rendered.
#[derive(Debug, Parser)]
#[command(name = "gonio", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Describe a BRDF file: format, symmetry, axes, channels, values, albedo per incidence.
    Inspect(cmd::inspect::Args),
    /// Evaluate a BRDF file at direction pairs read from CSV (wi_x,wi_y,wi_z,wo_x,wo_y,wo_z).
    Eval(cmd::eval::Args),
    /// Draw outgoing directions from a BRDF file's importance sampler, given an incidence.
    Sample(cmd::sample::Args),
    /// Convert a BRDF file to gonio's native format (or to Zemax text).
    Convert(cmd::convert::Args),
    /// Fill a table from an analytic model (lambert, phong, blinn, ggx-aniso).
    Generate(cmd::generate::Args),
    /// Benchmarks: `paper` reproduces the paper's tables 1-4 beside our kernels.
    Bench(cmd::bench::Args),
    /// Render a scene (or the built-in one) with measured materials, to PNG or OpenEXR.
    Render(cmd::render::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Inspect(a) => cmd::inspect::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Sample(a) => cmd::sample::run(a),
        Command::Convert(a) => cmd::convert::run(a),
        Command::Generate(a) => cmd::generate::run(a),
        Command::Bench(a) => cmd::bench::run(a),
        Command::Render(a) => cmd::render::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gonio: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
