//! The Voronoi tessellation of a set of sites, every cell clipped to a domain rectangle.
//!
//! # Algorithm
//!
//! 1. Validate (finite, in range, inside the domain), normalise `-0.0` to `0.0` and sort the sites
//!    along a Hilbert curve over the domain; equal sites become adjacent and share one cell.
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
//! Constructions are computed relative to each cell's site (see [`crate::geometry`]).
//!
//! Cells are stored in flat arrays: cell `c` owns vertices `offsets[c]..offsets[c+1]` of
//! [`Tessellation::vertices`], counter-clockwise (positive shoelace area), and for each vertex
//! the label of the edge that starts there: the neighbouring cell's index, or one of the
//! negative `BORDER_*` codes when the edge lies on the domain border.

use crate::error::{check_finite, Error, ErrorKind, Result};
use crate::geometry::{
    check_coordinate_range, clip_halfplane, dedup_consecutive, incircle, orient2d, LVertex, Point,
    Rect, Snap,
};
use crate::quality::{quality_from_parts, QualitySummary};
use rayon::prelude::*;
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
            self.vertices[(k + 1) % n]
                .sub(self.vertices[k])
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
    counts: Vec<u32>,
    vertices: Vec<Point>,
    labels: Vec<i32>,
    area: Vec<f64>,
    perimeter: Vec<f64>,
    quality: Vec<f64>,
    on_border: Vec<bool>,
}

