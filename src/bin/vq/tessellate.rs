//! `vq tessellate`: sites from a CSV file or uniform random sites, tessellated in a rectangle.

use super::Failure;
use clap::Args;
use std::io::{BufRead, BufWriter, Write};
use std::path::PathBuf;
use std::time::Instant;
use voronoi_quality::{Point, Rect, Tessellation, TessellationOptions};

#[derive(Args)]
pub struct TessellateArgs {
    /// CSV file with one `x,y` site per line (whitespace around the numbers allowed); blank lines
    /// and `#` comment lines are skipped, and so is the first other line when it holds no number
    /// (a header such as `x,y`). Every other line must be two finite numbers: the bad ones are
    /// reported with their line numbers. `-` reads standard input. Needs --image-size or --rect.
    /// Omit it with --random.
    sites: Option<PathBuf>,
    /// Generate N uniform random sites in the domain instead of reading a file; without
    /// --image-size or --rect the domain is 0,0,3840,2160.
    #[arg(long, value_name = "N", conflicts_with = "sites")]
    random: Option<usize>,
    /// Seed of the random sites (same seed, same sites on every platform).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Domain rectangle `x_min,y_min,x_max,y_max`. A sites file needs it or --image-size;
    /// --random defaults to 0,0,3840,2160.
    #[arg(long, value_name = "X0,Y0,X1,Y1", value_parser = parse_rect, allow_hyphen_values = true)]
    rect: Option<Rect>,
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
    /// Collapse Voronoi edges shorter than this fraction of the domain's diagonal (in both of
    /// their cells), so that lattices given in decimals (e.g. tenths of a pixel) give their
    /// squares; 0 keeps the exact diagram of the double inputs. In [0, 1e-3].
    #[arg(long, value_name = "FRACTION", default_value_t = voronoi_quality::tessellation::DEFAULT_EDGE_TOLERANCE, value_parser = parse_edge_tolerance)]
    edge_tolerance: f64,
    /// Write one CSV row per cell (index, site, vertices, area, perimeter, quality, border).
    #[arg(long, value_name = "FILE")]
    cells: Option<PathBuf>,
}

/// The domain of `--random` when neither --image-size nor --rect is given.
const RANDOM_DEFAULT_DOMAIN: [f64; 4] = [0.0, 0.0, 3840.0, 2160.0];

/// At most this many bad lines are listed in the error of [`read_sites`] (then a count of the
/// rest).
const MAX_REPORTED_LINES: usize = 20;

/// At most this many characters of a bad line are quoted in the error.
const MAX_QUOTED_CHARS: usize = 60;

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

