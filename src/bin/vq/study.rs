//! `vq study` and `vq compare`.
//!
//! `vq study` runs the study ([`voronoi_quality::study`]) over a batch of images at every point
//! of a parameter sweep. A batch never aborts: an image that cannot be read, or a generator
//! that cannot run on it, gives rows with an `error` (and a line of `errors.csv`), the rest
//! completes, and the exit status is 1 (`--fail-fast` stops at the first error instead).

use super::output;
use super::Failure;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use sha2::{Digest, Sha256};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;
use voronoi_quality::image::GrayImage;
use voronoi_quality::ssim::ssim;
use voronoi_quality::study::{
    self, parse_generators, Aggregate, Generator, StudyConfig, StudyRow, StudyTessellation,
};
use voronoi_quality::Error;

/// The values `--generators` accepts (and the shells complete): every generator's name and
/// `all` (a test checks them against `Generator::ALL`).
const GENERATOR_NAMES: [&str; 12] = [
    "corner", "harris", "edge", "keypoint", "dominant", "modal", "extrema", "random", "grid",
    "hex", "poisson", "all",
];

#[derive(Args)]
#[command(
    after_help = "Exit status: 0 every image and generator ran; 1 some image or generator \
failed (their rows have an `error`, listed in errors.csv; the rest of the batch completes), or a \
result could not be written; 2 usage error (unknown option, parameter or generator, bad value, \
unreadable --config or --sites, an --out that is a file, not empty, or cannot be written), found \
before any work starts."
)]
pub struct StudyArgs {
    /// Images (PNG, JPEG, PNM, TIFF, BMP, WebP; colour is converted to gray) or directories of
    /// images, processed in parallel. Without any, the bundled 181x241 astronaut face is used.
    images: Vec<PathBuf>,
    /// Search directories recursively.
    #[arg(long, short = 'r')]
    recursive: bool,
    /// Comma-separated generators: corner, harris, edge, keypoint, dominant, modal, extrema,
    /// random, grid, hex, poisson (or `all`). Default: the study file's, else the paper's
    /// corner, edge, dominant, keypoint.
    #[arg(long, value_delimiter = ',', ignore_case = true, hide_possible_values = true,
          value_parser = clap::builder::PossibleValuesParser::new(GENERATOR_NAMES))]
    generators: Option<Vec<String>>,
    /// Lloyd step counts of the centroid-site rows, e.g. `0,1,3,10` (0 alone: none); the same as
    /// `--set lloyd.steps=...`. Default 1. All counts come from one run of the largest.
    #[arg(long, value_name = "K,...", value_delimiter = ',', allow_negative_numbers = true,
          value_parser = parse_lloyd_count)]
    centroidal: Option<Vec<usize>>,
    /// Set a parameter: `--set edge.low=30 --set dominant.a=20` (`--print-config` lists every
    /// name with its default and documentation).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
    /// Sweep a parameter over values: `--sweep corner.min_distance=1,5,10`. Several give the
    /// grid of their combinations; each point gives its own rows, with the swept values as
    /// columns.
    #[arg(long = "sweep", value_name = "NAME=V1,V2,...")]
    sweep: Vec<String>,
    /// Read the generators, parameters and sweep from a study file (TOML, as --print-config
    /// writes it; keys left out keep their defaults). --generators, --centroidal, --set and
    /// --sweep apply on top.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Print the study file of this configuration (every parameter documented, with its
    /// default) and exit.
    #[arg(long)]
    print_config: bool,
    /// Tessellate these sites (a CSV of `x,y` lines, as `vq tessellate` reads) instead of
    /// generating any: needs --image (backdrop of the pictures, density of the Lloyd steps) or
    /// --image-size (uniform density, no pictures).
    #[arg(long, value_name = "FILE.csv", conflicts_with = "images")]
    sites: Option<PathBuf>,
    /// With --sites: the image the sites belong to.
    #[arg(
        long,
        value_name = "IMAGE",
        requires = "sites",
        conflicts_with = "image_size"
    )]
    image: Option<PathBuf>,
    /// With --sites: the size of the image the sites belong to.
    #[arg(long, value_name = "WxH", requires = "sites", value_parser = super::tessellate::parse_size)]
    image_size: Option<(usize, usize)>,
    /// Write the results here: summary.csv and summary.json (one row per image x generator x
    /// sweep point x Lloyd count), errors.csv, config.toml (the exact configuration: `vq study
    /// --config OUT/config.toml` on the same images reproduces summary.csv), run.json (version,
    /// threads, every image's path, size and SHA-256, the files written), index.html, and per
    /// image a folder with, for each tessellation, the cells (_cells.csv), the mesh over the
    /// image coloured by quality (_overlay.png/.svg), the quality histogram
    /// (_histogram.png/.svg) and both side by side (_figure.png/.svg). The folder must be empty
    /// or not exist (see --force).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// With --out: when the folder holds a previous run (its run.json), delete that run's files
    /// first. Files the previous run did not write are never deleted.
    #[arg(long, requires = "out")]
    force: bool,
    /// With --out: write the summaries, index.html and the cells CSVs but no pictures (for large
    /// batches: the pictures of a 512x512 image take 22 to 25 MB; without them there is no
    /// picture size limit).
    #[arg(long, requires = "out")]
    no_pictures: bool,
    /// Stop at the first image or generator that fails (exit status 1) instead of recording
    /// the error and going on.
    #[arg(long)]
    fail_fast: bool,
    /// Print the time of each stage (load, sites, tessellation) per image and generator.
    #[arg(long)]
    timings: bool,
}

