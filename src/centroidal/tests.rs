//! Tests of the density table, the exact integration and the Lloyd driver.

use super::density::*;
use super::integrate::*;
use super::*;
use crate::limits::MAX_DENSITY_SIDE;

#[test]
fn lloyd_output_is_aligned_with_the_input_sites() {
    let (w, h) = (60usize, 40usize);
    let img: Vec<u8> = (0..w * h).map(|k| ((k * 37) % 251) as u8).collect();
    let d = Density::intensity(&img, w, h, w, 1.0).unwrap();
    let dom = d.domain();
    let mut st = 9u64;
    let mut r = || {
        st = st
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (st >> 11) as f64 / (1u64 << 53) as f64
    };
    let sites: Vec<Point> = (0..150)
        .map(|_| {
            Point::new(
                dom.x_min + r() * dom.width(),
                dom.y_min + r() * dom.height(),
            )
        })
        .collect();
    // Three Lloyd steps by hand: site k moves to the centroid of its own cell each time.
    let mut by_hand = sites.clone();
    for _ in 0..3 {
        let t = Tessellation::new(&by_hand, dom).unwrap();
        let m = cell_moments(&t, &d, 1).unwrap();
        by_hand = t
            .input_cells()
            .iter()
            .map(|&c| m[c as usize].centroid)
            .collect();
    }
    let three = centroid_sites(&sites, &d, 3).unwrap();
    for k in 0..sites.len() {
        let e = (three[k] - by_hand[k]).norm2().sqrt();
        assert!(e < 1e-9, "site {k}: {:?} vs {:?}", three[k], by_hand[k]);
    }
}
use crate::error::ErrorKind;
use proptest::prelude::*;

/// A small deterministic generator for test data (xorshift64*).
struct Gen(u64);
impl Gen {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn random_sites(g: &mut Gen, n: usize, w: usize, h: usize) -> Vec<Point> {
    (0..n)
        .map(|_| Point::new(g.unit() * w as f64 - 0.5, g.unit() * h as f64 - 0.5))
        .collect()
}

fn random_image(g: &mut Gen, w: usize, h: usize) -> Vec<u8> {
    (0..w * h).map(|_| (g.next() >> 56) as u8).collect()
}

/// Polygon area and centroid by the textbook shoelace formulas (independent of the code
/// under test).
fn shoelace(poly: &[Point]) -> (f64, Point) {
    let n = poly.len();
    let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for k in 0..n {
        let (p, q) = (poly[k], poly[(k + 1) % n]);
        let c = p.x * q.y - q.x * p.y;
        a += c;
        cx += (p.x + q.x) * c;
        cy += (p.y + q.y) * c;
    }
    (0.5 * a, Point::new(cx / (3.0 * a), cy / (3.0 * a)))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-300)
}

/// The quantised density of pixel `(i, j)` and the table's prefix entries, independent of
/// the integration.
fn table_of(d: &Density) -> &[Entry] {
    match &d.kind {
        Kind::Pixels { table } => table,
        Kind::Uniform => panic!("uniform"),
    }
}

fn random_f32(g: &mut Gen, w: usize, h: usize) -> Vec<f32> {
    (0..w * h)
        .map(|_| match g.next() % 4 {
            0 => 0.0,
            1 => (g.unit() * 1e-3) as f32,
            _ => (g.unit() * 7.3).powi(3) as f32,
        })
        .collect()
}

#[test]
fn density_prefixes_are_the_exact_integer_sums() {
    let mut g = Gen(31);
    let (w, h) = (83, 71); // not a multiple of BAND_ROWS
    let img = random_image(&mut g, w, h);
    let f = random_f32(&mut g, w, h);
    for d in [
        Density::intensity(&img, w, h, w, 3.0).unwrap(),
        Density::inverted_intensity(&img, w, h, w, 0.0).unwrap(),
        Density::from_f32(&f, w, h, w, 0.25).unwrap(),
    ] {
        let t = table_of(&d);
        let s = 1.0 / d.quantum();
        let q = |i: usize, j: usize| -> u128 {
            let v = d.pixel(i, j).unwrap() * s;
            assert_eq!(
                v,
                v.round(),
                "pixel ({i}, {j}) is not a multiple of the quantum"
            );
            v as u128
        };
        let mut total = 0u128;
        for j in 0..h {
            for i in 0..=w {
                let e = t[j * (w + 1) + i];
                let row: u128 = (0..i).map(|k| q(k, j)).sum();
                assert_eq!(e.row as u128, row, "row prefix ({i}, {j})");
                if i < w {
                    let col: u128 = (0..j).map(|l| q(i, l)).sum();
                    assert_eq!(e.col as u128, col, "column prefix ({i}, {j})");
                    total += q(i, j);
                }
            }
        }
        assert_eq!(d.total_mass(), total as f64 / s);
    }
}

