//! The Delaunay neighbours of every cell, packed once the triangulation is complete: what
//! [`super::cell::ring_cell`] reads of a site's neighbourhood (each neighbour's cell, in
//! counter-clockwise order, with the three flags of [`Neighbor`]) in 4 bytes per neighbour,
//! so that the triangulation (about 144 bytes per site in spade's DCEL) is dropped before the
//! cells are built. At 1M sites that takes the peak from the DCEL plus every output array to
//! the larger of the two.
//!
//! The degenerate edges are found on the way, from the ring itself: edge `s -> w_j` is
//! degenerate when its two faces, `(s, w_j, w_{j+1})` and `(s, w_{j-1}, w_j)`, are inner and
//! co-circular (exact in-circle test on points the walk has at hand), tested from the end with
//! the smaller cell. The flags of the few degenerate edges (none for sites in general position)
//! are then set in the rings of their two ends and of their two opposite vertices.

use super::cell::{Neighbor, Scratch};
use super::triangulate::{Dt, SiteVertex};
use crate::geometry::{incircle, Point};
use rayon::prelude::*;
use spade::handles::{FixedVertexHandle, VertexHandle};
use spade::Triangulation;

/// Flag: the face to the left of the edge towards the neighbour is an inner face.
const INNER: u32 = 1 << 31;
/// Flag: the edge towards the neighbour is degenerate.
const DEG: u32 = 1 << 30;
/// Flag: the edge opposite the site in the left face is degenerate.
const OPP_DEG: u32 = 1 << 29;
/// The neighbour's cell.
const CELL: u32 = OPP_DEG - 1;

/// Cells per job of the parallel packing.
const JOB: usize = 4096;

/// The neighbour rings of all cells (see the module documentation).
pub(super) struct Rings {
    /// Cell `c`'s neighbours are `entries[offsets[c]..offsets[c + 1]]`.
    offsets: Vec<u32>,
    entries: Vec<u32>,
}

/// One neighbour of a ring being packed: its cell, its position, and whether the face to the
/// left of the edge towards it is inner.
type RingEntry = (u32, Point, bool);

/// Packs the ring of the site of `vh` (cell `c`) into `out` (the flags but the degenerate
/// ones), and appends to `deg` the degenerate edges from it to a neighbour with a larger cell,
/// as `(c, neighbour)`. `ring` is scratch.
fn pack(
    vh: VertexHandle<'_, SiteVertex>,
    c: u32,
    out: &mut [u32],
    ring: &mut Vec<RingEntry>,
    deg: &mut Vec<(u32, u32)>,
) {
    ring.clear();
    ring.extend(vh.out_edges().map(|e| {
        let to = e.to();
        let p = to.position();
        (to.data().cell, Point::new(p.x, p.y), !e.face().is_outer())
    }));
    debug_assert_eq!(ring.len(), out.len(), "the ring's degree");
    let s = {
        let p = vh.position();
        Point::new(p.x, p.y)
    };
    let k = ring.len();
    for (j, o) in out.iter_mut().enumerate() {
        let (cell, w, inner) = ring[j];
        *o = if inner { cell | INNER } else { cell };
        if c < cell && inner && k >= 3 {
            let (_, prev, prev_inner) = ring[(j + k - 1) % k];
            let (_, next, _) = ring[(j + 1) % k];
            if prev_inner && incircle(s, w, next, prev) == 0.0 {
                deg.push((c, cell));
            }
        }
    }
}

/// The position in `ring` (packed entries) of the neighbour `cell`.
fn find(ring: &[u32], cell: u32) -> Option<usize> {
    ring.iter().position(|&v| v & CELL == cell)
}

