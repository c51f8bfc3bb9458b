//! The tessellation against an exact reference (issue 12): every cell built in rational
//! arithmetic by clipping the domain with the bisector of every other site, on near-degenerate
//! input: near-duplicate pairs, clusters far apart, 1e12 offsets with tiny cells, ulp-spaced
//! grids, collinear ulp triples, and lattices given in decimals with holes.
//!
//! With `edge_tolerance = 0` the library must give the exact diagram of the double inputs:
//! every vertex within 2 ulps of the exact one, the exact vertex count,
//! relative area error <= 1e-12, areas summing to the rectangle within 1e-12, symmetric
//! neighbours. With the default tolerance, lattices given in decimals must give the cells of the
//! exact (decimal) lattice.

// The reproducers' coordinates are quoted as the issue gives them (17 digits).
#![allow(clippy::excessive_precision)]

use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{Signed, ToPrimitive, Zero};
use proptest::prelude::*;
use voronoi_quality::{Point, Rect, Tessellation, TessellationOptions};

type Q = BigRational;

fn q(v: f64) -> Q {
    Q::from_float(v).unwrap()
}

#[derive(Clone, Debug, PartialEq)]
struct QP {
    x: Q,
    y: Q,
}

/// The double nearest to `v` (ties to even), by stepping from an approximation.
fn round(v: &Q) -> f64 {
    let mut a = v.to_f64().unwrap();
    loop {
        let (up, down) = (a.next_up(), a.next_down());
        let two = Q::from_integer(BigInt::from(2));
        let hi = (q(a) + q(up)) / &two;
        let lo = (q(a) + q(down)) / &two;
        if *v > hi || (*v == hi && a.to_bits() & 1 == 1) {
            a = up;
        } else if *v < lo || (*v == lo && a.to_bits() & 1 == 1) {
            a = down;
        } else {
            return a;
        }
    }
}

/// The exact cell of site `i`: the domain clipped by the bisector of every other distinct site;
/// vertices counter-clockwise, each with the label of the edge that starts there (the other
/// site's index, or -1 for the border).
fn exact_cell(sites: &[QP], i: usize, d: &[Q; 4]) -> Vec<(QP, i64)> {
    let [x0, y0, x1, y1] = d;
    let mut poly = vec![
        (
            QP {
                x: x0.clone(),
                y: y0.clone(),
            },
            -1,
        ),
        (
            QP {
                x: x1.clone(),
                y: y0.clone(),
            },
            -1,
        ),
        (
            QP {
                x: x1.clone(),
                y: y1.clone(),
            },
            -1,
        ),
        (
            QP {
                x: x0.clone(),
                y: y1.clone(),
            },
            -1,
        ),
    ];
    let s = &sites[i];
    for (j, w) in sites.iter().enumerate() {
        if w == s {
            continue;
        }
        // Keep f(p) = 2 (w - s) . p - (|w|^2 - |s|^2) <= 0 (closer to s).
        let dx = &w.x - &s.x;
        let dy = &w.y - &s.y;
        let c = &w.x * &w.x + &w.y * &w.y - &s.x * &s.x - &s.y * &s.y;
        let two = Q::from_integer(BigInt::from(2));
        let f = |p: &QP| &two * (&dx * &p.x + &dy * &p.y) - &c;
        let fs: Vec<Q> = poly.iter().map(|(p, _)| f(p)).collect();
        if fs.iter().all(|v| !v.is_positive()) {
            continue;
        }
        let n = poly.len();
        let mut out = Vec::new();
        for k in 0..n {
            let (p, l) = &poly[k];
            let (pn, _) = &poly[(k + 1) % n];
            let (fc, fnx) = (&fs[k], &fs[(k + 1) % n]);
            if !fc.is_positive() {
                let lab = if fc.is_zero() && fnx.is_positive() {
                    j as i64
                } else {
                    *l
                };
                out.push((p.clone(), lab));
            }
            if (fc.is_negative() && fnx.is_positive()) || (fc.is_positive() && fnx.is_negative()) {
                let t = fc / (fc - fnx);
                let x = QP {
                    x: &p.x + &t * (&pn.x - &p.x),
                    y: &p.y + &t * (&pn.y - &p.y),
                };
                let lab = if fc.is_negative() { j as i64 } else { *l };
                out.push((x, lab));
            }
        }
        poly = out;
    }
    poly
}