#[test]
fn density_quantisation_is_exact_for_bytes_and_bounded_for_floats() {
    let mut g = Gen(37);
    let (w, h) = (40, 300);
    let img = random_image(&mut g, w, h);
    // 8-bit images with an integer floor: exact.
    for floor in [0.0, 1.0, 40.0, 255.0, 300.0] {
        let d = Density::intensity(&img, w, h, w, floor).unwrap();
        assert!(d.quantum() <= 1.0);
        for j in 0..h {
            for i in 0..w {
                assert_eq!(d.pixel(i, j), Some((img[j * w + i] as f64).max(floor)));
            }
        }
    }
    // Fractional floors and floats: within half a quantum, and the quantum is at most
    // max * side / 2^32.
    let f = random_f32(&mut g, w, h);
    type Exact<'a> = Box<dyn Fn(usize) -> f64 + 'a>;
    let cases: Vec<(Density, Exact)> = vec![
        (
            Density::intensity(&img, w, h, w, 0.3).unwrap(),
            Box::new(|k| (img[k] as f64).max(0.3)),
        ),
        (
            Density::from_f32(&f, w, h, w, 0.0).unwrap(),
            Box::new(|k| f[k] as f64),
        ),
        (
            Density::from_f32(&f, w, h, w, 1e-4).unwrap(),
            Box::new(|k| (f[k] as f64).max(1e-4)),
        ),
    ];
    for (d, exact) in cases {
        let max = (0..w * h).map(&exact).fold(0.0, f64::max);
        let side = w.max(h) as f64;
        assert!(d.quantum() <= max * side / 2f64.powi(32) * 2.0 * (1.0 + 1e-12));
        assert!(d.quantum() * (q_max(w.max(h)) as f64) >= max);
        for j in 0..h {
            for i in 0..w {
                let err = (d.pixel(i, j).unwrap() - exact(j * w + i)).abs();
                assert!(
                    err <= 0.5 * d.quantum() * (1.0 + 1e-12),
                    "({i}, {j}): {err}"
                );
            }
        }
    }
    // Huge and tiny scales stay powers of two, and an all-zero density is zero.
    for v in [1e30f32, 3e-38, 1.5e-45] {
        let d = Density::from_f32(&[v; 6], 3, 2, 3, 0.0).unwrap();
        assert_eq!(d.pixel(1, 1), Some(v as f64), "{v}");
        assert_eq!(d.quantum().log2().fract(), 0.0);
    }
    let d = Density::from_f32(&[0.0; 6], 3, 2, 3, 0.0).unwrap();
    assert_eq!((d.total_mass(), d.max_density()), (0.0, 0.0));
}

#[test]
fn density_line_sums_at_the_bound_do_not_overflow() {
    // Every pixel at the largest value: the rows sum to just below 2^32.
    let (w, h) = (4099, 3);
    let d = Density::from_f32(&vec![7.0f32; w * h], w, h, w, 0.0).unwrap();
    let t = table_of(&d);
    let s = 1.0 / d.quantum();
    let q = (7.0 * s) as u64;
    assert!(q <= q_max(w) as u64 && 2 * q > q_max(w) as u64);
    for j in 0..h {
        let total = t[j * (w + 1) + w].row as u64;
        assert_eq!(total, q * w as u64);
        assert!(total <= u32::MAX as u64 && total > u32::MAX as u64 / 2);
    }
    assert_eq!(d.total_mass(), 7.0 * (w * h) as f64);
    // The same along the columns.
    let (w, h) = (2, 5001);
    let d = Density::from_f32(&vec![1.0f32; w * h], w, h, w, 0.0).unwrap();
    let t = table_of(&d);
    let s = 1.0 / d.quantum();
    let last = t[(h - 1) * (w + 1) + 1].col as u64 + s as u64;
    assert_eq!(last, s as u64 * h as u64);
    assert!(last <= u32::MAX as u64);
    // Sides beyond the bound are refused before anything is allocated.
    assert!(check_side(MAX_DENSITY_SIDE, 1).is_ok());
    assert!(q_max(MAX_DENSITY_SIDE) >= 256);
    let e = check_side(1, MAX_DENSITY_SIDE + 1).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::LimitExceeded);
    assert!(e.message().contains("16777215"), "{e}");
}

