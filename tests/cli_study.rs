//! End-to-end tests of `vq study` and `vq compare`.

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

const COLUMNS: [&str; 20] = [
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
];

/// Checks summary.csv and summary.json; returns the CSV rows as (image, generator, steps).
fn check_summary(dir: &Path, images: usize, generators: &[&str]) -> Vec<(String, String, usize)> {
    let csv = std::fs::read_to_string(dir.join("summary.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header, COLUMNS);
    let mut keys = Vec::new();
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f.len(), COLUMNS.len(), "{line}");
        assert!(generators.contains(&f[1]), "{line}");
        let steps: usize = f[2].parse().unwrap();
        assert!(steps == 0 || steps == 1, "{line}");
        let sites: usize = f[3].parse().unwrap();
        assert!(sites > 0, "{line}");
        let cells: usize = f[4].parse().unwrap();
        assert!(0 < cells && cells <= sites, "{line}");
        let v: Vec<f64> = f[5..10].iter().map(|s| s.parse::<f64>().unwrap()).collect();
        for x in &v {
            assert!(x.is_finite(), "{line}");
        }
        let (q, interior, min, max, std) = (v[0], v[1], v[2], v[3], v[4]);
        assert!(
            0.0 < min && min <= q && q <= max && max <= 1.0 + 1e-9,
            "{line}"
        );
        assert!((0.0..=1.0).contains(&interior), "{line}");
        assert!((0.0..=0.5).contains(&std), "{line}");
        let hist: u64 = f[10..].iter().map(|s| s.parse::<u64>().unwrap()).sum();
        assert_eq!(hist as usize, cells, "{line}");
        keys.push((f[0].to_string(), f[1].to_string(), steps));
    }
    assert_eq!(keys.len(), images * generators.len() * 2);
    let json = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    assert!(json.trim_start().starts_with('[') && json.trim_end().ends_with(']'));
    assert_eq!(json.matches("\"q_all\":").count(), keys.len());
    assert!(!json.contains("null") && !json.contains("NaN"));
    keys
}

#[test]
fn study_of_the_bundled_face() {
    let dir = std::env::temp_dir().join(format!("vq_cli_study_face_{}", std::process::id()));
    let text = run(&["study", "--out", dir.to_str().unwrap(), "--timings"]);
    assert!(text.contains("astronaut_face_181x241.png"), "{text}");
    assert!(text.contains("timings"), "{text}");
    let keys = check_summary(&dir, 1, &["corner", "edge", "dominant", "keypoint"]);
    assert_eq!(keys[0].1, "corner");
    assert_eq!(keys[0].2, 0);
    assert_eq!(keys[1].2, 1);
    std::fs::remove_dir_all(&dir).ok();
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
}
