//! Property tests of the clipped Voronoi tessellation: the invariants every input must satisfy.

use proptest::prelude::*;
use voronoi_quality::tessellation::DEFAULT_EDGE_TOLERANCE;
use voronoi_quality::{Point, Rect, Tessellation, TessellationOptions};

/// Scale of the test coordinates, for tolerances.
fn scale(d: &Rect) -> f64 {
    d.width().max(d.height())
}

/// How far `q` is outside the convex polygon `poly`, as the excess of the fan areas around `q`
/// over the polygon's area divided by its perimeter (0 inside; about the distance outside).
/// Unlike edge side tests this is robust to tiny edges whose direction is rounding noise.
fn outside_by(poly: &[Point], q: Point) -> f64 {
    let n = poly.len();
    let (mut fan, mut area, mut per) = (0.0, 0.0, 0.0);
    for k in 0..n {
        let (a, b) = (poly[k], poly[(k + 1) % n]);
        fan += (a - q).cross(b - q).abs();
        area += (a - poly[0]).cross(b - poly[0]);
        per += (b - a).norm2().sqrt();
    }
    (0.5 * fan - 0.5 * area) / per
}

/// Checks every invariant of a tessellation of `sites` in `d`.
fn check_invariants(sites: &[Point], d: Rect, probes: &[Point]) {
    let t = Tessellation::new(sites, d).expect("valid input");
    let s = scale(&d);
    let tol = 1e-9 * s;

    // Cells partition the rectangle.
    let total: f64 = t.areas().iter().sum();
    assert!(
        (total - d.area()).abs() <= 1e-9 * d.area(),
        "areas sum to {total}, domain {}",
        d.area()
    );

    // Each input site maps to the cell of an equal site.
    for (i, &c) in t.input_cells().iter().enumerate() {
        let cs = t.sites()[c as usize];
        assert!(
            cs.x == sites[i].x && cs.y == sites[i].y,
            "site {i} mapped to {cs:?}"
        );
    }

    for (ci, c) in t.cells().enumerate() {
        let n = c.vertices.len();
        assert!(n >= 3, "cell {ci} has {n} vertices");
        assert!(c.area > 0.0, "cell {ci} area {}", c.area);
        // Convex and counter-clockwise (up to rounding of the constructions).
        for k in 0..n {
            let a = c.vertices[k];
            let b = c.vertices[(k + 1) % n];
            let e = c.vertices[(k + 2) % n];
            let cr = (b - a).cross(e - b);
            assert!(cr >= -1e-9 * s * s, "cell {ci} not convex at {k}: {cr}");
            assert!(
                a.x >= d.x_min - tol && a.x <= d.x_max + tol,
                "vertex outside domain"
            );
            assert!(
                a.y >= d.y_min - tol && a.y <= d.y_max + tol,
                "vertex outside domain"
            );
        }
        // The site lies in its own cell.
        let out = outside_by(c.vertices, c.site);
        assert!(out <= tol, "site of cell {ci} outside its cell by {out}");
        // Quality is in (0, 1].
        assert!(
            c.quality > 0.0 && c.quality <= 1.0 + 1e-12,
            "q = {}",
            c.quality
        );
        // Neighbours are symmetric. (An edge shorter than rounding noise, from nearly
        // co-circular sites, may be seen from one side only.)
        for (k, &nb) in c.edge_labels.iter().enumerate() {
            let len = (c.vertices[(k + 1) % n] - c.vertices[k]).norm2().sqrt();
            if nb >= 0 && len > tol {
                let other = t.cell(nb as usize).unwrap();
                assert!(
                    other.neighbors().any(|x| x == ci),
                    "{ci} -> {nb} not symmetric"
                );
            }
        }
        // Border flag agrees with the labels.
        assert_eq!(c.on_border, c.edge_labels.iter().any(|&l| l < 0));
    }

    // A probe point lies in the cell of its nearest site.
    for &q in probes {
        let mut best = (f64::INFINITY, 0usize);
        let mut second = f64::INFINITY;
        for (i, s) in t.sites().iter().enumerate() {
            let d2 = (q - *s).norm2();
            if d2 < best.0 {
                second = best.0;
                best = (d2, i);
            } else if d2 < second {
                second = d2;
            }
        }
        if second - best.0 <= 1e-9 * s * s {
            continue; // (nearly) equidistant: either cell is right
        }
        let c = t.cell(best.1).unwrap();
        let out = outside_by(c.vertices, q);
        assert!(
            out <= tol,
            "probe {q:?} outside the cell of its nearest site by {out}"
        );
    }
}