#[test]
fn density_table_does_not_depend_on_the_thread_count() {
    let mut g = Gen(41);
    let (w, h) = (57, 203);
    let img = random_image(&mut g, w, h);
    let f = random_f32(&mut g, w, h);
    let build = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            (
                Density::intensity(&img, w, h, w, 2.0).unwrap(),
                Density::from_f32(&f, w, h, w, 0.5).unwrap(),
            )
        })
    };
    let (a, b) = (build(1), build(3));
    assert_eq!(table_of(&a.0), table_of(&b.0));
    assert_eq!(table_of(&a.1), table_of(&b.1));
    assert_eq!(a.1.quantum(), b.1.quantum());
}

/// `∫ (1, x, y, x², y²)` over a polygon (shoelace-type closed forms, about the origin).
fn poly_moments(poly: &[Point]) -> [f64; 5] {
    let n = poly.len();
    let mut r = [0.0; 5];
    for k in 0..n {
        let (p, q) = (poly[k], poly[(k + 1) % n]);
        let c = p.x * q.y - q.x * p.y;
        r[0] += c / 2.0;
        r[1] += (p.x + q.x) * c / 6.0;
        r[2] += (p.y + q.y) * c / 6.0;
        r[3] += (p.x * p.x + p.x * q.x + q.x * q.x) * c / 12.0;
        r[4] += (p.y * p.y + p.y * q.y + q.y * q.y) * c / 12.0;
    }
    r
}

/// Sutherland-Hodgman clipping of `poly` to the half-plane `s * (x[axis] - c) <= 0`.
fn clip(poly: &[Point], axis: usize, c: f64, s: f64) -> Vec<Point> {
    let f = |p: &Point| s * (if axis == 0 { p.x } else { p.y } - c);
    let mut out = Vec::new();
    for k in 0..poly.len() {
        let (p, q) = (poly[k], poly[(k + 1) % poly.len()]);
        let (fp, fq) = (f(&p), f(&q));
        if fp <= 0.0 {
            out.push(p);
        }
        if (fp < 0.0 && fq > 0.0) || (fp > 0.0 && fq < 0.0) {
            let t = fp / (fp - fq);
            out.push(Point::new(p.x + t * (q.x - p.x), p.y + t * (q.y - p.y)));
        }
    }
    out
}

/// Moments of `poly` about `z` under `d` by clipping it to every pixel.
fn brute_force(d: &Density, poly: &[Point], z: Point) -> (f64, Point, f64) {
    let rel: Vec<Point> = poly.iter().map(|&p| p - z).collect();
    let mut acc = [0.0; 5];
    for j in 0..d.height() {
        for i in 0..d.width() {
            let (cx, cy) = (i as f64 - z.x, j as f64 - z.y);
            let mut p = clip(&rel, 0, cx + 0.5, 1.0);
            p = clip(&p, 0, cx - 0.5, -1.0);
            p = clip(&p, 1, cy + 0.5, 1.0);
            p = clip(&p, 1, cy - 0.5, -1.0);
            if p.len() < 3 {
                continue;
            }
            let r = d.pixel(i, j).unwrap();
            for (a, m) in acc.iter_mut().zip(poly_moments(&p)) {
                *a += r * m;
            }
        }
    }
    let c = Point::new(z.x + acc[1] / acc[0], z.y + acc[2] / acc[0]);
    (acc[0], c, acc[3] + acc[4])
}

