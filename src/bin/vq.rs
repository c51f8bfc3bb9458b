//! `vq`: the command-line tool of voronoi-quality.

use clap::{CommandFactory, Parser, Subcommand};
use std::process::ExitCode;

/// The exit statuses, in `vq --help` and the README.
const EXIT_STATUS_HELP: &str = "Exit status: 0 success; 1 some work failed (an image that cannot \
be read, a generator or a tessellation that fails, a result that cannot be written: the rest of \
a batch still completes and its errors are listed); 2 usage error (unknown option, parameter or \
generator, bad value, unreadable --config or --sites, an output path that cannot be written, \
found before any work starts).";

#[derive(Parser)]
#[command(
    name = "vq",
    version,
    about = "Quality of Voronoi tessellations (A-iyeh & Peters): q = 4 tan(pi/n) A / sum(l^2) per cell, q_all = mean",
    after_help = EXIT_STATUS_HELP
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Tessellate sites (a CSV file of `x,y` lines, or uniform random sites) in a rectangle and
    /// print the quality summary and histogram.
    #[command(after_help = EXIT_STATUS_HELP)]
    Tessellate(tessellate::TessellateArgs),
    /// The paper's experiment: run site generators on images, tessellate their sites and their
    /// centroid sites, and print (and optionally write) the quality summaries.
    Study(study::StudyArgs),
    /// SSIM of two images (Wang et al. 2004) beside the q_all of each image's corner sites.
    #[command(after_help = EXIT_STATUS_HELP)]
    Compare(study::CompareArgs),
}

/// `vq generate ...`, parsed on its own so that the man pages and completions it writes do not
/// list it (scripts/install.sh calls it; not documented).
#[derive(Parser)]
#[command(
    name = "vq generate",
    about = "Write vq's man pages or shell completions"
)]
struct GenerateCli {
    #[command(subcommand)]
    what: Generate,
}

#[derive(Subcommand)]
enum Generate {
    /// The man pages vq.1, vq-study.1, vq-tessellate.1 and vq-compare.1, into DIR.
    Man { dir: std::path::PathBuf },
    /// The completions of SHELL (bash: vq.bash, zsh: _vq, fish: vq.fish), into DIR.
    Completions {
        shell: clap_complete::Shell,
        dir: std::path::PathBuf,
    },
}

#[path = "vq/output.rs"]
mod output;
#[path = "vq/study.rs"]
mod study;

#[path = "vq/tessellate.rs"]
mod tessellate;

/// Why a command failed, which decides its exit status.
pub enum Failure {
    /// Exit status 2: the command line, or a file or path it names, is unusable; found before
    /// any work.
    Usage(String),
    /// Exit status 1: the work failed.
    Failed(String),
}

/// Exit statuses.
pub const EXIT_FAILED: u8 = 1;
pub const EXIT_USAGE: u8 = 2;

impl Failure {
    fn status(&self) -> u8 {
        match self {
            Failure::Usage(_) => EXIT_USAGE,
            Failure::Failed(_) => EXIT_FAILED,
        }
    }

    fn message(&self) -> &str {
        match self {
            Failure::Usage(m) | Failure::Failed(m) => m,
        }
    }
}

/// The man pages and completions of `vq generate`.
fn generate(what: Generate) -> Result<(), Failure> {
    let io = |dir: &std::path::Path, e: std::io::Error| {
        Failure::Failed(format!("{}: {e}", dir.display()))
    };
    match what {
        Generate::Man { dir } => {
            output::check_output_dir(&dir, "vq generate man").map_err(Failure::Usage)?;
            clap_mangen::generate_to(Cli::command(), &dir).map_err(|e| io(&dir, e))
        }
        Generate::Completions { shell, dir } => {
            output::check_output_dir(&dir, "vq generate completions").map_err(Failure::Usage)?;
            clap_complete::generate_to(shell, &mut Cli::command(), "vq", &dir)
                .map(|_| ())
                .map_err(|e| io(&dir, e))
        }
    }
}

fn main() -> ExitCode {
    let r = if std::env::args_os().nth(1).is_some_and(|a| a == "generate") {
        let g = GenerateCli::parse_from(std::env::args_os().skip(1));
        generate(g.what)
    } else {
        match Cli::parse().command {
            Command::Tessellate(a) => tessellate::run(a),
            Command::Study(a) => return ExitCode::from(study::run(a)),
            Command::Compare(a) => study::compare(a),
        }
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("vq: {}", e.message());
            ExitCode::from(e.status())
        }
    }
}