impl CellChunk {
    fn push(&mut self, site: Point, poly: &[LVertex]) {
        let n = poly.len();
        let mut a2 = 0.0;
        let mut per = 0.0;
        let mut sum_l2 = 0.0;
        let mut border = false;
        for k in 0..n {
            let p = poly[k].p;
            let q = poly[if k + 1 == n { 0 } else { k + 1 }].p;
            a2 += p.cross(q);
            let l2 = q.sub(p).norm2();
            sum_l2 += l2;
            per += l2.sqrt();
            border |= poly[k].label < 0;
            self.vertices.push(p.add(site));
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

/// Reusable scratch buffers of one worker.
#[derive(Default)]
struct Scratch {
    a: Vec<LVertex>,
    b: Vec<LVertex>,
    nbr: Vec<(Point, i32, bool)>,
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
        let order = hilbert_order(&pts, &domain);

        // Group equal sites; cells are numbered in order of first appearance in the input.
        let n = pts.len();
        let mut rep = vec![0u32; n];
        let mut distinct_in_order: Vec<u32> = Vec::new(); // representative input index, Hilbert order
        let mut i = 0;
        while i < n {
            let r = order[i];
            let mut j = i;
            while j < n && pts[order[j] as usize] == pts[r as usize] {
                // The sort puts the smallest input index of a group first.
                rep[order[j] as usize] = r;
                j += 1;
            }
            distinct_in_order.push(r);
            i = j;
        }
        let m = distinct_in_order.len();
        let mut cell_of_rep = vec![u32::MAX; n];
        let mut input_cell = vec![0u32; n];
        let mut sites_out = Vec::with_capacity(m);
        for idx in 0..n {
            let r = rep[idx] as usize;
            if r == idx {
                cell_of_rep[idx] = sites_out.len() as u32;
                sites_out.push(pts[idx]);
            }
            input_cell[idx] = cell_of_rep[r];
        }
        drop(cell_of_rep);
        drop(rep);
        // Hilbert-ordered distinct sites as cell indices.
        let hilbert_cells: Vec<u32> = distinct_in_order
            .iter()
            .map(|&r| input_cell[r as usize])
            .collect();
        drop(distinct_in_order);
        drop(order);
        drop(pts);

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
        run(&|| build(&sites_out, &hilbert_cells, &input_cell, domain, parallel))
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
fn hilbert_order(pts: &[Point], domain: &Rect) -> Vec<u32> {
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
    keys.sort_unstable_by(|a, b| {
        a.0.cmp(&b.0)
            .then_with(|| {
                let (p, q) = (pts[a.1 as usize], pts[b.1 as usize]);
                p.x.total_cmp(&q.x).then(p.y.total_cmp(&q.y))
            })
            .then(a.1.cmp(&b.1))
    });
    keys.into_iter().map(|k| k.1).collect()
}

fn build(
    sites: &[Point],
    hilbert_cells: &[u32],
    input_cell: &[u32],
    domain: Rect,
    parallel: bool,
) -> Result<Tessellation> {
    let m = sites.len();
    // Find a non-degenerate triangle (exactly), in Hilbert order.
    let a = hilbert_cells[0] as usize;
    let seed = if m >= 3 {
        let b = hilbert_cells[1] as usize;
        hilbert_cells[2..]
            .iter()
            .map(|&c| c as usize)
            .find(|&c| orient2d(sites[a], sites[b], sites[c]) != 0.0)
            .map(|c| (a, b, c))
    } else {
        None
    };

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
                out.push(sites[c], &sc.a);
            };
            run_cells(m, parallel, &cell_fn)
        }
        Some((a, b, c)) => {
            let dt = triangulate(sites, hilbert_cells, (a, b, c))?;
            let mut handle_of = vec![0u32; m];
            for v in dt.vertices() {
                handle_of[v.data().cell as usize] = v.fix().index() as u32;
            }
            let cell_fn = |c: usize, sc: &mut Scratch, out: &mut CellChunk| {
                let vh = dt.vertex(spade::handles::FixedVertexHandle::from_index(
                    handle_of[c] as usize,
                ));
                delaunay_cell(sites[c], vh, &domain, sc);
                out.push(sites[c], &sc.a);
            };
            run_cells(m, parallel, &cell_fn)
        }
    };

    // Concatenate the chunks into the flat arrays.
    let total: usize = chunks.iter().map(|c| c.vertices.len()).sum();
    if total > u32::MAX as usize {
        return Err(Error::overflow(format!(
            "{total} cell vertices exceed the u32 offsets"
        )));
    }
    let mut t = Tessellation {
        domain,
        sites: sites.to_vec(),
        input_cell: input_cell.to_vec(),
        offsets: Vec::with_capacity(m + 1),
        vertices: Vec::with_capacity(total),
        labels: Vec::with_capacity(total),
        area: Vec::with_capacity(m),
        perimeter: Vec::with_capacity(m),
        quality: Vec::with_capacity(m),
        on_border: Vec::with_capacity(m),
    };
    t.offsets.push(0);
    let mut off = 0u32;
    for ch in chunks {
        for &k in &ch.counts {
            off += k;
            t.offsets.push(off);
        }
        t.vertices.extend_from_slice(&ch.vertices);
        t.labels.extend_from_slice(&ch.labels);
        t.area.extend_from_slice(&ch.area);
        t.perimeter.extend_from_slice(&ch.perimeter);
        t.quality.extend_from_slice(&ch.quality);
        t.on_border.extend_from_slice(&ch.on_border);
    }
    Ok(t)
}

const CHUNK: usize = 4096;

fn run_cells(
    m: usize,
    parallel: bool,
    cell_fn: &(dyn Fn(usize, &mut Scratch, &mut CellChunk) + Sync),
) -> Vec<CellChunk> {
    let chunk = |start: usize| {
        let mut sc = Scratch::default();
        let mut out = CellChunk::default();
        for c in start..(start + CHUNK).min(m) {
            cell_fn(c, &mut sc, &mut out);
        }
        out
    };
    let starts: Vec<usize> = (0..m).step_by(CHUNK).collect();
    if parallel {
        starts.into_par_iter().map(chunk).collect()
    } else {
        starts.into_iter().map(chunk).collect()
    }
}

fn triangulate(sites: &[Point], hilbert_cells: &[u32], seed: (usize, usize, usize)) -> Result<Dt> {
    let mut dt = Dt::with_capacity(sites.len(), 3 * sites.len(), 2 * sites.len());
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
    for &c in hilbert_cells {
        let c = c as usize;
        if c != seed.0 && c != seed.1 && c != seed.2 {
            ins(&mut dt, c)?;
        }
    }
    if dt.num_vertices() != sites.len() {
        return Err(Error::internal(format!(
            "triangulation has {} vertices for {} distinct sites",
            dt.num_vertices(),
            sites.len()
        )));
    }
    Ok(dt)
}

#[inline]
fn p(v: Point2<f64>) -> Point {
    Point::new(v.x, v.y)
}

/// Circumcentre of the counter-clockwise triangle `(s, b, c)`, relative to `s`.
#[inline]
fn circumcenter_rel(s: Point, b: Point, c: Point) -> Point {
    let u = b.sub(s);
    let v = c.sub(s);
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
    let degenerate = |nbr: &[(Point, i32, bool)], j: usize| {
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
            dedup_consecutive(&mut sc.a);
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
    for w in sc.nbr.iter_mut() {
        w.2 = true;
    }
    clip_cell(s, domain, sc);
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
        let d = w.sub(s);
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
    dedup_consecutive(&mut sc.a);
}

#[cfg(test)]
mod tests {
    use super::*;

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