/// A Lloyd count of `--centroidal`: a non-negative integer.
fn parse_lloyd_count(s: &str) -> Result<usize, String> {
    s.trim()
        .parse()
        .map_err(|_| format!("a Lloyd step count is a non-negative integer (0: none), got `{s}`"))
}

/// The public-domain face of the paper's experiments, compiled in.
const DEFAULT_IMAGE: &[u8] = include_bytes!("../../../tests/data/astronaut_face_181x241.png");
const DEFAULT_NAME: &str = "astronaut_face_181x241.png";
/// The file extensions searched in directories (the `image` crate's decoders).
const EXTENSIONS: [&str; 12] = [
    "png", "jpg", "jpeg", "pgm", "ppm", "pnm", "pbm", "pam", "tif", "tiff", "bmp", "webp",
];

use super::{EXIT_FAILED, EXIT_USAGE};

enum Source {
    Bundled,
    File(PathBuf),
}

/// Runs `process` on every image, the results in input order. With at least as many images as
/// threads, each of the global pool's threads takes whole images in turn and runs each on itself
/// alone (in a one-thread rayon pool): the images already keep every core busy, and a stage
/// split across threads (keypoint bands, tessellation chunks, Lloyd) costs more CPU than it
/// runs alone. Fewer images than threads run side by side on the global pool, their stages
/// split over it.
fn per_image<R: Send>(
    srcs: &[Input],
    folders: &[String],
    process: &(dyn Fn((&Input, &String)) -> R + Sync),
) -> Vec<R> {
    let threads = rayon::current_num_threads();
    if threads < 2 || srcs.len() < threads {
        return srcs.par_iter().zip(folders).map(process).collect();
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut done: Vec<(usize, R)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| {
                    let alone = rayon::ThreadPoolBuilder::new().num_threads(1).build();
                    let take = || {
                        let mut mine = Vec::new();
                        loop {
                            let i = next.fetch_add(1, Ordering::Relaxed);
                            if i >= srcs.len() {
                                return mine;
                            }
                            mine.push((i, process((&srcs[i], &folders[i]))));
                        }
                    };
                    match alone {
                        Ok(pool) => pool.install(take),
                        // No thread to spare: run on this one, the stages still split.
                        Err(_) => take(),
                    }
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect()
    });
    done.sort_by_key(|&(i, _)| i);
    done.into_iter().map(|(_, r)| r).collect()
}

struct Input {
    /// The name in the tables: the path as given or found.
    name: String,
    source: Source,
}

fn is_image(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

fn walk(dir: &Path, recursive: bool, out: &mut Vec<PathBuf>) -> Result<(), String> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            if recursive {
                walk(&p, true, out)?;
            }
        } else if p.is_file() && is_image(&p) {
            out.push(p);
        }
    }
    Ok(())
}

