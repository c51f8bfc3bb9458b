//! The two-thread construction: two halves of the Hilbert order triangulated in parallel, and
//! the seam between them.

use super::cell::{delaunay_cell, ring_cell, PVertex, Scratch};
use super::chunk::{run_cells, CellChunk};
use super::rings::Rings;
use super::triangulate::{degenerate_edges, find_seed, handles, triangulate, Dt};
use crate::error::Result;
use crate::geometry::{Point, Rect};
use spade::Triangulation;

/// Below this many sites the two-thread split does not pay for its seam work. Measured with
/// `examples/perf` at 2 threads (2026-12-22, best of 21 runs): uniform sites 5k 4.5 -> 3.5 ms,
/// 10k 7.3 -> 5.8 ms with the split, 2k-3k still 13-20% faster, 1k equal; a 50x50 lattice
/// equal, holed and hexagonal lattices of 4k-11k sites 15-25% faster. Kept at 5k rather than
/// lower: the split costs extra work (the halos, the seam test), which is lost where the other
/// threads are busy with work of their own, as in a study's images (up to about 4.5k sites
/// each with the paper's generators).
pub(super) const SPLIT_MIN_SITES: usize = 5_000;

/// A uniform grid over the domain, used to find which triangulation holds all the sites near a
/// point.
struct Grid {
    x0: f64,
    y0: f64,
    inv_h: f64,
    nx: usize,
    ny: usize,
}

impl Grid {
    fn new(domain: &Rect, m: usize) -> Grid {
        // About four sites per grid cell.
        let h = (domain.area() / m as f64).sqrt() * 2.0;
        let nx = ((domain.width() / h).ceil() as usize).clamp(1, 4096);
        let ny = ((domain.height() / h).ceil() as usize).clamp(1, 4096);
        Grid {
            x0: domain.x_min,
            y0: domain.y_min,
            inv_h: (nx as f64 / domain.width()).min(ny as f64 / domain.height()),
            nx,
            ny,
        }
    }

    /// `floor((v - lo) / h)` clamped to `0..n` (NaN to 0): a clamp and one truncating
    /// conversion (the truncation of a non-negative value is its floor).
    #[inline]
    fn index(&self, v: f64, lo: f64, n: usize) -> usize {
        // `f64::max` returns 0 for NaN, so `t` is a number in [0, n - 1].
        let t = ((v - lo) * self.inv_h).max(0.0).min((n - 1) as f64);
        // SAFETY: `t` is finite and in `[0, n - 1]`, `n <= 4096`: representable as `u32`.
        unsafe { t.to_int_unchecked::<u32>() as usize }
    }

    /// The grid column and row of `p`.
    fn coords(&self, p: Point) -> (usize, usize) {
        (
            self.index(p.x, self.x0, self.nx),
            self.index(p.y, self.y0, self.ny),
        )
    }

    fn cell(&self, p: Point) -> usize {
        let (gx, gy) = self.coords(p);
        gy * self.nx + gx
    }

    /// For every grid cell, the bits set in `bits` of every cell of its 3 x 3 neighbourhood
    /// (clipped to the grid).
    fn and_3x3(&self, bits: &[u8]) -> Vec<u8> {
        let (nx, ny) = (self.nx, self.ny);
        let mut rows = vec![0u8; nx * ny];
        for gy in 0..ny {
            for gx in 0..nx {
                let (a, b) = (gx.saturating_sub(1), (gx + 1).min(nx - 1));
                rows[gy * nx + gx] = (a..=b).fold(!0, |acc, x| acc & bits[gy * nx + x]);
            }
        }
        let mut out = vec![0u8; nx * ny];
        for gy in 0..ny {
            let (a, b) = (gy.saturating_sub(1), (gy + 1).min(ny - 1));
            for gx in 0..nx {
                out[gy * nx + gx] = (a..=b).fold(!0, |acc, y| acc & rows[y * nx + gx]);
            }
        }
        out
    }

    /// Grid cells overlapping the square of half-side `r` around `c`: `(x0, x1, y0, y1)`.
    fn range(&self, c: Point, r: f64) -> (usize, usize, usize, usize) {
        (
            self.index(c.x - r, self.x0, self.nx),
            self.index(c.x + r, self.x0, self.nx),
            self.index(c.y - r, self.y0, self.ny),
            self.index(c.y + r, self.y0, self.ny),
        )
    }
}

