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

    /// The bytes its arrays hold (their capacities).
    fn bytes(&self) -> usize {
        use std::mem::size_of;
        (self.cells.capacity() + self.failed.capacity() + self.counts.capacity()) * 4
            + self.vertices.capacity() * size_of::<Point>()
            + self.labels.capacity() * 4
            + (self.area.capacity() + self.perimeter.capacity() + self.quality.capacity()) * 8
            + self.on_border.capacity()
            + self.merged.capacity() * size_of::<(Point, Point)>()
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
    // The edges (vertex k, vertex k + 1) for k = 0 .. n from `first` on, with the vertex
    // before each: iterators over the two halves of the rotation, not indices modulo n.
    let mut prev = poly[if first == 0 { n - 1 } else { first - 1 }].v.rel;
    let mut cur = &poly[first];
    // max(|x|, |y|) of the current vertex's absolute position (for the tolerance filter):
    // computed once per vertex, and the maximum over an edge's two ends is the same value as
    // the maximum over its four coordinates.
    let mag = |p: Point| p.x.abs().max(p.y.abs());
    let mut cur_mag = mag(cur.v.abs);
    let nexts = poly[first + 1..]
        .iter()
        .chain(&poly[..first])
        .chain(std::iter::once(&poly[first]));
    for nx in nexts {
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
            let nx_mag = mag(pb);
            let mag = cur_mag.max(nx_mag);
            cur_mag = nx_mag;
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

fn scatter(
    mut chunks: Vec<CellChunk>,
    m: usize,
    domain: Rect,
    parallel: bool,
) -> Result<Tessellation> {
    // One chunk holding every cell in order (one thread) is the output as it stands.
    if chunks.len() == 1
        && chunks[0].cells.len() == m
        && chunks[0]
            .cells
            .iter()
            .enumerate()
            .all(|(k, &c)| c as usize == k)
    {
        let mut ch = chunks.pop().expect("one chunk");
        ch.vertices.shrink_to_fit();
        ch.labels.shrink_to_fit();
        return from_counts(&ch.counts, m).map(|offsets| Tessellation {
            domain,
            offsets,
            vertices: ch.vertices,
            labels: ch.labels,
            area: ch.area,
            perimeter: ch.perimeter,
            quality: ch.quality,
            on_border: ch.on_border,
            ..Tessellation::empty()
        });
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
    let offsets = from_counts(&counts, m)?;
    drop(counts);
    let total = offsets[m] as usize;
    // The output arrays are reserved, not written: their pages become resident as the chunks
    // are copied in, and each chunk is freed once copied and its memory given back to the
    // system as the copy proceeds ([`release_freed`]), so that the peak stays near the size
    // of the output, not twice it.
    let mut vertices: Vec<Point> = Vec::with_capacity(total);
    let mut labels: Vec<i32> = Vec::with_capacity(total);
    let mut area: Vec<f64> = Vec::with_capacity(m);
    let mut perimeter: Vec<f64> = Vec::with_capacity(m);
    let mut quality: Vec<f64> = Vec::with_capacity(m);
    let mut on_border: Vec<bool> = Vec::with_capacity(m);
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
        let offsets = &offsets;
        let freed = std::sync::atomic::AtomicUsize::new(0);
        let scatter = |ch: CellChunk| {
            let mut src = 0usize;
            for (i, &c) in ch.cells.iter().enumerate() {
                let c = c as usize;
                let (dst, k) = (offsets[c] as usize, ch.counts[i] as usize);
                // SAFETY: each cell occurs in exactly one chunk (checked above), so the ranges
                // `dst..dst + k` (within `total`, by the offsets) and the slots `c` (< m) that
                // different chunks write never overlap, and they lie within the reserved
                // capacities, which outlive the scatter.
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
                    out.area.add(c).write(ch.area[i]);
                    out.perimeter.add(c).write(ch.perimeter[i]);
                    out.quality.add(c).write(ch.quality[i]);
                    out.on_border.add(c).write(ch.on_border[i]);
                }
                src += k;
            }
            let bytes = ch.bytes();
            drop(ch);
            release_freed(&freed, bytes);
        };
        if parallel {
            chunks.into_par_iter().rev().for_each(scatter);
        } else {
            chunks.into_iter().rev().for_each(scatter);
        }
    }
    // SAFETY: every cell was copied exactly once (the counts check): the first `total`
    // vertices and labels (the sum of the cells' counts, by the offsets) and the `m` per-cell
    // values are initialised.
    unsafe {
        vertices.set_len(total);
        labels.set_len(total);
        area.set_len(m);
        perimeter.set_len(m);
        quality.set_len(m);
        on_border.set_len(m);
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

/// Bytes freed between two returns of free memory to the system in [`scatter`].
const RELEASE_EVERY: usize = 16 << 20;

/// Counts `bytes` more freed by the scatter in `freed`, and every [`RELEASE_EVERY`] bytes
/// asks the allocator to give its free pages back to the system. The chunks are heap blocks
/// below glibc's mmap threshold, which `free` keeps in the arenas; without this the scatter's
/// peak would hold the chunks and the output at once.
fn release_freed(freed: &std::sync::atomic::AtomicUsize, bytes: usize) {
    let before = freed.fetch_add(bytes, std::sync::atomic::Ordering::Relaxed);
    if before / RELEASE_EVERY != (before + bytes) / RELEASE_EVERY {
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        // SAFETY: malloc_trim only returns free memory of the allocator's arenas to the system.
        unsafe {
            libc::malloc_trim(0);
        }
    }
}

/// The cell offsets (`m + 1`, from 0) of the per-cell vertex counts.
fn from_counts(counts: &[u32], m: usize) -> Result<Vec<u32>> {
    debug_assert_eq!(counts.len(), m);
    let mut offsets = Vec::with_capacity(m + 1);
    offsets.push(0u32);
    let mut total = 0u32;
    for &k in counts {
        total = total.checked_add(k).ok_or_else(|| {
            Error::overflow(format!(
                "more than {} cell vertices exceed the u32 offsets",
                u32::MAX
            ))
        })?;
        offsets.push(total);
    }
    Ok(offsets)
}

/// The exact area of the polygon (vertices of the cell of `site`), rounded; `None` for far
/// points. In integer arithmetic on one common denominator, rounded once; in rationals where
/// that rounding does not cover the range.
fn exact_area(site: Point, poly: &[PVertex]) -> Option<f64> {
    let low = exact::common_low(poly.iter().flat_map(|v| construct::def_values(site, &v.v)));
    // Vertex by vertex: a cell of 100k vertices (the apex of a fan) holds two exact vertices,
    // not 100k.
    let mut a2 = exact::Area2::new();
    for v in poly {
        a2.push(&construct::exact_ipoint(site, &v.v, low)?);
    }
    if let Some(a2) = a2.rounded(low) {
        return Some(a2 * 0.5);
    }
    exact_area_rational(site, poly)
}

/// [`exact_area`] in rational arithmetic (vertex by vertex, as there).
fn exact_area_rational(site: Point, poly: &[PVertex]) -> Option<f64> {
    let mut pts = poly.iter().map(|v| construct::exact_point(site, &v.v));
    let Some(first) = pts.next() else {
        return Some(0.0);
    };
    let first = first?;
    let mut a2 = exact::Q::default();
    let mut prev = first.clone();
    for p in pts {
        let p = p?;
        a2 += &prev.x * &p.y - &p.x * &prev.y;
        prev = p;
    }
    a2 += &prev.x * &first.y - &first.x * &prev.y;
    Some(exact::round(&a2) * 0.5)
}

/// The most cells in a chunk of the parallel construction.
pub(super) const CHUNK: usize = 4096;
/// The fewest cells in a chunk, unless there are fewer cells.
const MIN_CHUNK: usize = 512;

/// Cells per chunk when `n` cells are built in parallel: at least four chunks per thread when
/// that leaves [`MIN_CHUNK`] cells or more in each (so that a few thousand cells are shared out
/// rather than built by one thread), at most [`CHUNK`].
fn chunk_len(n: usize, threads: usize) -> usize {
    n.div_ceil(4 * threads.max(1)).clamp(MIN_CHUNK, CHUNK)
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

// SAFETY: the workers write disjoint elements only (see `scatter`).
unsafe impl Sync for ScatterTarget {}

/// Builds cell `c` into the chunk and returns true, or returns false (pushing nothing) when the
/// cell cannot be decided from the triangulation at hand (see [`split_cells`]).
pub(super) type CellFn<'a> = dyn Fn(usize, &mut Scratch, &mut CellChunk) -> bool + Sync + 'a;

/// Builds the cells listed in `order` (cell indices, in the order that is cache-friendly for
/// the triangulation), in chunks, in parallel when asked.
pub(super) fn run_cells(order: &[u32], parallel: bool, cell_fn: &CellFn<'_>) -> Vec<CellChunk> {
    let chunk = |cells: &[u32]| {
        let mut sc = Scratch::for_cells(cells.len());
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
        let len = chunk_len(order.len(), rayon::current_num_threads());
        order.par_chunks(len).map(chunk).collect()
    } else {
        // One chunk: in cell order it becomes the output arrays without a copy.
        vec![chunk(order)]
    }
}

#[cfg(test)]
mod chunk_tests {
    use super::{chunk_len, CHUNK, MIN_CHUNK};

    #[test]
    fn chunks_share_small_inputs_and_stay_bounded() {
        assert_eq!(chunk_len(100, 2), MIN_CHUNK); // one chunk of 100
        assert_eq!(chunk_len(4000, 2), 512); // 8 chunks
        assert_eq!(chunk_len(10_000, 2), 1250); // 8 chunks
        assert_eq!(chunk_len(1_000_000, 2), CHUNK);
        assert_eq!(chunk_len(1_000_000, 0), CHUNK);
        assert_eq!(chunk_len(20_000, 8), 625);
    }
}