fn inputs(args: &[PathBuf], recursive: bool) -> Result<Vec<Input>, String> {
    if args.is_empty() {
        return Ok(vec![Input {
            name: DEFAULT_NAME.to_string(),
            source: Source::Bundled,
        }]);
    }
    let mut out = Vec::new();
    for p in args {
        if p.is_dir() {
            let mut files = Vec::new();
            walk(p, recursive, &mut files)?;
            if files.is_empty() {
                return Err(format!(
                    "{}: no image files in the directory{}",
                    p.display(),
                    if recursive {
                        " or below"
                    } else {
                        " (--recursive searches below)"
                    }
                ));
            }
            out.extend(files.into_iter().map(|f| Input {
                name: f.display().to_string(),
                source: Source::File(f),
            }));
        } else {
            // A missing or unreadable file is an error of that image, not of the batch.
            out.push(Input {
                name: p.display().to_string(),
                source: Source::File(p.clone()),
            });
        }
    }
    Ok(out)
}

/// The configuration of the arguments: the study file, then --generators, --centroidal, --set,
/// --sweep.
fn configure(a: &StudyArgs) -> Result<StudyConfig, String> {
    let mut c = match &a.config {
        Some(p) => StudyConfig::load(p).map_err(|e| e.to_string())?,
        None => StudyConfig::default(),
    };
    if let Some(g) = &a.generators {
        c.generators = parse_generators(g).map_err(|e| e.to_string())?;
    }
    if let Some(k) = &a.centroidal {
        c.params.lloyd.steps = k.clone();
    }
    for s in &a.set {
        c.params
            .set_assignment(s)
            .map_err(|e| format!("--set {s}: {e}"))?;
    }
    for s in &a.sweep {
        c.sweep
            .add_assignment(s)
            .map_err(|e| format!("--sweep {s}: {e}"))?;
    }
    // Every point must be valid before any work starts.
    for i in 0..c.sweep.len() {
        c.sweep.apply(&c.params, i).map_err(|e| e.to_string())?;
    }
    Ok(c)
}

/// What was read of one image.
struct Loaded {
    image: Option<GrayImage>,
    bytes: Option<u64>,
    sha256: Option<String>,
    error: Option<Error>,
}

/// Reads and decodes an image; the SHA-256 of the file only when `hash` (for run.json).
fn load(src: &Source, hash: bool) -> Loaded {
    let bytes = match src {
        Source::Bundled => Ok(DEFAULT_IMAGE.to_vec()),
        // Regular files only (a FIFO or a device is refused before it is opened for reading),
        // within the decoder's file-size limit.
        Source::File(p) => voronoi_quality::image::read_image_file(
            p,
            voronoi_quality::image::LoadOptions::default().max_file_size,
        ),
    };
    match bytes {
        Err(e) => Loaded {
            image: None,
            bytes: None,
            sha256: None,
            error: Some(e),
        },
        Ok(b) => {
            let sha = hash.then(|| format!("{:x}", Sha256::digest(&b)));
            let (image, error) = match GrayImage::decode(&b) {
                Ok(i) => (Some(i), None),
                Err(e) => {
                    let name = match src {
                        Source::Bundled => DEFAULT_NAME.to_string(),
                        Source::File(p) => p.display().to_string(),
                    };
                    let msg = e.message().replace("<memory>", &name);
                    (None, Some(Error::new(e.kind(), msg)))
                }
            };
            Loaded {
                image,
                bytes: Some(b.len() as u64),
                sha256: sha,
                error,
            }
        }
    }
}

/// Rows of an image that could not be read: every generator at every point, with the error.
fn error_rows(config: &StudyConfig, generators: &[Generator], e: &Error) -> Vec<StudyTessellation> {
    study::failed_rows(config, generators, e)
        .into_iter()
        .map(|row| StudyTessellation {
            row,
            tessellation: None,
        })
        .collect()
}

struct ImageResult {
    name: String,
    rows: Vec<StudyRow>,
    load_seconds: f64,
    study_seconds: f64,
    /// Writing the cells CSV and the pictures (`--out`).
    render_seconds: f64,
    size: Option<(usize, usize)>,
    bytes: Option<u64>,
    sha256: Option<String>,
    error: Option<Error>,
    files: Option<output::ImageFiles>,
}

pub fn fmt_f(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.6}")
    } else {
        "-".into()
    }
}

fn progress_bar(images: usize) -> ProgressBar {
    if images < 2 {
        return ProgressBar::hidden();
    }
    // Drawn on stderr only when it is a terminal.
    ProgressBar::new(images as u64).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} images  {elapsed_precise} (eta {eta})")
            .expect("a valid template"),
    )
}

