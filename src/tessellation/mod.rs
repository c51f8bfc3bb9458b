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
//!    (crossing the border) is its ring, or for a site on the convex hull its unbounded cell cut
//!    to a far box, clipped to the domain side by side. Delaunay edges whose two triangles are
//!    co-circular (exact in-circle test) are dual to zero-length Voronoi edges and are dropped,
//!    so every interior cell of a square lattice is an exact square with four vertices. The
//!    cells read only each site's neighbour ring, which is packed from the triangulation
//!    (`rings.rs`, 4 bytes a neighbour) so that the triangulation is dropped first.
//! 5. Every vertex is correctly rounded: the double nearest to the exact vertex of the double
//!    inputs (`construct.rs`: floating point with a forward error bound, exact rational
//!    arithmetic where the bound cannot certify the rounding). So a vertex has one value in
//!    every cell that uses it, and every topological decision (is a vertex inside the domain,
//!    on which side of a line) is exact. Area, perimeter and quality are computed from the
//!    vertices relative to the cell's site, before any rounding to absolute coordinates: a cell
//!    counts its distinct exact vertices even where two of them round to the same double (far
//!    from the origin), and then lists both, equal.
//! 6. Edge tolerance ([`TessellationOptions::edge_tolerance`]): Voronoi edges shorter than the
//!    tolerance times the domain's diagonal are collapsed into one vertex (the decision uses the
//!    shared rounded vertices, exact where they are too close to call, so both cells of an edge
//!    agree and neighbour lists stay symmetric; every cell using one of the merged vertices gets
//!    the same value, the smallest of them). This gives lattices given in decimals (spacing 0.1,
//!    tenths of a pixel, whose exact diagram has edges of 1e-17) their squares and pentagons.
//!    An edge whose Delaunay triangles have two sites closer than 8 tolerances is kept (near-
//!    duplicate sites make thin cells whose short edges are real), and a cell that would keep
//!    fewer than three vertices keeps all of them. 0 gives the exact diagram of the double
//!    inputs.
//!
//! 7. With two or more threads and at least 5k sites, the Hilbert order is cut in halves that
//!    are triangulated in parallel, each with a halo of the other half's sites near the seam; a
//!    cell is taken from its half only when every site that could cut it is in that
//!    triangulation, and the few other seam cells are rebuilt from a third triangulation. The
//!    vertices of clipped cells are recomputed from the two lines meeting at each, and a vertex
//!    shared by more than three cells is computed, in each of them, from the triangle of the
//!    cell's site and its two neighbours on the co-circular polygon (present in every
//!    triangulation, whichever diagonals cut the polygon), so the result is bitwise the same for
//!    every thread count.
//!
//! Cells are stored in flat arrays: cell `c` owns vertices `offsets[c]..offsets[c+1]` of
//! [`Tessellation::vertices`], counter-clockwise (positive shoelace area), and for each vertex
//! the label of the edge that starts there: the neighbouring cell's index, or one of the
//! negative `BORDER_*` codes when the edge lies on the domain border.

mod cell;
mod chunk;
mod collapse;
pub(crate) mod construct;
mod exact;
mod hilbert;
mod rings;
mod split;
#[cfg(test)]
mod tests;
mod triangle_cache;
mod triangulate;
mod validate;

use crate::error::{Error, Result};
use crate::geometry::{Point, Rect};
use crate::quality::QualitySummary;
use cell::{strip_cell, Scratch};
use chunk::{assemble, run_cells, CellChunk};
pub(crate) use hilbert::hilbert_order;
use rayon::prelude::*;
use rings::Rings;
use spade::Triangulation;
use split::{split_cells, SPLIT_MIN_SITES};
use triangulate::{degenerate_edges, find_seed, handles, triangulate};
use validate::validate_sites;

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

/// The default [`TessellationOptions::edge_tolerance`]: 1e-14 of the domain's diagonal (about
/// 45 units in the last place of the diagonal).
pub const DEFAULT_EDGE_TOLERANCE: f64 = 1e-14;

