//! The exact integration of a density over the cells: closed-form polygon moments for the
//! uniform density, Green's theorem on the pixel grid for the others, every Voronoi edge
//! walked once ([module documentation](super)).

use super::density::{Density, Entry, Kind};
use crate::error::{Error, Result};
use crate::geometry::Point;
use crate::tessellation::Tessellation;
use rayon::prelude::*;

/// The table with the image size and `1 / s`, for the integration.
#[derive(Clone, Copy)]
pub(super) struct TableView<'a> {
    pub(super) table: &'a [Entry],
    pub(super) width: usize,
    pub(super) height: usize,
    pub(super) inv_scale: f64,
}

/// Mass, centroid and energy of one cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellMoments {
    /// `m = ∫_V rho`. Exactly 0 when the cell carries no mass (up to rounding noise).
    pub mass: f64,
    /// `∫_V rho x / m`, inside the cell's bounding box; the cell's site when `mass == 0`.
    pub centroid: Point,
    /// `∫_V rho |x - z|²` about the cell's site `z` (never negative).
    pub energy: f64,
}

/// Closed-form polygon moments, taken relative to `z` (exact up to rounding).
pub(super) fn uniform_moments(poly: &[Point], z: Point) -> CellMoments {
    let n = poly.len();
    let (mut a2, mut sx, mut sy, mut sxx, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for k in 0..n {
        let p = poly[k] - z;
        let q = poly[if k + 1 == n { 0 } else { k + 1 }] - z;
        let c = p.cross(q);
        a2 += c;
        sx += (p.x + q.x) * c;
        sy += (p.y + q.y) * c;
        sxx += (p.x * p.x + p.x * q.x + q.x * q.x) * c;
        syy += (p.y * p.y + p.y * q.y + q.y * q.y) * c;
    }
    let mass = 0.5 * a2;
    if mass <= 0.0 {
        return CellMoments {
            mass: 0.0,
            centroid: z,
            energy: 0.0,
        };
    }
    let centroid = Point::new(z.x + sx / (3.0 * a2), z.y + sy / (3.0 * a2));
    CellMoments {
        mass,
        centroid: clamp_to_bbox(centroid, poly),
        energy: ((sxx + syy) / 12.0).max(0.0),
    }
}

pub(super) fn clamp_to_bbox(p: Point, poly: &[Point]) -> Point {
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for v in poly {
        x0 = x0.min(v.x);
        y0 = y0.min(v.y);
        x1 = x1.max(v.x);
        y1 = y1.max(v.y);
    }
    Point::new(p.x.clamp(x0, x1), p.y.clamp(y0, y1))
}

/// Moment accumulator, in the units of the quantised densities: `∫ q (1, y, y²)` from the row
/// prefixes (`∮ G dy`), `∫ q (x, x²)` from the column prefixes (`-∮ H dx`), and the magnitude of
/// the row prefix terms (for the zero-mass test).
#[derive(Default, Clone, Copy)]
pub(super) struct Acc {
    pub(super) m: f64,
    pub(super) mx: f64,
    pub(super) my: f64,
    pub(super) mxx: f64,
    pub(super) myy: f64,
    pub(super) scale: f64,
}

impl Acc {
    /// Adds `sign * other` (the magnitude `scale` always adds).
    #[inline]
    fn add(&mut self, o: &Acc, sign: f64) {
        self.m += sign * o.m;
        self.mx += sign * o.mx;
        self.my += sign * o.my;
        self.mxx += sign * o.mxx;
        self.myy += sign * o.myy;
        self.scale += o.scale;
    }

    /// Adds the piece `(xa, ya) -> (xb, yb)` lying inside pixel `(i, j)`, whose row prefix is
    /// `r0`, column prefix `c0` and density `q`: `∫ G dy` for `(1, y, y²)` and `-∫ H dx` for
    /// `(x, x²)`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn piece(&mut self, r0: f64, c0: f64, q: f64, i: usize, j: usize, a: Point, b: Point) {
        let (h, d) = (b.y - a.y, b.x - a.x);
        let (xm, ym) = (0.5 * (a.x + b.x), 0.5 * (a.y + b.y));
        let x2 = xm * xm + d * d * (1.0 / 12.0);
        let y2 = ym * ym + h * h * (1.0 / 12.0);
        // The partial pixel: from its left side i - 0.5 to the edge along x (row form), from
        // its top side j - 0.5 along y (column form); `k` is the covariance term of the two
        // linear coordinates along the piece.
        let um = xm - (i as f64 - 0.5);
        let vm = ym - (j as f64 - 0.5);
        let k = h * d * (1.0 / 12.0);
        self.m += h * (r0 + q * um);
        self.my += h * (r0 * ym + q * (ym * um + k));
        self.myy += h * (r0 * y2 + q * (um * y2 + 2.0 * ym * k));
        self.mx -= d * (c0 * xm + q * (xm * vm + k));
        self.mxx -= d * (c0 * x2 + q * (vm * x2 + 2.0 * xm * k));
        self.scale += (h * r0).abs();
    }
}

