//! SSIM against scikit-image: `structural_similarity(a, b, gaussian_weights=True, sigma=1.5,
//! use_sample_covariance=False, data_range=255, full=True)` (Debian's `python3-skimage`, installed
//! by scripts/test.sh) on pairs of test images and degraded copies written as gray PNGs. The
//! mean and every pixel of the map must agree within 1e-6.

use std::path::{Path, PathBuf};
use std::process::Command;
use voronoi_quality::image::GrayImage;
use voronoi_quality::sites::patterns::SplitMix64;
use voronoi_quality::ssim::ssim;

fn data(name: &str) -> GrayImage {
    GrayImage::load(format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

fn write_png(path: &Path, img: &GrayImage) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut enc = png::Encoder::new(f, img.width() as u32, img.height() as u32);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header()
        .unwrap()
        .write_image_data(img.as_bytes())
        .unwrap();
}

fn map(img: &GrayImage, f: impl Fn(&GrayImage, usize, usize) -> u8) -> GrayImage {
    let (w, h) = (img.width(), img.height());
    let mut v = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            v.push(f(img, x, y));
        }
    }
    GrayImage::from_vec(v, w, h).unwrap()
}

fn at(img: &GrayImage, x: isize, y: isize) -> u8 {
    let xc = x.clamp(0, img.width() as isize - 1) as usize;
    let yc = y.clamp(0, img.height() as isize - 1) as usize;
    img.view().get(xc, yc)
}

fn blur(img: &GrayImage) -> GrayImage {
    map(img, |g, x, y| {
        let mut s = 0u32;
        for dy in -1..=1 {
            for dx in -1..=1 {
                s += at(g, x as isize + dx, y as isize + dy) as u32;
            }
        }
        ((s + 4) / 9) as u8
    })
}

fn noisy(img: &GrayImage, amp: f64, seed: u64) -> GrayImage {
    let mut rng = SplitMix64::new(seed);
    let mut out = img.clone();
    for p in out.as_bytes_mut() {
        *p = (*p as f64 + amp * (rng.next_f64() - 0.5))
            .round()
            .clamp(0.0, 255.0) as u8;
    }
    out
}

fn shifted(img: &GrayImage, dx: isize, dy: isize) -> GrayImage {
    map(img, |g, x, y| at(g, x as isize - dx, y as isize - dy))
}

fn contrast(img: &GrayImage) -> GrayImage {
    map(img, |g, x, y| {
        (g.view().get(x, y) as f64 * 0.6 + 40.0).round() as u8
    })
}

fn crop(img: &GrayImage, x: usize, y: usize, w: usize, h: usize) -> GrayImage {
    img.view().roi(x, y, w, h).unwrap().to_image()
}

fn python() -> &'static str {
    // Debian's interpreter, where python3-skimage lives, before any other python3 on PATH.
    if Path::new("/usr/bin/python3").exists() {
        "/usr/bin/python3"
    } else {
        "python3"
    }
}

const SCRIPT: &str = r#"
import sys, numpy as np
from skimage.io import imread
from skimage.metrics import structural_similarity
for line in sys.stdin.read().split('\n'):
    if not line.strip():
        continue
    a_path, b_path, out_path = line.split('\t')
    a = imread(a_path); b = imread(b_path)
    assert a.dtype == np.uint8 and a.ndim == 2, (a.dtype, a.shape)
    m, s = structural_similarity(a, b, gaussian_weights=True, sigma=1.5,
                                 use_sample_covariance=False, data_range=255, full=True)
    np.asarray(s, dtype='<f8').tofile(out_path)
    print(repr(float(m)))
"#;

#[test]
fn ssim_matches_scikit_image() {
    let dir = std::env::temp_dir().join(format!("vq_ssim_skimage_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let face = data("astronaut_face_181x241.png");
    let camera = data("camera.png");
    let coins = data("coins.png");
    let brick = crop(&data("brick.png"), 13, 7, 37, 23);
    let pairs: Vec<(&str, GrayImage, GrayImage)> = vec![
        ("face_same", face.clone(), face.clone()),
        ("face_blur", face.clone(), blur(&face)),
        ("face_noise", face.clone(), noisy(&face, 60.0, 7)),
        ("face_shift", face.clone(), shifted(&face, 3, 2)),
        ("camera_noise", camera.clone(), noisy(&camera, 30.0, 11)),
        ("coins_contrast", coins.clone(), contrast(&coins)),
        (
            "brick_crop_blur",
            brick.clone(),
            blur(&noisy(&brick, 80.0, 5)),
        ),
    ];
    let mut lines = String::new();
    let mut files: Vec<PathBuf> = Vec::new();
    for (name, a, b) in &pairs {
        let (pa, pb, pm) = (
            dir.join(format!("{name}_a.png")),
            dir.join(format!("{name}_b.png")),
            dir.join(format!("{name}_map.f64")),
        );
        write_png(&pa, a);
        write_png(&pb, b);
        lines += &format!("{}\t{}\t{}\n", pa.display(), pb.display(), pm.display());
        files.push(pm);
    }
    let mut child = Command::new(python())
        .args(["-c", SCRIPT])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("python3 (with python3-skimage) must be installed");
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(lines.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "scikit-image failed (is python3-skimage installed?): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    let means: Vec<f64> = stdout.lines().map(|l| l.trim().parse().unwrap()).collect();
    assert_eq!(means.len(), pairs.len());
    let mut worst: f64 = 0.0;
    for (((name, a, b), sk_mean), map_file) in pairs.iter().zip(&means).zip(&files) {
        let ours = ssim(&a.view(), &b.view()).unwrap();
        let bytes = std::fs::read(map_file).unwrap();
        let sk_map: Vec<f64> = bytes
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(sk_map.len(), ours.map.len(), "{name}");
        let map_diff = ours
            .map
            .iter()
            .zip(&sk_map)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max);
        let d = (ours.mean - sk_mean).abs();
        println!(
            "{name:16} ours {:.12} skimage {sk_mean:.12} |diff| {d:.2e}, map max |diff| {map_diff:.2e}",
            ours.mean
        );
        assert!(d <= 1e-6, "{name}: mean differs by {d}");
        assert!(map_diff <= 1e-6, "{name}: map differs by {map_diff}");
        worst = worst.max(d).max(map_diff);
    }
    println!("worst |ours - skimage| = {worst:.2e}");
    std::fs::remove_dir_all(&dir).ok();
}
