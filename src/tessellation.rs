//! The Voronoi tessellation of a set of sites, every cell clipped to a domain rectangle.
//!
//! # Algorithm
//!
//! 1. Validate (finite, in range, inside the domain), normalise `-0.0` to `0.0` and sort the sites
//!    along a Hilbert curve over the domain; equal sites become adjacent and share one cell.
//!    Cells are numbered in this order (not in input order): [`Tessellation::input_cells`] maps
//!    each input site to its cell, [`Tessellation::sites`] each cell to its site.
//! 2. If all distinct sites are collinear (decided exactly), the cells are parallel strips: each
//!    is the domain clipped by the bisectors with its predecessor and successor along the line.
//! 3. Otherwise the Delaunay triangulation is built by `spade`, seeded with a non-degenerate
//!    triangle and then inserted in Hilbert order (near-linear on every input shape; spade's
//!    `bulk_load` is quadratic on collinear-plus-one-point input).
//! 4. A cell whose ring of circumcentres lies inside the domain is that ring; any other cell
//!    (on the convex hull, or crossing the border) is the domain clipped by the bisectors of its
//!    Delaunay neighbours. Delaunay edges whose two triangles are co-circular (exact in-circle
//!    test) are dual to zero-length Voronoi edges and are dropped, so every interior cell of a
//!    square lattice is an exact square with four vertices.
//!
//! 5. With two or more threads and at least 20k sites, the Hilbert order is cut in halves that
//!    are triangulated in parallel, each with a halo of the other half's sites near the seam; a
//!    cell is taken from its half only when every site that could cut it is in that
//!    triangulation, and the few other seam cells are rebuilt from a third triangulation. The
//!    vertices of clipped cells are recomputed from the two lines meeting at each, so the result
//!    is bitwise the same for every thread count (for input whose Delaunay triangulation is
//!    unique, i.e. without co-circular sites).
//!
//! Constructions are computed relative to each cell's site (see [`crate::geometry`]).
//!
//! Cells are stored in flat arrays: cell `c` owns vertices `offsets[c]..offsets[c+1]` of
//! [`Tessellation::vertices`], counter-clockwise (positive shoelace area), and for each vertex
//! the label of the edge that starts there: the neighbouring cell's index, or one of the
//! negative `BORDER_*` codes when the edge lies on the domain border.

use crate::error::{check_finite, Error, ErrorKind, Result};
use crate::geometry::{
    check_coordinate_range, clip_halfplane, dedup_consecutive_by, incircle, orient2d, LVertex,
    Point, Rect, Snap,
};
use crate::quality::{quality_from_parts, QualitySummary};
use rayon::prelude::*;
use spade::handles::FixedVertexHandle;
use spade::{DelaunayTriangulation, HasPosition, Point2, Triangulation};

/// Edge label: the edge lies on the domain's `y = y_min` side.
pub const BORDER_Y_MIN: i32 = -1;
/// Edge label: the edge lies on the domain's `x = x_max` side.
pub const BORDER_X_MAX: i32 = -2;
/// Edge label: the edge lies on the domain's `y = y_max` side.
pub const BORDER_Y_MAX: i32 = -3;
/// Edge label: the edge lies on the domain's `x = x_min` side.
pub const BORDER_X_MIN: i32 = -4;

/// Largest number of input sites accepted (cell and neighbour indices are stored as `i32`).
pub const MAX_SITES: usize = i32::MAX as usize;

/// Options for building a tessellation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TessellationOptions {
    /// Worker threads for the cell construction: 0 uses rayon's global pool (all cores, or
    /// `RAYON_NUM_THREADS`), 1 runs on the calling thread only, `k` uses a pool of `k` threads.
    pub threads: usize,
}

/// A clipped Voronoi tessellation. See the [module docs](self).
#[derive(Debug, Clone)]
pub struct Tessellation {
    domain: Rect,
    sites: Vec<Point>,
    input_cell: Vec<u32>,
    offsets: Vec<u32>,
    vertices: Vec<Point>,
    labels: Vec<i32>,
    area: Vec<f64>,
    perimeter: Vec<f64>,
    quality: Vec<f64>,
    on_border: Vec<bool>,
}

/// Read-only view of one cell.
#[derive(Debug, Clone, Copy)]
pub struct Cell<'a> {
    /// The cell's site.
    pub site: Point,
    /// Vertices, counter-clockwise.
    pub vertices: &'a [Point],
    /// Per vertex `k`: the label of the edge from vertex `k` to vertex `k + 1` (neighbour cell
    /// index, or a negative `BORDER_*` code).
    pub edge_labels: &'a [i32],
    /// Area.
    pub area: f64,
    /// Perimeter.
    pub perimeter: f64,
    /// Quality `4 tan(pi/n) A / sum(l^2)`.
    pub quality: f64,
    /// Whether an edge of the cell lies on the domain border.
    pub on_border: bool,
}

impl Cell<'_> {
    /// Indices of the neighbouring cells, one per shared edge, counter-clockwise.
    pub fn neighbors(&self) -> impl Iterator<Item = usize> + '_ {
        self.edge_labels
            .iter()
            .filter(|&&l| l >= 0)
            .map(|&l| l as usize)
    }

    /// Edge lengths, edge `k` running from vertex `k` to vertex `k + 1`.
    pub fn edge_lengths(&self) -> impl Iterator<Item = f64> + '_ {
        let n = self.vertices.len();
        (0..n).map(move |k| {
            (self.vertices[(k + 1) % n] - self.vertices[k])
                .norm2()
                .sqrt()
        })
    }
}