/// Green's-theorem integration of the pixel density over the convex polygon `poly`.
pub(super) fn pixel_moments(t: &TableView, poly: &[Point], z: Point) -> CellMoments {
    let mut acc = Acc::default();
    let n = poly.len();
    for k in 0..n {
        let q = poly[if k + 1 == n { 0 } else { k + 1 }];
        edge_integral(t, poly[k], q, &mut acc);
    }
    finish(acc, poly, z, t.inv_scale)
}

/// Hints the CPU to load the entry at `p` into the cache (no effect on other architectures).
#[inline(always)]
pub(super) fn prefetch(p: *const Entry) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: prefetching is a hint that never faults, whatever the address.
    #[allow(unused_unsafe)]
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>(p as *const i8);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// `floor(v)` clamped to `[0, max]` (`max` a non-negative integer below 2^32) as an index: a
/// clamp and one truncating conversion, no libm call and no saturation fix-ups.
#[inline(always)]
pub(super) fn index(v: f64, max: f64) -> usize {
    // `f64::max` returns 0 for NaN, so `c` is a number in [0, max].
    let c = v.max(0.0).min(max);
    // SAFETY: `c` is finite and in `[0, max] ⊂ [0, 2^32)`, representable as `u32`.
    unsafe { c.to_int_unchecked::<u32>() as usize }
}

/// Requests the table entry of every row the edge `p -> q` crosses (where the edge meets the
/// row's centre line), so that the cache misses of a later walk overlap: the walk jumps to a
/// new row of the table at every step in y, and the table is far larger than the caches.
#[inline(always)]
pub(super) fn prefetch_edge(t: &TableView, p: Point, q: Point) {
    let dy = q.y - p.y;
    if dy == 0.0 || dy.is_nan() {
        return;
    }
    let w1 = t.width + 1;
    let imax = (t.width - 1) as f64;
    let jmax = (t.height - 1) as f64;
    let (ya, yb) = if dy > 0.0 { (p.y, q.y) } else { (q.y, p.y) };
    let ja = index(ya + 0.5, jmax);
    let jb = index(yb + 0.5, jmax);
    let slope = (q.x - p.x) / dy;
    for j in ja..=jb {
        let x = p.x + (j as f64 - p.y) * slope;
        let i = index(x + 0.5, imax);
        prefetch(t.table.as_ptr().wrapping_add(j * w1 + i));
    }
}

/// Adds `∮ G dy` and `-∮ H dx` along the edge `p -> q` to `acc`, piece by piece of the pixel
/// grid.
#[inline]
pub(super) fn edge_integral(t: &TableView, p: Point, q: Point, out: &mut Acc) {
    prefetch_edge(t, p, q);
    edge_integral_walk(t, p, q, out);
}

/// [`edge_integral`] without the prefetch (for callers that requested the rows earlier).
#[inline(always)]
pub(super) fn edge_integral_walk(t: &TableView, p: Point, q: Point, out: &mut Acc) {
    // Accumulate in a local (kept in registers), then add once.
    let mut acc = Acc::default();
    edge_walk(t, p, q, &mut acc);
    out.add(&acc, 1.0);
}

/// The first grid line `k + 0.5` after `x1` in the direction of `dx` (the line through `x1`
/// itself is behind when moving down), the direction `±1`, the edge parameter `t` at that line
/// (`t = 1` is the end of the edge; infinite when `dx = 0`) and the step of `t` from one line
/// to the next.
#[inline(always)]
pub(super) fn grid_start(x1: f64, dx: f64) -> (f64, f64, f64, f64) {
    let (nb, s) = if dx > 0.0 {
        ((x1 + 0.5).floor() + 0.5, 1.0)
    } else {
        ((x1 + 0.5).ceil() - 1.5, -1.0)
    };
    let inv = if dx != 0.0 { 1.0 / dx } else { 0.0 };
    let t = if dx != 0.0 {
        (nb - x1) * inv
    } else {
        f64::INFINITY
    };
    (nb, s, t, inv.abs())
}

