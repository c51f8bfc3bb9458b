//! Unit tests of the tessellation.

use super::*;
use crate::error::ErrorKind;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Halo width of the two-thread split in tests (see `split_cells`).
pub(crate) static HALO_RINGS: AtomicUsize = AtomicUsize::new(2);
/// Number of cells rebuilt from a seam triangulation (see `split_cells`).
pub(crate) static SEAM_REBUILDS: AtomicUsize = AtomicUsize::new(0);

/// Uniform doubles in [0, 1) from a seeded linear congruential generator (for the unit tests
/// of the tessellation's modules).
pub(super) fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut st = seed;
    move || {
        st = st
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (st >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn split_with_seam_rebuild_equals_one_triangulation() {
    let d = Rect::new(0.0, 0.0, 1000.0, 700.0);
    let mut r = uniform(5);
    let sites: Vec<Point> = (0..30_000)
        .map(|_| Point::new(r() * 1000.0, r() * 700.0))
        .collect();
    assert_seam_rebuild_equals_one_triangulation(&sites, d, DEFAULT_EDGE_TOLERANCE);
}

/// Tessellates `sites` with one thread and with two and a one-ring halo, where some seam cells
/// reach beyond the halo and are rebuilt from the seam's triangulation, and checks that the
/// rebuild ran and that every cell has one thread's bits.
fn assert_seam_rebuild_equals_one_triangulation(sites: &[Point], d: Rect, edge_tolerance: f64) {
    let with = |threads| {
        Tessellation::with_options(
            sites,
            d,
            &TessellationOptions {
                threads,
                edge_tolerance,
            },
        )
    };
    let one = with(1).unwrap();
    HALO_RINGS.store(1, Ordering::Relaxed);
    let rebuilt = SEAM_REBUILDS.load(Ordering::Relaxed);
    let two = with(2);
    HALO_RINGS.store(2, Ordering::Relaxed);
    let two = two.unwrap();
    assert!(
        SEAM_REBUILDS.load(Ordering::Relaxed) > rebuilt,
        "the seam rebuild did not run"
    );
    assert_eq!(one.offsets(), two.offsets());
    assert_eq!(one.edge_labels(), two.edge_labels());
    let differ = (0..one.cell_count())
        .filter(|&c| {
            let (a, b) = (one.cell(c).unwrap(), two.cell(c).unwrap());
            let bits = |v: &[Point], area: f64, per: f64| -> Vec<u64> {
                v.iter()
                    .flat_map(|p| [p.x, p.y])
                    .chain([area, per])
                    .map(f64::to_bits)
                    .collect()
            };
            bits(a.vertices, a.area, a.perimeter) != bits(b.vertices, b.area, b.perimeter)
        })
        .count();
    assert_eq!(differ, 0, "cells that differ, of {}", one.cell_count());
}

#[test]
fn seam_rebuild_of_co_circular_cells_equals_one_triangulation() {
    // Rings of the 20 integer points at distance 25 from integer centres 120 apart, a fifth of
    // the rings left out (seeded), half with their centre: vertices shared by up to 21 cells
    // whose circumcentres are not exact in floating point, fans that the halves' triangulations
    // and the seam's cut with different diagonals, and cells around the gaps that reach beyond
    // a one-ring halo.
    let mut r = uniform(17);
    let ring = [(0, 25), (7, 24), (15, 20), (20, 15), (24, 7), (25, 0)];
    let mut pts: Vec<(i32, i32)> = Vec::new();
    for cy in (100..2100).step_by(120) {
        for cx in (100..3800).step_by(120) {
            if r() < 0.2 {
                continue;
            }
            let start = pts.len();
            for &(a, b) in &ring {
                for (sx, sy) in [(1, 1), (1, -1), (-1, 1), (-1, -1)] {
                    let q = (cx + sx * a, cy + sy * b);
                    if !pts[start..].contains(&q) {
                        pts.push(q);
                    }
                }
            }
            if r() < 0.5 {
                pts.push((cx, cy));
            }
        }
    }
    let sites: Vec<Point> = pts
        .iter()
        .map(|&(x, y)| Point::new(x as f64, y as f64))
        .collect();
    assert!(sites.len() > split::SPLIT_MIN_SITES);
    assert_seam_rebuild_equals_one_triangulation(&sites, Rect::new(0.0, 0.0, 3840.0, 2160.0), 0.0);
}

fn rect() -> Rect {
    Rect::new(0.0, 0.0, 10.0, 6.0)
}

fn total_area(t: &Tessellation) -> f64 {
    t.areas().iter().sum()
}

#[test]
fn one_site_is_the_whole_domain() {
    let t = Tessellation::new(&[Point::new(3.0, 2.0)], rect()).unwrap();
    assert_eq!(t.cell_count(), 1);
    let c = t.cell(0).unwrap();
    assert_eq!(c.vertices.len(), 4);
    assert_eq!(c.area, 60.0);
    assert!(c.on_border);
    assert_eq!(c.neighbors().count(), 0);
}

#[test]
fn two_sites_split_by_the_bisector() {
    let t = Tessellation::new(&[Point::new(2.0, 3.0), Point::new(6.0, 3.0)], rect()).unwrap();
    assert_eq!(t.areas(), &[24.0, 36.0]);
    assert_eq!(t.cell(0).unwrap().neighbors().collect::<Vec<_>>(), vec![1]);
}

#[test]
fn duplicates_share_a_cell() {
    let sites = [
        Point::new(1.0, 1.0),
        Point::new(0.0, 5.0),
        Point::new(-0.0, 5.0),
        Point::new(1.0, 1.0),
        Point::new(8.0, 2.0),
    ];
    let t = Tessellation::new(&sites, rect()).unwrap();
    assert_eq!(t.cell_count(), 3);
    assert_eq!(t.input_cells(), &[0, 1, 1, 0, 2]);
    assert!((total_area(&t) - 60.0).abs() < 1e-12);
}

#[test]
fn square_lattice_cells_are_exact_squares() {
    let mut sites = Vec::new();
    for j in 0..6 {
        for i in 0..10 {
            sites.push(Point::new(i as f64, j as f64));
        }
    }
    let t = Tessellation::new(&sites, Rect::for_image(10, 6)).unwrap();
    for c in t.cells() {
        assert_eq!(c.vertices.len(), 4, "{:?}", c.vertices);
        assert_eq!(c.area, 1.0);
        assert_eq!(c.quality, 1.0);
    }
    assert_eq!(t.mean_quality(), 1.0);
}

#[test]
fn collinear_sites_are_strips() {
    let sites: Vec<_> = (0..7)
        .map(|i| Point::new(1.0 + i as f64, 1.0 + i as f64 * 0.5))
        .collect();
    let t = Tessellation::new(&sites, rect()).unwrap();
    assert_eq!(t.cell_count(), 7);
    assert!((total_area(&t) - 60.0).abs() < 1e-12);
    for (i, c) in t.cells().enumerate() {
        let nb: Vec<_> = c.neighbors().collect();
        assert!(nb.iter().all(|&n| n + 1 == i || n == i + 1), "{i}: {nb:?}");
    }
}

#[test]
fn bad_input_is_rejected() {
    let d = rect();
    let e = Tessellation::new(&[], d).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::InvalidArgument);
    let e = Tessellation::new(&[Point::new(1.0, 1.0), Point::new(f64::NAN, 1.0)], d).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::NonFinite);
    assert!(e.message().contains("site 1"), "{e}");
    let e = Tessellation::new(&[Point::new(11.0, 1.0)], d).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::OutsideDomain);
    let e = Tessellation::new(&[Point::new(1.0, 1.0)], Rect::new(0.0, 0.0, 0.0, 1.0)).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::InvalidArgument);
}