/// Prepares `--out`: creates it, or with --force deletes the previous run's files (as its
/// run.json lists them). A non-empty folder is refused otherwise.
fn prepare_out(dir: &Path, force: bool) -> Result<(), String> {
    if dir.is_dir() {
        let non_empty = std::fs::read_dir(dir)
            .map_err(|e| format!("--out {}: {e}", dir.display()))?
            .next()
            .is_some();
        if non_empty {
            if !force {
                return Err(format!(
                    "--out {}: the folder is not empty (--force deletes the files of the previous \
                     run it holds)",
                    dir.display()
                ));
            }
            clear_previous_run(dir)?;
        }
    }
    // A file, a file on the way, a folder that cannot be created or written: refused here.
    output::check_output_dir(dir, "--out")
}

fn clear_previous_run(dir: &Path) -> Result<(), String> {
    let run = dir.join("run.json");
    let text = std::fs::read_to_string(&run).map_err(|_| {
        format!(
            "--out {}: the folder is not empty and holds no run.json of a previous `vq study`: \
             not clearing it (choose an empty folder)",
            dir.display()
        )
    })?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", run.display()))?;
    let files = v["files"]
        .as_array()
        .ok_or_else(|| format!("{}: no list of files", run.display()))?;
    let mut dirs = std::collections::BTreeSet::new();
    for f in files {
        let Some(rel) = f.as_str() else { continue };
        let rel = Path::new(rel);
        // Only plain relative paths inside the folder.
        if rel.is_absolute()
            || rel
                .components()
                .any(|c| !matches!(c, std::path::Component::Normal(_)))
        {
            continue;
        }
        let p = dir.join(rel);
        if p.is_file() {
            std::fs::remove_file(&p).map_err(|e| format!("{}: {e}", p.display()))?;
        }
        let mut parent = rel.parent();
        while let Some(d) = parent {
            if d.as_os_str().is_empty() {
                break;
            }
            dirs.insert(d.to_path_buf());
            parent = d.parent();
        }
    }
    // Deepest first; only folders left empty.
    for d in dirs.iter().rev() {
        let _ = std::fs::remove_dir(dir.join(d));
    }
    let _ = std::fs::remove_file(&run);
    Ok(())
}

