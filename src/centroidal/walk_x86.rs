//! The edge walk of the exact integration on two `f64` lanes (x86-64 with AVX2).
//!
//! [`edge_walk`](super::integrate::edge_walk) cuts an edge at the pixel grid lines and adds each piece's
//! row form (`∮ G dy`: the moments in `1, y, y²`) and column form (`-∮ H dx`: `x, x²`). The two
//! forms are the same expressions with `x` and `y`, `h` and `-d`, the row and column prefixes
//! swapped, so here they run side by side: lane 0 is the column form (the x coordinates, `-d`,
//! the column prefix `c0`, `vm`), lane 1 the row form (the y coordinates, `h`, `r0`, `um`). The
//! choice of the next grid line is a compare and a blend on the pair `(tx, ty)` instead of
//! selects on scalars.
//!
//! Every lane evaluates the scalar walk's operations in the same order (no fused multiply-adds,
//! `x - y` as `x + (-y)`, `2 ym k` as `(ym + ym) k`), so the results are the portable walk's
//! bits; `centroidal::tests::edge_pass_is_the_same_bits_with_and_without_avx2` checks it. Lane 0
//! of the first moment sum (the column form of the mass) is computed and dropped.

use super::density::Entry;
use super::integrate::{grid_start, Acc, TableView};
use crate::geometry::Point;
use std::arch::x86_64::*;

/// `u32` values zero-extended into the two 64-bit lanes of `v`, as `f64` (exact: the magic
/// number 2^52 makes the integer the low mantissa bits).
#[inline(always)]
unsafe fn u32_lanes_to_f64(v: __m128i) -> __m128d {
    let magic = _mm_set1_epi64x(0x4330_0000_0000_0000);
    _mm_sub_pd(
        _mm_castsi128_pd(_mm_or_si128(v, magic)),
        _mm_set1_pd(4_503_599_627_370_496.0),
    )
}

