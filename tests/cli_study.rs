//! End-to-end tests of `vq study` and `vq compare`.

mod common;

use common::csv_fields;
use std::path::Path;
use std::process::Command;

fn vq() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vq"))
}

fn run(args: &[&str]) -> String {
    let out = vq().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "vq {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn data(name: &str) -> String {
    format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"))
}

const COLUMNS: [&str; 24] = [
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
    "energy",
    "lloyd_steps_energy",
    "hist_0",
    "hist_1",
    "hist_2",
    "hist_3",
    "hist_4",
    "hist_5",
    "hist_6",
    "hist_7",
    "hist_8",
    "hist_9",
    "note",
    "error",
];

/// Checks summary.csv and summary.json; returns the CSV rows as (image, generator, steps).
fn check_summary(dir: &Path, images: usize, generators: &[&str]) -> Vec<(String, String, usize)> {
    let csv = std::fs::read_to_string(dir.join("summary.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<String> = csv_fields(lines.next().unwrap());
    assert_eq!(header, COLUMNS);
    let mut keys = Vec::new();
    for line in lines {
        let f = csv_fields(line);
        assert_eq!(f.len(), COLUMNS.len(), "{line}");
        assert!(generators.contains(&f[1].as_str()), "{line}");
        let steps: usize = f[2].parse().unwrap();
        assert!(steps == 0 || steps == 1, "{line}");
        let sites: usize = f[3].parse().unwrap();
        assert!(sites > 0, "{line}");
        let cells: usize = f[4].parse().unwrap();
        assert!(0 < cells && cells <= sites, "{line}");
        let v: Vec<f64> = f[5..11].iter().map(|s| s.parse::<f64>().unwrap()).collect();
        for x in &v {
            assert!(x.is_finite(), "{line}");
        }
        let (q, interior, min, max, std, energy) = (v[0], v[1], v[2], v[3], v[4], v[5]);
        assert!(
            0.0 < min && min <= q && q <= max && max <= 1.0 + 1e-9,
            "{line}"
        );
        assert!((0.0..=1.0).contains(&interior), "{line}");
        assert!((0.0..=0.5).contains(&std), "{line}");
        assert!(energy > 0.0, "{line}");
        if steps > 0 {
            assert_eq!(f[11].split(' ').count(), steps, "{line}");
        } else {
            assert!(f[11].is_empty(), "{line}");
        }
        let hist: u64 = f[12..22].iter().map(|s| s.parse::<u64>().unwrap()).sum();
        assert_eq!(hist as usize, cells, "{line}");
        assert!(f[23].is_empty(), "no error: {line}");
        keys.push((f[0].to_string(), f[1].to_string(), steps));
    }
    assert_eq!(keys.len(), images * generators.len() * 2);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let rows = json["rows"].as_array().unwrap();
    assert_eq!(rows.len(), keys.len());
    for (r, k) in rows.iter().zip(&keys) {
        assert_eq!(r["image"], k.0.as_str());
        assert_eq!(r["generator"], k.1.as_str());
        assert!(r["q_all"].as_f64().unwrap() > 0.0);
        assert!(r["error"].is_null());
        // The row's parameters: its generator's section, and lloyd for centroid rows.
        let params = r["params"].as_object().unwrap();
        assert!(params
            .keys()
            .all(|n| n.starts_with(&format!("{}.", k.1)) || n.starts_with("lloyd.")));
        assert_eq!(params.contains_key("lloyd.steps"), k.2 > 0);
    }
    assert!(json["config"]["params"]["edge"]["low"].is_number());
    assert!(json["across_images"]["groups"].is_array());
    keys
}

/// A decoded PNG: width, height, RGB pixels.
struct Rgb {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

impl Rgb {
    fn at(&self, x: usize, y: usize) -> [u8; 3] {
        let k = 3 * (y * self.width + x);
        [self.data[k], self.data[k + 1], self.data[k + 2]]
    }
}

fn decode_png(path: &Path) -> Rgb {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap();
    let mut data = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut data).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    data.truncate(info.buffer_size());
    Rgb {
        width: info.width as usize,
        height: info.height as usize,
        data,
    }
}

fn write_gray_png(path: &Path, width: usize, height: usize, pixel: impl Fn(usize, usize) -> u8) {
    let file = std::fs::File::create(path).unwrap();
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width as u32, height as u32);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Eight);
    let data: Vec<u8> = (0..width * height)
        .map(|k| pixel(k % width, k / width))
        .collect();
    enc.write_header().unwrap().write_image_data(&data).unwrap();
}

