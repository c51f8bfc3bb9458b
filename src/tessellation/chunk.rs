//! The cells built by one worker (a chunk of the cell order), and their assembly into the
//! tessellation's flat arrays.

use super::cell::{PVertex, Scratch};
use super::collapse;
use super::{construct, exact};
use super::{ConstructionStats, Tessellation};
use crate::error::{Error, Result};
use crate::geometry::{Point, Rect};
use crate::quality::quality_from_parts;
use rayon::prelude::*;

/// Per-cell output of the cell builder, accumulated per chunk.
#[derive(Default)]
pub(super) struct CellChunk {
    pub cells: Vec<u32>,
    pub failed: Vec<u32>,
    pub counts: Vec<u32>,
    pub vertices: Vec<Point>,
    pub labels: Vec<i32>,
    pub area: Vec<f64>,
    pub perimeter: Vec<f64>,
    pub quality: Vec<f64>,
    pub on_border: Vec<bool>,
    /// The end points of every edge collapsed by the edge tolerance (see [`collapse`]).
    pub merged: Vec<(Point, Point)>,
    /// How the vertices and areas were computed.
    pub stats: ConstructionStats,
}

impl CellChunk {
    /// Room for `cells` cells of about six vertices.
    pub fn with_capacity(cells: usize) -> Self {
        let v = cells * 6 + cells / 2;
        CellChunk {
            cells: Vec::with_capacity(cells),
            counts: Vec::with_capacity(cells),
            vertices: Vec::with_capacity(v),
            labels: Vec::with_capacity(v),
            area: Vec::with_capacity(cells),
            perimeter: Vec::with_capacity(cells),
            quality: Vec::with_capacity(cells),
            on_border: Vec::with_capacity(cells),
            ..CellChunk::default()
        }
    }

    /// Appends the cell of `site` built in `sc.a`, after collapsing its edges shorter than
    /// `tol` (absolute; 0 keeps every edge). Area, perimeter and quality come from the
    /// vertices relative to the site, the stored vertices are the absolute ones.
    pub fn push(&mut self, site: Point, sc: &mut Scratch, tol: f64) {
        // The polygon starts at the edge with the smallest label (labels are distinct within a
        // cell), so that the stored polygon, and the rounding of the sums over it, do not
        // depend on which triangulation or thread produced it. It is measured (and stored) in
        // that rotation without being moved.
        let mut first = min_label(&sc.a);
        let mut m = measure(&sc.a, first, tol);
        if m.near_tol {
            collapse::collapse_short_edges(site, &mut sc.a, tol, &mut self.merged, &mut sc.b);
            first = min_label(&sc.a);
            m = measure(&sc.a, first, 0.0);
        }
        let poly: &[PVertex] = &sc.a;
        let n = poly.len();
        let mut area = 0.5 * m.a2;
        // The error of the area from the vertices' errors: each vertex moves the area by at
        // most its error times the distance between its neighbours. Where that bound is loose
        // against the area (a thin cell: near-duplicate sites, ulp-spaced grids), the area is
        // recomputed exactly from the exact vertices.
        let bound = 0.5 * m.bound + (n as f64) * f64::EPSILON * area.abs();
        if bound.is_nan() || bound > 1e-13 * area.abs() {
            if let Some(a) = exact_area(site, poly) {
                area = a;
                self.stats.exact_areas += 1;
            }
        }
        let (head, tail) = poly.split_at(first);
        for v in tail.iter().chain(head) {
            self.vertices.push(v.v.abs);
            self.labels.push(v.label);
        }
        self.counts.push(n as u32);
        self.area.push(area);
        self.perimeter.push(m.per);
        self.quality.push(quality_from_parts(n, area, m.sum_l2));
        self.on_border.push(m.border);
    }
}

/// The index of the vertex with the smallest label (0 for an empty polygon).
fn min_label(poly: &[PVertex]) -> usize {
    (0..poly.len()).min_by_key(|&k| poly[k].label).unwrap_or(0)
}

/// The measures of a cell polygon from its site-relative vertices.
struct Measures {
    a2: f64,
    per: f64,
    sum_l2: f64,
    border: bool,
    /// Sum over vertices of the error bound times the distance between the neighbours.
    bound: f64,
    /// Whether an edge may be shorter than the tolerance (a cheap filter on the absolute
    /// vertices, symmetric in an edge's two ends).
    near_tol: bool,
}

