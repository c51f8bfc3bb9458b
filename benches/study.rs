//! The study over a batch (issue 16): `vq study DIR --out OUT --no-pictures` on 100 images of
//! 512x512, the paper's generators (corner, edge, dominant, keypoint) and one Lloyd step, as a
//! user runs it. Run with `cargo bench --bench study` (the `vq` binary is built by cargo).
//!
//! The images are made once into `target/bench-study/images/`: 512x512 colour crops of the
//! bundled test images, each scaled by 1 to 2.2 (bilinear), at a different offset, every other
//! one mirrored, written as PNG. Prints the fastest of `VQ_BENCH_RUNS` (default 3) runs: wall
//! time, the CPU time of the `vq` process (user + system, `getrusage` of the children), its peak
//! resident memory, and where the time went (the sums of `--timings` over the images, in CPU
//! milliseconds of the stage's thread).
//!
//! `cargo bench --bench study -- THREADS` sets `RAYON_NUM_THREADS` of the study (default: all
//! cores).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const IMAGES: usize = 100;
const SIDE: u32 = 512;

fn make_images(dir: &Path) {
    let done = dir.join(format!("img{:03}.png", IMAGES - 1));
    if done.is_file() {
        return;
    }
    std::fs::create_dir_all(dir).expect("create the image folder");
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let names = [
        "astronaut",
        "brick",
        "camera",
        "coins",
        "rocket",
        "text",
        "astronaut_face_181x241",
    ];
    let sources: Vec<image::RgbImage> = names
        .iter()
        .map(|n| {
            image::open(data.join(format!("{n}.png")))
                .expect("a bundled test image")
                .to_rgb8()
        })
        .collect();
    for i in 0..IMAGES {
        let src = &sources[i % sources.len()];
        let scale = (1.0 + 0.15 * (i / sources.len()) as f64) * f64::from(SIDE)
            / f64::from(src.width().min(src.height()));
        let (w, h) = (
            ((f64::from(src.width()) * scale).round() as u32).max(SIDE),
            ((f64::from(src.height()) * scale).round() as u32).max(SIDE),
        );
        let big = image::imageops::resize(src, w, h, image::imageops::FilterType::Triangle);
        let ox = (w - SIDE) * ((i as u32 * 37) % 11) / 10;
        let oy = (h - SIDE) * ((i as u32 * 53) % 7) / 6;
        let mut crop = image::imageops::crop_imm(&big, ox, oy, SIDE, SIDE).to_image();
        if i % 2 == 1 {
            image::imageops::flip_horizontal_in_place(&mut crop);
        }
        crop.save(dir.join(format!("img{i:03}.png")))
            .expect("write a batch image");
    }
}

/// CPU seconds (user + system) and peak resident KiB of the terminated children so far.
fn children_usage() -> (f64, i64) {
    // SAFETY: getrusage only writes the struct passed to it.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut u) };
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    (secs(u.ru_utime) + secs(u.ru_stime), u.ru_maxrss)
}

/// Per-stage sums of the `--timings` lines (ms): `load`, `study`, `cells CSV`, and per
/// generator `<name> sites` / `<name> tessellation`.
fn stage_sums(stdout: &str) -> BTreeMap<String, f64> {
    let mut sums = BTreeMap::new();
    let mut add = |k: String, v: &str| {
        if let Ok(v) = v.trim().trim_end_matches(',').parse::<f64>() {
            *sums.entry(k).or_insert(0.0) += v;
        }
    };
    let mut in_timings = false;
    for line in stdout.lines() {
        if line.starts_with("timings (ms):") {
            in_timings = true;
            continue;
        }
        if !in_timings || line.trim_start().starts_with("total wall time") {
            continue;
        }
        if let Some((_, rest)) = line.split_once("): ") {
            // "  name (WxH): load 4.6, study 40.5, pictures and cells CSV 3.1"
            for part in rest.split(", ") {
                if let Some(v) = part.strip_prefix("load ") {
                    add("load".into(), v);
                } else if let Some(v) = part.strip_prefix("study ") {
                    add("study (all generators)".into(), v);
                } else if let Some(v) = part.strip_prefix("pictures and cells CSV ") {
                    add("cells CSV".into(), v);
                }
            }
        } else if let Some((head, rest)) = line.split_once(": sites ") {
            // "    corner    point 0 lloyd 1: sites 1.2, tessellation 1.0"
            let words: Vec<&str> = head.split_whitespace().collect();
            let (g, lloyd) = (words[0], words.last().copied().unwrap_or("0"));
            let kind = if lloyd == "0" { "sites" } else { "Lloyd step" };
            let (sites, tess) = rest.split_once(", tessellation ").unwrap_or((rest, "0"));
            add(format!("{g} {kind}"), sites);
            add(format!("{g} tessellation"), tess);
        }
    }
    sums
}

fn main() {
    let threads = std::env::args()
        .skip(1)
        .find(|a| a.parse::<usize>().is_ok());
    let runs: usize = std::env::var("VQ_BENCH_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/bench-study");
    let images = root.join("images");
    let out = root.join("out");
    make_images(&images);
    let vq = env!("CARGO_BIN_EXE_vq");
    println!(
        "vq study of {IMAGES} images of {SIDE}x{SIDE} (paper generators, 1 Lloyd step, \
         --no-pictures), threads: {}",
        threads.as_deref().unwrap_or("all cores")
    );
    let mut best: Option<(f64, f64, i64, String)> = None;
    for run in 0..runs {
        let before = children_usage().0;
        let mut cmd = Command::new(vq);
        cmd.arg("study").arg(&images).arg("--out").arg(&out).args([
            "--force",
            "--no-pictures",
            "--timings",
        ]);
        if let Some(t) = &threads {
            cmd.env("RAYON_NUM_THREADS", t);
        }
        let start = Instant::now();
        let output = cmd.output().expect("run vq");
        let wall = start.elapsed().as_secs_f64();
        let (after, peak_kib) = children_usage();
        assert!(
            output.status.success(),
            "vq study failed: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        let cpu = after - before;
        println!("run {}: {wall:.3} s wall, {cpu:.3} s CPU", run + 1);
        if best.as_ref().is_none_or(|b| wall < b.0) {
            let text = String::from_utf8_lossy(&output.stdout).into_owned();
            best = Some((wall, cpu, peak_kib, text));
        }
    }
    let (wall, cpu, peak_kib, stdout) = best.expect("at least one run");
    println!(
        "best: {wall:.3} s wall, {cpu:.3} s CPU ({:.1} ms CPU per image), peak RSS {:.1} MiB \
         (the largest of the runs)",
        cpu * 1e3 / IMAGES as f64,
        peak_kib as f64 / 1024.0
    );
    println!("where the time went (sum over the images of --timings, ms):");
    let sums = stage_sums(&stdout);
    let mut parts: Vec<(&String, &f64)> = sums.iter().collect();
    parts.sort_by(|a, b| b.1.total_cmp(a.1));
    for (k, v) in parts {
        println!("  {k:28} {v:9.1}");
    }
}