/// Sites as a mix of free points and points snapped to a coarse grid (to provoke collinear,
/// co-circular and duplicate configurations).
fn sites_strategy(d: Rect) -> impl Strategy<Value = Vec<Point>> {
    let free = (0.0..=1.0f64, 0.0..=1.0f64)
        .prop_map(move |(u, v)| Point::new(d.x_min + u * d.width(), d.y_min + v * d.height()));
    let grid = (0u32..=8, 0u32..=8).prop_map(move |(i, j)| {
        Point::new(
            d.x_min + d.width() * i as f64 / 8.0,
            d.y_min + d.height() * j as f64 / 8.0,
        )
    });
    prop::collection::vec(prop_oneof![free, grid], 1..120)
}

fn probes_strategy(d: Rect) -> impl Strategy<Value = Vec<Point>> {
    prop::collection::vec(
        (0.0..=1.0f64, 0.0..=1.0f64)
            .prop_map(move |(u, v)| Point::new(d.x_min + u * d.width(), d.y_min + v * d.height())),
        8,
    )
}

const DOMAIN: Rect = Rect::new(-0.5, -0.5, 63.5, 47.5);

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn invariants_hold(sites in sites_strategy(DOMAIN), probes in probes_strategy(DOMAIN)) {
        check_invariants(&sites, DOMAIN, &probes);
    }

    #[test]
    fn invariants_hold_far_from_the_origin(sites in sites_strategy(Rect::new(1e9, -2e9, 1e9 + 640.0, -2e9 + 480.0))) {
        check_invariants(&sites, Rect::new(1e9, -2e9, 1e9 + 640.0, -2e9 + 480.0), &[]);
    }

    #[test]
    fn quality_is_invariant_under_translation_and_scaling(sites in sites_strategy(DOMAIN), k in 1i32..6, dx in -1000i32..1000) {
        let a = Tessellation::new(&sites, DOMAIN).unwrap();
        let s = 2f64.powi(k) * 1.5;
        let map = |p: Point| Point::new(p.x * s + dx as f64, p.y * s - 3.0 * dx as f64);
        let d2 = Rect::new(DOMAIN.x_min * s + dx as f64, DOMAIN.y_min * s - 3.0 * dx as f64,
                           DOMAIN.x_max * s + dx as f64, DOMAIN.y_max * s - 3.0 * dx as f64);
        let moved: Vec<Point> = sites.iter().map(|&p| map(p)).collect();
        let b = Tessellation::new(&moved, d2).unwrap();
        prop_assert_eq!(a.cell_count(), b.cell_count());
        for c in 0..a.cell_count() {
            prop_assert!((a.qualities()[c] - b.qualities()[c]).abs() <= 1e-9);
            prop_assert!((a.areas()[c] * s * s - b.areas()[c]).abs() <= 1e-9 * b.areas()[c].max(1.0));
        }
    }
}

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn uniform_random_sites() {
    let d = Rect::new(0.0, 0.0, 3840.0, 2160.0);
    let mut st = 7;
    let sites: Vec<Point> = (0..5000)
        .map(|_| Point::new(lcg(&mut st) * 3840.0, lcg(&mut st) * 2160.0))
        .collect();
    let probes: Vec<Point> = (0..500)
        .map(|_| Point::new(lcg(&mut st) * 3840.0, lcg(&mut st) * 2160.0))
        .collect();
    check_invariants(&sites, d, &probes);
    let q = Tessellation::new(&sites, d).unwrap().mean_quality();
    println!("q_all of 5000 uniform random sites: {q:.6}");
    assert!((q - 0.629).abs() < 0.01, "{q}");
}

