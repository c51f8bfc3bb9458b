//! `vq study` and `vq compare`.

use super::{output, CompareArgs, StudyArgs};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;
use voronoi_quality::image::GrayImage;
use voronoi_quality::ssim::ssim;
use voronoi_quality::study::{self, Generator, StudyRow};

/// The public-domain face of the paper's experiments, compiled in.
const DEFAULT_IMAGE: &[u8] = include_bytes!("../../../tests/data/astronaut_face_181x241.png");
const DEFAULT_NAME: &str = "astronaut_face_181x241.png";
const EXTENSIONS: [&str; 7] = ["png", "jpg", "jpeg", "pgm", "ppm", "pnm", "pbm"];

enum Source {
    Bundled,
    File(PathBuf),
}

fn sources(args: &[PathBuf]) -> Result<Vec<(String, Source)>, String> {
    if args.is_empty() {
        return Ok(vec![(DEFAULT_NAME.to_string(), Source::Bundled)]);
    }
    let mut out = Vec::new();
    for p in args {
        if p.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| format!("{}: {e}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    f.is_file()
                        && f.extension()
                            .and_then(|e| e.to_str())
                            .is_some_and(|e| EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
                })
                .collect();
            files.sort();
            if files.is_empty() {
                return Err(format!("{}: no image files in the directory", p.display()));
            }
            for f in files {
                out.push((f.display().to_string(), Source::File(f)));
            }
        } else {
            out.push((p.display().to_string(), Source::File(p.clone())));
        }
    }
    Ok(out)
}

fn parse_generators(names: &[String]) -> Result<Vec<Generator>, String> {
    let mut out: Vec<Generator> = Vec::new();
    for n in names {
        if n.trim().eq_ignore_ascii_case("all") {
            out.extend(Generator::ALL);
            continue;
        }
        let g: Generator = n
            .parse()
            .map_err(|e: voronoi_quality::Error| e.to_string())?;
        out.push(g);
    }
    let mut seen = std::collections::HashSet::new();
    out.retain(|g| seen.insert(*g));
    if out.is_empty() {
        return Err("no generator chosen".into());
    }
    Ok(out)
}

struct ImageResult {
    rows: Vec<StudyRow>,
    load_seconds: f64,
    study_seconds: f64,
    /// Writing the cells CSV and the pictures (`--out`).
    render_seconds: f64,
    size: (usize, usize),
    files: Option<output::ImageFiles>,
}

pub fn fmt_f(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.6}")
    } else {
        "-".into()
    }
}

