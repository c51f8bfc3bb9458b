//! Quick timing of the tessellation: `cargo run --release --example perf -- N THREADS`.
use std::time::Instant;
use voronoi_quality::{Point, Rect, Tessellation, TessellationOptions};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: usize = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(1_000_000);
    let threads: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let mut st = 42u64;
    let mut r = || {
        st = st
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (st >> 11) as f64 / (1u64 << 53) as f64
    };
    let sites: Vec<Point> = (0..n)
        .map(|_| Point::new(r() * 3840.0, r() * 2160.0))
        .collect();
    let d = Rect::new(0.0, 0.0, 3840.0, 2160.0);
    for _ in 0..3 {
        let t0 = Instant::now();
        let t = Tessellation::with_options(
            &sites,
            d,
            &TessellationOptions {
                threads,
                ..Default::default()
            },
        )
        .unwrap();
        println!(
            "{n} sites, {threads} threads: {:.1} ms, q_all {:.9}, {:?}",
            t0.elapsed().as_secs_f64() * 1e3,
            t.mean_quality(),
            t.construction_stats()
        );
    }
}