#[test]
fn hexagonal_lattice_interior_cells_are_regular_hexagons() {
    let h = 3f64.sqrt() / 2.0;
    let mut sites = Vec::new();
    for j in 0..20 {
        for i in 0..20 {
            sites.push(Point::new(i as f64 + 0.5 * (j % 2) as f64, j as f64 * h));
        }
    }
    let d = Rect::new(-0.7, -0.7, 20.2, 19.0 * h + 0.7);
    check_invariants(&sites, d, &[]);
    let t = Tessellation::new(&sites, d).unwrap();
    let mut interior = 0;
    // Cells at least two rows/columns inside the lattice are regular hexagons (cells at the
    // lattice's zig-zag edge legitimately reach outwards).
    let inner = |p: Point| p.x >= 1.9 && p.x <= 17.6 && p.y >= 1.9 * h && p.y <= 17.1 * h;
    for c in t.cells().filter(|c| inner(c.site)) {
        interior += 1;
        assert_eq!(c.vertices.len(), 6, "{:?}", c.vertices);
        assert!((c.quality - 1.0).abs() < 1e-12, "{}", c.quality);
        assert!((c.area - h).abs() < 1e-12);
    }
    assert!(interior >= 15 * 15, "{interior}");
}

#[test]
fn square_lattice_interior_cells_are_exact_squares() {
    let mut sites = Vec::new();
    for j in 0..30 {
        for i in 0..40 {
            sites.push(Point::new(i as f64 * 3.0 + 1.0, j as f64 * 3.0 + 1.0));
        }
    }
    let d = Rect::new(-0.5, -0.5, 120.5, 90.5);
    check_invariants(&sites, d, &[]);
    let t = Tessellation::new(&sites, d).unwrap();
    let mut interior = 0;
    for c in t.cells() {
        assert_eq!(c.vertices.len(), 4);
        if !c.on_border {
            interior += 1;
            assert_eq!(c.quality, 1.0);
            assert_eq!(c.area, 9.0);
        }
    }
    assert_eq!(interior, 38 * 28);
    let s = t.summary(10).unwrap();
    assert_eq!(s.interior_mean, 1.0);
}

#[test]
fn degenerate_shapes() {
    let d = Rect::new(0.0, 0.0, 100.0, 50.0);
    let shapes: Vec<(&str, Vec<Point>)> = vec![
        (
            "horizontal line",
            (0..50).map(|i| Point::new(i as f64 * 2.0, 25.0)).collect(),
        ),
        (
            "vertical line",
            (0..50).map(|i| Point::new(30.0, i as f64)).collect(),
        ),
        (
            "diagonal",
            (0..50)
                .map(|i| Point::new(i as f64 * 2.0, i as f64))
                .collect(),
        ),
        (
            "collinear plus one",
            (0..50)
                .map(|i| Point::new(i as f64 * 2.0, 10.0))
                .chain([Point::new(40.0, 45.0)])
                .collect(),
        ),
        (
            "corners and border",
            vec![
                Point::new(0.0, 0.0),
                Point::new(100.0, 0.0),
                Point::new(100.0, 50.0),
                Point::new(0.0, 50.0),
                Point::new(50.0, 0.0),
                Point::new(0.0, 25.0),
                Point::new(50.0, 25.0),
            ],
        ),
        (
            "co-circular",
            (0..24)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::PI / 12.0;
                    Point::new(50.0 + 20.0 * a.cos(), 25.0 + 20.0 * a.sin())
                })
                .collect(),
        ),
        (
            "cluster",
            (0..200)
                .map(|k| Point::new(50.0 + (k % 7) as f64 * 1e-6, 25.0 + (k / 7) as f64 * 1e-6))
                .collect(),
        ),
        ("two", vec![Point::new(1.0, 1.0), Point::new(99.0, 49.0)]),
        ("one", vec![Point::new(100.0, 50.0)]),
        ("duplicates", vec![Point::new(3.0, 3.0); 10]),
    ];
    for (name, sites) in shapes {
        println!("shape: {name}");
        check_invariants(&sites, d, &[Point::new(13.0, 17.0), Point::new(77.7, 3.3)]);
    }
}