/// The measures of the polygon taken from vertex `first` on (the sums are rounded in that
/// order).
fn measure(poly: &[PVertex], first: usize, tol: f64) -> Measures {
    let n = poly.len();
    let mut m = Measures {
        a2: 0.0,
        per: 0.0,
        sum_l2: 0.0,
        border: false,
        bound: 0.0,
        near_tol: false,
    };
    if n == 0 {
        return m;
    }
    let at = |k: usize| {
        let i = first + k;
        &poly[if i >= n { i - n } else { i }]
    };
    let mut prev = at(n - 1).v.rel;
    let mut cur = at(0);
    for k in 0..n {
        let nx = at(if k + 1 == n { 0 } else { k + 1 });
        let (p, q) = (cur.v.rel, nx.v.rel);
        m.a2 += p.cross(q);
        let l2 = (q - p).norm2();
        m.sum_l2 += l2;
        m.per += l2.sqrt();
        m.border |= cur.label < 0;
        let d = q - prev;
        m.bound += cur.v.err * (d.x.abs() + d.y.abs());
        if tol > 0.0 {
            let (pa, pb) = (cur.v.abs, nx.v.abs);
            let e = pb - pa;
            let mag = pa.x.abs().max(pa.y.abs()).max(pb.x.abs()).max(pb.y.abs());
            m.near_tol |=
                e.x.abs().max(e.y.abs()) <= tol + 16.0 * f64::EPSILON * mag + f64::MIN_POSITIVE;
        }
        prev = p;
        cur = nx;
    }
    m
}

/// The tessellation (without `sites` and `input_cell`, which the caller fills in) from the
/// chunks of the `m` cells, each built exactly once, in any order.
pub(super) fn assemble(
    chunks: Vec<CellChunk>,
    m: usize,
    domain: Rect,
    parallel: bool,
) -> Result<Tessellation> {
    let mut stats = ConstructionStats::default();
    for c in &chunks {
        stats.add(&c.stats);
    }
    let merged: Vec<(Point, Point)> = chunks
        .iter()
        .flat_map(|c| c.merged.iter().copied())
        .collect();
    let mut t = scatter(chunks, m, domain, parallel)?;
    stats.collapsed_edges = merged.len();
    t.stats = stats;
    collapse::unify_merged_vertices(&mut t.vertices, &merged);
    Ok(t)
}

fn scatter(chunks: Vec<CellChunk>, m: usize, domain: Rect, parallel: bool) -> Result<Tessellation> {
    // Scatter the chunks into the flat arrays, in cell order.
    // Chunks holding consecutive cells in order are the output as they stand (the usual case:
    // cells are numbered in the order they are built).
    let mut next = 0usize;
    let in_order = chunks.iter().all(|ch| {
        let ok = ch
            .cells
            .iter()
            .enumerate()
            .all(|(k, &c)| c as usize == next + k);
        next += ch.cells.len();
        ok
    }) && next == m;
    if in_order {
        return concatenate(chunks, m, domain);
    }
    // Every cell must have been built exactly once (the parallel scatter relies on it).
    let mut counts = vec![u32::MAX; m];
    for ch in &chunks {
        for (&c, &k) in ch.cells.iter().zip(&ch.counts) {
            if counts[c as usize] != u32::MAX {
                return Err(Error::internal(format!("cell {c} was built twice")));
            }
            counts[c as usize] = k;
        }
    }
    if let Some(c) = counts.iter().position(|&k| k == u32::MAX) {
        return Err(Error::internal(format!("cell {c} was not built")));
    }
    let mut offsets = Vec::with_capacity(m + 1);
    offsets.push(0u32);
    let mut total = 0usize;
    for &k in &counts {
        total += k as usize;
        if total > u32::MAX as usize {
            return Err(Error::overflow(format!(
                "more than {} cell vertices exceed the u32 offsets",
                u32::MAX
            )));
        }
        offsets.push(total as u32);
    }
    drop(counts);
    let mut vertices = vec![Point::default(); total];
    let mut labels = vec![0i32; total];
    let mut area = vec![0.0; m];
    let mut perimeter = vec![0.0; m];
    let mut quality = vec![0.0; m];
    let mut on_border = vec![false; m];
    {
        let out = ScatterTarget {
            vertices: vertices.as_mut_ptr(),
            labels: labels.as_mut_ptr(),
            area: area.as_mut_ptr(),
            perimeter: perimeter.as_mut_ptr(),
            quality: quality.as_mut_ptr(),
            on_border: on_border.as_mut_ptr(),
        };
        let out = &out; // captured whole: the struct is Sync, its raw fields are not
        let scatter = |ch: CellChunk| {
            let mut src = 0usize;
            for (i, &c) in ch.cells.iter().enumerate() {
                let c = c as usize;
                let (dst, k) = (offsets[c] as usize, ch.counts[i] as usize);
                // SAFETY: each cell occurs in exactly one chunk (checked above), so the ranges
                // `dst..dst + k` (within `total`, by the offsets) and the slots `c` (< m) that
                // different chunks write never overlap, and the arrays outlive the scatter.
                unsafe {
                    std::ptr::copy_nonoverlapping(
                        ch.vertices[src..].as_ptr(),
                        out.vertices.add(dst),
                        k,
                    );
                    std::ptr::copy_nonoverlapping(
                        ch.labels[src..].as_ptr(),
                        out.labels.add(dst),
                        k,
                    );
                    *out.area.add(c) = ch.area[i];
                    *out.perimeter.add(c) = ch.perimeter[i];
                    *out.quality.add(c) = ch.quality[i];
                    *out.on_border.add(c) = ch.on_border[i];
                }
                src += k;
            }
        };
        if parallel {
            chunks.into_par_iter().for_each(scatter);
        } else {
            chunks.into_iter().for_each(scatter);
        }
    }
    Ok(Tessellation {
        domain,
        offsets,
        vertices,
        labels,
        area,
        perimeter,
        quality,
        on_border,
        ..Tessellation::empty()
    })
}

