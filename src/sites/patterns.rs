//! Baseline site patterns of the related work: uniform random, square grid, hexagonal lattice,
//! jittered grid and Poisson-disk (Bridson) samples, all inside a domain rectangle.
//!
//! # Reproducibility
//!
//! Random patterns draw from [`SplitMix64`] (Steele, Lea & Flood 2014, the generator that seeds
//! `java.util.SplittableRandom`), implemented here so that the stream is fixed forever and does
//! not depend on another crate's versioning. The patterns use only IEEE-754 additions,
//! multiplications, divisions and comparisons (no `sin`/`cos`/`sqrt` of random values, whose
//! last bit may differ between C libraries), so the same seed gives bit-identical sites on every
//! platform.

use crate::error::{Error, Result};
use crate::geometry::{Point, Rect};
use crate::tessellation::MAX_SITES;

/// The SplitMix64 pseudo-random generator: a 64-bit state advanced by the golden-ratio
/// increment `0x9e3779b97f4a7c15` and output through a 64-bit finaliser.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator with the given seed (any value, including 0).
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// A uniform value in `[0, 1)` with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform value in `[lo, hi]` (`lo <= hi`).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        (lo + (hi - lo) * self.next_f64()).clamp(lo, hi)
    }
}

fn check_domain(domain: &Rect) -> Result<()> {
    domain.validate()
}

fn check_count(n: f64, what: &str) -> Result<usize> {
    if n.is_nan() || n > MAX_SITES as f64 {
        return Err(Error::overflow(format!(
            "{what}: about {n:.3e} sites exceed the maximum of {MAX_SITES}"
        )));
    }
    let n = n as usize;
    crate::limits::check_count(n, std::mem::size_of::<Point>() as u64, what)?;
    Ok(n)
}

fn check_spacing(spacing: f64, what: &str) -> Result<()> {
    if !spacing.is_finite() {
        return Err(Error::non_finite(format!(
            "{what} is {spacing}, not finite"
        )));
    }
    if spacing <= 0.0 {
        return Err(Error::invalid(format!(
            "{what} must be positive, got {spacing}"
        )));
    }
    Ok(())
}

/// `n` sites drawn uniformly and independently in `domain` from the seed `seed` (x then y
/// from one [`SplitMix64`] stream).
///
/// Errors: `n == 0` or above the site limit, an invalid domain.
pub fn uniform_random(domain: Rect, n: usize, seed: u64) -> Result<Vec<Point>> {
    check_domain(&domain)?;
    if n == 0 {
        return Err(Error::invalid(
            "uniform random sites: the count must be positive",
        ));
    }
    check_count(n as f64, "uniform random sites")?;
    let mut rng = SplitMix64::new(seed);
    let mut out = crate::limits::try_with_capacity(n, "uniform random sites")?;
    out.extend((0..n).map(|_| {
        let x = rng.uniform(domain.x_min, domain.x_max);
        let y = rng.uniform(domain.y_min, domain.y_max);
        Point::new(x, y)
    }));
    Ok(out)
}

/// Number of lattice points with spacing `s` on a side of length `len`, and the margin that
/// centres them.
fn axis(len: f64, s: f64) -> (usize, f64) {
    let n = ((len / s).floor() as usize).max(1);
    let span = (n - 1) as f64 * s;
    let n = if span > len { 1 } else { n };
    let margin = (len - (n - 1) as f64 * s) * 0.5;
    (n, margin)
}

/// A square grid with spacing `spacing`, centred in `domain`: `floor(W / s) x floor(H / s)`
/// sites (at least one per axis) in row-major order.
///
/// Errors: a non-positive or non-finite spacing, too many sites, an invalid domain.
pub fn square_grid(domain: Rect, spacing: f64) -> Result<Vec<Point>> {
    check_domain(&domain)?;
    check_spacing(spacing, "grid spacing")?;
    let (w, h) = (domain.width(), domain.height());
    check_count(
        (w / spacing).floor().max(1.0) * (h / spacing).floor().max(1.0),
        "square grid",
    )?;
    let (nx, mx) = axis(w, spacing);
    let (ny, my) = axis(h, spacing);
    let mut out = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        let y = (domain.y_min + my + j as f64 * spacing).clamp(domain.y_min, domain.y_max);
        for i in 0..nx {
            let x = (domain.x_min + mx + i as f64 * spacing).clamp(domain.x_min, domain.x_max);
            out.push(Point::new(x, y));
        }
    }
    Ok(out)
}