/// Calls `f` with every grid cell overlapped by the closed disk through the site `s` centred on
/// each vertex of the cell polygon `poly` (relative to `s`), slightly enlarged; stops early and
/// returns false when `f` does. These disks hold every site that could cut the polygon.
///
/// `near_true`: `f` is known to return true on every cell of the 3 x 3 neighbourhood of the
/// site's grid cell, so a disk inside it is not visited cell by cell (most cells' disks are:
/// a grid cell holds about four sites).
fn for_each_disk_cell(
    grid: &Grid,
    s: Point,
    poly: &[PVertex],
    near_true: bool,
    f: impl FnMut(usize) -> bool,
) -> bool {
    for_each_disk_cell_of(grid, s, poly.iter().map(|v| v.v.rel), near_true, f)
}

/// [`for_each_disk_cell`] with the polygon's vertices relative to `s`.
fn for_each_disk_cell_of(
    grid: &Grid,
    s: Point,
    poly: impl Iterator<Item = Point> + Clone,
    near_true: bool,
    mut f: impl FnMut(usize) -> bool,
) -> bool {
    let radius = |rel: Point| rel.norm2().sqrt() * (1.0 + 1e-9) + 1e-9 / grid.inv_h;
    if near_true {
        // The grid range of all the disks at once (the index is monotone, so this is the union
        // of their ranges): when it is inside the 3 x 3 neighbourhood, no cell needs a visit.
        // (`min` and `max` skip NaN, which the cell-by-cell visit maps to grid cell 0: any NaN
        // takes that visit.)
        let (mut lo, mut hi, mut nan) = (s, s, false);
        for rel in poly.clone() {
            let (c, r) = (s + rel, radius(rel));
            let (x0, x1, y0, y1) = (c.x - r, c.x + r, c.y - r, c.y + r);
            nan |= (x0 + x1 + y0 + y1).is_nan();
            lo = Point::new(lo.x.min(x0), lo.y.min(y0));
            hi = Point::new(hi.x.max(x1), hi.y.max(y1));
        }
        let (sx, sy) = grid.coords(s);
        let (x0, y0) = grid.coords(lo);
        let (x1, y1) = grid.coords(hi);
        if !nan && x0 + 1 >= sx && x1 <= sx + 1 && y0 + 1 >= sy && y1 <= sy + 1 {
            return true;
        }
    }
    for rel in poly {
        let (x0, x1, y0, y1) = grid.range(s + rel, radius(rel));
        for gy in y0..=y1 {
            for gx in x0..=x1 {
                if !f(gy * grid.nx + gx) {
                    return false;
                }
            }
        }
    }
    true
}