impl Rings {
    /// Packs the rings of the cells of `dt` (`handle_of[c]`: cell `c`'s vertex; the `m =
    /// handle_of.len()` cells absent from `dt` get empty rings); `None` when the cells or the
    /// neighbour count do not fit the packing (more than 2^29 cells or 2^32 entries), where
    /// the cells are built from the triangulation itself.
    pub(super) fn new(dt: &Dt, handle_of: &[FixedVertexHandle], parallel: bool) -> Option<Rings> {
        let m = handle_of.len();
        if m > CELL as usize {
            return None;
        }
        // Degrees from one linear scan of the directed edges (each leaves its origin), not
        // from walking every vertex's ring twice.
        let mut degree = vec![0u32; m];
        for e in dt.directed_edges() {
            degree[e.from().data().cell as usize] += 1;
        }
        let mut offsets = Vec::with_capacity(m + 1);
        offsets.push(0u32);
        let mut total = 0u64;
        for &d in &degree {
            total += d as u64;
            if total > u32::MAX as u64 {
                return None;
            }
            offsets.push(total as u32);
        }
        drop(degree);
        let mut entries = vec![0u32; total as usize];
        // Disjoint slices of `entries`, one per job of JOB cells.
        let mut jobs: Vec<(usize, &mut [u32])> = Vec::with_capacity(m.div_ceil(JOB));
        let mut rest: &mut [u32] = &mut entries;
        for c0 in (0..m).step_by(JOB) {
            let c1 = (c0 + JOB).min(m);
            let (head, tail) = rest.split_at_mut((offsets[c1] - offsets[c0]) as usize);
            jobs.push((c0, head));
            rest = tail;
        }
        let fill = |(c0, out): (usize, &mut [u32])| -> Vec<(u32, u32)> {
            let base = offsets[c0] as usize;
            let c1 = (c0 + JOB).min(m);
            let (mut ring, mut deg) = (Vec::new(), Vec::new());
            for c in c0..c1 {
                let (a, b) = (offsets[c] as usize - base, offsets[c + 1] as usize - base);
                if a < b {
                    let vh = dt.vertex(handle_of[c]);
                    pack(vh, c as u32, &mut out[a..b], &mut ring, &mut deg);
                }
            }
            deg
        };
        let deg: Vec<Vec<(u32, u32)>> = if parallel {
            jobs.into_par_iter().map(fill).collect()
        } else {
            jobs.into_iter().map(fill).collect()
        };
        let mut rings = Rings { offsets, entries };
        for &(a, b) in deg.iter().flatten() {
            rings.mark_degenerate(a, b);
        }
        Some(rings)
    }

    /// Flags the degenerate edge between cells `a` and `b`: DEG in the rings of both, and
    /// OPP_DEG in the rings of the two vertices opposite to it, at the face the edge bounds.
    fn mark_degenerate(&mut self, a: u32, b: u32) {
        let range =
            |c: u32| self.offsets[c as usize] as usize..self.offsets[c as usize + 1] as usize;
        let ra = range(a);
        let k = ra.len();
        let j = find(&self.entries[ra.clone()], b).expect("b is a neighbour of a");
        // Left face (a, b, c) and right face (a, d, b) of the edge a -> b.
        let c = self.entries[ra.start + (j + 1) % k] & CELL;
        let d = self.entries[ra.start + (j + k - 1) % k] & CELL;
        self.entries[ra.start + j] |= DEG;
        let rb = range(b);
        let i = find(&self.entries[rb.clone()], a).expect("a is a neighbour of b");
        self.entries[rb.start + i] |= DEG;
        // Face (c, a, b) is the left face of c -> a, whose opposite edge is a -> b; face
        // (d, b, a) the left face of d -> b.
        for (v, w) in [(c, a), (d, b)] {
            let rv = range(v);
            let i = find(&self.entries[rv.clone()], w).expect("a face's vertex");
            debug_assert!(self.entries[rv.start + i] & INNER != 0);
            self.entries[rv.start + i] |= OPP_DEG;
        }
    }

    /// Fills `sc.nbr` with the neighbours of cell `c` (`sites`: the sites by cell); returns
    /// whether they are all inner (the cell is bounded).
    pub(super) fn neighbors(&self, c: usize, sites: &[Point], sc: &mut Scratch) -> bool {
        sc.nbr.clear();
        let mut all_inner = true;
        let ring = &self.entries[self.offsets[c] as usize..self.offsets[c + 1] as usize];
        for &v in ring {
            let cell = v & CELL;
            let inner = v & INNER != 0;
            all_inner &= inner;
            sc.nbr.push(Neighbor {
                p: sites[cell as usize],
                cell: cell as i32,
                inner,
                deg: v & DEG != 0,
                opp_deg: v & OPP_DEG != 0,
            });
        }
        all_inner
    }
}