/// Well-formed enough: every element closed in order, attributes quoted, one root `<svg>`.
/// Returns the number of elements of each name asked for.
fn check_svg(path: &Path, count: &[&str]) -> Vec<usize> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut counts = vec![0; count.len()];
    let mut stack: Vec<String> = Vec::new();
    let mut roots = 0;
    let mut rest = text.as_str();
    while let Some(k) = rest.find('<') {
        assert!(!rest[..k].contains('>'), "{}: stray '>'", path.display());
        rest = &rest[k + 1..];
        if let Some(r) = rest.strip_prefix("!--") {
            rest = &r[r.find("-->").expect("comment closed") + 3..];
            continue;
        }
        if rest.starts_with('?') {
            rest = &rest[rest.find("?>").expect("declaration closed") + 2..];
            continue;
        }
        // The tag runs to the first '>' outside quotes.
        let mut quote = None;
        let end = rest
            .char_indices()
            .find(|&(_, c)| match quote {
                Some(q) => {
                    if c == q {
                        quote = None;
                    }
                    false
                }
                None => {
                    if c == '"' || c == '\'' {
                        quote = Some(c);
                    }
                    c == '>'
                }
            })
            .map(|(i, _)| i)
            .unwrap_or_else(|| panic!("{}: unclosed tag", path.display()));
        let tag = &rest[..end];
        rest = &rest[end + 1..];
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(
                stack.pop().as_deref(),
                Some(name.trim()),
                "{}",
                path.display()
            );
            continue;
        }
        let name: String = tag
            .chars()
            .take_while(|c| !c.is_whitespace() && *c != '/')
            .collect();
        assert!(!name.is_empty(), "{}: empty tag", path.display());
        assert_eq!(tag.matches('"').count() % 2, 0, "{}: {tag}", path.display());
        if stack.is_empty() {
            assert_eq!(name, "svg", "{}", path.display());
            roots += 1;
        }
        if let Some(i) = count.iter().position(|c| *c == name) {
            counts[i] += 1;
        }
        if !tag.ends_with('/') {
            stack.push(name);
        }
    }
    assert!(stack.is_empty(), "{}: unclosed {stack:?}", path.display());
    assert!(
        rest.trim().is_empty(),
        "{}: text after the root",
        path.display()
    );
    assert_eq!(roots, 1, "{}", path.display());
    counts
}

const CELL_COLUMNS: &str = "cell,site_x,site_y,vertices,area,perimeter,quality,on_border";

/// One row of a cells CSV.
struct CellRow {
    x: f64,
    y: f64,
    area: f64,
    quality: f64,
}

fn check_cells(path: &Path, width: usize, height: usize) -> Vec<CellRow> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(CELL_COLUMNS), "{}", path.display());
    let mut rows = Vec::new();
    for (i, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f.len(), 8, "{line}");
        assert_eq!(f[0].parse::<usize>().unwrap(), i, "{line}");
        let v: Vec<f64> = f[1..7].iter().map(|s| s.parse::<f64>().unwrap()).collect();
        assert!(v.iter().all(|x| x.is_finite()), "{line}");
        let (x, y, n, area, perim, q) = (v[0], v[1], v[2], v[3], v[4], v[5]);
        assert!((-0.5..=width as f64 - 0.5).contains(&x), "{line}");
        assert!((-0.5..=height as f64 - 0.5).contains(&y), "{line}");
        assert!(n >= 3.0 && n.fract() == 0.0, "{line}");
        assert!(area > 0.0 && perim > 0.0, "{line}");
        assert!((0.0..=1.0 + 1e-12).contains(&q), "{line}");
        assert!(f[7] == "0" || f[7] == "1", "{line}");
        rows.push(CellRow {
            x,
            y,
            area,
            quality: q,
        });
    }
    // The cells partition the image.
    let total: f64 = rows.iter().map(|r| r.area).sum();
    assert!(
        (total - (width * height) as f64).abs() < 1e-6 * total,
        "{}: area {total}",
        path.display()
    );
    rows
}

/// The q_all (column 5) and cells (column 4) of a summary.csv row.
fn summary_row(dir: &Path, image_suffix: &str, generator: &str, steps: usize) -> (usize, f64) {
    let csv = std::fs::read_to_string(dir.join("summary.csv")).unwrap();
    let f = csv
        .lines()
        .skip(1)
        .map(csv_fields)
        .find(|f| f[0].ends_with(image_suffix) && f[1] == generator && f[2] == steps.to_string())
        .unwrap_or_else(|| panic!("no row {image_suffix} {generator} {steps}"));
    (f[4].parse().unwrap(), f[5].parse().unwrap())
}