#[derive(Clone, Copy)]
struct SiteVertex {
    pos: Point2<f64>,
    cell: u32,
}

impl HasPosition for SiteVertex {
    type Scalar = f64;
    fn position(&self) -> Point2<f64> {
        self.pos
    }
}

type Dt = DelaunayTriangulation<SiteVertex>;

/// Per-cell output of the cell builder, accumulated per chunk.
#[derive(Default)]
struct CellChunk {
    cells: Vec<u32>,
    failed: Vec<u32>,
    counts: Vec<u32>,
    vertices: Vec<Point>,
    labels: Vec<i32>,
    area: Vec<f64>,
    perimeter: Vec<f64>,
    quality: Vec<f64>,
    on_border: Vec<bool>,
}

impl CellChunk {
    /// Room for `cells` cells of about six vertices.
    fn with_capacity(cells: usize) -> Self {
        let v = cells * 6 + cells / 2;
        CellChunk {
            cells: Vec::with_capacity(cells),
            failed: Vec::new(),
            counts: Vec::with_capacity(cells),
            vertices: Vec::with_capacity(v),
            labels: Vec::with_capacity(v),
            area: Vec::with_capacity(cells),
            perimeter: Vec::with_capacity(cells),
            quality: Vec::with_capacity(cells),
            on_border: Vec::with_capacity(cells),
        }
    }

    /// Appends a cell given relative to its site; vertices that coincide once translated back
    /// to absolute coordinates are merged first.
    fn push(&mut self, site: Point, poly: &mut Vec<LVertex>) {
        dedup_consecutive_by(poly, |p| p + site);
        // Start at the edge with the smallest label (labels are distinct within a cell), so the
        // stored polygon does not depend on which triangulation or thread produced it.
        if let Some(first) = (0..poly.len()).min_by_key(|&k| poly[k].label) {
            poly.rotate_left(first);
        }
        let n = poly.len();
        let mut a2 = 0.0;
        let mut per = 0.0;
        let mut sum_l2 = 0.0;
        let mut border = false;
        for k in 0..n {
            let p = poly[k].p;
            let q = poly[if k + 1 == n { 0 } else { k + 1 }].p;
            a2 += p.cross(q);
            let l2 = (q - p).norm2();
            sum_l2 += l2;
            per += l2.sqrt();
            border |= poly[k].label < 0;
            self.vertices.push(p + site);
            self.labels.push(poly[k].label);
        }
        let area = 0.5 * a2;
        self.counts.push(n as u32);
        self.area.push(area);
        self.perimeter.push(per);
        self.quality.push(quality_from_parts(n, area, sum_l2));
        self.on_border.push(border);
    }
}

/// A Delaunay neighbour of a cell's site: its position, its cell, and whether the face to the
/// left of the edge towards it is an inner face.
type Neighbor = (Point, i32, bool);

/// Reusable scratch buffers of one worker.
#[derive(Default)]
struct Scratch {
    a: Vec<LVertex>,
    b: Vec<LVertex>,
    nbr: Vec<Neighbor>,
}

impl Tessellation {
    /// Builds the clipped Voronoi tessellation of `sites` in `domain` with default options.
    ///
    /// Errors: no sites, too many sites, NaN/inf or out-of-range coordinates (the message names
    /// the site index), a site outside the domain, an empty or inverted domain.
    pub fn new(sites: &[Point], domain: Rect) -> Result<Self> {
        Self::with_options(sites, domain, &TessellationOptions::default())
    }

    /// Builds the tessellation with explicit [`TessellationOptions`].
    pub fn with_options(
        sites: &[Point],
        domain: Rect,
        options: &TessellationOptions,
    ) -> Result<Self> {
        domain.validate()?;
        if sites.is_empty() {
            return Err(Error::invalid(
                "no sites: a tessellation needs at least one site",
            ));
        }
        if sites.len() > MAX_SITES {
            return Err(Error::overflow(format!(
                "{} sites exceed the maximum of {MAX_SITES}",
                sites.len()
            )));
        }
        let pts = validate_sites(sites, &domain)?;
        let order = hilbert_order(&pts, &domain, options.threads != 1);

        // Group equal sites (adjacent after the sort); cells are numbered along the Hilbert
        // curve, so that neighbouring cells are close in memory.
        let n = pts.len();
        let mut input_cell = vec![0u32; n];
        let mut sites_out = Vec::new();
        let mut i = 0;
        while i < n {
            let r = order[i] as usize;
            let cell = sites_out.len() as u32;
            sites_out.push(pts[r]);
            while i < n && pts[order[i] as usize] == pts[r] {
                input_cell[order[i] as usize] = cell;
                i += 1;
            }
        }
        drop(order);
        drop(pts);
        let hilbert_cells: Vec<u32> = (0..sites_out.len() as u32).collect();

        let run = |f: &(dyn Fn() -> Result<Tessellation> + Sync)| -> Result<Tessellation> {
            match options.threads {
                0 | 1 => f(),
                k => rayon::ThreadPoolBuilder::new()
                    .num_threads(k)
                    .build()
                    .map_err(|e| Error::internal(format!("cannot start {k} threads: {e}")))?
                    .install(f),
            }
        };
        let parallel = options.threads != 1;
        let mut t = run(&|| build(&sites_out, &hilbert_cells, domain, parallel))?;
        // Moved in rather than copied by `build`: at 1M sites that is 20 MB less at the peak.
        t.sites = sites_out;
        t.input_cell = input_cell;
        Ok(t)
    }