/// The two-thread construction: the Hilbert order is cut in two halves, each triangulated on
/// its own thread together with a halo of the other half's sites near the seam. A cell is taken
/// from its half's triangulation when every site that could cut it (those in the closed disks
/// through the site around its vertices) is in that triangulation; the remaining seam cells
/// are rebuilt from a third triangulation of every site near them. The halves' cells are built
/// from their neighbour rings ([`Rings`]), packed once each half is triangulated, so that both
/// triangulations are dropped before the cells take their memory. The result is the same
/// tessellation as the one-triangulation construction. `None` when a half is degenerate or
/// beyond the rings' packing.
pub(super) fn split_cells(
    sites: &[Point],
    hilbert_cells: &[u32],
    domain: &Rect,
    tol: f64,
) -> Result<Option<Vec<CellChunk>>> {
    #[cfg(not(test))]
    const HALO_RINGS: usize = 2;
    // Tests shrink the halo to exercise the seam rebuild.
    #[cfg(test)]
    #[allow(non_snake_case)]
    let HALO_RINGS: usize = super::tests::HALO_RINGS.load(std::sync::atomic::Ordering::Relaxed);
    let m = sites.len();
    let half = m / 2;
    let (h1, h2) = hilbert_cells.split_at(half);
    let grid = Grid::new(domain, m);
    let ng = grid.nx * grid.ny;
    let mut side = vec![0u8; m];
    for &c in h2 {
        side[c as usize] = 1;
    }
    // Which halves have sites in each grid cell (bit 0: first half, bit 1: second), one half
    // on each thread.
    let occupied = |list: &[u32], bit: u8| {
        let mut has = vec![0u8; ng];
        for &c in list {
            has[grid.cell(sites[c as usize])] = bit;
        }
        has
    };
    let (mut has, has2) = rayon::join(|| occupied(h1, 1), || occupied(h2, 2));
    for (a, b) in has.iter_mut().zip(has2) {
        *a |= b;
    }
    // near[g] bit k: a site of half k lies within HALO_RINGS grid cells (a box dilation).
    let dilate = |bits: &[u8]| -> Vec<u8> {
        let mut tmp = vec![0u8; ng];
        for gy in 0..grid.ny {
            for gx in 0..grid.nx {
                let (a, b) = (
                    gx.saturating_sub(HALO_RINGS),
                    (gx + HALO_RINGS).min(grid.nx - 1),
                );
                tmp[gy * grid.nx + gx] = (a..=b).fold(0, |acc, x| acc | bits[gy * grid.nx + x]);
            }
        }
        let mut out = vec![0u8; ng];
        for gy in 0..grid.ny {
            let (a, b) = (
                gy.saturating_sub(HALO_RINGS),
                (gy + HALO_RINGS).min(grid.ny - 1),
            );
            for gx in 0..grid.nx {
                out[gy * grid.nx + gx] = (a..=b).fold(0, |acc, y| acc | tmp[y * grid.nx + gx]);
            }
        }
        out
    };
    let near = dilate(&has);
    // Triangulation k holds its half plus the other half's sites in grid cells near half k;
    // covered[g] bit k: every site of grid cell g is in triangulation k.
    let mut covered = vec![0u8; ng];
    for g in 0..ng {
        for k in 0..2u8 {
            let other = 1u8 << (1 - k);
            if has[g] & other == 0 || near[g] & (1 << k) != 0 {
                covered[g] |= 1 << k;
            }
        }
    }
    let with_halo = |own: &[u32], other: &[u32], k: u8| -> Vec<u32> {
        let mut list = own.to_vec();
        list.extend(
            other
                .iter()
                .copied()
                .filter(|&c| near[grid.cell(sites[c as usize])] & (1 << k) != 0),
        );
        list
    };
    let (list1, list2) = rayon::join(|| with_halo(h1, h2, 0), || with_halo(h2, h1, 1));
    let (Some(seed1), Some(seed2)) = (find_seed(sites, h1), find_seed(sites, h2)) else {
        return Ok(None);
    };
    let (dt1, dt2) = rayon::join(
        || triangulate(sites, &list1, seed1),
        || triangulate(sites, &list2, seed2),
    );
    let (dt1, dt2) = (dt1?, dt2?);
    drop((list1, list2));
    // Each half's cells need only its neighbour rings: the triangulations go first.
    let pack = |dt: Dt| {
        let hd = handles(&dt, m);
        Rings::new(&dt, &hd, true)
    };
    let (r1, r2) = rayon::join(|| pack(dt1), || pack(dt2));
    let (Some(r1), Some(r2)) = (r1, r2) else {
        return Ok(None); // beyond the packing: one triangulation
    };
    let half_cell = |rings: &Rings, c: usize, sc: &mut Scratch| {
        let all_inner = rings.neighbors(c, sites, sc);
        ring_cell(sites[c], c as u32, all_inner, domain, sc);
    };
    let covered_3x3 = grid.and_3x3(&covered);
    let safe_in = |k: u8, c: usize, sc: &Scratch| {
        let near = covered_3x3[grid.cell(sites[c])] & (1 << k) != 0;
        for_each_disk_cell(&grid, sites[c], &sc.a, near, |g| covered[g] & (1 << k) != 0)
    };
    let f1 = |c: usize, sc: &mut Scratch, out: &mut CellChunk| {
        half_cell(&r1, c, sc);
        safe_in(0, c, sc) && {
            out.push(sites[c], sc, tol);
            true
        }
    };
    let f2 = |c: usize, sc: &mut Scratch, out: &mut CellChunk| {
        half_cell(&r2, c, sc);
        safe_in(1, c, sc) && {
            out.push(sites[c], sc, tol);
            true
        }
    };
    let (mut chunks, c2) = rayon::join(|| run_cells(h1, true, &f1), || run_cells(h2, true, &f2));
    chunks.extend(c2);

    // Seam cells: triangulate every site in the grid cells their disks reach.
    let failed: Vec<u32> = chunks
        .iter()
        .flat_map(|ch| ch.failed.iter().copied())
        .collect();
    if failed.is_empty() {
        return Ok(Some(chunks));
    }
    let mut needed = vec![false; ng];
    let mut sc = Scratch::default();
    for &c in &failed {
        let c = c as usize;
        half_cell(if side[c] == 0 { &r1 } else { &r2 }, c, &mut sc);
        needed[grid.cell(sites[c])] = true;
        for_each_disk_cell(&grid, sites[c], &sc.a, false, |g| {
            needed[g] = true;
            true
        });
    }
    drop((r1, r2));
    let seam: Vec<u32> = hilbert_cells
        .iter()
        .copied()
        .filter(|&c| needed[grid.cell(sites[c as usize])])
        .collect();
    if seam.len() > m / 2 {
        return Ok(None); // no gain over one triangulation
    }
    let Some(seed) = find_seed(sites, &seam) else {
        return Ok(None);
    };
    #[cfg(test)]
    super::tests::SEAM_REBUILDS.fetch_add(failed.len(), std::sync::atomic::Ordering::Relaxed);
    let dt = triangulate(sites, &seam, seed)?;
    let hd = handles(&dt, m);
    let deg = degenerate_edges(&dt, true);
    let f = |c: usize, sc: &mut Scratch, out: &mut CellChunk| {
        delaunay_cell(sites[c], dt.vertex(hd[c]), &deg, domain, sc);
        out.push(sites[c], sc, tol);
        true
    };
    chunks.extend(run_cells(&failed, true, &f));
    Ok(Some(chunks))
}

