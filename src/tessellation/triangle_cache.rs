//! A small cache of canonical circumcentres, one per worker.
//!
//! Every inner Delaunay triangle gives one vertex to each of its three cells, and each cell
//! computes it ([`construct::canonical_circumcenter`]: the lexicographic sort, the
//! circumcentre in double and its error bound, about 150 instructions, and for about one vertex
//! in ten at a few thousand sites the correctly rounded vertex in double-double). The canonical vertex is
//! a function of the triangle alone, so the second and third cells can take it from the first.
//! Cells are built in Hilbert order, which keeps a triangle's three cells close: at 1M uniform
//! sites the largest minus the smallest cell index of a triangle is under 256 for 90% of the
//! triangles, under 1024 for 95%. So a direct-mapped table of a few thousand entries, keyed by
//! the triangle's sorted cells, serves most of the later uses.
//!
//! A hit returns the very bits a miss computes: the results do not depend on what the cache
//! holds, nor on how the cells are split among workers.

use super::construct::{self, Canonical};
use crate::geometry::Point;

/// The most entries of a table (104 bytes each: 416 KiB, within a core's L2 cache).
const MAX_SLOTS: usize = 4096;

/// The fewest entries of a table in use.
const MIN_SLOTS: usize = 256;

#[derive(Clone, Copy)]
struct Slot {
    /// The triangle's cells, increasing; `[0, 0, 0]` (no triangle) when empty.
    key: [u32; 3],
    value: Option<Canonical>,
}

const EMPTY: Slot = Slot {
    key: [0; 3],
    value: None,
};

/// The cache of one worker (see the module documentation). An empty table (`Default`) caches
/// nothing.
#[derive(Default)]
pub(super) struct TriangleCache {
    slots: Vec<Slot>,
}

impl TriangleCache {
    /// A table for a worker that builds about `cells` cells.
    pub fn for_cells(cells: usize) -> Self {
        let n = (2 * cells).next_power_of_two().clamp(MIN_SLOTS, MAX_SLOTS);
        TriangleCache {
            slots: vec![EMPTY; n],
        }
    }

    /// The canonical circumcentre of the triangle of the sites `s`, `b`, `c`, whose cells are
    /// `cs`, `cb`, `cc` (distinct cells have distinct sites).
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn canonical(
        &mut self,
        s: Point,
        b: Point,
        c: Point,
        cs: u32,
        cb: u32,
        cc: u32,
    ) -> Option<Canonical> {
        if self.slots.is_empty() {
            return construct::canonical_circumcenter(s, b, c);
        }
        let key = sorted(cs, cb, cc);
        let h = (key[0] as u64)
            .wrapping_mul(0x9e37_79b9_7f4a_7c15)
            .wrapping_add((key[1] as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f))
            .wrapping_add((key[2] as u64).wrapping_mul(0x1656_67b1_9e37_79f9));
        let i = (h >> 40) as usize & (self.slots.len() - 1);
        let slot = &mut self.slots[i];
        if slot.key == key {
            return slot.value;
        }
        let value = construct::canonical_circumcenter(s, b, c);
        *slot = Slot { key, value };
        value
    }
}

/// `[a, b, c]` in increasing order.
#[inline]
fn sorted(a: u32, b: u32, c: u32) -> [u32; 3] {
    let (lo, hi) = (a.min(b), a.max(b));
    let (mid, top) = (hi.min(c), hi.max(c));
    let (bot, mid) = (lo.min(mid), lo.max(mid));
    [bot, mid, top]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_sorted() {
        for (a, b, c) in [
            (1, 2, 3),
            (3, 2, 1),
            (2, 3, 1),
            (2, 1, 3),
            (1, 3, 2),
            (3, 1, 2),
        ] {
            assert_eq!(sorted(a, b, c), [1, 2, 3]);
        }
        assert_eq!(sorted(5, 5, 1), [1, 5, 5]);
    }

    #[test]
    fn hits_give_the_computed_bits() {
        let pts: Vec<Point> = (0..64)
            .map(|i| {
                let t = i as f64;
                Point::new(
                    (t * 0.618_033_988_7).fract() * 97.0,
                    (t * 0.414_213_562).fract() * 89.0,
                )
            })
            .collect();
        let mut cache = TriangleCache::for_cells(10);
        for round in 0..3 {
            for i in 0..62u32 {
                for (a, b, c) in [(i, i + 1, i + 2), (i + 2, i, i + 1), (i + 1, i + 2, i)] {
                    let (pa, pb, pc) = (pts[a as usize], pts[b as usize], pts[c as usize]);
                    let want = construct::canonical_circumcenter(pa, pb, pc);
                    let got = cache.canonical(pa, pb, pc, a, b, c);
                    assert_eq!(got, want, "round {round}, triangle {a} {b} {c}");
                }
            }
        }
    }
}