    /// The domain rectangle.
    pub fn domain(&self) -> Rect {
        self.domain
    }

    /// Number of cells (distinct sites).
    pub fn cell_count(&self) -> usize {
        self.sites.len()
    }

    /// Number of input sites (duplicates included).
    pub fn input_count(&self) -> usize {
        self.input_cell.len()
    }

    /// The distinct sites; `sites()[c]` is the site of cell `c`.
    pub fn sites(&self) -> &[Point] {
        &self.sites
    }

    /// For each input site, the index of its cell.
    pub fn input_cells(&self) -> &[u32] {
        &self.input_cell
    }

    /// Vertex offsets: cell `c` owns vertices `offsets()[c]..offsets()[c + 1]`.
    pub fn offsets(&self) -> &[u32] {
        &self.offsets
    }

    /// All cell vertices, cell after cell.
    pub fn vertices(&self) -> &[Point] {
        &self.vertices
    }

    /// All edge labels, parallel to [`Self::vertices`].
    pub fn edge_labels(&self) -> &[i32] {
        &self.labels
    }

    /// Cell areas.
    pub fn areas(&self) -> &[f64] {
        &self.area
    }

    /// Cell perimeters.
    pub fn perimeters(&self) -> &[f64] {
        &self.perimeter
    }

    /// Cell qualities `4 tan(pi/n) A / sum(l^2)`.
    pub fn qualities(&self) -> &[f64] {
        &self.quality
    }

    /// Per cell: whether an edge lies on the domain border.
    pub fn on_border(&self) -> &[bool] {
        &self.on_border
    }

    /// Cell `c`, or `None` when out of range.
    pub fn cell(&self, c: usize) -> Option<Cell<'_>> {
        if c >= self.sites.len() {
            return None;
        }
        let (s, e) = (self.offsets[c] as usize, self.offsets[c + 1] as usize);
        Some(Cell {
            site: self.sites[c],
            vertices: &self.vertices[s..e],
            edge_labels: &self.labels[s..e],
            area: self.area[c],
            perimeter: self.perimeter[c],
            quality: self.quality[c],
            on_border: self.on_border[c],
        })
    }

    /// Iterates over all cells in index order.
    pub fn cells(&self) -> impl Iterator<Item = Cell<'_>> + '_ {
        (0..self.cell_count()).map(move |c| self.cell(c).expect("in range"))
    }

    /// Quality summary (`q_all` and the rest) with a histogram of `bins` bins over `[0, 1]`.
    pub fn summary(&self, bins: usize) -> QualitySummary {
        let interior: Vec<bool> = self.on_border.iter().map(|&b| !b).collect();
        QualitySummary::from_qualities(&self.quality, &interior, bins)
            .expect("a tessellation has at least one cell")
    }

    /// The paper's `q_all`: the mean cell quality.
    pub fn mean_quality(&self) -> f64 {
        self.quality.iter().sum::<f64>() / self.quality.len() as f64
    }
}

fn validate_sites(sites: &[Point], domain: &Rect) -> Result<Vec<Point>> {
    let mut pts = Vec::with_capacity(sites.len());
    for (i, p) in sites.iter().enumerate() {
        check_finite(p.x, || format!("site {i} x"))?;
        check_finite(p.y, || format!("site {i} y"))?;
        check_coordinate_range(p.x, || format!("site {i} x"))?;
        check_coordinate_range(p.y, || format!("site {i} y"))?;
        if !domain.contains(*p) {
            return Err(Error::new(
                ErrorKind::OutsideDomain,
                format!(
                    "site {i} ({}, {}) lies outside the domain [{}, {}] x [{}, {}]",
                    p.x, p.y, domain.x_min, domain.x_max, domain.y_min, domain.y_max
                ),
            ));
        }
        // `+ 0.0` turns -0.0 into 0.0 so that both are the same site.
        pts.push(Point::new(p.x + 0.0, p.y + 0.0));
    }
    Ok(pts)
}

/// Hilbert curve index of `(x, y)` on a `2^order x 2^order` grid (the classic `xy2d`).
fn hilbert_index(order: u32, x: u32, y: u32) -> u64 {
    let n = 1u32 << order;
    let (mut x, mut y) = (x, y);
    let mut d: u64 = 0;
    let mut s = n >> 1;
    while s > 0 {
        let rx = (x & s != 0) as u32;
        let ry = (y & s != 0) as u32;
        d += (s as u64) * (s as u64) * ((3 * rx) ^ ry) as u64;
        if ry == 0 {
            if rx == 1 {
                x = n - 1 - x;
                y = n - 1 - y;
            }
            std::mem::swap(&mut x, &mut y);
        }
        s >>= 1;
    }
    d
}

