//! The `gonio` command line: argument parsing and output; the work happens in the library crates.

/// `println!` that never panics: see [`print_line`].
macro_rules! outln {
    () => {
        $crate::print_line(format_args!(""))
    };
    ($($t:tt)*) => {
        $crate::print_line(format_args!($($t)*))
    };
}

mod cmd;
mod figure;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// gonio: measured BRDFs (Zemax, RGL, MERL, Integra DDR, SSDD, gonio tables), evaluated fast,
/// sampled, converted, plotted and rendered.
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
    /// Convert a BRDF file to another format (gonio, Zemax, MERL, RGL, DDR, SSDD), or resample it.
    Convert(cmd::convert::Args),
    /// Fill a table from an analytic model (lambert, phong, blinn, ggx-aniso).
    Generate(cmd::generate::Args),
    /// Benchmarks: `paper` reproduces the paper's tables 1-4 beside our kernels.
    Bench(cmd::bench::Args),
    /// Render a scene (or the built-in one) with measured materials, to PNG or OpenEXR.
    Render(cmd::render::Args),
    /// Draw a BRDF file: polar plot, heat map, albedo curve or 3D lobe, to PNG or SVG.
    Plot(cmd::plot::Args),
    /// Write a self-contained HTML report on a BRDF file: inspect, figures, an interactive view.
    Report(cmd::report::Args),
    /// Merge the EXR parts of a sharded render (--tile, --crop, --spp-range) into one image.
    Merge(cmd::merge::Args),
}

/// Print one line on stdout. `println!` panics when stdout fails ("failed printing to stdout",
/// exit 101); here a reader that went away (`gonio … | head -1`) ends the process quietly and
/// any other failure (a full disk) with an error and status 1.
pub fn print_line(args: std::fmt::Arguments) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(args).and_then(|()| out.write_all(b"\n")) {
        stdout_failed(&e);
    }
}

/// End the process after stdout failed: quietly for a closed pipe, else with the error.
pub fn stdout_failed(e: &std::io::Error) -> ! {
    if e.kind() != std::io::ErrorKind::BrokenPipe {
        eprintln!("gonio: error: writing to stdout: {e}");
        std::process::exit(1);
    }
    std::process::exit(0)
}

/// Rust starts programs with SIGPIPE ignored, so that writing to a closed pipe returns an
/// error instead of ending the process; restoring the default makes `gonio … | head -1` end
/// quietly, as other Unix tools do, whichever way the output is written.
#[cfg(unix)]
fn restore_sigpipe() {
    // SAFETY: called first in main, before any other thread exists; SIG_DFL is a valid
    // disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(not(unix))]
fn restore_sigpipe() {}

fn main() -> ExitCode {
    restore_sigpipe();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Inspect(a) => cmd::inspect::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Sample(a) => cmd::sample::run(a),
        Command::Convert(a) => cmd::convert::run(a),
        Command::Generate(a) => cmd::generate::run(a),
        Command::Bench(a) => cmd::bench::run(a),
        Command::Render(a) => cmd::render::run(a),
        Command::Merge(a) => cmd::merge::run(a),
        Command::Plot(a) => cmd::plot::run(a),
        Command::Report(a) => cmd::report::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Where SIGPIPE cannot be restored, a closed pipe comes back as an error.
            let pipe = e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            });
            if pipe {
                return ExitCode::SUCCESS;
            }
            eprintln!("gonio: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