struct Exact {
    n: usize,
    area: f64,
    quality: f64,
    vertices: Vec<Point>,
    neighbors: Vec<usize>,
}

fn exact_measures(poly: &[(QP, i64)]) -> Exact {
    let n = poly.len();
    let mut a2 = Q::zero();
    let mut l2 = Q::zero();
    for k in 0..n {
        let (p, _) = &poly[k];
        let (r, _) = &poly[(k + 1) % n];
        a2 += &p.x * &r.y - &r.x * &p.y;
        let dx = &r.x - &p.x;
        let dy = &r.y - &p.y;
        l2 += &dx * &dx + &dy * &dy;
    }
    let area = a2.to_f64().unwrap() / 2.0;
    let quality = 4.0 * (std::f64::consts::PI / n as f64).tan() * area / l2.to_f64().unwrap();
    Exact {
        n,
        area,
        quality,
        vertices: poly
            .iter()
            .map(|(p, _)| Point::new(round(&p.x), round(&p.y)))
            .collect(),
        neighbors: {
            let mut v: Vec<usize> = poly
                .iter()
                .filter(|(_, l)| *l >= 0)
                .map(|(_, l)| *l as usize)
                .collect();
            v.sort();
            v
        },
    }
}

/// The spacing of the doubles at `b` (its ulp).
fn ulp(b: f64) -> f64 {
    let a = b.abs();
    a.next_up() - a
}

fn opts(tol: f64) -> TessellationOptions {
    TessellationOptions {
        threads: 1,
        edge_tolerance: tol,
    }
}

fn domain_q(d: &Rect) -> [Q; 4] {
    [q(d.x_min), q(d.y_min), q(d.x_max), q(d.y_max)]
}

/// Checks the exact diagram (tolerance 0) of `sites` in `d` against the reference; returns the
/// worst relative area error.
fn check_exact(sites: &[Point], d: Rect) -> f64 {
    let t = Tessellation::with_options(sites, d, &opts(0.0)).expect("valid input");
    let qs: Vec<QP> = sites
        .iter()
        .map(|p| QP {
            x: q(p.x + 0.0),
            y: q(p.y + 0.0),
        })
        .collect();
    let dq = domain_q(&d);
    let mut worst: f64 = 0.0;
    let mut total = 0.0;
    let mut seen = vec![false; t.cell_count()];
    for (i, &c) in t.input_cells().iter().enumerate() {
        let c = c as usize;
        if std::mem::replace(&mut seen[c], true) {
            continue;
        }
        let e = exact_measures(&exact_cell(&qs, i, &dq));
        let cell = t.cell(c).unwrap();
        total += cell.area;
        assert_eq!(
            cell.vertices.len(),
            e.n,
            "site {i} {:?}: {} vertices, exact {}: {:?} vs {:?}",
            sites[i],
            cell.vertices.len(),
            e.n,
            cell.vertices,
            e.vertices
        );
        // Every vertex within 2 ulps of an exact one (the reference lists them rounded).
        for p in cell.vertices {
            let close = |a: f64, b: f64| (a - b).abs() <= 2.0 * ulp(b);
            assert!(
                e.vertices
                    .iter()
                    .any(|x| close(p.x, x.x) && close(p.y, x.y)),
                "site {i}: vertex {p:?} is not within 2 ulps of an exact one: {:?} vs {:?}",
                cell.vertices,
                e.vertices
            );
        }
        let rel = (cell.area - e.area).abs() / e.area;
        assert!(
            rel <= 1e-12,
            "site {i}: area {} exact {} ({rel:e})",
            cell.area,
            e.area
        );
        worst = worst.max(rel);
        assert!(
            (cell.quality - e.quality).abs() <= 1e-11,
            "site {i}: q {} exact {}",
            cell.quality,
            e.quality
        );
        // Neighbours, as input-site cells.
        let mut nb: Vec<usize> = cell.neighbors().collect();
        nb.sort();
        let mut enb: Vec<usize> = e
            .neighbors
            .iter()
            .map(|&j| t.input_cells()[j] as usize)
            .collect();
        enb.sort();
        enb.dedup();
        assert_eq!(nb, enb, "site {i}: neighbours");
    }
    assert!(
        (total - d.area()).abs() <= 1e-12 * d.area(),
        "areas sum to {total}, domain {}",
        d.area()
    );
    check_symmetric(&t);
    worst
}