/// Input indices sorted by (Hilbert index, x, y, index).
pub(crate) fn hilbert_order(pts: &[Point], domain: &Rect, parallel: bool) -> Vec<u32> {
    const ORDER: u32 = 16;
    let cells = ((1u32 << ORDER) - 1) as f64;
    let sx = cells / domain.width();
    let sy = cells / domain.height();
    let quant = |v: f64, lo: f64, s: f64| (((v - lo) * s).max(0.0) as u32).min((1 << ORDER) - 1);
    let mut keys: Vec<(u64, u32)> = pts
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let hx = quant(p.x, domain.x_min, sx);
            let hy = quant(p.y, domain.y_min, sy);
            (hilbert_index(ORDER, hx, hy), i as u32)
        })
        .collect();
    let cmp = |a: &(u64, u32), b: &(u64, u32)| {
        a.0.cmp(&b.0)
            .then_with(|| {
                let (p, q) = (pts[a.1 as usize], pts[b.1 as usize]);
                p.x.total_cmp(&q.x).then(p.y.total_cmp(&q.y))
            })
            .then(a.1.cmp(&b.1))
    };
    if parallel {
        keys.par_sort_unstable_by(cmp);
    } else {
        keys.sort_unstable_by(cmp);
    }
    keys.into_iter().map(|k| k.1).collect()
}

/// The cells of the distinct `sites` (in cell order); the caller fills in `sites` and
/// `input_cell` of the result.
fn build(
    sites: &[Point],
    hilbert_cells: &[u32],
    domain: Rect,
    parallel: bool,
) -> Result<Tessellation> {
    let m = sites.len();
    let seed = find_seed(sites, hilbert_cells);

    let chunks: Vec<CellChunk> = match seed {
        None => {
            // One site, two sites, or all collinear: strips along the line.
            let mut line: Vec<u32> = (0..m as u32).collect();
            line.sort_unstable_by(|&i, &j| {
                let (p, q) = (sites[i as usize], sites[j as usize]);
                p.x.total_cmp(&q.x).then(p.y.total_cmp(&q.y))
            });
            let mut prev_next = vec![(u32::MAX, u32::MAX); m];
            for w in line.windows(2) {
                prev_next[w[0] as usize].1 = w[1];
                prev_next[w[1] as usize].0 = w[0];
            }
            let cell_fn = |c: usize, sc: &mut Scratch, out: &mut CellChunk| {
                sc.nbr.clear();
                let (p, q) = prev_next[c];
                for o in [p, q] {
                    if o != u32::MAX {
                        sc.nbr.push((sites[o as usize], o as i32, true));
                    }
                }
                clip_cell(sites[c], &domain, sc);
                out.push(sites[c], &mut sc.a);
                true
            };
            run_cells(&line, parallel, &cell_fn)
        }
        Some(seed) => {
            let split = if parallel && m >= SPLIT_MIN_SITES && rayon::current_num_threads() >= 2 {
                split_cells(sites, hilbert_cells, &domain)?
            } else {
                None
            };
            match split {
                Some(chunks) => chunks,
                None => {
                    let dt = triangulate(sites, hilbert_cells, seed)?;
                    let handle_of = handles(&dt, m);
                    let cell_fn = |c: usize, sc: &mut Scratch, out: &mut CellChunk| {
                        delaunay_cell(sites[c], dt.vertex(handle_of[c]), &domain, sc);
                        out.push(sites[c], &mut sc.a);
                        true
                    };
                    run_cells(hilbert_cells, parallel, &cell_fn)
                }
            }
        }
    };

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
        sites: Vec::new(),
        input_cell: Vec::new(),
        offsets,
        vertices,
        labels,
        area,
        perimeter,
        quality,
        on_border,
    })
}

const CHUNK: usize = 4096;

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
        sites: Vec::new(),
        input_cell: Vec::new(),
        offsets,
        vertices: all.vertices,
        labels: all.labels,
        area: all.area,
        perimeter: all.perimeter,
        quality: all.quality,
        on_border: all.on_border,
    })
}

/// Raw pointers to the output arrays of the scatter, shared by its workers.
struct ScatterTarget {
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
type CellFn<'a> = dyn Fn(usize, &mut Scratch, &mut CellChunk) -> bool + Sync + 'a;

/// Builds the cells listed in `order` (cell indices, in the order that is cache-friendly for
/// the triangulation), in chunks, in parallel when asked.
fn run_cells(order: &[u32], parallel: bool, cell_fn: &CellFn<'_>) -> Vec<CellChunk> {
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
        out
    };
    if parallel {
        order.par_chunks(CHUNK).map(chunk).collect()
    } else {
        // One chunk: in cell order it becomes the output arrays without a copy.
        vec![chunk(order)]
    }
}

/// Delaunay triangulation of the sites `list` (cell indices, in Hilbert order), starting from the
/// non-degenerate triangle `seed`.
fn triangulate(sites: &[Point], list: &[u32], seed: (usize, usize, usize)) -> Result<Dt> {
    let n = list.len();
    let mut dt = Dt::with_capacity(n, 3 * n, 2 * n);
    let sv = |c: usize| SiteVertex {
        pos: Point2::new(sites[c].x, sites[c].y),
        cell: c as u32,
    };
    let ins = |dt: &mut Dt, c: usize| {
        dt.insert(sv(c))
            .map_err(|e| Error::internal(format!("spade rejected site of cell {c}: {e:?}")))
    };
    for c in [seed.0, seed.1, seed.2] {
        ins(&mut dt, c)?;
    }
    for &c in list {
        let c = c as usize;
        if c != seed.0 && c != seed.1 && c != seed.2 {
            ins(&mut dt, c)?;
        }
    }
    if dt.num_vertices() != n {
        return Err(Error::internal(format!(
            "triangulation has {} vertices for {n} distinct sites",
            dt.num_vertices()
        )));
    }
    Ok(dt)
}

