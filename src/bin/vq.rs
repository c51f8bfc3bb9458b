//! `vq`: the command-line tool of voronoi-quality.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "vq",
    version,
    about = "Quality of Voronoi tessellations (A-iyeh & Peters): q = 4 tan(pi/n) A / sum(l^2) per cell, q_all = mean"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Tessellate sites (a CSV file of `x,y` lines, or uniform random sites) in a rectangle and
    /// print the quality summary and histogram.
    Tessellate(tessellate::TessellateArgs),
    /// The paper's experiment: run site generators on images, tessellate their sites and their
    /// centroid sites, and print (and optionally write) the quality summaries.
    Study(study::StudyArgs),
    /// SSIM of two images (Wang et al. 2004) beside the q_all of each image's corner sites.
    Compare(study::CompareArgs),
}

#[path = "vq/output.rs"]
mod output;
#[path = "vq/study.rs"]
mod study;

#[path = "vq/tessellate.rs"]
mod tessellate;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Tessellate(a) => tessellate::run(a),
        Command::Study(a) => return ExitCode::from(study::run(a)),
        Command::Compare(a) => study::compare(a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("vq: {e}");
            ExitCode::FAILURE
        }
    }
}