#[cfg(test)]
mod seam_tests {
    use super::*;

    /// The seam test's shortcut (a cell whose disks stay in a wholly covered 3 x 3
    /// neighbourhood is not visited) gives the cell-by-cell visit's answer: random coverage
    /// maps and polygons of every size against the grid, on a square and a flat domain.
    #[test]
    fn the_neighbourhood_shortcut_gives_the_visit_answer() {
        let mut unit = crate::tessellation::tests::uniform(5);
        let (mut shortcuts, mut refusals) = (0, 0);
        for (domain, m) in [
            (Rect::new(0.0, 0.0, 100.0, 100.0), 2000),
            (Rect::new(-5.0, 3.0, 395.0, 23.0), 700),
        ] {
            let grid = Grid::new(&domain, m);
            let ng = grid.nx * grid.ny;
            for density in [0.97, 0.8, 0.3] {
                let covered: Vec<u8> = (0..ng)
                    .map(|_| u8::from(unit() < density) | (u8::from(unit() < density) << 1))
                    .collect();
                let near = grid.and_3x3(&covered);
                // The 3 x 3 AND, recomputed directly.
                for gy in 0..grid.ny {
                    for gx in 0..grid.nx {
                        let mut all = !0u8;
                        for y in gy.saturating_sub(1)..=(gy + 1).min(grid.ny - 1) {
                            for x in gx.saturating_sub(1)..=(gx + 1).min(grid.nx - 1) {
                                all &= covered[y * grid.nx + x];
                            }
                        }
                        assert_eq!(near[gy * grid.nx + gx], all);
                    }
                }
                for _ in 0..3000 {
                    let s = Point::new(
                        domain.x_min + unit() * domain.width(),
                        domain.y_min + unit() * domain.height(),
                    );
                    let scale = [0.05, 0.5, 2.0, 6.0][(unit() * 4.0) as usize] / grid.inv_h;
                    let poly: Vec<Point> = (0..3 + (unit() * 6.0) as usize)
                        .map(|_| Point::new((unit() - 0.5) * scale, (unit() - 0.5) * scale))
                        .collect();
                    for k in 0..2u8 {
                        let test = |g: usize| covered[g] & (1 << k) != 0;
                        let fast = near[grid.cell(s)] & (1 << k) != 0;
                        let visit =
                            for_each_disk_cell_of(&grid, s, poly.iter().copied(), false, test);
                        let short =
                            for_each_disk_cell_of(&grid, s, poly.iter().copied(), fast, test);
                        assert_eq!(short, visit, "site {s:?}, polygon {poly:?}");
                        shortcuts += usize::from(fast && visit);
                        refusals += usize::from(!visit);
                    }
                }
            }
        }
        assert!(
            shortcuts > 1000 && refusals > 1000,
            "{shortcuts} {refusals}"
        );
    }
}