/// Checks every file of one image's folder: cells CSV, PNGs, SVGs, and their links in
/// index.html.
fn check_pictures(
    dir: &Path,
    folder: &str,
    image_suffix: &str,
    (width, height): (usize, usize),
    generators: &[&str],
    lloyd: usize,
) {
    let index = std::fs::read_to_string(dir.join("index.html")).unwrap();
    assert!(index.starts_with("<!DOCTYPE html>") && index.trim_end().ends_with("</html>"));
    assert!(index.contains("href=\"summary.csv\""));
    let scale = 512usize.div_ceil(width).max(1);
    let (ow, oh) = (width * scale, height * scale);
    for g in generators {
        for (variant, steps) in [("plain".to_string(), 0), (format!("lloyd{lloyd}"), lloyd)] {
            let base = format!("{folder}/{g}_{variant}");
            let p = |suffix: &str| dir.join(format!("{base}_{suffix}"));
            let cells = check_cells(&p("cells.csv"), width, height);
            let (count, q_all) = summary_row(dir, image_suffix, g, steps);
            assert_eq!(cells.len(), count, "{base}");
            let mean = cells.iter().map(|c| c.quality).sum::<f64>() / count as f64;
            assert!((mean - q_all).abs() < 1e-9, "{base}: {mean} vs {q_all}");
            let overlay = decode_png(&p("overlay.png"));
            assert_eq!((overlay.width, overlay.height), (ow, oh), "{base}");
            let hist = decode_png(&p("histogram.png"));
            assert_eq!((hist.width, hist.height), (640, 480), "{base}");
            let fig = decode_png(&p("figure.png"));
            assert_eq!((fig.width, fig.height), (ow + 640, oh.max(480)), "{base}");
            let n = check_svg(&p("overlay.svg"), &["polygon", "circle", "image"]);
            assert_eq!(n, [count, count, 1], "{base}");
            let n = check_svg(&p("histogram.svg"), &["text", "rect"]);
            assert!(n[0] >= 10 && n[1] >= 10, "{base}: {n:?}");
            let n = check_svg(&p("figure.svg"), &["svg", "polygon"]);
            assert_eq!(n, [3, count], "{base}");
            for suffix in [
                "figure.png",
                "figure.svg",
                "overlay.png",
                "overlay.svg",
                "histogram.png",
                "histogram.svg",
                "cells.csv",
            ] {
                assert!(
                    index.contains(&format!("\"{base}_{suffix}\"")),
                    "index.html links {base}_{suffix}"
                );
            }
        }
    }
}