#[inline(always)]
pub(super) fn edge_walk(t: &TableView, p: Point, q: Point, acc: &mut Acc) {
    let table = t.table;
    let w1 = t.width + 1;
    let imax = (t.width - 1) as f64;
    let jmax = (t.height - 1) as f64;
    let (x1, y1, x2, y2) = (p.x, p.y, q.x, q.y);
    let dx = x2 - x1;
    let dy = y2 - y1;
    if dx == 0.0 && dy == 0.0 {
        return;
    }
    let (mut nbx, sx, mut tx, step_tx) = grid_start(x1, dx);
    let (mut nby, sy, mut ty, step_ty) = grid_start(y1, dy);
    let mut a = p;
    loop {
        // The next crossing: a vertical grid line (tx < ty), a horizontal one (ty < tx), a
        // grid corner (both), or the end of the edge. The values are selected rather than
        // branched on (the order of crossings is data-dependent and mispredicts).
        let last = tx >= 1.0 && ty >= 1.0;
        let xstep = tx <= ty;
        let ystep = ty <= tx;
        let bx = if xstep { nbx } else { x1 + dx * ty };
        let by = if ystep { nby } else { y1 + dy * tx };
        let b = if last { q } else { Point::new(bx, by) };
        nbx += if xstep { sx } else { 0.0 };
        tx += if xstep { step_tx } else { 0.0 };
        nby += if ystep { sy } else { 0.0 };
        ty += if ystep { step_ty } else { 0.0 };
        // The piece's pixel, from its midpoint (coordinates are >= -0.5).
        let i = index(0.5 * (a.x + b.x) + 0.5, imax);
        let j = index(0.5 * (a.y + b.y) + 0.5, jmax);
        let k = j * w1 + i;
        let (e0, e1) = (table[k], table[k + 1]);
        let qv = e1.row.wrapping_sub(e0.row);
        acc.piece(e0.row as f64, e0.col as f64, qv as f64, i, j, a, b);
        if last {
            break;
        }
        a = b;
    }
}

pub(super) fn finish(acc: Acc, poly: &[Point], z: Point, inv_scale: f64) -> CellMoments {
    let mass = acc.m;
    // Rounding noise of the prefix differences is about n * eps * scale.
    if mass.is_nan() || mass <= 1e-11 * acc.scale || mass <= 0.0 {
        return CellMoments {
            mass: 0.0,
            centroid: z,
            energy: 0.0,
        };
    }
    let cx = acc.mx / mass;
    let cy = acc.my / mass;
    // ∫ rho |x - z|² = ∫ rho |x - c|² + m |c - z|², the first part from the central moments.
    let central = (acc.mxx - acc.mx * cx) + (acc.myy - acc.my * cy);
    let d = Point::new(cx - z.x, cy - z.y);
    let energy = central.max(0.0) + mass * d.norm2();
    CellMoments {
        mass: mass * inv_scale,
        centroid: clamp_to_bbox(Point::new(cx, cy), poly),
        energy: energy * inv_scale,
    }
}

pub(super) fn check_domain(t: &Tessellation, density: &Density) -> Result<()> {
    let (d, e) = (t.domain(), density.domain());
    if d != e {
        return Err(Error::invalid(format!(
            "the tessellation's domain [{}, {}] x [{}, {}] is not the density's image domain [{}, {}] x [{}, {}]",
            d.x_min, d.x_max, d.y_min, d.y_max, e.x_min, e.x_max, e.y_min, e.y_max
        )));
    }
    Ok(())
}

/// Runs `f` on `threads` worker threads: 0 uses rayon's global pool, 1 the calling thread only
/// (no parallelism), `k` a pool of `k` threads.
pub(super) fn with_threads<T: Send>(threads: usize, f: impl FnOnce(bool) -> T + Send) -> Result<T> {
    match threads {
        0 => Ok(f(true)),
        1 => Ok(f(false)),
        k => {
            crate::limits::check_threads(k, "the cell moments")?;
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(k)
                .build()
                .map_err(|e| Error::internal(format!("cannot start {k} threads: {e}")))?;
            Ok(pool.install(|| f(true)))
        }
    }
}

