//! The order of the sites along a Hilbert curve over the domain.
//!
//! The curve is the classic `xy2d` one ([`hilbert_index_reference`]): at each level, from the
//! most significant bit down, the quadrant's digit is `(3 rx) ^ ry`, and the lower bits are
//! transformed by a swap of the axes (when `ry = 0`) and a complement of both (when also
//! `rx = 1`). Those transformations form a group of four, so the curve is a four-state
//! automaton; [`hilbert_index`] runs it four levels at a time from a 1024-entry table built at
//! compile time from the same rule, and gives the same indices.

use crate::geometry::{Point, Rect};
use rayon::prelude::*;

/// Levels of the Hilbert grid: a `2^16 x 2^16` grid over the domain, indices below `2^32`.
const ORDER: u32 = 16;

/// Levels decoded per table lookup.
const STEP: u32 = 4;

/// Hilbert curve index of `(x, y)` on a `2^order x 2^order` grid, one level at a time (the
/// reference of the table-driven [`hilbert_index`]).
#[cfg(test)]
fn hilbert_index_reference(order: u32, x: u32, y: u32) -> u64 {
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

/// The automaton over `STEP` levels: entry `state << 8 | xbits << 4 | ybits` (the state's bit 0:
/// the axes are swapped, bit 1: both are complemented) holds the `2 STEP` bits of the index in
/// its low byte and the next state in bits 8..10.
const fn step_table() -> [u16; 1024] {
    let mut t = [0u16; 1024];
    let mut e = 0;
    while e < 1024 {
        let mut state = e >> 8;
        let (xb, yb) = ((e >> 4) & 15, e & 15);
        let mut digits = 0;
        let mut level = STEP;
        while level > 0 {
            level -= 1;
            let (ox, oy) = ((xb >> level) & 1, (yb >> level) & 1);
            let (swap, comp) = (state & 1, (state >> 1) & 1);
            let (a, b) = if swap == 1 { (oy, ox) } else { (ox, oy) };
            let (rx, ry) = (a ^ comp, b ^ comp);
            digits = (digits << 2) | ((3 * rx) ^ ry);
            if ry == 0 {
                // Complement (when rx = 1), then swap: both commute with the state's own.
                state ^= 1 | ((rx & 1) << 1);
            }
        }
        t[e] = (digits | (state << 8)) as u16;
        e += 1;
    }
    t
}

static STEP_TABLE: [u16; 1024] = step_table();

/// Hilbert curve index of `(x, y)` on the `2^ORDER x 2^ORDER` grid, as
/// [`hilbert_index_reference`] computes it.
#[inline]
fn hilbert_index(x: u32, y: u32) -> u64 {
    let mut state = 0usize;
    let mut d = 0u64;
    let mut shift = ORDER;
    while shift > 0 {
        shift -= STEP;
        let xb = ((x >> shift) & 15) as usize;
        let yb = ((y >> shift) & 15) as usize;
        let e = STEP_TABLE[(state << 8) | (xb << 4) | yb];
        d = (d << (2 * STEP)) | (e & 0xff) as u64;
        state = (e >> 8) as usize;
    }
    d
}

/// Input indices sorted by (Hilbert index, x, y, index).
pub(crate) fn hilbert_order(pts: &[Point], domain: &Rect, parallel: bool) -> Vec<u32> {
    let cells = ((1u32 << ORDER) - 1) as f64;
    let sx = cells / domain.width();
    let sy = cells / domain.height();
    let quant = |v: f64, lo: f64, s: f64| (((v - lo) * s).max(0.0) as u32).min((1 << ORDER) - 1);
    // Keys `index << 32 | input index` (indices below 2^32): a sort of plain integers, then
    // the runs of equal Hilbert indices (sites in one grid cell: rare) ordered by (x, y, index).
    let key = |(i, p): (usize, &Point)| {
        let hx = quant(p.x, domain.x_min, sx);
        let hy = quant(p.y, domain.y_min, sy);
        (hilbert_index(hx, hy) << 32) | i as u64
    };
    let mut keys: Vec<u64> = if parallel {
        pts.par_iter().enumerate().map(key).collect()
    } else {
        pts.iter().enumerate().map(key).collect()
    };
    // The keys are made in increasing input index, so a stable sort by the Hilbert index (the
    // high 32 bits) is the sort of the whole keys: a radix sort, four passes of 8 bits over the
    // keys (fewer instructions on one thread than a comparison sort on two).
    radsort::sort_by_key(&mut keys, |&k| (k >> 32) as u32);
    let mut start = 0;
    while start < keys.len() {
        let h = keys[start] >> 32;
        let mut end = start + 1;
        while end < keys.len() && keys[end] >> 32 == h {
            end += 1;
        }
        if end - start > 1 {
            keys[start..end].sort_unstable_by(|&a, &b| {
                let (p, q) = (pts[a as u32 as usize], pts[b as u32 as usize]);
                p.x.total_cmp(&q.x)
                    .then(p.y.total_cmp(&q.y))
                    .then((a as u32).cmp(&(b as u32)))
            });
        }
        start = end;
    }
    keys.into_iter().map(|k| k as u32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_gives_the_reference_indices() {
        // Every point of a 256 x 256 grid (placed in the top levels and in the bottom ones),
        // and pseudo-random points of the full grid.
        for x in 0..256u32 {
            for y in 0..256u32 {
                for shift in [0, 4, 8] {
                    let (a, b) = (x << shift, y << shift);
                    assert_eq!(
                        hilbert_index(a, b),
                        hilbert_index_reference(ORDER, a, b),
                        "({a}, {b})"
                    );
                }
            }
        }
        let mut s = 7u64;
        for _ in 0..200_000 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let (a, b) = ((s >> 48) as u32, ((s >> 16) & 0xffff) as u32);
            assert_eq!(hilbert_index(a, b), hilbert_index_reference(ORDER, a, b));
        }
    }

    #[test]
    fn ties_are_ordered_by_position_then_index() {
        let d = Rect::new(0.0, 0.0, 1.0, 1.0);
        // Four sites in one grid cell and one far away.
        let pts = [
            Point::new(0.5, 0.5 + 1e-9),
            Point::new(0.9, 0.1),
            Point::new(0.5, 0.5),
            Point::new(0.5 - 1e-9, 0.5),
            Point::new(0.5, 0.5),
        ];
        for parallel in [false, true] {
            let o = hilbert_order(&pts, &d, parallel);
            let pos = |i: u32| o.iter().position(|&k| k == i).unwrap();
            assert!(pos(3) + 1 == pos(2) && pos(2) + 1 == pos(4) && pos(4) + 1 == pos(0));
            let mut sorted = o.clone();
            sorted.sort();
            assert_eq!(sorted, vec![0, 1, 2, 3, 4]);
        }
    }

    /// The radix-sorted order is the comparison order of (Hilbert index, x, y, input index),
    /// on clustered points with many equal Hilbert indices and on spread ones.
    #[test]
    fn order_is_the_reference_sort() {
        let d = Rect::new(-3.0, 2.0, 5.0, 9.0);
        let mut unit = crate::tessellation::tests::uniform(11);
        for (n, spread) in [(5000usize, 1.0), (3000, 1e-6), (257, 0.5)] {
            let pts: Vec<Point> = (0..n)
                .map(|_| {
                    Point::new(
                        1.0 + spread * (unit() * 4.0 - 2.0),
                        5.0 + spread * (unit() * 3.0 - 1.5),
                    )
                })
                .collect();
            let cells = ((1u32 << ORDER) - 1) as f64;
            let h = |p: &Point| {
                let q = |v: f64, lo: f64, w: f64| {
                    (((v - lo) * (cells / w)).max(0.0) as u32).min((1 << ORDER) - 1)
                };
                hilbert_index(q(p.x, d.x_min, d.width()), q(p.y, d.y_min, d.height()))
            };
            let mut reference: Vec<u32> = (0..n as u32).collect();
            reference.sort_by(|&a, &b| {
                let (p, q) = (&pts[a as usize], &pts[b as usize]);
                h(p).cmp(&h(q))
                    .then(p.x.total_cmp(&q.x))
                    .then(p.y.total_cmp(&q.y))
                    .then(a.cmp(&b))
            });
            for parallel in [false, true] {
                assert_eq!(hilbert_order(&pts, &d, parallel), reference, "n = {n}");
            }
        }
    }
}