/// A non-degenerate triangle (decided exactly) among the sites `list`, in list order.
fn find_seed(sites: &[Point], list: &[u32]) -> Option<(usize, usize, usize)> {
    if list.len() < 3 {
        return None;
    }
    let (a, b) = (list[0] as usize, list[1] as usize);
    list[2..]
        .iter()
        .map(|&c| c as usize)
        .find(|&c| orient2d(sites[a], sites[b], sites[c]) != 0.0)
        .map(|c| (a, b, c))
}

/// For each of the `m` cells, its vertex handle in `dt` (unused entries for absent cells).
fn handles(dt: &Dt, m: usize) -> Vec<FixedVertexHandle> {
    let mut h = vec![FixedVertexHandle::from_index(0); m];
    for v in dt.vertices() {
        h[v.data().cell as usize] = v.fix();
    }
    h
}

/// Below this many sites the two-thread split does not pay for its seam work.
const SPLIT_MIN_SITES: usize = 20_000;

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

    fn index(&self, v: f64, lo: f64, n: usize) -> usize {
        let t = ((v - lo) * self.inv_h).floor();
        if t <= 0.0 {
            0
        } else {
            (t as usize).min(n - 1)
        }
    }

    fn cell(&self, p: Point) -> usize {
        self.index(p.y, self.y0, self.ny) * self.nx + self.index(p.x, self.x0, self.nx)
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
fn for_each_disk_cell(
    grid: &Grid,
    s: Point,
    poly: &[LVertex],
    mut f: impl FnMut(usize) -> bool,
) -> bool {
    for v in poly {
        let r = v.p.norm2().sqrt() * (1.0 + 1e-9) + 1e-9 / grid.inv_h;
        let (x0, x1, y0, y1) = grid.range(s + v.p, r);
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
/// are rebuilt from a third triangulation of every site near them. The result is the same
/// tessellation as the one-triangulation construction. `None` when a half is degenerate.
fn split_cells(
    sites: &[Point],
    hilbert_cells: &[u32],
    domain: &Rect,
) -> Result<Option<Vec<CellChunk>>> {
    #[cfg(not(test))]
    const HALO_RINGS: usize = 2;
    // Tests shrink the halo to exercise the seam rebuild.
    #[cfg(test)]
    #[allow(non_snake_case)]
    let HALO_RINGS: usize = tests::HALO_RINGS.load(std::sync::atomic::Ordering::Relaxed);
    let m = sites.len();
    let half = m / 2;
    let (h1, h2) = hilbert_cells.split_at(half);
    let grid = Grid::new(domain, m);
    let ng = grid.nx * grid.ny;
    let mut side = vec![0u8; m];
    for &c in h2 {
        side[c as usize] = 1;
    }
    // Which halves have sites in each grid cell (bit 0: first half, bit 1: second).
    let mut has = vec![0u8; ng];
    for (c, p) in sites.iter().enumerate() {
        has[grid.cell(*p)] |= 1 << side[c];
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
    let list1 = with_halo(h1, h2, 0);
    let list2 = with_halo(h2, h1, 1);
    let (Some(seed1), Some(seed2)) = (find_seed(sites, h1), find_seed(sites, h2)) else {
        return Ok(None);
    };
    let (dt1, dt2) = rayon::join(
        || triangulate(sites, &list1, seed1),
        || triangulate(sites, &list2, seed2),
    );
    let (dt1, dt2) = (dt1?, dt2?);
    drop((list1, list2));
    let (hd1, hd2) = rayon::join(|| handles(&dt1, m), || handles(&dt2, m));
    let half_cell = |dt: &Dt, hd: &[FixedVertexHandle], c: usize, sc: &mut Scratch| {
        delaunay_cell(sites[c], dt.vertex(hd[c]), domain, sc);
    };
    let safe_in = |k: u8, c: usize, sc: &Scratch| {
        for_each_disk_cell(&grid, sites[c], &sc.a, |g| covered[g] & (1 << k) != 0)
    };
    let f1 = |c: usize, sc: &mut Scratch, out: &mut CellChunk| {
        half_cell(&dt1, &hd1, c, sc);
        safe_in(0, c, sc) && {
            out.push(sites[c], &mut sc.a);
            true
        }
    };
    let f2 = |c: usize, sc: &mut Scratch, out: &mut CellChunk| {
        half_cell(&dt2, &hd2, c, sc);
        safe_in(1, c, sc) && {
            out.push(sites[c], &mut sc.a);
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
        if side[c] == 0 {
            half_cell(&dt1, &hd1, c, &mut sc);
        } else {
            half_cell(&dt2, &hd2, c, &mut sc);
        }
        needed[grid.cell(sites[c])] = true;
        for_each_disk_cell(&grid, sites[c], &sc.a, |g| {
            needed[g] = true;
            true
        });
    }
    drop((dt1, dt2, hd1, hd2));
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
    tests::SEAM_REBUILDS.fetch_add(failed.len(), std::sync::atomic::Ordering::Relaxed);
    let dt = triangulate(sites, &seam, seed)?;
    let hd = handles(&dt, m);
    let f = |c: usize, sc: &mut Scratch, out: &mut CellChunk| {
        delaunay_cell(sites[c], dt.vertex(hd[c]), domain, sc);
        out.push(sites[c], &mut sc.a);
        true
    };
    chunks.extend(run_cells(&failed, true, &f));
    Ok(Some(chunks))
}

#[inline]
fn p(v: Point2<f64>) -> Point {
    Point::new(v.x, v.y)
}

/// Circumcentre of the counter-clockwise triangle `(s, b, c)`, relative to `s`.
#[inline]
fn circumcenter_rel(s: Point, b: Point, c: Point) -> Point {
    let u = b - s;
    let v = c - s;
    // The exact orientation gives the denominator's sign and an accurate value.
    let d = 2.0 * orient2d(s, b, c);
    let (u2, v2) = (u.norm2(), v.norm2());
    Point::new((v.y * u2 - u.y * v2) / d, (u.x * v2 - v.x * u2) / d)
}

/// Computes the clipped cell of the site `s` (Delaunay vertex `vh`) into `sc.a`.
fn delaunay_cell(
    s: Point,
    vh: spade::handles::VertexHandle<'_, SiteVertex>,
    domain: &Rect,
    sc: &mut Scratch,
) {
    // Neighbours in counter-clockwise order with "left face is inner".
    sc.nbr.clear();
    let mut all_inner = true;
    for e in vh.out_edges() {
        let inner = !e.face().is_outer();
        all_inner &= inner;
        sc.nbr
            .push((p(e.to().position()), e.to().data().cell as i32, inner));
    }
    let k = sc.nbr.len();
    // Edge j (to neighbour j) is degenerate (dual to a zero-length Voronoi edge) when both its
    // triangles are inner and co-circular: left (s, w_j, w_{j+1}), right (s, w_{j-1}, w_j).
    let degenerate = |nbr: &[Neighbor], j: usize| {
        let (wj, _, left_inner) = nbr[j];
        let (wprev, _, right_inner) = nbr[(j + k - 1) % k];
        let wnext = nbr[(j + 1) % k].0;
        left_inner && right_inner && incircle(s, wj, wnext, wprev) == 0.0
    };

    if all_inner {
        // Ring of circumcentres: vertex j is the circumcentre of the left face of edge j; the
        // edge from vertex j to vertex j+1 is dual to Delaunay edge j+1.
        let (xl, xh) = (domain.x_min - s.x, domain.x_max - s.x);
        let (yl, yh) = (domain.y_min - s.y, domain.y_max - s.y);
        sc.a.clear();
        let mut inside = true;
        for j in 0..k {
            let jn = (j + 1) % k;
            if degenerate(&sc.nbr, jn) {
                continue;
            }
            let c = circumcenter_rel(s, sc.nbr[j].0, sc.nbr[jn].0);
            inside &= c.x >= xl && c.x <= xh && c.y >= yl && c.y <= yh;
            sc.a.push(LVertex {
                p: c,
                label: sc.nbr[jn].1,
            });
        }
        if inside && sc.a.len() >= 3 {
            return;
        }
    }
    if k > HALFPLANE_MAX_DEGREE {
        // Clipping by k bisectors one after another costs O(k^2) when the cell has O(k)
        // vertices (the apex of collinear-plus-one-point input); walk the ring instead, unless
        // its circumcentres lie far outside the domain (nearly flat triangles), where the ring
        // is ill-conditioned and the bisector clipping below stays accurate.
        if !all_inner {
            hull_chain(s, domain, sc, &degenerate);
        }
        let reach = 4.0 * (domain.width() + domain.height());
        let well_conditioned =
            sc.a.iter()
                .all(|v| v.label == FAR_BOX || v.p.norm2().sqrt() <= reach);
        if well_conditioned {
            clip_to_domain(s, domain, sc);
            return;
        }
    }
    // Hull cell, or a ring crossing the border: clip the domain by the bisectors.
    let mut write = 0;
    for j in 0..k {
        if !degenerate(&sc.nbr, j) {
            sc.nbr[write] = sc.nbr[j];
            write += 1;
        }
    }
    sc.nbr.truncate(write);
    // A canonical clipping order: the result does not depend on the triangulation's edge order.
    sc.nbr.sort_unstable_by_key(|w| w.1);
    clip_cell(s, domain, sc);
}

/// Above this Delaunay degree a hull cell is built from its ring of circumcentres and rays
/// (linear in the degree) instead of clipping the domain by every bisector (quadratic).
const HALFPLANE_MAX_DEGREE: usize = 16;

/// Label of the edges of the far bounding box in [`hull_chain`]; they are always clipped away.
const FAR_BOX: i32 = i32::MIN;

/// The unbounded cell of the hull site `s` (relative to `s`), cut to a far box that contains the
/// domain and every circumcentre with a margin: the ring of circumcentres of the inner faces, the
/// two rays dual to the hull edges, and the far box's corners between them. Left in `sc.a`.
fn hull_chain(
    s: Point,
    domain: &Rect,
    sc: &mut Scratch,
    degenerate: &dyn Fn(&[Neighbor], usize) -> bool,
) {
    let k = sc.nbr.len();
    // The out-edge whose left face is the outer face.
    let j0 = (0..k).find(|&j| !sc.nbr[j].2).expect("a hull vertex");
    sc.a.clear();
    let (mut bx0, mut bx1) = (domain.x_min - s.x, domain.x_max - s.x);
    let (mut by0, mut by1) = (domain.y_min - s.y, domain.y_max - s.y);
    // Circumcentres of the inner faces j0+1 .. j0-1 (CCW); vertex j starts the edge dual to j+1.
    for step in 1..k {
        let j = (j0 + step) % k;
        let jn = (j + 1) % k;
        if jn != j0 && degenerate(&sc.nbr, jn) {
            continue;
        }
        let c = circumcenter_rel(s, sc.nbr[j].0, sc.nbr[jn].0);
        bx0 = bx0.min(c.x);
        bx1 = bx1.max(c.x);
        by0 = by0.min(c.y);
        by1 = by1.max(c.y);
        sc.a.push(LVertex {
            p: c,
            label: sc.nbr[jn].1,
        });
    }
    let margin = (bx1 - bx0).max(by1 - by0);
    let (bx0, bx1, by0, by1) = (bx0 - margin, bx1 + margin, by0 - margin, by1 + margin);
    // Where the ray from c in direction u leaves the far box, and on which side
    // (0: y = by0, 1: x = bx1, 2: y = by1, 3: x = bx0).
    let exit = |c: Point, u: Point| -> (Point, usize) {
        let mut best = (f64::INFINITY, 0usize);
        let mut consider = |t: f64, side: usize| {
            if t < best.0 {
                best = (t, side);
            }
        };
        if u.x > 0.0 {
            consider((bx1 - c.x) / u.x, 1);
        } else if u.x < 0.0 {
            consider((bx0 - c.x) / u.x, 3);
        }
        if u.y > 0.0 {
            consider((by1 - c.y) / u.y, 2);
        } else if u.y < 0.0 {
            consider((by0 - c.y) / u.y, 0);
        }
        let (t, side) = best;
        let mut e = Point::new(c.x + t * u.x, c.y + t * u.y);
        match side {
            0 => e.y = by0,
            1 => e.x = bx1,
            2 => e.y = by1,
            _ => e.x = bx0,
        }
        (e, side)
    };
    let w_in = sc.nbr[(j0 + 1) % k].0 - s; // hull edge with the outer face on its right
    let w_out = sc.nbr[j0].0 - s; // hull edge with the outer face on its left
    let first = sc.a[0].p;
    let last = sc.a[sc.a.len() - 1].p;
    let (e1, s1) = exit(first, Point::new(w_in.y, -w_in.x));
    let (e2, s2) = exit(last, Point::new(-w_out.y, w_out.x));
    let in_label = sc.nbr[(j0 + 1) % k].1;
    sc.a.last_mut().expect("non-empty").label = sc.nbr[j0].1;
    sc.a.push(LVertex {
        p: e2,
        label: FAR_BOX,
    });
    // Far-box corners from e2 counter-clockwise to e1.
    let corner = [
        Point::new(bx1, by0),
        Point::new(bx1, by1),
        Point::new(bx0, by1),
        Point::new(bx0, by0),
    ];
    let along = |e: Point, side: usize| [e.x, e.y, -e.x, -e.y][side];
    if !(s1 == s2 && along(e1, s1) >= along(e2, s2)) {
        let mut side = s2;
        loop {
            sc.a.push(LVertex {
                p: corner[side],
                label: FAR_BOX,
            });
            side = (side + 1) % 4;
            if side == s1 {
                break;
            }
        }
    }
    sc.a.push(LVertex {
        p: e1,
        label: in_label,
    });
    sc.a.rotate_right(1); // start at e1, for readability of the polygon
}

/// Clips the convex polygon `sc.a` (relative to `s`) to the domain.
fn clip_to_domain(s: Point, domain: &Rect, sc: &mut Scratch) {
    let (xl, xh) = (domain.x_min - s.x, domain.x_max - s.x);
    let (yl, yh) = (domain.y_min - s.y, domain.y_max - s.y);
    let sides = [
        (Point::new(-1.0, 0.0), -xl, BORDER_X_MIN, Snap::X(xl)),
        (Point::new(1.0, 0.0), xh, BORDER_X_MAX, Snap::X(xh)),
        (Point::new(0.0, -1.0), -yl, BORDER_Y_MIN, Snap::Y(yl)),
        (Point::new(0.0, 1.0), yh, BORDER_Y_MAX, Snap::Y(yh)),
    ];
    for (n, c, label, snap) in sides {
        clip_halfplane(&sc.a, n, c, label, snap, &mut sc.b);
        std::mem::swap(&mut sc.a, &mut sc.b);
    }
    debug_assert!(sc.a.iter().all(|v| v.label != FAR_BOX));
}

/// The domain (relative to `s`) clipped by the bisector of `s` and each point of `sc.nbr`; the
/// result is left in `sc.a`.
fn clip_cell(s: Point, domain: &Rect, sc: &mut Scratch) {
    let (xl, xh) = (domain.x_min - s.x, domain.x_max - s.x);
    let (yl, yh) = (domain.y_min - s.y, domain.y_max - s.y);
    sc.a.clear();
    sc.a.extend_from_slice(&[
        LVertex {
            p: Point::new(xl, yl),
            label: BORDER_Y_MIN,
        },
        LVertex {
            p: Point::new(xh, yl),
            label: BORDER_X_MAX,
        },
        LVertex {
            p: Point::new(xh, yh),
            label: BORDER_Y_MAX,
        },
        LVertex {
            p: Point::new(xl, yh),
            label: BORDER_X_MIN,
        },
    ]);
    for idx in 0..sc.nbr.len() {
        let (w, label, _) = sc.nbr[idx];
        let d = w - s;
        // Points x (relative to s) closer to s than to w: d . x <= |d|^2 / 2.
        let snap = if d.y == 0.0 {
            Snap::X(0.5 * d.x)
        } else if d.x == 0.0 {
            Snap::Y(0.5 * d.y)
        } else {
            Snap::None
        };
        clip_halfplane(&sc.a, d, 0.5 * d.norm2(), label, snap, &mut sc.b);
        std::mem::swap(&mut sc.a, &mut sc.b);
    }
    canonical_vertices(s, domain, sc);
}

/// Recomputes every vertex of the clipped polygon `sc.a` (relative to `s`) from the two lines
/// that meet there (the edge labels before and after it): circumcentres for two neighbours, a
/// bisector-border intersection, or a domain corner. The values then depend only on the cell's
/// final combinatorics, not on the clipping history (which differs between triangulations of
/// different site subsets), and agree with the ring construction of interior cells.
fn canonical_vertices(s: Point, domain: &Rect, sc: &mut Scratch) {
    let n = sc.a.len();
    if n < 3 {
        return;
    }
    let (xl, xh) = (domain.x_min - s.x, domain.x_max - s.x);
    let (yl, yh) = (domain.y_min - s.y, domain.y_max - s.y);
    let site_of = |label: i32| sc.nbr.iter().find(|w| w.1 == label).map(|w| w.0);
    // A border label as the fixed coordinate of its line: (is_x, value).
    let border = |label: i32| match label {
        BORDER_X_MIN => (true, xl),
        BORDER_X_MAX => (true, xh),
        BORDER_Y_MIN => (false, yl),
        _ => (false, yh),
    };
    for k in 0..n {
        let (lin, lout) = (sc.a[(k + n - 1) % n].label, sc.a[k].label);
        let v = match (lin >= 0, lout >= 0) {
            (true, true) => match (site_of(lin), site_of(lout)) {
                (Some(a), Some(b)) if orient2d(s, a, b) > 0.0 => circumcenter_rel(s, a, b),
                _ => continue,
            },
            (false, false) => {
                let ((ax, av), (bx, bv)) = (border(lin), border(lout));
                match (ax, bx) {
                    (true, false) => Point::new(av, bv),
                    (false, true) => Point::new(bv, av),
                    _ => continue,
                }
            }
            _ => {
                let (w, b) = if lin >= 0 { (lin, lout) } else { (lout, lin) };
                let Some(wp) = site_of(w) else { continue };
                let d = wp - s;
                let c = 0.5 * d.norm2();
                match border(b) {
                    (true, x) if d.y != 0.0 => Point::new(x, (c - d.x * x) / d.y),
                    (false, y) if d.x != 0.0 => Point::new((c - d.y * y) / d.x, y),
                    _ => continue,
                }
            }
        };
        sc.a[k].p = v;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// Halo width of the two-thread split in tests (see `split_cells`).
    pub(super) static HALO_RINGS: AtomicUsize = AtomicUsize::new(2);
    /// Number of cells rebuilt from a seam triangulation (see `split_cells`).
    pub(super) static SEAM_REBUILDS: AtomicUsize = AtomicUsize::new(0);

    #[test]
    fn split_with_seam_rebuild_equals_one_triangulation() {
        let d = Rect::new(0.0, 0.0, 1000.0, 700.0);
        let mut st = 5u64;
        let mut r = || {
            st = st
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (st >> 11) as f64 / (1u64 << 53) as f64
        };
        let sites: Vec<Point> = (0..30_000)
            .map(|_| Point::new(r() * 1000.0, r() * 700.0))
            .collect();
        let one =
            Tessellation::with_options(&sites, d, &TessellationOptions { threads: 1 }).unwrap();
        // With a one-ring halo some seam cells reach beyond it and must be rebuilt.
        HALO_RINGS.store(1, Ordering::Relaxed);
        let rebuilt = SEAM_REBUILDS.load(Ordering::Relaxed);
        let two = Tessellation::with_options(&sites, d, &TessellationOptions { threads: 2 });
        HALO_RINGS.store(2, Ordering::Relaxed);
        let two = two.unwrap();
        assert!(
            SEAM_REBUILDS.load(Ordering::Relaxed) > rebuilt,
            "the seam rebuild did not run"
        );
        assert_eq!(one.offsets(), two.offsets());
        assert_eq!(one.edge_labels(), two.edge_labels());
        assert_eq!(one.vertices(), two.vertices());
        assert_eq!(one.areas(), two.areas());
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
        let e =
            Tessellation::new(&[Point::new(1.0, 1.0), Point::new(f64::NAN, 1.0)], d).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::NonFinite);
        assert!(e.message().contains("site 1"), "{e}");
        let e = Tessellation::new(&[Point::new(11.0, 1.0)], d).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::OutsideDomain);
        let e =
            Tessellation::new(&[Point::new(1.0, 1.0)], Rect::new(0.0, 0.0, 0.0, 1.0)).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InvalidArgument);
    }
}