/// A hexagonal (triangular) lattice with nearest-neighbour distance `spacing`: rows
/// `spacing * sqrt(3) / 2` apart, every odd row shifted by `spacing / 2`, centred in `domain`.
/// Its Voronoi cells away from the border are regular hexagons.
///
/// Errors: a non-positive or non-finite spacing, too many sites, an invalid domain.
pub fn hexagonal_lattice(domain: Rect, spacing: f64) -> Result<Vec<Point>> {
    check_domain(&domain)?;
    check_spacing(spacing, "lattice spacing")?;
    let (w, h) = (domain.width(), domain.height());
    let dy = spacing * (3.0f64.sqrt() * 0.5);
    check_count(
        ((w / spacing).floor() + 1.0) * ((h / dy).floor() + 1.0),
        "hexagonal lattice",
    )?;
    let (ny, my) = axis(h, dy);
    // Columns: even rows at x0 + i s, odd rows at x0 + s/2 + i s; centre the union.
    let (nx, mx) = if w >= 1.5 * spacing {
        let n = ((w - 0.5 * spacing) / spacing).floor() as usize + 1;
        (n, (w - ((n - 1) as f64 * spacing + 0.5 * spacing)) * 0.5)
    } else {
        (1, 0.5 * w)
    };
    let mut out = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        let y = (domain.y_min + my + j as f64 * dy).clamp(domain.y_min, domain.y_max);
        let shift = if j % 2 == 1 && nx > 1 {
            0.5 * spacing
        } else {
            0.0
        };
        for i in 0..nx {
            let x = domain.x_min + mx + shift + i as f64 * spacing;
            out.push(Point::new(x.clamp(domain.x_min, domain.x_max), y));
        }
    }
    Ok(out)
}

/// A jittered grid: the domain is split into `ceil(W / s) x ceil(H / s)` equal cells and each
/// gets one site at its centre displaced by `jitter * (u - 1/2)` cell sizes per axis, `u`
/// uniform in `[0, 1)`; `jitter = 0` is the cell-centred grid, `jitter = 1` a stratified
/// sample. Row-major order.
///
/// Errors: a non-positive spacing, `jitter` outside `[0, 1]`, too many sites, an invalid domain.
pub fn jittered_grid(domain: Rect, spacing: f64, jitter: f64, seed: u64) -> Result<Vec<Point>> {
    check_domain(&domain)?;
    check_spacing(spacing, "grid spacing")?;
    if !(0.0..=1.0).contains(&jitter) {
        return Err(Error::invalid(format!(
            "jitter must be in [0, 1], got {jitter}"
        )));
    }
    let (w, h) = (domain.width(), domain.height());
    let nx = check_count((w / spacing).ceil().max(1.0), "jittered grid")?;
    let ny = check_count((h / spacing).ceil().max(1.0), "jittered grid")?;
    check_count(nx as f64 * ny as f64, "jittered grid")?;
    let (cw, ch) = (w / nx as f64, h / ny as f64);
    let mut rng = SplitMix64::new(seed);
    let mut out = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            let ox = jitter * (rng.next_f64() - 0.5);
            let oy = jitter * (rng.next_f64() - 0.5);
            let x = domain.x_min + (i as f64 + 0.5 + ox) * cw;
            let y = domain.y_min + (j as f64 + 0.5 + oy) * ch;
            out.push(Point::new(
                x.clamp(domain.x_min, domain.x_max),
                y.clamp(domain.y_min, domain.y_max),
            ));
        }
    }
    Ok(out)
}

