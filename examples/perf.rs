//! Quick timing of the tessellation:
//! `cargo run --release --example perf -- N THREADS [KIND [RUNS]]`.
//!
//! KIND: `uniform` (default; N random sites in 3840x2160), `lattice` (N x N integer lattice,
//! pixel-convention domain), `holed` (that lattice with 20% of the sites removed, seeded),
//! `hex` (hexagonal lattice of about N x N sites, spacing 1), `collinear` (N sites on a diagonal
//! of 3840x2160, as `c_tests/bench_tessellation`'s, unshuffled) and `collinear1` (those and the
//! point (3000, 100)). RUNS: default 3 (1 for
//! instruction counts under callgrind). Each run prints a checksum of every bit of the vertices,
//! areas and perimeters, to compare the output of two builds.
use std::time::Instant;
use voronoi_quality::{Point, Rect, Tessellation, TessellationOptions};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: usize = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(1_000_000);
    let threads: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let kind = a.get(3).map(String::as_str).unwrap_or("uniform");
    let runs: usize = a.get(4).and_then(|s| s.parse().ok()).unwrap_or(3);
    let mut st = 42u64;
    let mut r = || {
        st = st
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (st >> 11) as f64 / (1u64 << 53) as f64
    };
    let lattice = |n: usize| -> (Vec<Point>, Rect) {
        let s = (0..n * n)
            .map(|k| Point::new((k % n) as f64, (k / n) as f64))
            .collect();
        let h = n as f64 - 0.5;
        (s, Rect::new(-0.5, -0.5, h, h))
    };
    let (sites, d): (Vec<Point>, Rect) = match kind {
        "uniform" => (
            (0..n)
                .map(|_| Point::new(r() * 3840.0, r() * 2160.0))
                .collect(),
            Rect::new(0.0, 0.0, 3840.0, 2160.0),
        ),
        "lattice" => lattice(n),
        "holed" => {
            let (s, d) = lattice(n);
            (s.into_iter().filter(|_| r() >= 0.2).collect(), d)
        }
        "hex" => {
            let h = 3.0f64.sqrt() * 0.5;
            let rows = (n as f64 / h) as usize;
            let s = (0..rows * n)
                .map(|k| {
                    let (i, j) = (k % n, k / n);
                    Point::new(i as f64 + 0.5 * (j & 1) as f64, j as f64 * h)
                })
                .collect();
            (
                s,
                Rect::new(-0.25, -0.4, n as f64 - 0.25, (rows - 1) as f64 * h + 0.4),
            )
        }
        "collinear" | "collinear1" => {
            // The steps of c_tests' collinear_diagonal, halved until the line fits the box.
            let (mut sx, mut sy) = (1.875, 1.0546875);
            while (n - 1) as f64 * sx > 3840.0 || (n - 1) as f64 * sy > 2160.0 {
                sx *= 0.5;
                sy *= 0.5;
            }
            let mut s: Vec<Point> = (0..n)
                .map(|k| Point::new(k as f64 * sx, k as f64 * sy))
                .collect();
            if kind == "collinear1" {
                s.push(Point::new(3000.0, 100.0));
            }
            (s, Rect::new(0.0, 0.0, 3840.0, 2160.0))
        }
        _ => panic!("unknown kind {kind}: uniform, lattice, holed, hex, collinear or collinear1"),
    };
    let m = sites.len();
    for _ in 0..runs {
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
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        // FNV-1a over the bits of the output's floats.
        let mut h = 0xcbf2_9ce4_8422_2325u64;
        let bits = t.vertices().iter().flat_map(|p| [p.x, p.y]);
        for v in bits
            .chain(t.areas().iter().copied())
            .chain(t.perimeters().iter().copied())
        {
            h = (h ^ v.to_bits()).wrapping_mul(0x100_0000_01b3);
        }
        println!(
            "{kind} {m} sites, {threads} threads: {ms:.1} ms, q_all {:.9}, checksum {h:016x}, {:?}",
            t.mean_quality(),
            t.construction_stats()
        );
    }
}