/// Runs `vq study`; returns the exit status.
pub fn run(a: StudyArgs) -> u8 {
    let usage = |m: String| {
        eprintln!("vq: {m}");
        EXIT_USAGE
    };
    let config = match configure(&a) {
        Ok(c) => c,
        Err(m) => return usage(m),
    };
    if a.print_config {
        print!("{}", config.to_toml());
        return 0;
    }
    let t_all = Instant::now();
    let given = match &a.sites {
        Some(p) => match super::tessellate::read_sites(p) {
            Ok(s) => Some(s),
            Err(m) => return usage(m),
        },
        None => None,
    };
    if given.is_some() && a.image.is_none() && a.image_size.is_none() {
        return usage("--sites needs --image IMAGE or --image-size WxH".into());
    }
    let srcs = if given.is_some() {
        match &a.image {
            Some(p) => vec![Input {
                name: p.display().to_string(),
                source: Source::File(p.clone()),
            }],
            None => vec![Input {
                name: a
                    .sites
                    .as_ref()
                    .map(|p| p.display().to_string())
                    .unwrap_or_default(),
                source: Source::Bundled,
            }],
        }
    } else {
        match inputs(&a.images, a.recursive) {
            Ok(s) => s,
            Err(m) => return usage(m),
        }
    };
    let generators: Vec<Generator> = if given.is_some() {
        vec![Generator::Given]
    } else {
        config.generators.clone()
    };
    let names: Vec<String> = srcs.iter().map(|s| s.name.clone()).collect();
    let folders = output::folders(&names);
    if let Some(dir) = &a.out {
        if let Err(m) = prepare_out(dir, a.force) {
            return usage(m);
        }
    }
    let stop = AtomicBool::new(false);
    let bar = progress_bar(srcs.len());
    let process =
        |(src, folder): (&Input, &String)| {
            if stop.load(Ordering::Relaxed) {
                return None;
            }
            let name = &src.name;
            let t = Instant::now();
            let loaded = if given.is_some() && a.image.is_none() {
                Loaded {
                    image: None,
                    bytes: None,
                    sha256: None,
                    error: None,
                }
            } else {
                load(&src.source, a.out.is_some())
            };
            let load_seconds = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let size = loaded.image.as_ref().map(|i| (i.width(), i.height())).or(
                if loaded.error.is_none() {
                    a.image_size
                } else {
                    None
                },
            );
            let mut full = match (&loaded.image, &loaded.error, &given) {
                (_, Some(e), _) => error_rows(&config, &generators, e),
                (img, None, Some(sites)) => {
                    let view = img.as_ref().map(|i| i.view());
                    let size = size.unwrap_or((0, 0));
                    study::study_of_sites(sites, view.as_ref(), size, &config)
                        .unwrap_or_else(|e| error_rows(&config, &generators, &e))
                }
                (Some(img), None, None) => study::study_config(&img.view(), &config)
                    .unwrap_or_else(|e| error_rows(&config, &generators, &e)),
                (None, None, None) => Vec::new(),
            };
            for st in &mut full {
                st.row.image = name.clone();
            }
            let study_seconds = t.elapsed().as_secs_f64();
            let rows: Vec<StudyRow> = full.iter().map(|st| st.row.clone()).collect();
            let mut error = loaded.error.clone();
            let t = Instant::now();
            let files = match &a.out {
                Some(dir) => match output::write_image(
                    dir,
                    folder,
                    name,
                    loaded.image.as_ref().map(|i| i.view()).as_ref(),
                    size,
                    full,
                    !a.no_pictures,
                    &config.sweep,
                ) {
                    Ok(f) => Some(f),
                    Err(m) => {
                        error = Some(Error::new(voronoi_quality::ErrorKind::Io, m));
                        None
                    }
                },
                None => None,
            };
            if a.fail_fast && (error.is_some() || rows.iter().any(|r| r.error.is_some())) {
                stop.store(true, Ordering::Relaxed);
            }
            bar.inc(1);
            Some(ImageResult {
                name: name.clone(),
                rows,
                load_seconds,
                study_seconds,
                render_seconds: t.elapsed().as_secs_f64(),
                size,
                bytes: loaded.bytes,
                sha256: loaded.sha256,
                error,
                files,
            })
        };
    let results: Vec<Option<ImageResult>> = per_image(&srcs, &folders, &process);
    bar.finish_and_clear();
    if a.fail_fast {
        // The first error in input order.
        for r in results.iter().flatten() {
            let e = r.error.as_ref().map(|e| e.to_string()).or_else(|| {
                r.rows.iter().find_map(|x| {
                    x.error
                        .as_ref()
                        .map(|e| format!("{}, {}: {e}", x.image, x.generator))
                })
            });
            if let Some(e) = e {
                eprintln!("vq: {e} (--fail-fast: stopped)");
                return EXIT_FAILED;
            }
        }
    }
    let mut results: Vec<ImageResult> = results.into_iter().flatten().collect();
    let files: Vec<output::ImageFiles> =
        results.iter_mut().filter_map(|r| r.files.take()).collect();
    for f in &files {
        if let Some(n) = &f.picture_note {
            eprintln!("vq: {}: {n} (its CSVs are written)", f.name);
        }
    }
    let wall = t_all.elapsed().as_secs_f64();
    let rows: Vec<&StudyRow> = results.iter().flat_map(|r| &r.rows).collect();
    let owned: Vec<StudyRow> = rows.iter().map(|r| (*r).clone()).collect();
    let aggregate = Aggregate::of(&owned);

    print!("{}", table(&rows, &config));
    let across = format!(
        "across {} image{}: mean q_all per generator with its 95% confidence interval (Student t), \
         ranks (first/last of the generators of an image), centroid sites raising q_all\n{}",
        results.len(),
        if results.len() == 1 { "" } else { "s" },
        aggregate.table(&config.sweep)
    );
    println!("\n{across}");

    if a.timings {
        println!("timings (ms):");
        for res in &results {
            let (w, h) = res.size.unwrap_or((0, 0));
            print!(
                "  {} ({w}x{h}): load {:.1}, study {:.1}",
                res.name,
                res.load_seconds * 1e3,
                res.study_seconds * 1e3
            );
            if a.out.is_some() {
                print!(", pictures and cells CSV {:.1}", res.render_seconds * 1e3);
            }
            println!();
            for r in &res.rows {
                println!(
                    "    {:9} point {} lloyd {}: sites {:.1}, tessellation {:.1}",
                    r.generator.name(),
                    r.point,
                    r.centroidal_steps,
                    r.sites_seconds * 1e3,
                    r.tessellation_seconds * 1e3
                );
            }
        }
        println!("  total wall time {:.1} ms", wall * 1e3);
    }

    let errors = errors_csv(&results);
    let n_errors = errors.lines().count().saturating_sub(1);
    let failed_images = results
        .iter()
        .filter(|r| r.error.is_some() || r.rows.iter().any(|x| x.error.is_some()))
        .count();
    for r in &results {
        if let Some(e) = &r.error {
            eprintln!("vq: {e}");
        }
        let mut seen = std::collections::BTreeSet::new();
        for x in &r.rows {
            if let (Some(e), None) = (&x.error, &r.error) {
                if seen.insert((x.generator, e.to_string())) {
                    eprintln!("vq: {}, {}: {e}", r.name, x.generator);
                }
            }
        }
    }

    if let Some(dir) = &a.out {
        let mut written: Vec<String> = Vec::new();
        let mut put = |file: &str, text: &str| -> Result<(), String> {
            write_file(&dir.join(file), text)?;
            written.push(file.to_string());
            Ok(())
        };
        let r = (|| -> Result<(), String> {
            put("summary.csv", &csv(&rows, &config))?;
            put("summary.json", &json(&rows, &config, &aggregate))?;
            put("errors.csv", &errors)?;
            put("config.toml", &config.to_toml())?;
            put(
                "index.html",
                &output::index_html(&files, &generators, &config.sweep, &across),
            )?;
            Ok(())
        })();
        if let Err(m) = r {
            eprintln!("vq: {m}");
            return EXIT_FAILED;
        }
        for f in &files {
            written.extend(f.written.iter().cloned());
        }
        written.push("run.json".into());
        let run = run_json(&results, &files, &written, wall);
        if let Err(m) = write_file(&dir.join("run.json"), &run) {
            eprintln!("vq: {m}");
            return EXIT_FAILED;
        }
        println!(
            "wrote {} (summary.csv, summary.json, errors.csv, config.toml, run.json, index.html{})",
            dir.display(),
            if a.no_pictures {
                ", the cells CSVs"
            } else {
                ", the cells CSVs and the pictures of each tessellation"
            }
        );
    }
    if n_errors > 0 {
        eprintln!(
            "vq: {failed_images} of {} image{} had errors ({n_errors} in all{})",
            results.len(),
            if results.len() == 1 { "" } else { "s" },
            if a.out.is_some() {
                ", see errors.csv"
            } else {
                ""
            }
        );
        return EXIT_FAILED;
    }
    0
}

