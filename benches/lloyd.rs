//! One Lloyd iteration with exact pixel integration (issue 5): 512x512 with 1k and 10k sites,
//! 3840x2160 with 10k and 100k sites, on one and two threads. Plain `std::time`; run with
//! `cargo bench --bench lloyd`. Prints the fastest of several runs, the cost per pixel and per
//! site. "moments" is the exact integration alone (all cells of a built tessellation),
//! "iteration" is a whole Lloyd step (tessellation + moments + centroids + q_all). "B/px" is
//! the density table's bytes per pixel, "peak" the process's peak resident memory so far
//! (`getrusage`, monotone over the cases).
//!
//! `VQ_BENCH_ONCE=1 cargo bench --bench lloyd -- 3840x2160/10000` builds the density and runs
//! one Lloyd step on one thread, untimed, for an instruction profile:
//! `valgrind --tool=callgrind --toggle-collect='*lloyd_observed*' target/release/deps/lloyd-*`.

use std::time::Instant;
use voronoi_quality::centroidal::{cell_moments, hilbert_sorted, lloyd, Density, LloydOptions};
use voronoi_quality::sites::patterns::uniform_random;
use voronoi_quality::{Rect, Tessellation, TessellationOptions};

/// The fastest of `runs` wall-clock timings in ms (the minimum is the least disturbed by other
/// processes on a shared machine).
fn best_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    (0..runs)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .fold(f64::INFINITY, f64::min)
}

/// Peak resident memory of the process in MiB (`getrusage`; Linux reports KiB).
fn peak_mib() -> f64 {
    // SAFETY: getrusage only writes the struct passed to it.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    u.ru_maxrss as f64 / 1024.0
}

fn main() {
    let once = std::env::var_os("VQ_BENCH_ONCE").is_some();
    let cases = [
        (512usize, 512usize, 1_000usize),
        (512, 512, 10_000),
        (3840, 2160, 10_000),
        (3840, 2160, 100_000),
    ];
    println!(
        "{:>10} {:>7} {:>3} | {:>9} {:>9} {:>9} {:>10} | {:>9} {:>9} | {:>5} {:>9}",
        "image",
        "sites",
        "thr",
        "density",
        "tess",
        "moments",
        "iteration",
        "ns/pixel",
        "ns/site",
        "B/px",
        "peak"
    );
    // Optional filter: `cargo bench --bench lloyd -- 3840` runs the matching cases only.
    let filter: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    for (w, h, n) in cases {
        let name = format!("{w}x{h}/{n}");
        // A filter naming a case exactly selects that case alone (`3840x2160/10000` would
        // otherwise also match `3840x2160/100000`).
        let exact = filter
            .iter()
            .any(|f| cases.iter().any(|&(a, b, c)| *f == format!("{a}x{b}/{c}")));
        let selected = |f: &String| {
            if exact {
                name == *f
            } else {
                name.contains(f.as_str())
            }
        };
        if !filter.is_empty() && !filter.iter().any(selected) {
            continue;
        }
        let img: Vec<u8> = (0..w * h)
            .map(|p| {
                let (i, j) = (p % w, p / w);
                ((i * 7 + j * 13 + (i * j) % 31) % 256) as u8
            })
            .collect();
        let sites = uniform_random(Rect::for_image(w, h), n, 2024).unwrap();
        // Lloyd iterates in Hilbert order; measure the integration alone in that order too.
        let sorted = hilbert_sorted(&sites, &Rect::for_image(w, h));
        if once {
            let d = Density::intensity(&img, w, h, w, 1.0).unwrap();
            let opts = LloydOptions {
                max_iterations: 1,
                tolerance: 0.0,
                threads: 1,
            };
            let r = std::hint::black_box(lloyd(&sites, &d, &opts).unwrap());
            println!(
                "{name}: one step, energy {:.17e}, q_all {:.17}, {:.2} table bytes/pixel",
                r.steps[0].energy,
                r.steps[0].q_all,
                d.table_bytes() as f64 / (w * h) as f64
            );
            continue;
        }
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let runs = if w * h > 1_000_000 { 5 } else { 11 };
            let (density_ms, tess_ms, mom_ms, iter_ms, bpp) = pool.install(|| {
                let mut d = None;
                let density_ms = best_ms(3, || {
                    d = Some(Density::intensity(&img, w, h, w, 1.0).unwrap())
                });
                let d = d.unwrap();
                let topts = TessellationOptions {
                    threads,
                    ..Default::default()
                };
                let mut t = None;
                let tess_ms = best_ms(runs, || {
                    t = Some(Tessellation::with_options(&sorted, d.domain(), &topts).unwrap())
                });
                let t = t.unwrap();
                let mom_ms = best_ms(runs, || {
                    std::hint::black_box(cell_moments(&t, &d, threads).unwrap());
                });
                let opts = LloydOptions {
                    max_iterations: 1,
                    tolerance: 0.0,
                    threads,
                };
                let iter_ms = best_ms(runs, || {
                    std::hint::black_box(lloyd(&sites, &d, &opts).unwrap());
                });
                let bpp = d.table_bytes() as f64 / (w * h) as f64;
                (density_ms, tess_ms, mom_ms, iter_ms, bpp)
            });
            println!(
                "{:>10} {:>7} {:>3} | {:>7.2}ms {:>7.2}ms {:>7.2}ms {:>8.2}ms | {:>9.3} {:>9.1} | {:>5.2} {:>6.0}MiB",
                format!("{w}x{h}"),
                n,
                threads,
                density_ms,
                tess_ms,
                mom_ms,
                iter_ms,
                iter_ms * 1e6 / (w * h) as f64,
                iter_ms * 1e6 / n as f64,
                bpp,
                peak_mib()
            );
        }
    }
}
