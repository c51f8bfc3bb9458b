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
    /// Largest image accepted, in pixels (width x height; the decoders check it from the file's
    /// header, before decoding). Default 16777216 (4096^2: a study of it stays within the
    /// default memory budget).
    #[arg(long, global = true, value_name = "PIXELS")]
    max_pixels: Option<u64>,
    /// Largest estimated peak memory of one piece of work (a study of one image, an SSIM, a
    /// tessellation), e.g. 2G, 512M or a number of bytes; work beyond it is refused before it
    /// starts, with the limit named. Default 2G.
    #[arg(long, global = true, value_name = "BYTES", value_parser = parse_bytes)]
    max_memory: Option<u64>,
}

/// `--max-memory`: bytes, with an optional K, M or G suffix (powers of 1024).
fn parse_bytes(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let (num, mul) = match t.chars().last() {
        Some('k' | 'K') => (&t[..t.len() - 1], 1u64 << 10),
        Some('m' | 'M') => (&t[..t.len() - 1], 1 << 20),
        Some('g' | 'G') => (&t[..t.len() - 1], 1 << 30),
        _ => (t, 1),
    };
    let v: u64 = num
        .parse()
        .map_err(|_| format!("'{s}' is not a size (bytes, or a number with K, M or G)"))?;
    v.checked_mul(mul)
        .filter(|&b| b > 0)
        .ok_or_else(|| format!("'{s}' is not a positive size that fits in 64 bits"))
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

#[path = "vq/decimal.rs"]
mod decimal;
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
    // Output into a closed pipe (`vq study | head`) ends the process quietly, as it does for
    // other Unix tools, instead of a panic on the failed write.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let r = if std::env::args_os().nth(1).is_some_and(|a| a == "generate") {
        // "vq generate" as the program name of its usage and errors.
        let args = std::iter::once("vq generate".into()).chain(std::env::args_os().skip(2));
        let g = GenerateCli::parse_from(args);
        generate(g.what)
    } else {
        let cli = Cli::parse();
        let d = voronoi_quality::limits::limits();
        if let Err(e) = voronoi_quality::limits::set_limits(voronoi_quality::limits::Limits {
            max_pixels: cli.max_pixels.unwrap_or(d.max_pixels),
            max_memory: cli.max_memory.unwrap_or(d.max_memory),
        }) {
            eprintln!("vq: {}", e.message());
            return ExitCode::from(2);
        }
        match cli.command {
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