fn table(rows: &[&StudyRow], config: &StudyConfig) -> String {
    let mut table = String::new();
    let name_w = rows.iter().map(|x| x.image.len()).max().unwrap_or(5).max(5);
    let swept: String = config
        .sweep
        .axes
        .iter()
        .map(|a| format!(" {:>12}", a.key.name))
        .collect();
    writeln!(
        table,
        "{:name_w$}  {:9}{swept} {:>5} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "image", "generator", "lloyd", "sites", "q_all", "interior", "min", "max", "std"
    )
    .unwrap();
    for r in rows {
        let sw: String = r
            .swept
            .iter()
            .map(|v| format!(" {:>12}", v.to_string()))
            .collect();
        write!(
            table,
            "{:name_w$}  {:9}{sw} {:>5} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9}",
            r.image,
            r.generator.name(),
            r.centroidal_steps,
            r.sites,
            fmt_f(r.q_all),
            fmt_f(r.interior_q_all),
            fmt_f(r.min),
            fmt_f(r.max),
            fmt_f(r.std_dev)
        )
        .unwrap();
        if let Some(e) = &r.error {
            write!(table, "  error: {e}").unwrap();
        } else if r.sites == 0 {
            if let Some(n) = &r.note {
                write!(table, "  {n}").unwrap();
            }
        }
        table.push('\n');
    }
    table
}

fn write_file(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))
}

/// CSV field: quoted when it holds a comma, a quote or a line break.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        String::new()
    }
}

/// The CSV columns before the swept parameters.
pub const CSV_LEAD: [&str; 2] = ["image", "generator"];
/// The CSV columns after the swept parameters (then `hist_0..`, `note`, `error`).
pub const CSV_COLUMNS: [&str; 10] = [
    "centroidal_steps",
    "sites",
    "cells",
    "q_all",
    "interior_q_all",
    "min",
    "max",
    "std_dev",
    "energy",
    "lloyd_steps_energy",
];