#[test]
fn large_offsets_do_not_cost_precision() {
    let mut st = 3;
    let local: Vec<Point> = (0..300)
        .map(|_| Point::new(lcg(&mut st) * 64.0, lcg(&mut st) * 64.0))
        .collect();
    let a = Tessellation::new(&local, Rect::new(0.0, 0.0, 64.0, 64.0)).unwrap();
    let off = 1e9;
    let far: Vec<Point> = local
        .iter()
        .map(|p| Point::new(p.x + off, p.y + off))
        .collect();
    let b = Tessellation::new(&far, Rect::new(off, off, off + 64.0, off + 64.0)).unwrap();
    for c in 0..a.cell_count() {
        let (x, y) = (a.areas()[c], b.areas()[c]);
        // The sites themselves are rounded to the 1e9 grid (ulp 1.2e-7), so compare loosely
        // against the unshifted sites, and exactly against the partition property.
        assert!((x - y).abs() <= 1e-4 * x.max(1.0), "cell {c}: {x} vs {y}");
    }
    let total: f64 = b.areas().iter().sum();
    assert!((total - 4096.0).abs() <= 1e-9 * 4096.0, "{total}");
}

#[test]
fn pathological_inputs_run_in_near_linear_time() {
    // Not timed: a quadratic algorithm would take minutes here (spade's bulk_load does).
    let d = Rect::new(0.0, 0.0, 1000.0, 1000.0);
    let mut sites: Vec<Point> = (0..50_000)
        .map(|i| Point::new(i as f64 * 0.02, i as f64 * 0.01))
        .collect();
    let t = Tessellation::new(&sites, d).unwrap();
    assert_eq!(t.cell_count(), 50_000);
    sites.push(Point::new(0.0, 999.0));
    let t = Tessellation::new(&sites, d).unwrap();
    assert_eq!(t.cell_count(), 50_001);
    let total: f64 = t.areas().iter().sum();
    assert!((total - 1e6).abs() < 1e-9 * 1e6);
}

#[test]
fn two_thread_split_construction_equals_one_triangulation() {
    let d = Rect::new(0.0, 0.0, 3840.0, 2160.0);
    let mut st = 11;
    let mut sites: Vec<Point> = (0..60_000)
        .map(|_| Point::new(lcg(&mut st) * 3840.0, lcg(&mut st) * 2160.0))
        .collect();
    // A dense cluster and an empty band, so that seam cells have large disks.
    for k in 0..5_000 {
        sites.push(Point::new(
            1900.0 + lcg(&mut st) * 40.0,
            1000.0 + (k as f64) * 0.01,
        ));
    }
    sites.retain(|p| !(p.x > 2500.0 && p.x < 3000.0));
    assert_threads_agree(&sites, d, DEFAULT_EDGE_TOLERANCE);
}

/// Tessellates `sites` with one thread, with two (the split construction, from 5k sites) and
/// with four (the split, its cells in more chunks than cores) and checks that every cell has
/// one thread's bits.
fn assert_threads_agree(sites: &[Point], d: Rect, edge_tolerance: f64) {
    let with = |threads| {
        Tessellation::with_options(
            sites,
            d,
            &TessellationOptions {
                threads,
                edge_tolerance,
            },
        )
        .unwrap()
    };
    let one = with(1);
    let bits = |v: &[Point]| {
        v.iter()
            .map(|p| (p.x.to_bits(), p.y.to_bits()))
            .collect::<Vec<_>>()
    };
    for threads in [2, 4] {
        let two = with(threads);
        assert_eq!(one.offsets(), two.offsets());
        assert_eq!(one.edge_labels(), two.edge_labels());
        let mut differ = Vec::new();
        for c in 0..one.cell_count() {
            let (a, b) = (one.cell(c).unwrap(), two.cell(c).unwrap());
            if bits(a.vertices) != bits(b.vertices)
                || a.area.to_bits() != b.area.to_bits()
                || a.quality.to_bits() != b.quality.to_bits()
            {
                differ.push(format!(
                    "cell {c} (site {:?}):\n{:?} area {:?}\n{:?} area {:?}",
                    a.site, a.vertices, a.area, b.vertices, b.area
                ));
            }
        }
        assert!(
            differ.is_empty(),
            "{} of {} cells differ between one and {threads} threads, the first:\n{}",
            differ.len(),
            one.cell_count(),
            differ[..differ.len().min(3)].join("\n")
        );
    }
}