/// Poisson-disk samples (Bridson 2007): sites at least `radius` apart, added around active
/// samples until none can take another within `radius..2 radius` after `attempts` tries
/// (Bridson uses 30). Candidates are drawn by rejection in the square around the active sample
/// (no trigonometry, so the result is reproducible bit for bit); the first sample is uniform in
/// the domain. The output is in insertion order.
///
/// `attempts` is 1 to [`crate::limits::MAX_POISSON_ATTEMPTS`] (10000); the background grid of
/// `ceil(W sqrt2 / r) x ceil(H sqrt2 / r)` cells and the sites (24 bytes a cell in all) must fit
/// the memory limit ([`crate::limits`]), which bounds the time too (at most `attempts`
/// candidates per site).
///
/// Errors: a non-positive or non-finite radius, `attempts` out of range, a radius so small that the
/// sample would exceed the site limit, an invalid domain.
pub fn poisson_disk(domain: Rect, radius: f64, attempts: usize, seed: u64) -> Result<Vec<Point>> {
    check_domain(&domain)?;
    check_spacing(radius, "Poisson-disk radius")?;
    if attempts == 0 || attempts > crate::limits::MAX_POISSON_ATTEMPTS {
        return Err(Error::invalid(format!(
            "Poisson-disk: attempts is {attempts}, expected 1 to {}",
            crate::limits::MAX_POISSON_ATTEMPTS
        )));
    }
    let (w, h) = (domain.width(), domain.height());
    let cs = radius / std::f64::consts::SQRT_2;
    let gx = (w / cs).ceil().max(1.0);
    let gy = (h / cs).ceil().max(1.0);
    check_count(gx * gy, "Poisson-disk background grid")?;
    let (gx, gy) = (gx as usize, gy as usize);
    // The grid (4 bytes a cell) and at most one site per cell (16 bytes, 4 in the active list).
    crate::limits::check_count(gx * gy, 24, "the Poisson-disk background grid and sites")?;
    let mut grid = crate::limits::try_vec(gx * gy, u32::MAX, "Poisson-disk background grid")?;
    let cell_of = |p: Point| -> (usize, usize) {
        let i = (((p.x - domain.x_min) / cs) as usize).min(gx - 1);
        let j = (((p.y - domain.y_min) / cs) as usize).min(gy - 1);
        (i, j)
    };
    let r2 = radius * radius;
    let mut rng = SplitMix64::new(seed);
    let mut pts: Vec<Point> = Vec::new();
    let mut active: Vec<u32> = Vec::new();
    let first = Point::new(
        rng.uniform(domain.x_min, domain.x_max),
        rng.uniform(domain.y_min, domain.y_max),
    );
    let (i, j) = cell_of(first);
    grid[j * gx + i] = 0;
    pts.push(first);
    active.push(0);
    while !active.is_empty() {
        let k = (rng.next_u64() % active.len() as u64) as usize;
        let c = pts[active[k] as usize];
        let mut placed = false;
        let mut tries = 0;
        while tries < attempts {
            let dx = (rng.next_f64() * 4.0 - 2.0) * radius;
            let dy = (rng.next_f64() * 4.0 - 2.0) * radius;
            let d2 = dx * dx + dy * dy;
            if !(r2..=4.0 * r2).contains(&d2) {
                continue; // rejection: not an attempt yet
            }
            tries += 1;
            let p = Point::new(c.x + dx, c.y + dy);
            if !domain.contains(p) {
                continue;
            }
            let (pi, pj) = cell_of(p);
            let mut ok = true;
            'near: for qj in pj.saturating_sub(2)..(pj + 3).min(gy) {
                for qi in pi.saturating_sub(2)..(pi + 3).min(gx) {
                    let g = grid[qj * gx + qi];
                    if g != u32::MAX && (pts[g as usize] - p).norm2() < r2 {
                        ok = false;
                        break 'near;
                    }
                }
            }
            if ok {
                grid[pj * gx + pi] = pts.len() as u32;
                active.push(pts.len() as u32);
                pts.push(p);
                placed = true;
                break;
            }
        }
        if !placed {
            active.swap_remove(k);
        }
    }
    Ok(pts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::ErrorKind;

    fn dom() -> Rect {
        Rect::for_image(181, 241)
    }

    fn inside(pts: &[Point], d: Rect) -> bool {
        pts.iter().all(|&p| d.contains(p))
    }

    #[test]
    fn splitmix_reference_values() {
        // Reference outputs of SplitMix64 seeded with 1234567 (from the published C code).
        let mut r = SplitMix64::new(1234567);
        let v: Vec<u64> = (0..3).map(|_| r.next_u64()).collect();
        assert_eq!(
            v,
            vec![
                6457827717110365317,
                3203168211198807973,
                9817491932198370423
            ]
        );
    }

    #[test]
    fn uniform_random_is_reproducible_and_inside() {
        let a = uniform_random(dom(), 500, 42).unwrap();
        assert_eq!(a.len(), 500);
        assert_eq!(a, uniform_random(dom(), 500, 42).unwrap());
        assert_ne!(a, uniform_random(dom(), 500, 43).unwrap());
        assert!(inside(&a, dom()));
        // Roughly uniform: each half holds about half the sites.
        let left = a.iter().filter(|p| p.x < 90.0).count();
        assert!((200..300).contains(&left), "{left}");
        assert_eq!(
            uniform_random(dom(), 0, 1).unwrap_err().kind(),
            ErrorKind::InvalidArgument
        );
    }

    #[test]
    fn grids_have_the_expected_counts() {
        let g = square_grid(dom(), 10.0).unwrap();
        assert_eq!(g.len(), 18 * 24);
        assert!(inside(&g, dom()));
        assert_eq!(g[1].x - g[0].x, 10.0);
        // Centred: equal margins.
        let d = dom();
        let (x0, x1) = (g[0].x - d.x_min, d.x_max - g[17].x);
        assert!((x0 - x1).abs() < 1e-12);
        assert_eq!(
            square_grid(Rect::for_image(3, 3), 10.0).unwrap(),
            vec![Point::new(1.0, 1.0)]
        );
        let h = hexagonal_lattice(dom(), 10.0).unwrap();
        assert!(inside(&h, dom()));
        let rows = (241.0 / (10.0 * 3f64.sqrt() / 2.0)).floor() as usize;
        assert_eq!(h.len(), rows * 18);
        // Nearest-neighbour distance is the spacing everywhere.
        for (k, p) in h.iter().enumerate() {
            let nn = h
                .iter()
                .enumerate()
                .filter(|&(m, _)| m != k)
                .map(|(_, q)| (*q - *p).norm2().sqrt())
                .fold(f64::INFINITY, f64::min);
            assert!((nn - 10.0).abs() < 1e-9, "{nn}");
        }
        let j = jittered_grid(dom(), 10.0, 1.0, 5).unwrap();
        assert_eq!(j.len(), 19 * 25);
        assert!(inside(&j, dom()));
        assert_eq!(j, jittered_grid(dom(), 10.0, 1.0, 5).unwrap());
        let j0 = jittered_grid(dom(), 10.0, 0.0, 5).unwrap();
        assert_eq!(
            j0[0],
            Point::new(-0.5 + 181.0 / 19.0 / 2.0, -0.5 + 241.0 / 25.0 / 2.0)
        );
        for bad in [0.0, -1.0] {
            assert_eq!(
                square_grid(dom(), bad).unwrap_err().kind(),
                ErrorKind::InvalidArgument
            );
            assert_eq!(
                hexagonal_lattice(dom(), bad).unwrap_err().kind(),
                ErrorKind::InvalidArgument
            );
            assert_eq!(
                jittered_grid(dom(), bad, 0.5, 1).unwrap_err().kind(),
                ErrorKind::InvalidArgument
            );
        }
        assert_eq!(
            square_grid(dom(), f64::NAN).unwrap_err().kind(),
            ErrorKind::NonFinite
        );
        assert!(jittered_grid(dom(), 5.0, 1.5, 1).is_err());
        assert_eq!(
            square_grid(dom(), 1e-9).unwrap_err().kind(),
            ErrorKind::Overflow
        );
    }

    #[test]
    fn poisson_disk_respects_the_radius_and_fills_the_domain() {
        let r = 6.0;
        let p = poisson_disk(dom(), r, 30, 9).unwrap();
        assert!(inside(&p, dom()));
        assert_eq!(p, poisson_disk(dom(), r, 30, 9).unwrap());
        assert_ne!(p, poisson_disk(dom(), r, 30, 10).unwrap());
        for (k, a) in p.iter().enumerate() {
            for b in &p[k + 1..] {
                assert!((*a - *b).norm2() >= r * r);
            }
        }
        // Maximal-ish: the density is between the packing bounds for Bridson samples.
        let density = p.len() as f64 * r * r / dom().area();
        assert!(
            (0.5..0.95).contains(&density),
            "{} sites, density {density}",
            p.len()
        );
        assert_eq!(
            poisson_disk(dom(), 0.0, 30, 1).unwrap_err().kind(),
            ErrorKind::InvalidArgument
        );
        assert!(poisson_disk(dom(), 1.0, 0, 1).is_err());
        assert_eq!(
            poisson_disk(dom(), 1e-9, 30, 1).unwrap_err().kind(),
            ErrorKind::Overflow
        );
    }
}