/// summary.csv: one row per image x generator x sweep point x Lloyd count; the swept
/// parameters as columns (named by their dotted names); no timing, so a rerun of the same
/// configuration on the same images gives the same bytes.
fn csv(rows: &[&StudyRow], config: &StudyConfig) -> String {
    let mut s = CSV_LEAD.join(",");
    for a in &config.sweep.axes {
        write!(s, ",{}", a.key.name).unwrap();
    }
    write!(s, ",{}", CSV_COLUMNS.join(",")).unwrap();
    for k in 0..study::BINS {
        write!(s, ",hist_{k}").unwrap();
    }
    s.push_str(",note,error\n");
    for r in rows {
        write!(s, "{},{}", csv_field(&r.image), r.generator.name()).unwrap();
        for v in &r.swept {
            write!(s, ",{}", csv_field(&v.to_string())).unwrap();
        }
        let steps: Vec<String> = r.energy_steps.iter().map(|e| num(*e)).collect();
        write!(
            s,
            ",{},{},{},{},{},{},{},{},{},{}",
            r.centroidal_steps,
            r.sites,
            r.cells,
            num(r.q_all),
            num(r.interior_q_all),
            num(r.min),
            num(r.max),
            num(r.std_dev),
            num(r.energy),
            csv_field(&steps.join(" "))
        )
        .unwrap();
        for c in &r.histogram {
            write!(s, ",{c}").unwrap();
        }
        write!(
            s,
            ",{},{}",
            csv_field(r.note.as_deref().unwrap_or("")),
            csv_field(&r.error.as_ref().map(|e| e.to_string()).unwrap_or_default())
        )
        .unwrap();
        s.push('\n');
    }
    s
}

fn jnum(v: f64) -> serde_json::Value {
    if v.is_finite() {
        v.into()
    } else {
        serde_json::Value::Null
    }
}

fn error_json(e: &Option<Error>) -> serde_json::Value {
    match e {
        None => serde_json::Value::Null,
        Some(e) => serde_json::json!({
            "kind": e.kind().name(),
            "message": e.message(),
        }),
    }
}

/// summary.json: the configuration, every row with the full parameter set it ran with (its
/// generator's section, and the `lloyd` section for centroid rows), and the figures across
/// images.
fn json(rows: &[&StudyRow], config: &StudyConfig, aggregate: &Aggregate) -> String {
    let points: Vec<study::StudyParams> = (0..config.sweep.len())
        .map(|i| config.sweep.apply(&config.params, i).expect("checked"))
        .collect();
    let rows: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            let p = &points[r.point];
            let mut params = serde_json::Map::new();
            let mut sections = vec![r.generator.name()];
            if r.centroidal_steps > 0 {
                sections.push("lloyd");
            }
            for sec in sections {
                for (name, v) in p.section(sec) {
                    params.insert(name.to_string(), v.to_json());
                }
            }
            let swept: serde_json::Map<String, serde_json::Value> = config
                .sweep
                .axes
                .iter()
                .zip(&r.swept)
                .map(|(a, v)| (a.key.name.to_string(), v.to_json()))
                .collect();
            serde_json::json!({
                "image": r.image,
                "generator": r.generator.name(),
                "point": r.point,
                "swept": swept,
                "centroidal_steps": r.centroidal_steps,
                "sites": r.sites,
                "cells": r.cells,
                "q_all": jnum(r.q_all),
                "interior_q_all": jnum(r.interior_q_all),
                "min": jnum(r.min),
                "max": jnum(r.max),
                "std_dev": jnum(r.std_dev),
                "histogram": r.histogram,
                "energy": jnum(r.energy),
                "lloyd_steps_energy": r.energy_steps.iter().map(|e| jnum(*e)).collect::<Vec<_>>(),
                "params": params,
                "note": r.note,
                "error": error_json(&r.error),
            })
        })
        .collect();
    let v = serde_json::json!({
        "vq_version": env!("CARGO_PKG_VERSION"),
        "config": config.to_json(),
        "rows": rows,
        "across_images": aggregate.to_json(&config.sweep),
    });
    let mut s = serde_json::to_string_pretty(&v).expect("JSON");
    s.push('\n');
    s
}

