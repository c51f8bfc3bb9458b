//! Quick timing of Canny (OpenCV's defaults: 50, 150, aperture 3, L1):
//! `cargo run --release --example cannyperf -- [IMAGE] [WIDTH HEIGHT] [REPS] [THREADS]` (the
//! image is resized bilinearly to WIDTH x HEIGHT when given, plus uniform noise in 0..8 as in
//! `c_tests/bench_opencv_corners_edges.cpp`). Prints the median wall time and the edge count.
#[path = "support/bench_image.rs"]
mod bench_image;

use std::time::Instant;
use voronoi_quality::image::GrayImage;
use voronoi_quality::sites::{canny_into, set_num_threads, CannyParams};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let (mut img, resized) = bench_image::load(&a, "tests/data/astronaut.png");
    if resized {
        let mut s = 7u32;
        let (w, h) = (img.view().width(), img.view().height());
        let px = img
            .as_bytes()
            .iter()
            .map(|&p| {
                s = s.wrapping_mul(1664525).wrapping_add(1013904223);
                p.saturating_add((s >> 29) as u8)
            })
            .collect();
        img = GrayImage::from_vec(px, w, h).unwrap();
    }
    let reps: usize = a.get(4).and_then(|s| s.parse().ok()).unwrap_or(9);
    let threads: usize = a.get(5).and_then(|s| s.parse().ok()).unwrap_or(1);
    set_num_threads(threads);
    let v = img.view();
    let mut out = vec![0u8; v.width() * v.height()];
    let p = CannyParams::default();
    let mut times = Vec::new();
    for _ in 0..reps {
        let t0 = Instant::now();
        canny_into(&v, &p, &mut out, v.width()).unwrap();
        times.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    let edges = out.iter().filter(|&&e| e != 0).count();
    println!(
        "{}x{}: {edges} edge pixels, median {:.2} ms (min {:.2}) over {reps}",
        v.width(),
        v.height(),
        times[reps / 2],
        times[0]
    );
}