/// The per-generator means across images (the paper's Figures 22 and 23), as a table.
fn across_images(results: &[ImageResult], generators: &[Generator], centroidal: usize) -> String {
    let mut table = String::new();
    writeln!(
        table,
        "{:9} {:>5} {:>9} {:>9}",
        "generator", "lloyd", "q_all", "interior"
    )
    .unwrap();
    let steps: Vec<usize> = if centroidal > 0 {
        vec![0, centroidal]
    } else {
        vec![0]
    };
    for g in generators {
        for &k in &steps {
            let sel: Vec<&StudyRow> = results
                .iter()
                .flat_map(|r| &r.rows)
                .filter(|r| r.generator == *g && r.centroidal_steps == k && r.q_all.is_finite())
                .collect();
            let mean = |f: fn(&StudyRow) -> f64| {
                let v: Vec<f64> = sel.iter().map(|r| f(r)).filter(|v| v.is_finite()).collect();
                if v.is_empty() {
                    f64::NAN
                } else {
                    v.iter().sum::<f64>() / v.len() as f64
                }
            };
            writeln!(
                table,
                "{:9} {:>5} {:>9} {:>9}",
                g.name(),
                k,
                fmt_f(mean(|r| r.q_all)),
                fmt_f(mean(|r| r.interior_q_all))
            )
            .unwrap();
        }
    }
    table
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

pub fn run(a: StudyArgs) -> Result<(), String> {
    let t_all = Instant::now();
    let generators = parse_generators(&a.generators)?;
    let srcs = sources(&a.images)?;
    let names: Vec<String> = srcs.iter().map(|(n, _)| n.clone()).collect();
    let folders = output::folders(&names);
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let bar = progress_bar(srcs.len());
    let results: Vec<Result<ImageResult, String>> = srcs
        .par_iter()
        .zip(&folders)
        .map(|((name, src), folder)| {
            let t = Instant::now();
            let img = match src {
                Source::Bundled => GrayImage::decode(DEFAULT_IMAGE),
                Source::File(p) => GrayImage::load(p),
            }
            .map_err(|e| e.to_string())?;
            let load_seconds = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let mut full = study::study_tessellations(&img.view(), &generators, a.centroidal)
                .map_err(|e| format!("{name}: {e}"))?;
            for st in &mut full {
                st.row.image = name.clone();
            }
            let study_seconds = t.elapsed().as_secs_f64();
            let rows: Vec<StudyRow> = full.iter().map(|st| st.row.clone()).collect();
            let t = Instant::now();
            let files = match &a.out {
                Some(dir) => Some(output::write_image(
                    dir,
                    folder,
                    name,
                    &img.view(),
                    full,
                    !a.no_pictures,
                )?),
                None => None,
            };
            bar.inc(1);
            Ok(ImageResult {
                rows,
                load_seconds,
                study_seconds,
                render_seconds: t.elapsed().as_secs_f64(),
                size: (img.width(), img.height()),
                files,
            })
        })
        .collect();
    bar.finish_and_clear();
    let mut results: Vec<ImageResult> = results.into_iter().collect::<Result<_, _>>()?;
    let wall = t_all.elapsed().as_secs_f64();

    let mut table = String::new();
    let name_w = results
        .iter()
        .flat_map(|r| r.rows.iter().map(|x| x.image.len()))
        .max()
        .unwrap_or(5)
        .max(5);
    writeln!(
        table,
        "{:name_w$}  {:9} {:>4} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "image", "generator", "lloyd", "sites", "q_all", "interior", "min", "max", "std"
    )
    .unwrap();
    for res in &results {
        for r in &res.rows {
            writeln!(
                table,
                "{:name_w$}  {:9} {:>4} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9}",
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
        }
    }
    let across = if results.len() > 1 {
        across_images(&results, &generators, a.centroidal)
    } else {
        String::new()
    };
    if !across.is_empty() {
        writeln!(
            table,
            "\nacross {} images: mean q_all per generator\n{across}",
            results.len()
        )
        .unwrap();
    }
    print!("{table}");

    if a.timings {
        println!("\ntimings (ms):");
        for res in &results {
            let name = res.rows.first().map_or("", |r| r.image.as_str());
            print!(
                "  {name} ({}x{}): load {:.1}, study {:.1}",
                res.size.0,
                res.size.1,
                res.load_seconds * 1e3,
                res.study_seconds * 1e3
            );
            if a.out.is_some() {
                print!(", pictures and cells CSV {:.1}", res.render_seconds * 1e3);
            }
            println!();
            for r in &res.rows {
                println!(
                    "    {:9} lloyd {}: sites {:.1}, tessellation {:.1}",
                    r.generator.name(),
                    r.centroidal_steps,
                    r.sites_seconds * 1e3,
                    r.tessellation_seconds * 1e3
                );
            }
        }
        println!("  total wall time {:.1} ms", wall * 1e3);
    }

    if let Some(dir) = &a.out {
        let rows: Vec<&StudyRow> = results.iter().flat_map(|r| &r.rows).collect();
        write_file(&dir.join("summary.csv"), &csv(&rows))?;
        write_file(&dir.join("summary.json"), &json(&rows))?;
        let files: Vec<output::ImageFiles> =
            results.iter_mut().filter_map(|r| r.files.take()).collect();
        let index = dir.join("index.html");
        write_file(&index, &output::index_html(&files, &generators, &across))?;
        println!(
            "\nwrote {}, {}, {} and per image the cells CSV and pictures of each tessellation",
            dir.join("summary.csv").display(),
            dir.join("summary.json").display(),
            index.display()
        );
    }
    Ok(())
}

fn write_file(path: &Path, text: &str) -> Result<(), String> {
    let mut f = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    f.write_all(text.as_bytes())
        .map_err(|e| format!("{}: {e}", path.display()))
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

/// The CSV columns, in order.
pub const CSV_COLUMNS: [&str; 10] = [
    "image",
    "generator",
    "centroidal_steps",
    "sites",
    "cells",
    "q_all",
    "interior_q_all",
    "min",
    "max",
    "std_dev",
];

fn csv(rows: &[&StudyRow]) -> String {
    let mut s = CSV_COLUMNS.join(",");
    for k in 0..rows.first().map_or(10, |r| r.histogram.len()) {
        write!(s, ",hist_{k}").unwrap();
    }
    s.push('\n');
    for r in rows {
        write!(
            s,
            "{},{},{},{},{},{},{},{},{},{}",
            csv_field(&r.image),
            r.generator.name(),
            r.centroidal_steps,
            r.sites,
            r.cells,
            num(r.q_all),
            num(r.interior_q_all),
            num(r.min),
            num(r.max),
            num(r.std_dev)
        )
        .unwrap();
        for c in &r.histogram {
            write!(s, ",{c}").unwrap();
        }
        s.push('\n');
    }
    s
}

fn json_str(s: &str) -> String {
    let mut o = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            c if (c as u32) < 0x20 => write!(o, "\\u{:04x}", c as u32).unwrap(),
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

fn json_num(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        "null".into()
    }
}

/// A JSON array of row objects (written by hand: flat numbers and strings need no serde).
fn json(rows: &[&StudyRow]) -> String {
    let mut s = String::from("[\n");
    for (i, r) in rows.iter().enumerate() {
        let hist: Vec<String> = r.histogram.iter().map(|c| c.to_string()).collect();
        writeln!(
            s,
            "  {{\"image\": {}, \"generator\": {}, \"centroidal_steps\": {}, \"sites\": {}, \"cells\": {}, \
             \"q_all\": {}, \"interior_q_all\": {}, \"min\": {}, \"max\": {}, \"std_dev\": {}, \
             \"histogram\": [{}]}}{}",
            json_str(&r.image),
            json_str(r.generator.name()),
            r.centroidal_steps,
            r.sites,
            r.cells,
            json_num(r.q_all),
            json_num(r.interior_q_all),
            json_num(r.min),
            json_num(r.max),
            json_num(r.std_dev),
            hist.join(", "),
            if i + 1 < rows.len() { "," } else { "" }
        )
        .unwrap();
    }
    s.push_str("]\n");
    s
}

pub fn compare(a: CompareArgs) -> Result<(), String> {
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