/// The exact area of the polygon (vertices of the cell of `site`), rounded; `None` for far
/// points.
fn exact_area(site: Point, poly: &[PVertex]) -> Option<f64> {
    let pts: Option<Vec<_>> = poly
        .iter()
        .map(|v| construct::exact_point(site, &v.v))
        .collect();
    let pts = pts?;
    let n = pts.len();
    let mut a2 = exact::Q::default();
    for k in 0..n {
        let (p, q) = (&pts[k], &pts[(k + 1) % n]);
        a2 += &p.x * &q.y - &q.x * &p.y;
    }
    Some(exact::round(&a2) * 0.5)
}

pub(super) const CHUNK: usize = 4096;

/// The tessellation from chunks that hold cells `0..m` in order.
fn concatenate(mut chunks: Vec<CellChunk>, m: usize, domain: Rect) -> Result<Tessellation> {
    let mut all = if chunks.len() == 1 {
        chunks.pop().expect("one chunk")
    } else {
        let total: usize = chunks.iter().map(|c| c.vertices.len()).sum();
        let mut all = CellChunk {
            counts: Vec::with_capacity(m),
            vertices: Vec::with_capacity(total),
            labels: Vec::with_capacity(total),
            area: Vec::with_capacity(m),
            perimeter: Vec::with_capacity(m),
            quality: Vec::with_capacity(m),
            on_border: Vec::with_capacity(m),
            ..CellChunk::default()
        };
        for ch in chunks {
            all.counts.extend_from_slice(&ch.counts);
            all.vertices.extend_from_slice(&ch.vertices);
            all.labels.extend_from_slice(&ch.labels);
            all.area.extend_from_slice(&ch.area);
            all.perimeter.extend_from_slice(&ch.perimeter);
            all.quality.extend_from_slice(&ch.quality);
            all.on_border.extend_from_slice(&ch.on_border);
        }
        all
    };
    let mut offsets = Vec::with_capacity(m + 1);
    offsets.push(0u32);
    let mut total = 0u32;
    for &k in &all.counts {
        total = total.checked_add(k).ok_or_else(|| {
            Error::overflow(format!(
                "more than {} cell vertices exceed the u32 offsets",
                u32::MAX
            ))
        })?;
        offsets.push(total);
    }
    all.vertices.shrink_to_fit();
    all.labels.shrink_to_fit();
    Ok(Tessellation {
        domain,
        offsets,
        vertices: all.vertices,
        labels: all.labels,
        area: all.area,
        perimeter: all.perimeter,
        quality: all.quality,
        on_border: all.on_border,
        ..Tessellation::empty()
    })
}

/// Raw pointers to the output arrays of the scatter, shared by its workers.
pub(super) struct ScatterTarget {
    vertices: *mut Point,
    labels: *mut i32,
    area: *mut f64,
    perimeter: *mut f64,
    quality: *mut f64,
    on_border: *mut bool,
}

// SAFETY: the workers write disjoint elements only (see the scatter in `build`).
unsafe impl Sync for ScatterTarget {}

/// Builds cell `c` into the chunk and returns true, or returns false (pushing nothing) when the
/// cell cannot be decided from the triangulation at hand (see [`split_cells`]).
pub(super) type CellFn<'a> = dyn Fn(usize, &mut Scratch, &mut CellChunk) -> bool + Sync + 'a;

/// Builds the cells listed in `order` (cell indices, in the order that is cache-friendly for
/// the triangulation), in chunks, in parallel when asked.
pub(super) fn run_cells(order: &[u32], parallel: bool, cell_fn: &CellFn<'_>) -> Vec<CellChunk> {
    let chunk = |cells: &[u32]| {
        let mut sc = Scratch::default();
        let mut out = CellChunk::with_capacity(cells.len());
        for &c in cells {
            if cell_fn(c as usize, &mut sc, &mut out) {
                out.cells.push(c);
            } else {
                out.failed.push(c);
            }
        }
        out.stats.exact_vertices = sc.counts.exact;
        out.stats.double_double_vertices = sc.counts.double_double;
        out
    };
    if parallel {
        order.par_chunks(CHUNK).map(chunk).collect()
    } else {
        // One chunk: in cell order it becomes the output arrays without a copy.
        vec![chunk(order)]
    }
}