#[test]
fn study_of_the_bundled_face() {
    let dir = std::env::temp_dir().join(format!("vq_cli_study_face_{}", std::process::id()));
    let text = run(&["study", "--out", dir.to_str().unwrap(), "--timings"]);
    assert!(text.contains("astronaut_face_181x241.png"), "{text}");
    assert!(text.contains("timings"), "{text}");
    assert!(text.contains("pictures and cells CSV"), "{text}");
    let gens = ["corner", "edge", "dominant", "keypoint"];
    let keys = check_summary(&dir, 1, &gens);
    assert_eq!(keys[0].1, "corner");
    assert_eq!(keys[0].2, 0);
    assert_eq!(keys[1].2, 1);
    check_pictures(
        &dir,
        "astronaut_face_181x241",
        "astronaut_face_181x241.png",
        (181, 241),
        &gens,
        1,
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The site dots of the rendered overlay sit on the pixels the mapping gives: a site at (x, y)
/// at scale s is drawn over output pixel (floor(s (x + 1/2)), floor(s (y + 1/2))). The sites are
/// read back from the cells CSV; the image is a synthetic ramp, so the colour away from the
/// sites and edges is the quality colour over a known gray.
#[test]
fn sites_land_on_their_pixels_of_the_overlay() {
    let base = std::env::temp_dir().join(format!("vq_cli_study_sites_{}", std::process::id()));
    std::fs::create_dir_all(&base).unwrap();
    let (w, h) = (64, 48);
    let img = base.join("ramp.png");
    let gray = |x: usize, y: usize| (40 + 2 * x + y) as u8;
    write_gray_png(&img, w, h, gray);
    let out = base.join("out");
    run(&[
        "study",
        img.to_str().unwrap(),
        "--generators",
        "grid,random",
        "--centroidal",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    let site_colour = [230, 20, 20];
    let s = 512usize.div_ceil(w) as f64; // 8
    for name in ["grid_plain", "random_plain", "random_lloyd1"] {
        let cells = check_cells(&out.join(format!("ramp/{name}_cells.csv")), w, h);
        let pic = decode_png(&out.join(format!("ramp/{name}_overlay.png")));
        assert_eq!((pic.width, pic.height), (w * 8, h * 8));
        for c in &cells {
            let (px, py) = ((s * (c.x + 0.5)).floor(), (s * (c.y + 0.5)).floor());
            let (px, py) = (
                px.min(pic.width as f64 - 1.0) as usize,
                py.min(pic.height as f64 - 1.0) as usize,
            );
            assert_eq!(
                pic.at(px, py),
                site_colour,
                "{name}: site ({}, {}) at ({px}, {py})",
                c.x,
                c.y
            );
        }
        // Far from everything the picture is not the site colour.
        assert_ne!(pic.at(0, 0), site_colour, "{name}");
        let reds = pic
            .data
            .chunks_exact(3)
            .filter(|p| *p == site_colour)
            .count();
        assert!(
            reds < pic.width * pic.height / 4,
            "{name}: {reds} site-coloured pixels"
        );
    }
    // The grid: square cells; a quarter spacing diagonally off a site is inside its cell, away
    // from the dot and the edges, and shows the quality colour (q = 1: yellow, viridis'
    // #fde725) at opacity 0.45 over the ramp.
    let cells = check_cells(&out.join("ramp/grid_plain_cells.csv"), w, h);
    let pic = decode_png(&out.join("ramp/grid_plain_overlay.png"));
    let mut xs: Vec<f64> = cells.iter().map(|c| c.x).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let spacing = xs[1] - xs[0];
    assert!(spacing > 2.0, "{spacing}");
    let mut checked = 0;
    for c in cells.iter().filter(|c| (c.quality - 1.0).abs() < 1e-9) {
        let (x, y) = (c.x + spacing / 4.0, c.y + spacing / 4.0);
        let (px, py) = ((s * (x + 0.5)) as usize, (s * (y + 0.5)) as usize);
        let got = pic.at(px, py);
        let g = gray(px / 8, py / 8) as f64;
        for (k, want) in [0xfd, 0xe7, 0x25].into_iter().enumerate() {
            let want = 0.45 * want as f64 + 0.55 * g;
            assert!(
                (got[k] as f64 - want).abs() <= 2.5,
                "({x}, {y}): {got:?}, want {want} in channel {k}"
            );
        }
        checked += 1;
    }
    assert!(checked > 100, "{checked} interior grid cells");
    std::fs::remove_dir_all(&base).ok();
}

#[test]
fn study_of_a_directory() {
    let base = std::env::temp_dir().join(format!("vq_cli_study_dir_{}", std::process::id()));
    let images = base.join("images");
    std::fs::create_dir_all(&images).unwrap();
    for name in ["coins.png", "astronaut_face_181x241.png"] {
        std::fs::copy(data(name), images.join(name)).unwrap();
    }
    std::fs::write(images.join("notes.txt"), "not an image").unwrap();
    let out = base.join("out");
    let gens = ["corner", "hex", "random"];
    let text = run(&[
        "study",
        images.to_str().unwrap(),
        "--generators",
        &gens.join(","),
        "--centroidal",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(text.contains("across 2 images"), "{text}");
    let keys = check_summary(&out, 2, &gens);
    assert!(keys.iter().any(|k| k.0.ends_with("coins.png")));
    check_pictures(&out, "coins", "coins.png", (384, 303), &gens, 1);
    check_pictures(
        &out,
        "astronaut_face_181x241",
        "astronaut_face_181x241.png",
        (181, 241),
        &gens,
        1,
    );
    let index = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(
        index.contains("Across the images") && index.contains("95% CI"),
        "the summary across images is on the page"
    );
    std::fs::remove_dir_all(&base).ok();
}

#[test]
fn study_rejects_unknown_generator() {
    let out = vq()
        .args(["study", "--generators", "corner,bogus"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("bogus"));
}

#[test]
fn compare_image_with_itself() {
    let face = data("astronaut_face_181x241.png");
    let text = run(&["compare", &face, &face]);
    let ssim: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("ssim"))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    assert!((ssim - 1.0).abs() < 1e-9, "{text}");
    assert!(text.contains("q_all A"), "{text}");
    let camera = data("camera.png");
    let out = vq().args(["compare", &face, &camera]).output().unwrap();
    assert!(!out.status.success(), "different sizes must fail");
    // A map in a missing folder is refused before anything is printed.
    let out = vq()
        .args(["compare", &face, &face, "--map", "/nonexistent/dir/map.png"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(out.stdout.is_empty());
    assert!(String::from_utf8_lossy(&out.stderr).contains("does not exist"));
}