fn check_symmetric(t: &Tessellation) {
    for c in 0..t.cell_count() {
        for nb in t.cell(c).unwrap().neighbors() {
            assert!(
                t.cell(nb).unwrap().neighbors().any(|x| x == c),
                "cell {c} lists {nb}, which does not list it"
            );
        }
    }
}

fn lcg(st: &mut u64) -> f64 {
    *st = st
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*st >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn f1_close_pair_shares_its_exact_vertex() {
    let d = Rect::new(0.0, 0.0, 1000.0, 1000.0);
    let sites = [
        Point::new(786.28303796307637, 26.918374125765784),
        Point::new(802.94672933970435, 7.126603473491917),
        Point::new(802.94672933970435, 7.1266034734929153),
    ];
    let worst = check_exact(&sites, d);
    println!("F1: worst relative area error {worst:e}");
    let t = Tessellation::with_options(&sites, d, &opts(0.0)).unwrap();
    let v = Point::new(782.86135987629223, 7.1266034734924162);
    for c in t.cells() {
        assert!(c.vertices.iter().any(|p| (*p - v).norm2() < 1e-24), "{c:?}");
    }
}

#[test]
fn f2_far_from_the_origin_counts_distinct_exact_vertices() {
    let d = Rect::new(1e12, 1e12, 1e12 + 1.0, 1e12 + 1.0);
    let sites = [
        Point::new(1000000000000.0475, 1000000000000.1421),
        Point::new(1000000000000.0215, 1000000000000.1224),
        Point::new(1000000000000.0179, 1000000000000.2346),
    ];
    check_exact(&sites, d);
    let t = Tessellation::new(&sites, d).unwrap();
    let c = t.cell(t.input_cells()[0] as usize).unwrap();
    assert_eq!(c.vertices.len(), 5);
    assert!((c.quality - 0.4405).abs() < 1e-4, "q {}", c.quality);
    // Collinear sites one ulp apart: strips of positive area.
    let d = Rect::new(0.0, 0.0, 2.0, 2.0);
    let sites = [
        Point::new(1.0000000000000004, 1.0000000000000002),
        Point::new(1.0000000000000007, 1.0000000000000002),
        Point::new(1.0000000000000002, 1.0000000000000002),
    ];
    check_exact(&sites, d);
    let t = Tessellation::new(&sites, d).unwrap();
    for c in t.cells() {
        assert_eq!(c.vertices.len(), 4);
        assert!(c.area > 0.0, "{c:?}");
    }
}

/// A `nx x ny` lattice of spacing `(sx, sy)` given in doubles, without the listed holes.
fn lattice(
    nx: usize,
    ny: usize,
    sx: f64,
    sy: f64,
    keep: &dyn Fn(usize, usize) -> bool,
) -> Vec<Point> {
    let mut v = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            if keep(i, j) {
                v.push(Point::new(i as f64 * sx, j as f64 * sy));
            }
        }
    }
    v
}

#[test]
fn f3_decimal_lattice_gives_its_pentagon() {
    // 4 x 4 lattice of spacing 0.1 without (0.2, 0), in [0, 0.3]^2.
    let sites = lattice(4, 4, 0.1, 0.1, &|i, j| !(i == 2 && j == 0));
    let d = Rect::new(0.0, 0.0, 0.30000000000000004, 0.30000000000000004);
    // Exact diagram of the double inputs: the library agrees with the reference, tiny edge and
    // all.
    check_exact(&sites, d);
    // Default tolerance: the pentagon of the decimal lattice, interior.
    let t = Tessellation::new(&sites, d).unwrap();
    let i = sites
        .iter()
        .position(|p| *p == Point::new(0.2, 0.1))
        .unwrap();
    let c = t.cell(t.input_cells()[i] as usize).unwrap();
    assert_eq!(c.vertices.len(), 5, "{c:?}");
    assert!((c.quality - 0.908178).abs() < 1e-6, "q {}", c.quality);
    assert!(!c.on_border, "{c:?}");
    check_symmetric(&t);
}

