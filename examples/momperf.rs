//! Quick timing of the exact cell moments (the integration of a Lloyd step) on one thread:
//! `cargo run --release --example momperf -- WIDTH HEIGHT SITES` (the synthetic image and the
//! uniform random sites in Hilbert order of `benches/lloyd.rs`). Prints the number of Voronoi
//! edges walked (each shared edge once), of pixel pieces they cut into (the walk's iterations),
//! the best of 30 calls and the time per piece, and a checksum of every bit of the moments, to
//! compare two builds.
use std::time::Instant;
use voronoi_quality::centroidal::{cell_moments, hilbert_sorted, Density};
use voronoi_quality::sites::patterns::uniform_random;
use voronoi_quality::{Rect, Tessellation};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let w: usize = a[1].parse().unwrap();
    let h: usize = a[2].parse().unwrap();
    let n: usize = a[3].parse().unwrap();
    let img: Vec<u8> = (0..w * h)
        .map(|p| ((p % w * 7 + p / w * 13 + (p % w * (p / w)) % 31) % 256) as u8)
        .collect();
    let sites = hilbert_sorted(
        &uniform_random(Rect::for_image(w, h), n, 2024).unwrap(),
        &Rect::for_image(w, h),
    );
    let d = Density::intensity(&img, w, h, w, 1.0).unwrap();
    let t = Tessellation::new(&sites, d.domain()).unwrap();
    let (offs, v, l) = (t.offsets(), t.vertices(), t.edge_labels());
    let (mut edges, mut pieces) = (0usize, 0usize);
    for c in 0..t.cell_count() {
        let (s, e) = (offs[c] as usize, offs[c + 1] as usize);
        for k in s..e {
            let d = l[k];
            if d >= 0 && (d as usize) < c {
                continue;
            }
            let (p, q) = (v[k], v[if k + 1 == e { s } else { k + 1 }]);
            let f = |x: f64| (x + 0.5).floor();
            edges += 1;
            pieces += ((f(q.x) - f(p.x)).abs() + (f(q.y) - f(p.y)).abs()) as usize + 1;
        }
    }
    let mut best = f64::INFINITY;
    let mut sum = 0u64;
    for _ in 0..30 {
        let s = Instant::now();
        let m = std::hint::black_box(cell_moments(&t, &d, 1).unwrap());
        best = best.min(s.elapsed().as_secs_f64());
        sum = m.iter().fold(0u64, |h, m| {
            [m.mass, m.centroid.x, m.centroid.y, m.energy]
                .iter()
                .fold(h, |h, v| (h ^ v.to_bits()).wrapping_mul(0x100000001b3))
        });
    }
    println!(
        "{edges} edges, {pieces} pieces, best {:.3} ms, {:.2} ns/piece, checksum {sum:016x}",
        best * 1e3,
        best * 1e9 / pieces as f64
    );
}