/// Rings of 20 co-circular integer points (radius 25) on a 120-pixel grid in `0..w` x `0..h`,
/// every other one with its centre: vertices shared by up to 21 cells, whose fans the two
/// threads' triangulations cut with different diagonals.
fn co_circular_rings(w: i32, h: i32) -> Vec<Point> {
    let offsets = [(0, 25), (7, 24), (15, 20), (20, 15), (24, 7), (25, 0)];
    let mut sites = Vec::new();
    for cy in (100..h - 60).step_by(120) {
        for cx in (100..w - 40).step_by(120) {
            let mut ring: Vec<(i32, i32)> = Vec::new();
            for &(a, b) in &offsets {
                for (sx, sy) in [(1, 1), (1, -1), (-1, 1), (-1, -1)] {
                    let p = (cx + sx * a, cy + sy * b);
                    if !ring.contains(&p) {
                        ring.push(p);
                    }
                }
            }
            if ((cx + cy) / 120) % 2 == 0 {
                ring.push((cx, cy));
            }
            sites.extend(ring.iter().map(|&(x, y)| Point::new(x as f64, y as f64)));
        }
    }
    sites
}

#[test]
fn two_threads_equal_one_on_co_circular_rings() {
    for (w, h, n) in [(3840, 2160, 10_803), (7680, 4320, 45_202)] {
        let sites = co_circular_rings(w, h);
        assert_eq!(sites.len(), n);
        for tol in [0.0, DEFAULT_EDGE_TOLERANCE] {
            assert_threads_agree(&sites, Rect::new(0.0, 0.0, w as f64, h as f64), tol);
        }
    }
}

/// Co-circular clusters (the integer points of circles of radius 25 and 65, some with the
/// centre) at randomly jittered integer centres, square-lattice patches whose Voronoi vertices
/// lie on the domain's edges, and a few uniform sites: seeded cases of about 7k sites, where two
/// threads split the construction and cut some clusters' fans differently.
#[test]
fn two_threads_equal_one_on_random_co_circular_clusters() {
    let circles: [&[(i32, i32)]; 2] = [
        &[(0, 25), (7, 24), (15, 20), (20, 15), (24, 7), (25, 0)],
        &[
            (0, 65),
            (16, 63),
            (25, 60),
            (33, 56),
            (39, 52),
            (52, 39),
            (56, 33),
            (60, 25),
            (63, 16),
            (65, 0),
        ],
    ];
    let (w, h) = (3000, 1800);
    for seed in 1..=4u64 {
        let mut st = seed;
        let mut below = |n: i32| (lcg(&mut st) * n as f64) as i32;
        let mut cluster = Vec::new();
        for cy in (80..h - 80).step_by(150) {
            for cx in (80..w - 80).step_by(150) {
                let (cx, cy) = (cx + below(21) - 10, cy + below(21) - 10);
                let c = circles[below(2) as usize];
                for &(a, b) in c {
                    for (sx, sy) in [(1, 1), (1, -1), (-1, 1), (-1, -1)] {
                        let p = (cx + sx * a, cy + sy * b);
                        if !cluster.contains(&p) {
                            cluster.push(p);
                        }
                    }
                }
                if below(2) == 0 {
                    cluster.push((cx, cy));
                }
            }
        }
        let mut sites: Vec<Point> = cluster
            .iter()
            .map(|&(x, y)| Point::new(x as f64, y as f64))
            .collect();
        // Lattice patches at half-integer sites against the left and the top edge.
        for k in 0..4 {
            let (x0, y0) = (0.0, 300.0 * k as f64 + 40.0);
            let (x1, y1) = (600.0 * k as f64 + 40.0, 0.0);
            for j in 0..10 {
                for i in 0..10 {
                    let (di, dj) = (i as f64 + 0.5, j as f64 + 0.5);
                    sites.push(Point::new(x0 + di, y0 + dj));
                    sites.push(Point::new(x1 + di, y1 + dj));
                }
            }
        }
        for _ in 0..200 {
            sites.push(Point::new(lcg(&mut st) * w as f64, lcg(&mut st) * h as f64));
        }
        assert!(sites.len() > 5_000, "{}", sites.len());
        for tol in [0.0, DEFAULT_EDGE_TOLERANCE] {
            assert_threads_agree(&sites, Rect::new(0.0, 0.0, w as f64, h as f64), tol);
        }
    }
}