#[test]
fn equal_sites_are_grouped_alike_in_parallel_and_serially() {
    // Runs of equal sites, some across the blocks of the parallel numbering (2^15 sites).
    let mut st = 11u64;
    let mut r = || {
        st = st
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        st >> 33
    };
    let mut pts = Vec::new();
    while pts.len() < 100_000 {
        let p = Point::new((r() % 1000) as f64, (r() % 1000) as f64);
        for _ in 0..1 + r() % 3 {
            pts.push(p);
        }
    }
    let order: Vec<u32> = {
        let mut o: Vec<u32> = (0..pts.len() as u32).collect();
        o.sort_by(|&a, &b| {
            let (p, q) = (pts[a as usize], pts[b as usize]);
            p.x.total_cmp(&q.x).then(p.y.total_cmp(&q.y))
        });
        o
    };
    let (s1, c1) = group_equal(&pts, &order, false);
    assert_eq!((s1.clone(), c1.clone()), group_equal(&pts, &order, true));
    // Every input site's cell holds its position, and the cells are distinct and in order.
    for (i, &c) in c1.iter().enumerate() {
        assert_eq!(s1[c as usize], pts[i]);
    }
    assert!(s1.windows(2).all(|w| w[0] != w[1]));
    assert!(s1.len() < pts.len() && s1.len() > pts.len() / 3);
}