#[test]
fn density_moments_match_brute_force_clipping() {
    let mut g = Gen(43);
    for case in 0..6 {
        let (w, h) = (13 + 7 * case, 29 - 3 * case);
        let img = random_image(&mut g, w, h);
        let f = random_f32(&mut g, w, h);
        let d = match case % 3 {
            0 => Density::intensity(&img, w, h, w, 1.0).unwrap(),
            1 => Density::inverted_intensity(&img, w, h, w, 0.0).unwrap(),
            _ => Density::from_f32(&f, w, h, w, 0.5).unwrap(),
        };
        let sites = random_sites(&mut g, 5 + 3 * case, w, h);
        let t = Tessellation::new(&sites, d.domain()).unwrap();
        let ms = cell_moments(&t, &d, 1).unwrap();
        for (c, cell) in t.cells().enumerate() {
            let (m, cen, e) = brute_force(&d, cell.vertices, cell.site);
            let got = &ms[c];
            assert!(
                rel(got.mass, m) < 1e-11,
                "case {case} cell {c}: {} vs {m}",
                got.mass
            );
            assert!(
                (got.centroid - cen).norm2().sqrt() < 1e-9,
                "case {case} cell {c}: {:?} vs {cen:?}",
                got.centroid
            );
            assert!(
                rel(got.energy, e) < 1e-9,
                "case {case} cell {c}: {} vs {e}",
                got.energy
            );
            // The single-polygon path agrees with the shared-edge one.
            let one = d.polygon_moments(cell.vertices, cell.site);
            assert!(rel(one.mass, got.mass) < 1e-12);
            assert!(rel(one.energy, got.energy) < 1e-10);
        }
        // A polygon with horizontal and vertical edges on grid lines and through corners.
        let poly = [
            Point::new(0.5, 1.5),
            Point::new(4.5, 1.5),
            Point::new(4.5, 3.0),
            Point::new(2.5, 5.5),
            Point::new(0.5, 4.5),
        ];
        let z = Point::new(2.0, 3.0);
        let (m, cen, e) = brute_force(&d, &poly, z);
        let got = d.polygon_moments(&poly, z);
        assert!(rel(got.mass, m) < 1e-12, "{} vs {m}", got.mass);
        assert!((got.centroid - cen).norm2().sqrt() < 1e-10);
        assert!(rel(got.energy, e) < 1e-10, "{} vs {e}", got.energy);
    }
}

#[test]
fn uniform_mass_and_centroid_are_the_polygon_area_and_centroid() {
    let mut g = Gen(7);
    let (w, h) = (53, 31);
    let sites = random_sites(&mut g, 40, w, h);
    let t = Tessellation::new(&sites, Rect::for_image(w, h)).unwrap();
    let ones = vec![1.0f32; w * h];
    let uni = Density::uniform(w, h).unwrap();
    let pix = Density::from_f32(&ones, w, h, w, 0.0).unwrap();
    let mu = cell_moments(&t, &uni, 1).unwrap();
    let mp = cell_moments(&t, &pix, 1).unwrap();
    for (c, cell) in t.cells().enumerate() {
        let (a, cen) = shoelace(cell.vertices);
        for m in [&mu[c], &mp[c]] {
            assert!(
                rel(m.mass, cell.area) < 1e-12,
                "cell {c}: {} vs {}",
                m.mass,
                cell.area
            );
            assert!(rel(m.mass, a) < 1e-12);
            assert!(
                rel(m.centroid.x, cen.x) < 1e-12,
                "{:?} vs {cen:?}",
                m.centroid
            );
            assert!(
                rel(m.centroid.y, cen.y) < 1e-12,
                "{:?} vs {cen:?}",
                m.centroid
            );
        }
        assert!(
            rel(mu[c].energy, mp[c].energy) < 1e-9,
            "{} vs {}",
            mu[c].energy,
            mp[c].energy
        );
    }
}