pub(super) fn moments_impl(
    t: &Tessellation,
    density: &Density,
    parallel: bool,
) -> Vec<CellMoments> {
    match &density.kind {
        Kind::Uniform => {
            let one = |c: usize| {
                let cell = t.cell(c).expect("in range");
                uniform_moments(cell.vertices, cell.site)
            };
            if parallel {
                (0..t.cell_count())
                    .into_par_iter()
                    .with_min_len(64)
                    .map(one)
                    .collect()
            } else {
                (0..t.cell_count()).map(one).collect()
            }
        }
        Kind::Pixels { table } => shared_edge_moments(t, &density.view(table), parallel),
    }
}

/// How many edge slots ahead of the walk [`shared_edge_moments`] prefetches the table rows.
pub(super) const PREFETCH_AHEAD: usize = 2;

/// The smallest table (in bytes) whose rows [`shared_edge_moments`] prefetches: a smaller one
/// stays in the caches (a 1024 x 1024 image's table is 8 MiB), where the requests would only
/// add instructions.
pub(super) const PREFETCH_MIN_BYTES: usize = 8 << 20;

/// Edge slots per job of the parallel first pass of [`shared_edge_moments`].
pub(super) const PASS_CHUNK: usize = 256;

/// The first pass of [`shared_edge_moments`]: the integral of every owned edge slot.
pub(super) struct EdgePass<'a> {
    pub(super) tv: &'a TableView<'a>,
    pub(super) verts: &'a [Point],
    pub(super) offs: &'a [u32],
    pub(super) labels: &'a [i32],
    pub(super) cell_of_slot: &'a [u32],
    /// Whether to request the rows of the edges ahead (the table is larger than the caches).
    pub(super) prefetch: bool,
}

impl EdgePass<'_> {
    /// The integrals of the slots `first..first + out.len()` into `out` (zero for the slots
    /// the cell does not own).
    pub(super) fn run(&self, first: usize, out: &mut [Acc]) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            if std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx512vl")
            {
                // SAFETY: the CPU has AVX2, AVX-512F and AVX-512VL.
                return unsafe { self.run_avx512(first, out) };
            }
            // SAFETY: the CPU has AVX2.
            return unsafe { self.run_avx2(first, out) };
        }
        self.run_portable(first, out)
    }

    /// [`EdgePass::run_avx2`] where the CPU also has AVX-512VL: the same two-lane walk and
    /// the same instructions' results, with the 32 vector registers of the EVEX encoding, so
    /// that the walk's values stay in registers (with 16, the compiler spills the running sums
    /// and the piece's start to the stack, in the chain from one piece to the next).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512vl")]
    pub(super) unsafe fn run_avx512(&self, first: usize, out: &mut [Acc]) {
        // SAFETY: the CPU has AVX2.
        unsafe { self.run_x86(first, out) }
    }

    /// [`EdgePass::run`] compiled for AVX2, with the two-lane edge walk of [`walk_x86`](super::walk_x86): the
    /// same operations in the same order (Rust does not fuse multiply-adds on its own), so the
    /// same bits as the portable build.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn run_avx2(&self, first: usize, out: &mut [Acc]) {
        // SAFETY: the CPU has AVX2.
        unsafe { self.run_x86(first, out) }
    }

    /// The pass with the two-lane walk, inlined into [`EdgePass::run_avx2`] and
    /// [`EdgePass::run_avx512`] and compiled for each one's instruction set.
    ///
    /// # Safety
    /// The CPU has AVX2.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn run_x86(&self, first: usize, out: &mut [Acc]) {
        // SAFETY: the CPU has AVX2 and the table view is a density's (`(W + 1) x H` entries).
        self.run_impl(first, out, |tv, p, q, o| {
            o.add(&unsafe { super::walk_x86::edge_walk(tv, p, q) }, 1.0)
        })
    }

    /// The portable pass.
    pub(super) fn run_portable(&self, first: usize, out: &mut [Acc]) {
        self.run_impl(first, out, edge_integral_walk)
    }

    #[inline(always)]
    fn run_impl(
        &self,
        first: usize,
        out: &mut [Acc],
        walk: impl Fn(&TableView, Point, Point, &mut Acc),
    ) {
        let n = self.verts.len();
        let next = |c: usize, k: usize| {
            if k + 1 == self.offs[c + 1] as usize {
                self.offs[c] as usize
            } else {
                k + 1
            }
        };
        let owned = |c: usize, k: usize| self.labels[k] < 0 || self.labels[k] as usize > c;
        for (d, o) in out.iter_mut().enumerate() {
            let k = first + d;
            // The rows of the edge PREFETCH_AHEAD slots ahead are requested before this one
            // is walked, so that their misses overlap with the walk.
            let ahead = k + PREFETCH_AHEAD;
            if self.prefetch && ahead < n {
                let c = self.cell_of_slot[ahead] as usize;
                if owned(c, ahead) {
                    prefetch_edge(self.tv, self.verts[ahead], self.verts[next(c, ahead)]);
                }
            }
            let c = self.cell_of_slot[k] as usize;
            if owned(c, k) {
                walk(self.tv, self.verts[k], self.verts[next(c, k)], o);
            }
        }
    }
}