/// Options for building a tessellation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TessellationOptions {
    /// Worker threads for the cell construction: 0 uses rayon's global pool (all cores, or
    /// `RAYON_NUM_THREADS`), 1 runs on the calling thread only, `k` uses a pool of `k` threads.
    pub threads: usize,
    /// Voronoi edges shorter than this fraction of the domain's diagonal are collapsed (see the
    /// [module docs](self), step 6); 0 keeps the exact diagram of the double inputs. In
    /// `[0, 1e-3]`; default [`DEFAULT_EDGE_TOLERANCE`].
    pub edge_tolerance: f64,
}

impl Default for TessellationOptions {
    fn default() -> Self {
        TessellationOptions {
            threads: 0,
            edge_tolerance: DEFAULT_EDGE_TOLERANCE,
        }
    }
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
    stats: ConstructionStats,
}

/// How a tessellation's vertices and areas were computed: how often the floating-point error
/// bounds sent the work to the slower certified paths. A vertex shared by three cells is
/// computed, and counted, once per cell.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ConstructionStats {
    /// Circumcentres certified only by the double-double stage.
    pub double_double_vertices: usize,
    /// Vertices computed in exact rational arithmetic.
    pub exact_vertices: usize,
    /// Cell areas recomputed exactly (thin cells, where the vertices' error bounds are loose
    /// against the area).
    pub exact_areas: usize,
    /// Voronoi edges collapsed by the edge tolerance (each counted in both of its cells).
    pub collapsed_edges: usize,
}

impl ConstructionStats {
    fn add(&mut self, o: &ConstructionStats) {
        self.double_double_vertices += o.double_double_vertices;
        self.exact_vertices += o.exact_vertices;
        self.exact_areas += o.exact_areas;
        self.collapsed_edges += o.collapsed_edges;
    }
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
        let tol = options.edge_tolerance;
        if !(0.0..=1e-3).contains(&tol) {
            return Err(Error::invalid(format!(
                "edge_tolerance {tol:e} is outside [0, 1e-3] (a fraction of the domain's diagonal)"
            )));
        }
        let tol = tol * domain.width().hypot(domain.height());
        let pts = validate_sites(sites, &domain)?;
        let order = hilbert_order(&pts, &domain, options.threads != 1);

        // Cells are numbered along the Hilbert curve, so that neighbouring cells are close in
        // memory.
        let (sites_out, input_cell) = group_equal(&pts, &order, options.threads != 1);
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
        let mut t = run(&|| build(&sites_out, &hilbert_cells, domain, parallel, tol))?;
        // Moved in rather than copied by `build`: at 1M sites that is 20 MB less at the peak.
        t.sites = sites_out;
        t.input_cell = input_cell;
        Ok(t)
    }

    /// An empty tessellation, filled in by the builders.
    fn empty() -> Tessellation {
        Tessellation {
            domain: Rect::new(0.0, 0.0, 1.0, 1.0),
            sites: Vec::new(),
            input_cell: Vec::new(),
            offsets: Vec::new(),
            vertices: Vec::new(),
            labels: Vec::new(),
            area: Vec::new(),
            perimeter: Vec::new(),
            quality: Vec::new(),
            on_border: Vec::new(),
            stats: ConstructionStats::default(),
        }
    }

    /// How the vertices and areas were computed (see [`ConstructionStats`]).
    pub fn construction_stats(&self) -> ConstructionStats {
        self.stats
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
    ///
    /// Errors: `bins` beyond the memory limit ([`crate::limits`]) or unallocatable.
    pub fn summary(&self, bins: usize) -> Result<QualitySummary> {
        let interior: Vec<bool> = self.on_border.iter().map(|&b| !b).collect();
        QualitySummary::from_qualities(&self.quality, &interior, bins)
    }

    /// The paper's `q_all`: the mean cell quality.
    pub fn mean_quality(&self) -> f64 {
        self.quality.iter().sum::<f64>() / self.quality.len() as f64
    }
}