#[test]
fn pixel_masses_sum_to_the_pixel_sum() {
    let mut g = Gen(11);
    let (w, h) = (61, 47);
    let img = random_image(&mut g, w, h);
    let sum: f64 = img.iter().map(|&v| v as f64).sum();
    let d = Density::intensity(&img, w, h, w, 0.0).unwrap();
    assert_eq!(d.total_mass(), sum);
    // Random sites, and a lattice whose vertices fall on pixel boundaries and corners.
    let mut lattice = Vec::new();
    for j in 0..6 {
        for i in 0..8 {
            lattice.push(Point::new(i as f64 * 7.5 + 0.5, j as f64 * 8.0));
        }
    }
    for sites in [random_sites(&mut g, 200, w, h), lattice] {
        let t = Tessellation::new(&sites, d.domain()).unwrap();
        let total: f64 = cell_moments(&t, &d, 0)
            .unwrap()
            .iter()
            .map(|m| m.mass)
            .sum();
        assert!(rel(total, sum) < 1e-12, "{total} vs {sum}");
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let mut g = Gen(13);
    let (w, h) = (70, 50);
    let img = random_image(&mut g, w, h);
    let d = Density::intensity(&img, w, h, w, 1.0).unwrap();
    let sites = random_sites(&mut g, 300, w, h);
    let t = Tessellation::new(&sites, d.domain()).unwrap();
    let a = cell_moments(&t, &d, 1).unwrap();
    assert_eq!(a, cell_moments(&t, &d, 2).unwrap());
    assert_eq!(a, cell_moments(&t, &d, 0).unwrap());
    let o = |threads| LloydOptions {
        max_iterations: 3,
        tolerance: 0.0,
        threads,
    };
    assert_eq!(
        lloyd(&sites, &d, &o(1)).unwrap(),
        lloyd(&sites, &d, &o(2)).unwrap()
    );
}

/// The AVX2 build of the edge pass (the two-lane walk) gives the portable build's bits:
/// random sites, and lattice sites whose edges run along the pixel grid lines and through
/// grid corners (the crossing ties `tx == ty`), on square and elongated images.
#[test]
fn edge_pass_is_the_same_bits_with_and_without_avx2() {
    let mut g = Gen(29);
    for (w, h, kind) in [
        (90, 70, 0),
        (7, 300, 0),
        (40, 30, 1),
        (64, 48, 2),
        (33, 5, 2),
    ] {
        let img = random_image(&mut g, w, h);
        let d = Density::intensity(&img, w, h, w, 1.0).unwrap();
        let Kind::Pixels { table } = &d.kind else {
            panic!("a pixel density")
        };
        let tv = d.view(table);
        let grid = |step: usize, keep: &dyn Fn(usize, usize) -> bool, off: f64| {
            let mut v: Vec<Point> = (0..h)
                .step_by(step)
                .flat_map(|j| (0..w).step_by(step).map(move |i| (i, j)))
                .filter(|&(i, j)| keep(i, j))
                .map(|(i, j)| Point::new(i as f64 + off, j as f64 + off))
                .collect();
            v.push(Point::new(w as f64 * 0.37, h as f64 * 0.61));
            v
        };
        let sites = match kind {
            // One site per pixel centre: the cells are the pixels, every edge lies on a
            // grid line and ends at grid corners.
            1 => grid(1, &|_, _| true, 0.0),
            // A checkerboard lattice of spacing 3 shifted to the grid corners: diamond
            // cells whose diagonal edges pass through grid corners (the crossing ties
            // `tx == ty`).
            2 => grid(3, &|i, j| (i / 3 + j / 3) % 2 == 0, 0.5),
            _ => random_sites(&mut g, 400, w, h),
        };
        let t = Tessellation::new(&sites, d.domain()).unwrap();
        let offs = t.offsets();
        let cell_of_slot: Vec<u32> = (0..t.cell_count())
            .flat_map(|c| (offs[c]..offs[c + 1]).map(move |_| c as u32))
            .collect();
        let pass = EdgePass {
            tv: &tv,
            verts: t.vertices(),
            offs,
            labels: t.edge_labels(),
            cell_of_slot: &cell_of_slot,
            // The rows' requests do not change the results; the small tables skip them.
            prefetch: true,
        };
        let n = t.vertices().len();
        let (mut a, mut b) = (vec![Acc::default(); n], vec![Acc::default(); n]);
        pass.run(0, &mut a);
        pass.run_portable(0, &mut b);
        let bits = |v: &[Acc]| -> Vec<[u64; 6]> {
            v.iter()
                .map(|x| [x.m, x.mx, x.my, x.mxx, x.myy, x.scale].map(f64::to_bits))
                .collect()
        };
        assert_eq!(bits(&a), bits(&b), "{w}x{h}");
        assert!(a.iter().any(|x| x.m != 0.0));
        // Each vector build the CPU can run, not only the one `run` picks.
        #[cfg(target_arch = "x86_64")]
        {
            let mut c = vec![Acc::default(); n];
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2.
                unsafe { pass.run_avx2(0, &mut c) };
                assert_eq!(bits(&c), bits(&b), "{w}x{h}, AVX2");
            }
            if std::is_x86_feature_detected!("avx2")
                && std::is_x86_feature_detected!("avx512f")
                && std::is_x86_feature_detected!("avx512vl")
            {
                c.fill(Acc::default());
                // SAFETY: the CPU has AVX2, AVX-512F and AVX-512VL.
                unsafe { pass.run_avx512(0, &mut c) };
                assert_eq!(bits(&c), bits(&b), "{w}x{h}, AVX-512VL");
            }
        }
    }
}

