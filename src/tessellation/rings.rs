//! The Delaunay neighbours of every cell, packed once the triangulation is complete: what
//! [`super::cell::ring_cell`] reads of a site's neighbourhood (each neighbour's cell, in
//! counter-clockwise order, with the three flags of [`Neighbor`]) in 4 bytes per neighbour,
//! so that the triangulation (about 144 bytes per site in spade's DCEL) is dropped before the
//! cells are built. At 1M sites that takes the peak from the DCEL plus every output array to
//! the larger of the two.

use super::cell::{Neighbor, Scratch};
use super::triangulate::{Dt, SiteVertex};
use crate::geometry::Point;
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

/// The packed neighbours of the site of `vh` (`deg`: the degenerate edges by index).
fn pack(vh: VertexHandle<'_, SiteVertex>, deg: &[bool], out: &mut [u32]) {
    debug_assert_eq!(vh.out_edges().count(), out.len(), "the ring's degree");
    for (o, e) in out.iter_mut().zip(vh.out_edges()) {
        let inner = !e.face().is_outer();
        let mut v = e.to().data().cell;
        if inner {
            v |= INNER;
            if deg[e.next().as_undirected().fix().index()] {
                v |= OPP_DEG;
            }
        }
        if deg[e.as_undirected().fix().index()] {
            v |= DEG;
        }
        *o = v;
    }
}

impl Rings {
    /// Packs the rings of the cells of `dt` (`handle_of[c]`: cell `c`'s vertex; the `m =
    /// handle_of.len()` cells absent from `dt` get empty rings); `None` when the cells or the
    /// neighbour count do not fit the packing (more than 2^29 cells or 2^32 entries), where
    /// the cells are built from the triangulation itself.
    pub(super) fn new(
        dt: &Dt,
        handle_of: &[FixedVertexHandle],
        deg: &[bool],
        parallel: bool,
    ) -> Option<Rings> {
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
        let fill = |(c0, out): (usize, &mut [u32])| {
            let base = offsets[c0] as usize;
            let c1 = (c0 + JOB).min(m);
            for c in c0..c1 {
                let (a, b) = (offsets[c] as usize - base, offsets[c + 1] as usize - base);
                if a < b {
                    pack(dt.vertex(handle_of[c]), deg, &mut out[a..b]);
                }
            }
        };
        if parallel {
            jobs.into_par_iter().for_each(fill);
        } else {
            jobs.into_iter().for_each(fill);
        }
        Some(Rings { offsets, entries })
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