/// Groups the equal sites of `pts`, which are adjacent in `order` (a permutation of their
/// indices): the distinct sites in that order (the first of each run of equal ones) and, for
/// each input site, the index of its distinct site (its cell). In parallel when asked: one
/// gather, then blocks of the order numbered from the counts of the blocks before them.
fn group_equal(pts: &[Point], order: &[u32], parallel: bool) -> (Vec<Point>, Vec<u32>) {
    use std::sync::atomic::{AtomicU32, Ordering::Relaxed};
    const BLOCK: usize = 1 << 15;
    let n = order.len();
    let mut sorted: Vec<Point> = if parallel {
        order.par_iter().map(|&r| pts[r as usize]).collect()
    } else {
        order.iter().map(|&r| pts[r as usize]).collect()
    };
    let starts = |i: usize| i == 0 || sorted[i] != sorted[i - 1];
    let blocks: Vec<(usize, usize)> = (0..n.div_ceil(BLOCK))
        .map(|b| (b * BLOCK, ((b + 1) * BLOCK).min(n)))
        .collect();
    let count = |&(lo, hi): &(usize, usize)| (lo..hi).filter(|&i| starts(i)).count();
    let counts: Vec<usize> = if parallel {
        blocks.par_iter().map(count).collect()
    } else {
        blocks.iter().map(count).collect()
    };
    // Cell of the last run started before each block (wrapping to u32::MAX before the first).
    let mut before = Vec::with_capacity(blocks.len());
    let mut cells = 0u32;
    for &k in &counts {
        before.push(cells.wrapping_sub(1));
        cells += k as u32;
    }
    // `order` is a permutation: every slot is stored exactly once.
    let cell_of: Vec<AtomicU32> = (0..n).map(|_| AtomicU32::new(0)).collect();
    let number = |(&(lo, hi), &c0): (&(usize, usize), &u32)| {
        let mut c = c0;
        for i in lo..hi {
            if starts(i) {
                c = c.wrapping_add(1);
            }
            cell_of[order[i] as usize].store(c, Relaxed);
        }
    };
    if parallel {
        blocks.par_iter().zip(&before).for_each(number);
    } else {
        blocks.iter().zip(&before).for_each(number);
    }
    if cells as usize != n {
        sorted.dedup();
    }
    let input_cell = cell_of.into_iter().map(AtomicU32::into_inner).collect();
    (sorted, input_cell)
}

/// The cells of the distinct `sites` (in cell order); the caller fills in `sites` and
/// `input_cell` of the result.
fn build(
    sites: &[Point],
    hilbert_cells: &[u32],
    domain: Rect,
    parallel: bool,
    tol: f64,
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
                        sc.nbr.push(cell::Neighbor {
                            p: sites[o as usize],
                            cell: o as i32,
                            inner: true,
                            deg: false,
                            opp_deg: false,
                        });
                    }
                }
                strip_cell(sites[c], &domain, sc);
                out.push(sites[c], sc, tol);
                true
            };
            run_cells(&line, parallel, &cell_fn)
        }
        Some(seed) => {
            let split = if parallel && m >= SPLIT_MIN_SITES && rayon::current_num_threads() >= 2 {
                split_cells(sites, hilbert_cells, &domain, tol)?
            } else {
                None
            };
            match split {
                Some(chunks) => chunks,
                None => {
                    let dt = triangulate(sites, hilbert_cells, seed)?;
                    let handle_of = handles(&dt, m);
                    match Rings::new(&dt, &handle_of, parallel) {
                        Some(rings) => {
                            // The cells need only the rings: the triangulation goes first.
                            drop((dt, handle_of));
                            let cell_fn = |c: usize, sc: &mut Scratch, out: &mut CellChunk| {
                                let all_inner = rings.neighbors(c, sites, sc);
                                cell::ring_cell(sites[c], c as u32, all_inner, &domain, sc);
                                out.push(sites[c], sc, tol);
                                true
                            };
                            run_cells(hilbert_cells, parallel, &cell_fn)
                        }
                        None => {
                            let deg = degenerate_edges(&dt, parallel);
                            let cell_fn = |c: usize, sc: &mut Scratch, out: &mut CellChunk| {
                                let v = dt.vertex(handle_of[c]);
                                cell::delaunay_cell(sites[c], v, &deg, &domain, sc);
                                out.push(sites[c], sc, tol);
                                true
                            };
                            run_cells(hilbert_cells, parallel, &cell_fn)
                        }
                    }
                }
            }
        }
    };

    assemble(chunks, m, domain, parallel)
}
