//! The Delaunay triangulation (spade), seeded with a non-degenerate triangle and filled in
//! Hilbert order.

use crate::error::{Error, Result};
use crate::geometry::{incircle, orient2d, Point};
use spade::handles::FixedVertexHandle;
use spade::{DelaunayTriangulation, HasPosition, Point2, Triangulation};

/// A site in the triangulation: its position and its cell.
pub(super) struct SiteVertex {
    pub pos: Point2<f64>,
    pub cell: u32,
}

impl HasPosition for SiteVertex {
    type Scalar = f64;
    fn position(&self) -> Point2<f64> {
        self.pos
    }
}

pub(super) type Dt = DelaunayTriangulation<SiteVertex>;

/// Delaunay triangulation of the sites `list` (cell indices, in Hilbert order), starting from the
/// non-degenerate triangle `seed`.
pub(super) fn triangulate(
    sites: &[Point],
    list: &[u32],
    seed: (usize, usize, usize),
) -> Result<Dt> {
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
pub(super) fn find_seed(sites: &[Point], list: &[u32]) -> Option<(usize, usize, usize)> {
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
pub(super) fn handles(dt: &Dt, m: usize) -> Vec<FixedVertexHandle> {
    let mut h = vec![FixedVertexHandle::from_index(0); m];
    for v in dt.vertices() {
        h[v.data().cell as usize] = v.fix();
    }
    h
}

/// For each undirected edge of `dt` (by index): whether both its triangles are inner and
/// co-circular (exact in-circle test), i.e. whether it is dual to a zero-length Voronoi edge.
/// Computed once per edge, for the cells of its two end points and of its two opposite
/// vertices, where cells are built from the triangulation itself (the seam of the two-thread
/// construction, rings beyond the packing); the packed rings find theirs on the way
/// ([`super::rings`]).
pub(super) fn degenerate_edges(dt: &Dt, parallel: bool) -> Vec<bool> {
    use rayon::prelude::*;
    use spade::handles::FixedUndirectedEdgeHandle;
    let test = |&h: &FixedUndirectedEdgeHandle| {
        let e = dt.undirected_edge(h).as_directed();
        let r = e.rev();
        match (e.opposite_vertex(), r.opposite_vertex()) {
            (Some(c), Some(d)) => {
                let pt = |v: spade::handles::VertexHandle<'_, SiteVertex>| {
                    Point::new(v.position().x, v.position().y)
                };
                incircle(pt(e.from()), pt(e.to()), pt(c), pt(d)) == 0.0
            }
            _ => false,
        }
    };
    // Fixed handles are numbered 0..n in iteration order.
    let edges: Vec<FixedUndirectedEdgeHandle> = dt.fixed_undirected_edges().collect();
    debug_assert!(edges.iter().enumerate().all(|(i, h)| h.index() == i));
    if parallel {
        edges.par_iter().map(test).collect()
    } else {
        edges.iter().map(test).collect()
    }
}