pub fn parse_size(s: &str) -> Result<(usize, usize), String> {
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

/// Reads the sites of `vq tessellate` (`-` is standard input): one `x,y` pair of finite
/// numbers per line, whitespace around each number allowed. Blank lines and lines starting with
/// `#` are skipped, and so is the first other line when none of its comma-separated fields is a
/// number (a header such as `x,y`, also after comment lines). Any other line that is not exactly
/// two finite numbers (a third column, a missing one, `1,abc`, `nan`, `inf`) is an error; the
/// error lists every such line with its number (the first [`MAX_REPORTED_LINES`], then a count
/// of the rest).
pub fn read_sites(path: &PathBuf) -> Result<Vec<Point>, String> {
    let stdin = path.as_os_str() == "-";
    let label = if stdin {
        "<stdin>".to_string()
    } else {
        path.display().to_string()
    };
    let reader: Box<dyn BufRead> = if stdin {
        Box::new(std::io::stdin().lock())
    } else {
        Box::new(std::io::BufReader::new(
            std::fs::File::open(path).map_err(|e| format!("{label}: {e}"))?,
        ))
    };
    parse_sites(reader, &label)
}

/// [`read_sites`] over any reader; `label` names the input in the error.
fn parse_sites(mut reader: impl BufRead, label: &str) -> Result<Vec<Point>, String> {
    let mut sites = Vec::new();
    let mut bad: Vec<String> = Vec::new();
    let mut bad_count = 0usize;
    let mut seen_content = false;
    let mut buf = Vec::new();
    let mut lineno = 0usize;
    loop {
        buf.clear();
        let n = reader
            .read_until(b'\n', &mut buf)
            .map_err(|e| format!("{label}: {e}"))?;
        if n == 0 {
            break;
        }
        lineno += 1;
        // Not UTF-8 is just an unparseable line (with replacement characters when quoted).
        let line = String::from_utf8_lossy(&buf);
        let mut t = line.trim();
        if lineno == 1 {
            t = t.trim_start_matches('\u{feff}').trim_start(); // a UTF-8 byte order mark
        }
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let first = !seen_content;
        seen_content = true;
        match parse_site(t) {
            Ok(p) => sites.push(p),
            Err(_) if first && is_header(t) => {}
            Err(why) => {
                bad_count += 1;
                if bad.len() < MAX_REPORTED_LINES {
                    bad.push(format!("line {lineno}: {why}"));
                }
            }
        }
    }
    if bad_count == 0 {
        return Ok(sites);
    }
    let mut msg = format!(
        "{label}: {bad_count} unparseable line{}: {}",
        if bad_count == 1 { "" } else { "s" },
        bad.join("; ")
    );
    if bad_count > bad.len() {
        msg.push_str(&format!("; and {} more", bad_count - bad.len()));
    }
    Err(msg)
}

/// One `x,y` line (already trimmed, not blank, not a comment).
fn parse_site(t: &str) -> Result<Point, String> {
    let fields: Vec<&str> = t.split(',').map(str::trim).collect();
    let got = quote(t);
    if fields.len() != 2 {
        let n = fields.len();
        let s = if n == 1 { "" } else { "s" };
        return Err(format!("expected `x,y`, got `{got}` ({n} field{s})"));
    }
    let mut v = [0.0f64; 2];
    for (slot, &field) in v.iter_mut().zip(&fields) {
        let f = quote(field);
        *slot = match field.parse::<f64>() {
            Ok(x) if x.is_finite() => x,
            Ok(_) => return Err(format!("expected `x,y`, got `{got}` (`{f}` is not finite)")),
            Err(_) => {
                return Err(format!(
                    "expected `x,y`, got `{got}` (`{f}` is not a number)"
                ))
            }
        };
    }
    Ok(Point::new(v[0], v[1]))
}

/// A header line: no field is a number (`nan` and `inf` count as numbers, so `nan,1` is an
/// error rather than a header).
fn is_header(t: &str) -> bool {
    t.split(',').all(|f| f.trim().parse::<f64>().is_err())
}

/// `t` cut to [`MAX_QUOTED_CHARS`] characters for an error message.
fn quote(t: &str) -> String {
    match t.char_indices().nth(MAX_QUOTED_CHARS) {
        Some((i, _)) => format!("{}...", &t[..i]),
        None => t.to_string(),
    }
}

/// `vq tessellate`: the arguments, the sites file and the `--cells` path are checked before
/// any work (status 2); a tessellation that fails or a cells file that cannot be written is
/// status 1.
pub fn run(a: TessellateArgs) -> Result<(), Failure> {
    let usage = |m: String| Failure::Usage(m);
    if a.sites.is_none() && a.random.is_none() {
        return Err(usage("give a sites file or --random N".into()));
    }
    let rect = match (a.image_size, a.rect) {
        (Some((w, h)), _) => Rect::for_image(w, h),
        (None, Some(r)) => r,
        (None, None) if a.random.is_some() => {
            let [x0, y0, x1, y1] = RANDOM_DEFAULT_DOMAIN;
            Rect::new(x0, y0, x1, y1)
        }
        (None, None) => {
            return Err(usage(
                "give the domain: --image-size WxH or --rect X0,Y0,X1,Y1 (sites read \
                        from a file have no default domain)"
                    .into(),
            ))
        }
    };
    rect.validate().map_err(|e| usage(e.to_string()))?;
    if let Some(path) = &a.cells {
        super::output::check_output_file(path, "--cells").map_err(usage)?;
    }
    let sites = match (&a.sites, a.random) {
        (Some(p), None) => read_sites(p).map_err(usage)?,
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
        _ => return Err(usage("give a sites file or --random N".into())),
    };
    let t0 = Instant::now();
    let t = Tessellation::with_options(
        &sites,
        rect,
        &TessellationOptions {
            threads: a.threads,
            edge_tolerance: a.edge_tolerance,
        },
    )
    .map_err(|e| Failure::Failed(e.to_string()))?;
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    let s = t
        .summary(a.bins)
        .map_err(|e| Failure::Failed(e.to_string()))?;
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
        let io = |e: std::io::Error| Failure::Failed(format!("{}: {e}", path.display()));
        let f = std::fs::File::create(path).map_err(io)?;
        let mut w = BufWriter::new(f);
        write_cells(Some(&t), &mut w).map_err(io)?;
        w.flush().map_err(io)?;
        println!("cells written to {}", path.display());
    }
    Ok(())
}

/// The per-cell CSV of `vq tessellate --cells` and `vq study --out`: one row per cell (in cell
/// order); only the header for `None`.
pub fn write_cells(t: Option<&Tessellation>, w: &mut impl Write) -> std::io::Result<()> {
    use super::decimal::{push_f64, push_usize};
    let mut line = Vec::with_capacity(160);
    line.extend_from_slice(b"cell,site_x,site_y,vertices,area,perimeter,quality,on_border\n");
    for (i, c) in t.into_iter().flat_map(|t| t.cells()).enumerate() {
        // The numbers as `Display` writes them (see decimal.rs), a line at a time.
        push_usize(&mut line, i);
        for v in [c.site.x, c.site.y] {
            line.push(b',');
            push_f64(&mut line, v);
        }
        line.push(b',');
        push_usize(&mut line, c.vertices.len());
        for v in [c.area, c.perimeter, c.quality] {
            line.push(b',');
            push_f64(&mut line, v);
        }
        line.extend_from_slice(if c.on_border { b",1\n" } else { b",0\n" });
        w.write_all(&line)?;
        line.clear();
    }
    w.write_all(&line)
}

/// `--edge-tolerance`: a fraction in [0, 1e-3].
fn parse_edge_tolerance(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .parse()
        .map_err(|_| format!("'{s}' is not a number (a fraction of the diagonal, e.g. 1e-14)"))?;
    if (0.0..=1e-3).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{s} is outside [0, 1e-3]"))
    }
}
