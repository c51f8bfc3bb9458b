//! `vq`: the command-line tool of voronoi-quality.

use clap::{Args, Parser, Subcommand};
use std::io::{BufRead, BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;
use voronoi_quality::{Point, Rect, Tessellation, TessellationOptions};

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
    Tessellate(TessellateArgs),
    /// The paper's experiment: run site generators on images, tessellate their sites and their
    /// centroid sites, and print (and optionally write) the quality summaries.
    Study(StudyArgs),
    /// SSIM of two images (Wang et al. 2004) beside the q_all of each image's corner sites.
    Compare(CompareArgs),
}

#[derive(Args)]
struct StudyArgs {
    /// Images (PNG, JPEG, PNM; colour is converted to gray) or directories of images, processed
    /// in parallel. Without any, the bundled 181x241 astronaut face is used.
    images: Vec<PathBuf>,
    /// Comma-separated generators: corner, harris, edge, keypoint, dominant, modal, extrema,
    /// random, grid, hex, poisson (or `all`). Default: the paper's corner, edge, dominant,
    /// keypoint.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "corner,edge,dominant,keypoint"
    )]
    generators: Vec<String>,
    /// Lloyd steps of the centroid sites (density = image intensity, floor 1); 0 skips them.
    #[arg(long, value_name = "K", default_value_t = 1)]
    centroidal: usize,
    /// Write the results here: summary.csv and summary.json (one row per image x generator x
    /// centroidal), index.html (every picture, per image a row per generator), and per image a
    /// folder with, for each generator and its centroid sites (GEN_plain, GEN_lloydK): the cells
    /// (_cells.csv), the mesh over the image with cells coloured by quality (_overlay.png/.svg),
    /// the quality histogram (_histogram.png/.svg) and both side by side (_figure.png/.svg).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// With --out: write the summaries, index.html and the cells CSVs but no pictures (for large
    /// batches: the pictures of a 512x512 image take about 25 MB).
    #[arg(long, requires = "out")]
    no_pictures: bool,
    /// Print the time of each stage (load, sites, tessellation) per image and generator.
    #[arg(long)]
    timings: bool,
}

#[derive(Args)]
struct CompareArgs {
    /// First image.
    a: PathBuf,
    /// Second image (same size as the first, at least 11x11).
    b: PathBuf,
    /// Write the SSIM map as an 8-bit gray PNG (0 -> black, 1 -> white; negatives clamped to 0).
    #[arg(long, value_name = "FILE")]
    map: Option<PathBuf>,
}

#[derive(Args)]
struct TessellateArgs {
    /// CSV file with one `x,y` site per line (a header line and `#` comments are skipped);
    /// `-` reads standard input. Omit it with --random.
    sites: Option<PathBuf>,
    /// Generate N uniform random sites in the rectangle instead of reading a file.
    #[arg(long, value_name = "N", conflicts_with = "sites")]
    random: Option<usize>,
    /// Seed of the random sites (same seed, same sites on every platform).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Domain rectangle `x_min,y_min,x_max,y_max`.
    #[arg(long, value_name = "X0,Y0,X1,Y1", default_value = "0,0,3840,2160", value_parser = parse_rect, allow_hyphen_values = true)]
    rect: Rect,
    /// The domain of a WxH image under the pixel convention, [-0.5, W-0.5] x [-0.5, H-0.5]
    /// (overrides --rect).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    image_size: Option<(usize, usize)>,
    /// Number of histogram bins over [0, 1].
    #[arg(long, default_value_t = 10)]
    bins: usize,
    /// Worker threads (0 = all cores, 1 = single-threaded).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Write one CSV row per cell (index, site, vertices, area, perimeter, quality, border).
    #[arg(long, value_name = "FILE")]
    cells: Option<PathBuf>,
}

fn parse_rect(s: &str) -> Result<Rect, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>().map_err(|e| format!("`{t}`: {e}")))
        .collect::<Result<_, _>>()?;
    if v.len() != 4 {
        return Err(format!(
            "expected 4 comma-separated numbers, got {}",
            v.len()
        ));
    }
    Ok(Rect::new(v[0], v[1], v[2], v[3]))
}

fn parse_size(s: &str) -> Result<(usize, usize), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("expected WxH, got `{s}`"))?;
    Ok((
        w.trim().parse().map_err(|e| format!("width: {e}"))?,
        h.trim().parse().map_err(|e| format!("height: {e}"))?,
    ))
}