#[test]
fn whole_domain_cell_has_the_closed_form_moments() {
    let mut g = Gen(3);
    let (w, h) = (9, 6);
    let img = random_image(&mut g, w, h);
    let stride = 11;
    let mut buf = vec![0u8; stride * h];
    for j in 0..h {
        buf[j * stride..j * stride + w].copy_from_slice(&img[j * w..(j + 1) * w]);
    }
    let d = Density::inverted_intensity(&buf, w, h, stride, 40.0).unwrap();
    let z = Point::new(2.25, 3.5);
    let t = Tessellation::new(&[z], d.domain()).unwrap();
    let m = cell_moments(&t, &d, 1).unwrap()[0];
    let (mut m0, mut mx, mut my, mut e) = (0.0, 0.0, 0.0, 0.0);
    for j in 0..h {
        for i in 0..w {
            let r = (255.0 - img[j * w + i] as f64).max(40.0);
            assert_eq!(d.pixel(i, j), Some(r));
            let (x, y) = (i as f64, j as f64);
            m0 += r;
            mx += r * x;
            my += r * y;
            e += r * ((x - z.x).powi(2) + (y - z.y).powi(2) + 1.0 / 6.0);
        }
    }
    assert!(rel(m.mass, m0) < 1e-13);
    assert!(rel(m.centroid.x, mx / m0) < 1e-13);
    assert!(rel(m.centroid.y, my / m0) < 1e-13);
    assert!(rel(m.energy, e) < 1e-12, "{} vs {e}", m.energy);
}

#[test]
fn triangle_inside_one_pixel() {
    let img = [0u8, 0, 0, 0, 200, 0, 0, 0, 0];
    let d = Density::intensity(&img, 3, 3, 3, 0.0).unwrap();
    let tri = [
        Point::new(0.6, 0.7),
        Point::new(1.4, 0.8),
        Point::new(1.0, 1.45),
    ];
    let m = d.polygon_moments(&tri, Point::new(1.0, 1.0));
    let (a, c) = shoelace(&tri);
    assert!(rel(m.mass, 200.0 * a) < 1e-13);
    assert!((m.centroid.x - c.x).abs() < 1e-13 && (m.centroid.y - c.y).abs() < 1e-13);
    // A triangle over zero-density pixels has zero mass and keeps its site.
    let tri0 = [
        Point::new(1.6, 1.7),
        Point::new(2.4, 1.8),
        Point::new(2.0, 2.45),
    ];
    let z = Point::new(2.0, 2.0);
    let m0 = d.polygon_moments(&tri0, z);
    assert_eq!((m0.mass, m0.centroid, m0.energy), (0.0, z, 0.0));
}

#[test]
fn agrees_with_brute_force_supersampling() {
    let mut g = Gen(5);
    let (w, h) = (12, 9);
    let img = random_image(&mut g, w, h);
    let d = Density::intensity(&img, w, h, w, 0.0).unwrap();
    let sites = random_sites(&mut g, 7, w, h);
    let t = Tessellation::new(&sites, d.domain()).unwrap();
    let exact = cell_moments(&t, &d, 1).unwrap();
    let n = 64; // samples per pixel side
    let k = t.cell_count();
    let (mut m, mut mx, mut my) = (vec![0.0; k], vec![0.0; k], vec![0.0; k]);
    let da = 1.0 / (n * n) as f64;
    for j in 0..h {
        for i in 0..w {
            let r = img[j * w + i] as f64;
            for b in 0..n {
                for a in 0..n {
                    let x = i as f64 - 0.5 + (a as f64 + 0.5) / n as f64;
                    let y = j as f64 - 0.5 + (b as f64 + 0.5) / n as f64;
                    let p = Point::new(x, y);
                    let c = (0..k)
                        .min_by(|&u, &v| {
                            let du = (t.sites()[u] - p).norm2();
                            let dv = (t.sites()[v] - p).norm2();
                            du.partial_cmp(&dv).unwrap()
                        })
                        .unwrap();
                    m[c] += r * da;
                    mx[c] += r * x * da;
                    my[c] += r * y * da;
                }
            }
        }
    }
    for c in 0..k {
        let cell = t.cell(c).unwrap();
        // Misassigned samples lie within a sample diagonal of the cell boundary.
        let bound = 255.0 * cell.perimeter * std::f64::consts::SQRT_2 / n as f64;
        assert!(
            (exact[c].mass - m[c]).abs() < bound,
            "cell {c}: {} vs {}",
            exact[c].mass,
            m[c]
        );
        let span = (w + h) as f64;
        assert!((exact[c].mass * exact[c].centroid.x - mx[c]).abs() < bound * span);
        assert!((exact[c].mass * exact[c].centroid.y - my[c]).abs() < bound * span);
    }
    // The estimate is much tighter than the bound in practice: check the total error.
    let err: f64 = (0..k).map(|c| (exact[c].mass - m[c]).abs()).sum();
    assert!(err < 0.01 * d.total_mass(), "total mass error {err}");
}