#[test]
fn f4_near_duplicates_keep_the_areas() {
    let d = Rect::new(0.0, 0.0, 100.0, 100.0);
    for k in [1u32, 4, 16, 64, 256] {
        let mut x = 50.0f64;
        for _ in 0..k {
            x = x.next_up();
        }
        let sites = [
            Point::new(50.0, 50.0),
            Point::new(x, 50.0),
            Point::new(20.0, 30.0),
            Point::new(70.0, 80.0),
            Point::new(30.0, 75.0),
            Point::new(80.0, 20.0),
        ];
        check_exact(&sites, d);
        for tol in [0.0, 1e-14] {
            let t = Tessellation::with_options(&sites, d, &opts(tol)).unwrap();
            let total: f64 = t.areas().iter().sum();
            assert!((total - 1e4).abs() <= 1e-8, "k {k}: areas sum to {total}");
            check_symmetric(&t);
        }
    }
    // A lattice 1e8 times wider than tall.
    let d = Rect::new(0.0, 0.0, 1e8, 1.0);
    let mut sites = Vec::new();
    for i in 0..20 {
        for j in 0..3 {
            sites.push(Point::new(i as f64 * 5e6 + 1e6, 0.25 + j as f64 * 0.25));
        }
    }
    let t = Tessellation::new(&sites, d).unwrap();
    let total: f64 = t.areas().iter().sum();
    assert!((total - 1e8).abs() <= 1e-12 * 1e8, "areas sum to {total}");
}

/// Lattices with 20% holes at the spacings: with the default tolerance every interior
/// cell has the vertex count and quality of the exact (decimal) lattice, neighbours are
/// symmetric and the areas sum to the rectangle.
#[test]
fn decimal_lattices_with_holes_match_the_exact_lattice() {
    // (spacing x, spacing y, the same as exact fractions).
    type Case = (f64, f64, (i64, i64), (i64, i64));
    let cases: [Case; 5] = [
        (0.1, 0.1, (1, 10), (1, 10)),
        (0.1, 0.15, (1, 10), (15, 100)),
        (1.0, 0.1, (1, 1), (1, 10)),
        (1.0, 2.0 / 3.0, (1, 1), (2, 3)),
        (7.0, 4.667, (7, 1), (4667, 1000)),
    ];
    let n = 17;
    let mut worst_q: f64 = 0.0;
    let mut cells = 0;
    for (case, &(sx, sy, (ax, bx), (ay, by))) in cases.iter().enumerate() {
        let mut st = 99 + case as u64;
        let holes: Vec<bool> = (0..n * n).map(|_| lcg(&mut st) < 0.2).collect();
        let keep = |i: usize, j: usize| !holes[j * n + i];
        let sites = lattice(n, n, sx, sy, &keep);
        let d = Rect::new(
            -0.5 * sx,
            -0.5 * sy,
            (n as f64 - 0.5) * sx,
            (n as f64 - 0.5) * sy,
        );
        let t = Tessellation::new(&sites, d).unwrap();
        check_symmetric(&t);
        let total: f64 = t.areas().iter().sum();
        assert!(
            (total - d.area()).abs() <= 1e-12 * d.area(),
            "case {case}: areas sum to {total}, domain {}",
            d.area()
        );
        // The exact decimal lattice: sites i * ax/bx, j * ay/by as rationals.
        let qsx = Q::new(BigInt::from(ax), BigInt::from(bx));
        let qsy = Q::new(BigInt::from(ay), BigInt::from(by));
        let mut qs = Vec::new();
        for j in 0..n {
            for i in 0..n {
                if keep(i, j) {
                    qs.push(QP {
                        x: &qsx * Q::from_integer(BigInt::from(i)),
                        y: &qsy * Q::from_integer(BigInt::from(j)),
                    });
                }
            }
        }
        let half = Q::new(BigInt::from(1), BigInt::from(2));
        let nn = Q::from_integer(BigInt::from(n as i64));
        let dq = [
            -(&half * &qsx),
            -(&half * &qsy),
            (&nn - &half) * &qsx,
            (&nn - &half) * &qsy,
        ];
        for (i, _) in sites.iter().enumerate() {
            let c = t.cell(t.input_cells()[i] as usize).unwrap();
            if c.on_border {
                continue;
            }
            // Only the cells near the middle: the reference is quadratic.
            let e = exact_measures(&exact_cell(&qs, i, &dq));
            assert_eq!(
                c.vertices.len(),
                e.n,
                "case {case} site {i} {:?}: {:?}",
                sites[i],
                c.vertices
            );
            let dq_ = (c.quality - e.quality).abs();
            assert!(
                dq_ <= 1e-9,
                "case {case} site {i}: q {} exact {}",
                c.quality,
                e.quality
            );
            worst_q = worst_q.max(dq_);
            cells += 1;
        }
    }
    println!("decimal lattices: {cells} interior cells, worst |q - q_exact| = {worst_q:e}");
}