/// SplitMix64: a tiny, well-known generator whose stream is the same on every platform.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn read_sites(path: &PathBuf) -> Result<Vec<Point>, String> {
    let reader: Box<dyn BufRead> = if path.as_os_str() == "-" {
        Box::new(std::io::stdin().lock())
    } else {
        Box::new(std::io::BufReader::new(
            std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?,
        ))
    };
    let mut sites = Vec::new();
    for (lineno, line) in reader.lines().enumerate() {
        let line = line.map_err(|e| format!("{}: {e}", path.display()))?;
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let mut it = t.split(',').map(str::trim);
        let (x, y) = (it.next().unwrap_or(""), it.next().unwrap_or(""));
        match (x.parse::<f64>(), y.parse::<f64>()) {
            (Ok(x), Ok(y)) => sites.push(Point::new(x, y)),
            _ if lineno == 0 => continue, // a header line
            _ => {
                return Err(format!(
                    "{}:{}: expected `x,y`, got `{t}`",
                    path.display(),
                    lineno + 1
                ))
            }
        }
    }
    Ok(sites)
}

fn tessellate(a: TessellateArgs) -> Result<(), String> {
    let rect = match a.image_size {
        Some((w, h)) => Rect::for_image(w, h),
        None => a.rect,
    };
    rect.validate().map_err(|e| e.to_string())?;
    let sites = match (&a.sites, a.random) {
        (Some(p), None) => read_sites(p)?,
        (None, Some(n)) => {
            let mut g = SplitMix64(a.seed);
            (0..n)
                .map(|_| {
                    let x = rect.x_min + g.next_f64() * rect.width();
                    let y = rect.y_min + g.next_f64() * rect.height();
                    Point::new(x, y)
                })
                .collect()
        }
        _ => return Err("give a sites file or --random N".into()),
    };
    let t0 = Instant::now();
    let t = Tessellation::with_options(&sites, rect, &TessellationOptions { threads: a.threads })
        .map_err(|e| e.to_string())?;
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    let s = t.summary(a.bins);
    println!(
        "domain        [{}, {}] x [{}, {}]",
        rect.x_min, rect.x_max, rect.y_min, rect.y_max
    );
    println!(
        "sites         {} ({} distinct)",
        sites.len(),
        t.cell_count()
    );
    println!("time          {ms:.1} ms");
    println!("q_all         {:.9}", s.mean);
    println!(
        "interior      {:.9} over {} cells ({} border cells)",
        s.interior_mean,
        s.interior_count,
        s.count - s.interior_count
    );
    println!("min / max     {:.6} / {:.6}", s.min, s.max);
    println!("std dev       {:.6}", s.std_dev);
    if a.bins > 0 {
        println!("histogram of q:");
        let peak = *s.histogram.iter().max().unwrap_or(&1).max(&1);
        for (k, &c) in s.histogram.iter().enumerate() {
            let lo = k as f64 / a.bins as f64;
            let hi = (k + 1) as f64 / a.bins as f64;
            let bar = "#".repeat((c * 50).div_ceil(peak) as usize);
            println!(
                "  [{lo:.2}, {hi:.2}{} {c:>9} {bar}",
                if k + 1 == a.bins { "]" } else { ")" }
            );
        }
    }
    if let Some(path) = &a.cells {
        let f = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut w = BufWriter::new(f);
        let io = |e: std::io::Error| format!("{}: {e}", path.display());
        write_cells(Some(&t), &mut w).map_err(io)?;
        w.flush().map_err(io)?;
        println!("cells written to {}", path.display());
    }
    Ok(())
}

/// The per-cell CSV of `vq tessellate --cells` and `vq study --out`: one row per cell (in cell
/// order); only the header for `None`.
fn write_cells(t: Option<&Tessellation>, w: &mut impl Write) -> std::io::Result<()> {
    writeln!(
        w,
        "cell,site_x,site_y,vertices,area,perimeter,quality,on_border"
    )?;
    for (i, c) in t.into_iter().flat_map(|t| t.cells()).enumerate() {
        writeln!(
            w,
            "{i},{},{},{},{},{},{},{}",
            c.site.x,
            c.site.y,
            c.vertices.len(),
            c.area,
            c.perimeter,
            c.quality,
            c.on_border as u8
        )?;
    }
    Ok(())
}

#[path = "vq/output.rs"]
mod output;
#[path = "vq/study.rs"]
mod study;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Tessellate(a) => tessellate(a),
        Command::Study(a) => study::run(a),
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