#[test]
fn zero_mass_cell_keeps_its_site() {
    // Left half black, right half white, no floor.
    let (w, h) = (20, 10);
    let img: Vec<u8> = (0..w * h)
        .map(|p| if p % w < 10 { 0 } else { 255 })
        .collect();
    let d = Density::intensity(&img, w, h, w, 0.0).unwrap();
    let sites = [
        Point::new(2.0, 2.0),
        Point::new(2.0, 7.0),
        Point::new(15.0, 5.0),
    ];
    let r = lloyd(
        &sites,
        &d,
        &LloydOptions {
            max_iterations: 1,
            tolerance: 0.0,
            threads: 1,
        },
    )
    .unwrap();
    assert_eq!(r.sites[0], sites[0]);
    assert_eq!(r.sites[1], sites[1]);
    assert_ne!(r.sites[2], sites[2]);
    // With a floor the black cells move.
    let d = Density::intensity(&img, w, h, w, 10.0).unwrap();
    let r = lloyd(
        &sites,
        &d,
        &LloydOptions {
            max_iterations: 1,
            tolerance: 0.0,
            threads: 1,
        },
    )
    .unwrap();
    assert_ne!(r.sites[0], sites[0]);
}

#[test]
fn bad_input_is_rejected() {
    assert_eq!(
        Density::uniform(0, 5).unwrap_err().kind(),
        ErrorKind::InvalidArgument
    );
    assert_eq!(
        Density::intensity(&[], 0, 0, 0, 0.0).unwrap_err().kind(),
        ErrorKind::InvalidArgument
    );
    assert_eq!(
        Density::intensity(&[1, 2, 3], 2, 2, 2, 0.0)
            .unwrap_err()
            .kind(),
        ErrorKind::BufferTooSmall
    );
    assert_eq!(
        Density::intensity(&[1, 2, 3, 4], 2, 2, 1, 0.0)
            .unwrap_err()
            .kind(),
        ErrorKind::InvalidArgument
    );
    assert_eq!(
        Density::intensity(&[1; 4], 2, 2, 2, -1.0)
            .unwrap_err()
            .kind(),
        ErrorKind::InvalidArgument
    );
    assert_eq!(
        Density::intensity(&[1; 4], 2, 2, 2, f64::NAN)
            .unwrap_err()
            .kind(),
        ErrorKind::NonFinite
    );
    let e = Density::from_f32(&[1.0, -2.0, 0.0, 1.0], 2, 2, 2, 0.0).unwrap_err();
    assert!(e.message().contains("(1, 0)"), "{e}");
    assert_eq!(
        Density::from_f32(&[f32::NAN; 4], 2, 2, 2, 0.0)
            .unwrap_err()
            .kind(),
        ErrorKind::NonFinite
    );
    let d = Density::uniform(4, 4).unwrap();
    let t = Tessellation::new(&[Point::new(1.0, 1.0)], Rect::for_image(5, 4)).unwrap();
    assert!(cell_moments(&t, &d, 1)
        .unwrap_err()
        .message()
        .contains("domain"));
    let o = LloydOptions {
        max_iterations: 0,
        ..Default::default()
    };
    assert!(lloyd(&[Point::new(1.0, 1.0)], &d, &o).is_err());
    let o = LloydOptions {
        tolerance: -1.0,
        ..Default::default()
    };
    assert!(lloyd(&[Point::new(1.0, 1.0)], &d, &o).is_err());
    assert!(centroid_sites(&[Point::new(1.0, 1.0)], &d, 0).is_err());
    assert_eq!(
        lloyd(&[Point::new(9.0, 1.0)], &d, &LloydOptions::default())
            .unwrap_err()
            .kind(),
        ErrorKind::OutsideDomain
    );
}