/// The integral of the edge `p -> q`: [`edge_walk`](super::integrate::edge_walk) into a zeroed accumulator, the same
/// bits.
///
/// # Safety
/// The CPU has AVX2, the table has `(t.width + 1) * t.height` entries, and `t.width` and
/// `t.height` are at least 1.
#[target_feature(enable = "avx2")]
#[inline]
pub(super) unsafe fn edge_walk(t: &TableView, p: Point, q: Point) -> Acc {
    let dx = q.x - p.x;
    let dy = q.y - p.y;
    if dx == 0.0 && dy == 0.0 {
        return Acc::default();
    }
    let (nbx, sx, tx, step_tx) = grid_start(p.x, dx);
    let (nby, sy, ty, step_ty) = grid_start(p.y, dy);
    let table = t.table.as_ptr();
    let w1 = t.width + 1;
    debug_assert_eq!(t.table.len(), w1 * t.height);
    // Lane 0: x, lane 1: y (`_mm_set_pd` takes the high lane first).
    let p1 = _mm_set_pd(p.y, p.x);
    let dd = _mm_set_pd(dy, dx);
    let end = _mm_set_pd(q.y, q.x);
    let sg = _mm_set_pd(sy, sx);
    let st = _mm_set_pd(step_ty, step_tx);
    let maxv = _mm_set_pd((t.height - 1) as f64, (t.width - 1) as f64);
    let mut nb = _mm_set_pd(nby, nbx);
    let mut tt = _mm_set_pd(ty, tx);
    let half = _mm_set1_pd(0.5);
    let one = _mm_set1_pd(1.0);
    let c12 = _mm_set1_pd(1.0 / 12.0);
    let zero = _mm_setzero_pd();
    // Flips the sign of lane 0: `(d, h)` becomes `(-d, h)`.
    let neg0 = _mm_set_pd(0.0, -0.0);
    let abs = _mm_castsi128_pd(_mm_set1_epi64x(i64::MAX));
    let lo32 = _mm_set1_epi64x(0xFFFF_FFFF);
    let (mut s0, mut s1, mut s2, mut sc) = (zero, zero, zero, zero);
    let mut a = p1;
    loop {
        // The next crossing, as in the scalar walk: lane 0 of `step` is `tx <= ty` (a vertical
        // grid line), lane 1 `ty <= tx` (a horizontal one); both at a grid corner.
        let ts = _mm_shuffle_pd::<0b01>(tt, tt);
        let step = _mm_cmple_pd(tt, ts);
        let last = _mm_movemask_pd(_mm_cmpge_pd(tt, one)) == 0b11;
        let cand = _mm_add_pd(p1, _mm_mul_pd(dd, ts));
        let b = if last {
            end
        } else {
            _mm_blendv_pd(cand, nb, step)
        };
        nb = _mm_add_pd(nb, _mm_and_pd(step, sg));
        tt = _mm_add_pd(tt, _mm_and_pd(step, st));
        // The piece's pixel from its midpoint, clamped to the image (NaN to 0 as `index`).
        let mid = _mm_mul_pd(half, _mm_add_pd(a, b));
        let f = _mm_min_pd(_mm_max_pd(_mm_add_pd(mid, half), zero), maxv);
        let ij = _mm_cvttpd_epi32(f);
        let i = _mm_cvtsi128_si32(ij) as u32 as usize;
        let j = _mm_extract_epi32::<1>(ij) as u32 as usize;
        // SAFETY: `i < width` and `j < height` (clamped above), so `k + 1 < w1 * height`: the
        // 16 bytes at `k` are the entries `k` and `k + 1`, `(row0, col0, row1, col1)`.
        let e = _mm_loadu_si128(table.add(j * w1 + i) as *const __m128i);
        // (c0, r0) and the pixel's density q = row1 - row0 (wrapping, as u32) in both lanes.
        let r = u32_lanes_to_f64(_mm_and_si128(_mm_shuffle_epi32::<0b00_00_00_01>(e), lo32));
        let qi = _mm_sub_epi32(_mm_srli_si128::<8>(e), e);
        let qq = u32_lanes_to_f64(_mm_and_si128(_mm_shuffle_epi32::<0>(qi), lo32));
        // The piece: d = (d, h), mid = (xm, ym), ss = (x2, y2), kk = (k, k), u = (vm, um).
        let d = _mm_sub_pd(b, a);
        let ss = _mm_add_pd(_mm_mul_pd(mid, mid), _mm_mul_pd(_mm_mul_pd(d, d), c12));
        let kk = _mm_mul_pd(_mm_mul_pd(d, _mm_shuffle_pd::<0b01>(d, d)), c12);
        let uv = _mm_sub_pd(mid, _mm_sub_pd(_mm_cvtepi32_pd(ij), half));
        let u = _mm_shuffle_pd::<0b01>(uv, uv);
        let w = _mm_xor_pd(d, neg0);
        s0 = _mm_add_pd(s0, _mm_mul_pd(w, _mm_add_pd(r, _mm_mul_pd(qq, u))));
        let inner1 = _mm_add_pd(_mm_mul_pd(mid, u), kk);
        s1 = _mm_add_pd(
            s1,
            _mm_mul_pd(w, _mm_add_pd(_mm_mul_pd(r, mid), _mm_mul_pd(qq, inner1))),
        );
        let inner2 = _mm_add_pd(_mm_mul_pd(u, ss), _mm_mul_pd(_mm_add_pd(mid, mid), kk));
        s2 = _mm_add_pd(
            s2,
            _mm_mul_pd(w, _mm_add_pd(_mm_mul_pd(r, ss), _mm_mul_pd(qq, inner2))),
        );
        sc = _mm_add_pd(sc, _mm_and_pd(_mm_mul_pd(d, r), abs));
        if last {
            break;
        }
        a = b;
    }
    let hi = |v: __m128d| _mm_cvtsd_f64(_mm_unpackhi_pd(v, v));
    Acc {
        m: hi(s0),
        mx: _mm_cvtsd_f64(s1),
        my: hi(s1),
        mxx: _mm_cvtsd_f64(s2),
        myy: hi(s2),
        scale: hi(sc),
    }
}

// `Entry` is two `u32` (row, col), 8 bytes: the 16-byte load above reads entries k and k + 1.
const _: () = assert!(std::mem::size_of::<Entry>() == 8);
