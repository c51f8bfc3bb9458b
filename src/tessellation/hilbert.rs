//! The order of the sites along a Hilbert curve over the domain.

use crate::geometry::{Point, Rect};
use rayon::prelude::*;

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