/// Pixel moments of all cells, integrating every Voronoi edge once: the edge between cells
/// `c < d` is walked as an edge of `c`, and `d` takes its negation (the same segment traversed
/// the other way). Border edges belong to their one cell. This halves the work and the memory
/// traffic, and makes the cells tile the domain exactly in the integration.
pub(super) fn shared_edge_moments(
    t: &Tessellation,
    tv: &TableView,
    parallel: bool,
) -> Vec<CellMoments> {
    let offs = t.offsets();
    let verts = t.vertices();
    let labels = t.edge_labels();
    let m = t.cell_count();
    let slot_range = |c: usize| offs[c] as usize..offs[c + 1] as usize;
    let next = |c: usize, k: usize| {
        if k + 1 == offs[c + 1] as usize {
            offs[c] as usize
        } else {
            k + 1
        }
    };
    // Pass 1: the integral of every owned edge slot (zero for the others).
    let mut cell_of_slot = Vec::with_capacity(verts.len());
    for c in 0..m {
        cell_of_slot.extend(slot_range(c).map(|_| c as u32));
    }
    let pass = EdgePass {
        tv,
        verts,
        offs,
        labels,
        cell_of_slot: &cell_of_slot,
        prefetch: std::mem::size_of_val(tv.table) >= PREFETCH_MIN_BYTES,
    };
    let mut slots = vec![Acc::default(); verts.len()];
    if parallel {
        slots
            .par_chunks_mut(PASS_CHUNK)
            .enumerate()
            .for_each(|(i, out)| pass.run(i * PASS_CHUNK, out));
    } else {
        pass.run(0, &mut slots);
    }
    // Pass 2: each cell sums its own edges and the negated shared edges of its neighbours.
    let finish_cell = |c: usize| -> CellMoments {
        let mut acc = Acc::default();
        let ci = c as i32;
        for k in slot_range(c) {
            let d = labels[k];
            if d < 0 || d > ci {
                acc.add(&slots[k], 1.0);
                continue;
            }
            // The neighbour's slot of this edge: the one labelled `c`, if it is the only one
            // and this cell lists the neighbour once.
            let (mut twin, mut theirs) = (0, 0);
            for k2 in slot_range(d as usize) {
                if labels[k2] == ci {
                    twin = k2;
                    theirs += 1;
                }
            }
            let ours = slot_range(c).filter(|&k2| labels[k2] == d).count();
            if theirs == 1 && ours == 1 {
                acc.add(&slots[twin], -1.0);
            } else {
                // The neighbour does not list this cell exactly once, or the shared edge is
                // split into several pieces (not expected): walk our own edge.
                edge_integral(tv, verts[k], verts[next(c, k)], &mut acc)
            }
        }
        finish(acc, &verts[slot_range(c)], t.sites()[c], tv.inv_scale)
    };
    if parallel {
        (0..m)
            .into_par_iter()
            .with_min_len(256)
            .map(finish_cell)
            .collect()
    } else {
        (0..m).map(finish_cell).collect()
    }
}

/// Mass, centroid and energy of every cell of `t` (indexed by cell), on `threads` threads
/// (0: rayon's global pool, 1: the calling thread).
///
/// Errors: the tessellation's domain is not the density's image domain.
pub fn cell_moments(
    t: &Tessellation,
    density: &Density,
    threads: usize,
) -> Result<Vec<CellMoments>> {
    check_domain(t, density)?;
    with_threads(threads, |par| moments_impl(t, density, par))
}

/// The energy `E(z, V) = Σ_i ∫_{V_i} rho |x - z_i|²` of the tessellation `t`.
pub fn energy(t: &Tessellation, density: &Density) -> Result<f64> {
    Ok(cell_moments(t, density, 0)?.iter().map(|m| m.energy).sum())
}