#[test]
fn converged_sites_are_within_tolerance_of_their_centroids() {
    let mut g = Gen(21);
    let (w, h) = (40, 30);
    let img = random_image(&mut g, w, h);
    let d = Density::intensity(&img, w, h, w, 5.0).unwrap();
    let sites = random_sites(&mut g, 25, w, h);
    let tol = 1e-3;
    let r = lloyd(
        &sites,
        &d,
        &LloydOptions {
            max_iterations: 5000,
            tolerance: tol,
            threads: 1,
        },
    )
    .unwrap();
    assert!(r.converged, "{} steps", r.steps.len());
    assert!(r.steps.last().unwrap().max_move < tol);
    let t = Tessellation::new(&r.sites, d.domain()).unwrap();
    for (m, s) in cell_moments(&t, &d, 1).unwrap().iter().zip(t.sites()) {
        assert!(
            (m.centroid - *s).norm2().sqrt() < tol,
            "{:?} vs {s:?}",
            m.centroid
        );
    }
    // Duplicates merge and the order of first appearance is kept.
    let dup = [sites[3], sites[1], sites[3]];
    let c = centroid_sites(&dup, &d, 1).unwrap();
    assert_eq!(c.len(), 2);
    let t = Tessellation::new(&dup[..2], d.domain()).unwrap();
    let m = cell_moments(&t, &d, 1).unwrap();
    assert_eq!(c, vec![m[0].centroid, m[1].centroid]);
}

#[test]
fn uniform_lloyd_converges_to_hexagons() {
    let mut g = Gen(99);
    let (w, h) = (160, 160);
    let d = Density::uniform(w, h).unwrap();
    let sites = random_sites(&mut g, 200, w, h);
    let q0 = Tessellation::new(&sites, d.domain())
        .unwrap()
        .mean_quality();
    let r = lloyd(
        &sites,
        &d,
        &LloydOptions {
            max_iterations: 400,
            tolerance: 1e-3,
            threads: 0,
        },
    )
    .unwrap();
    let t = Tessellation::new(&r.sites, d.domain()).unwrap();
    let interior: Vec<_> = t.cells().filter(|c| !c.on_border).collect();
    let hex = interior.iter().filter(|c| c.vertices.len() == 6).count();
    let frac = hex as f64 / interior.len() as f64;
    let q = t.mean_quality();
    println!(
        "uniform Lloyd {w}x{h}, 200 random sites: q_all {q0:.4} -> {q:.4} after {} iterations (converged: {}), interior hexagons {hex}/{} = {frac:.3}",
        r.steps.len(),
        r.converged,
        interior.len()
    );
    assert!(q > 0.9, "q_all {q}");
    assert!(frac > 0.6, "hexagon fraction {frac}");
    assert!(r
        .steps
        .windows(2)
        .all(|s| s[1].energy <= s[0].energy * (1.0 + 1e-12)));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
    #[test]
    fn energy_never_rises(seed in any::<u64>(), w in 2usize..28, h in 2usize..28,
                          n in 1usize..30, floor in prop_oneof![Just(0.0), 0.0f64..50.0],
                          kind in 0u8..3) {
        let mut g = Gen(seed | 1);
        let img = random_image(&mut g, w, h);
        let d = match kind {
            0 => Density::intensity(&img, w, h, w, floor).unwrap(),
            1 => Density::inverted_intensity(&img, w, h, w, floor).unwrap(),
            _ => {
                let f: Vec<f32> = img.iter().map(|&v| (v as f32 / 17.0).powi(3)).collect();
                Density::from_f32(&f, w, h, w, floor).unwrap()
            }
        };
        let sites = random_sites(&mut g, n, w, h);
        let r = lloyd(&sites, &d, &LloydOptions { max_iterations: 12, tolerance: 0.0, threads: 1 }).unwrap();
        for s in r.steps.windows(2) {
            prop_assert!(s[1].energy <= s[0].energy * (1.0 + 1e-10) + 1e-9,
                "energy rose: {} -> {}", s[0].energy, s[1].energy);
        }
    }
}