/// errors.csv: one line per failed image, and per failed generator of an image.
fn errors_csv(results: &[ImageResult]) -> String {
    let mut s = String::from("image,generator,point,centroidal_steps,kind,message\n");
    for r in results {
        if let Some(e) = &r.error {
            writeln!(
                s,
                "{},,,,{},{}",
                csv_field(&r.name),
                e.kind().name(),
                csv_field(e.message())
            )
            .unwrap();
            continue;
        }
        for x in &r.rows {
            if let Some(e) = &x.error {
                writeln!(
                    s,
                    "{},{},{},{},{},{}",
                    csv_field(&r.name),
                    x.generator.name(),
                    x.point,
                    x.centroidal_steps,
                    e.kind().name(),
                    csv_field(e.message())
                )
                .unwrap();
            }
        }
    }
    s
}

/// run.json: what ran, where and on what: the library version, the thread count, the command
/// line, per image its path, size and SHA-256 of the file, and every file written (which
/// `--force` deletes before a rerun).
fn run_json(
    results: &[ImageResult],
    files: &[output::ImageFiles],
    written: &[String],
    wall: f64,
) -> String {
    let images: Vec<serde_json::Value> = results
        .iter()
        .map(|r| {
            let folder = files
                .iter()
                .find(|f| f.name == r.name)
                .map(|f| f.folder.clone());
            serde_json::json!({
                "path": r.name,
                "folder": folder,
                "width": r.size.map(|s| s.0),
                "height": r.size.map(|s| s.1),
                "bytes": r.bytes,
                "sha256": r.sha256,
                "error": error_json(&r.error),
            })
        })
        .collect();
    let v = serde_json::json!({
        "vq_version": env!("CARGO_PKG_VERSION"),
        "library_version": voronoi_quality::version(),
        "threads": rayon::current_num_threads(),
        "command": std::env::args().collect::<Vec<_>>(),
        "wall_seconds": wall,
        "images": images,
        "files": written,
    });
    let mut s = serde_json::to_string_pretty(&v).expect("JSON");
    s.push('\n');
    s
}

#[derive(Args)]
pub struct CompareArgs {
    /// First image.
    a: PathBuf,
    /// Second image (same size as the first, at least 11x11).
    b: PathBuf,
    /// Write the SSIM map as an 8-bit gray PNG (0 -> black, 1 -> white; negatives clamped to 0).
    #[arg(long, value_name = "FILE")]
    map: Option<PathBuf>,
}

/// `vq compare`: a `--map` that cannot be written is refused (status 2) before any work; an
/// image that cannot be read, or of another size, fails it (status 1).
pub fn compare(a: CompareArgs) -> Result<(), Failure> {
    if let Some(map) = &a.map {
        output::check_output_file(map, "--map").map_err(Failure::Usage)?;
    }
    compare_images(a).map_err(Failure::Failed)
}

fn compare_images(a: CompareArgs) -> Result<(), String> {
    let ia = GrayImage::load(&a.a).map_err(|e| e.to_string())?;
    let ib = GrayImage::load(&a.b).map_err(|e| e.to_string())?;
    let s = ssim(&ia.view(), &ib.view()).map_err(|e| e.to_string())?;
    let q = |img: &GrayImage| -> Result<(usize, f64), String> {
        let rows = study::study(&img.view(), &[Generator::Corner], 0).map_err(|e| e.to_string())?;
        Ok((rows[0].sites, rows[0].q_all))
    };
    let (na, qa) = q(&ia)?;
    let (nb, qb) = q(&ib)?;
    println!("ssim          {:.9}", s.mean);
    println!(
        "q_all A       {} ({na} corner sites)  {}",
        fmt_f(qa),
        a.a.display()
    );
    println!(
        "q_all B       {} ({nb} corner sites)  {}",
        fmt_f(qb),
        a.b.display()
    );
    if let Some(path) = &a.map {
        let px: Vec<u8> = s
            .map
            .iter()
            .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
            .collect();
        image::GrayImage::from_raw(s.width as u32, s.height as u32, px)
            .ok_or("SSIM map size")?
            .save(path)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        println!("ssim map written to {}", path.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn generator_names_are_every_generator_and_all() {
        let mut names: Vec<&str> = voronoi_quality::study::Generator::ALL
            .iter()
            .map(|g| g.name())
            .collect();
        names.push("all");
        assert_eq!(names, super::GENERATOR_NAMES);
    }
}