fn jitter_sites(base: Vec<Point>, d: Rect) -> Vec<Point> {
    base.into_iter().filter(|p| d.contains(*p)).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Random sites, each with a partner at distance 1e-12 .. 1e-4.
    #[test]
    fn near_duplicate_pairs(seed in any::<u64>(), e in 4i32..12) {
        let d = Rect::new(0.0, 0.0, 1000.0, 1000.0);
        let mut st = seed;
        let dist = 10f64.powi(-e);
        let mut v = Vec::new();
        for _ in 0..12 {
            let p = Point::new(lcg(&mut st) * 1000.0, lcg(&mut st) * 1000.0);
            let a = lcg(&mut st) * std::f64::consts::TAU;
            v.push(p);
            v.push(Point::new(p.x + dist * a.cos(), p.y + dist * a.sin()));
        }
        check_exact(&jitter_sites(v, d), d);
    }

    /// Two clusters far apart: near (1, 1) and near (1e6, 1e6).
    #[test]
    fn clusters_far_apart(seed in any::<u64>()) {
        let d = Rect::new(0.0, 0.0, 1e6 + 2.0, 1e6 + 2.0);
        let mut st = seed;
        let mut v = Vec::new();
        for k in 0..20 {
            let o = if k % 2 == 0 { 1.0 } else { 1e6 };
            v.push(Point::new(o + lcg(&mut st), o + lcg(&mut st)));
        }
        check_exact(&v, d);
    }

    /// Tiny cells 1e12 from the origin.
    #[test]
    fn offsets_of_1e12(seed in any::<u64>()) {
        let d = Rect::new(1e12, 1e12, 1e12 + 1.0, 1e12 + 1.0);
        let mut st = seed;
        let v: Vec<Point> = (0..20)
            .map(|_| Point::new(1e12 + lcg(&mut st), 1e12 + lcg(&mut st)))
            .collect();
        check_exact(&jitter_sites(v, d), d);
    }

    /// Grids of sites a few ulps apart, and collinear ulp triples.
    #[test]
    fn ulp_spaced_grids(seed in any::<u64>(), collinear in any::<bool>()) {
        let d = Rect::new(0.0, 0.0, 2.0, 2.0);
        let mut st = seed;
        let mut v = Vec::new();
        let step = |x: f64, k: u64| (0..k).fold(x, |a, _| a.next_up());
        for _ in 0..9 {
            let i = (lcg(&mut st) * 8.0) as u64;
            let j = if collinear { 1 } else { (lcg(&mut st) * 8.0) as u64 };
            v.push(Point::new(step(1.0, i), step(1.0, j)));
        }
        check_exact(&v, d);
    }
}

/// The default edge tolerance leaves the study's integer pixel sites alone: on the test images,
/// with every generator, no edge is collapsed, and the cells are those of the exact diagram
/// (tolerance 0), bit for bit.
#[test]
fn default_tolerance_does_not_touch_pixel_sites() {
    use voronoi_quality::image::GrayImage;
    use voronoi_quality::study::{Generator, StudyParams};
    let params = StudyParams::default();
    let mut tessellations = 0;
    for name in ["camera.png", "coins.png", "text.png"] {
        let img =
            GrayImage::load(format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap();
        let d = Rect::for_image(img.width(), img.height());
        for g in Generator::ALL {
            let sites = g.sites_with(&img.view(), &params).unwrap();
            if sites.is_empty() {
                continue;
            }
            let t = Tessellation::new(&sites, d).unwrap();
            assert_eq!(t.construction_stats().collapsed_edges, 0, "{name} {g:?}");
            let e = Tessellation::with_options(&sites, d, &opts(0.0)).unwrap();
            assert_eq!(t.vertices(), e.vertices(), "{name} {g:?}");
            assert_eq!(t.qualities(), e.qualities(), "{name} {g:?}");
            tessellations += 1;
        }
    }
    println!("{tessellations} tessellations of pixel sites: nothing collapsed");
}
