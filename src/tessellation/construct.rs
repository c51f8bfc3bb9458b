//! Voronoi vertices, correctly rounded.
//!
//! A vertex is the circumcentre of a cell's site and two Delaunay neighbours, the intersection of
//! a bisector with a side of the domain, or a corner of the domain. Each is computed in double
//! relative to the cell's site together with a forward error bound (a priori, from the
//! magnitudes of the terms). The absolute coordinate is `site + relative`; its rounding is
//! certified when the exact sum (an error-free `two_sum`) and the bound leave no doubt about the
//! nearest double. Otherwise, and when the bound is above a few ulps of the relative coordinate
//! (a thin triangle, a close pair of sites), the vertex is recomputed in exact rational
//! arithmetic ([`super::exact`]) and rounded once.
//!
//! So every vertex is the double nearest to the exact vertex of the double inputs: every cell
//! that uses a vertex gets the same value, whichever sites and frame it computes it from, and
//! comparisons of a vertex with a side of the domain are exact (rounding is monotonic; a tie is
//! settled exactly). The relative coordinates, accurate to a few ulps of the cell's size, give
//! the areas, perimeters and qualities: a cell measured before any rounding to absolute
//! coordinates.

use super::exact::{self, QPoint};
use crate::geometry::Point;
use std::cmp::Ordering;

/// The unit roundoff, 2^-53.
const U: f64 = f64::EPSILON / 2.0;

/// The largest accepted error bound of a relative coordinate, in units of the roundoff times the
/// larger relative coordinate (256 u: a relative error of 2.8e-14, so that areas are accurate to
/// about 1e-13). A priori bounds of well-shaped triangles are about 30 u.
const REL_BOUND: f64 = 256.0 * U;

/// What a vertex is, for its exact recomputation (the cell's site `s` is implicit).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Def {
    /// A corner of the domain.
    Corner,
    /// The circumcentre of `s` and the two sites.
    Circum(Point, Point),
    /// The bisector of `s` and the site meets the vertical line `x = v`.
    BisX(Point, f64),
    /// The bisector of `s` and the site meets the horizontal line `y = v`.
    BisY(Point, f64),
    /// A point of the far box around a hull cell, not a vertex of the diagram (always clipped
    /// away); only `rel` is meaningful.
    Far,
}

/// A vertex of a cell.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Vertex {
    /// The absolute position: the double nearest to the exact vertex.
    pub abs: Point,
    /// The position relative to the cell's site, within `err` per coordinate (at most 128
    /// ulps of the larger coordinate).
    pub rel: Point,
    /// A bound of the error of `rel`, per coordinate.
    pub err: f64,
    /// A bound of the error of `abs`, per coordinate; 0 when `abs` is correctly rounded (the
    /// nearest double: then a strict comparison of `abs` is the exact one).
    pub abs_err: f64,
    /// Its definition.
    pub def: Def,
}

/// `a + b = hi + lo` exactly (Knuth's two-sum).
#[inline]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let hi = a + b;
    let bb = hi - a;
    let lo = (a - (hi - bb)) + (b - bb);
    (hi, lo)
}

/// The double nearest to `a + b*` when `b` is within `e` of `b*`, if that can be certified.
#[inline]
fn certify(a: f64, b: f64, e: f64) -> Option<f64> {
    let (hi, lo) = two_sum(a, b);
    if !hi.is_finite() {
        return None;
    }
    ((lo.abs() + e) * (1.0 + 4.0 * U) < 0.5 * min_gap(hi)).then_some(hi)
}

/// The smaller gap from the finite double `a` to its two neighbours, or less: the ulp of `a`,
/// half of it at a power of two (the gap below), the smallest subnormal at 0 and subnormals,
/// and 0 at the smallest normal power of two (where the true gap is the smallest subnormal:
/// smaller only makes a certificate stricter). From the bits, without `next_up`/`next_down`.
#[inline]
fn min_gap(a: f64) -> f64 {
    let u = ulp(a);
    if u == 0.0 {
        f64::from_bits(1)
    } else if a.to_bits() & 0x000f_ffff_ffff_ffff == 0 {
        0.5 * u
    } else {
        u
    }
}

/// A double-double number `hi + lo`, `|lo| <= ulp(hi) / 2`, about 106 bits.
#[derive(Clone, Copy)]
struct Dd {
    hi: f64,
    lo: f64,
}

/// `hi + lo = a + b` with `|a| >= |b|` (or a == 0).
#[inline]
fn fast_two_sum(a: f64, b: f64) -> Dd {
    let hi = a + b;
    Dd {
        hi,
        lo: b - (hi - a),
    }
}

/// Calls `$imp::<true>` (fused products) when the CPU has FMA, compiled for it, else
/// `$imp::<false>` (Dekker's splits): the same bits either way (see [`two_prod`]).
macro_rules! with_fma_if_any {
    ($imp:ident($($a:ident: $t:ty),*) -> $r:ty) => {{
        #[cfg(target_arch = "x86_64")]
        {
            /// # Safety
            /// The CPU has FMA.
            #[target_feature(enable = "fma")]
            unsafe fn fused($($a: $t),*) -> $r {
                $imp::<true>($($a),*)
            }
            if has_fma() {
                // SAFETY: the CPU has FMA.
                return unsafe { fused($($a),*) };
            }
            $imp::<false>($($a),*)
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            if has_fma() {
                $imp::<true>($($a),*)
            } else {
                $imp::<false>($($a),*)
            }
        }
    }};
}

/// Dekker's split of `a` into two halves of 26 bits.
#[inline]
fn split(a: f64) -> (f64, f64) {
    let c = 134217729.0 * a;
    let hi = c - (c - a);
    (hi, a - hi)
}

/// `a * b` exactly: with a fused multiply-add (`FMA`; the CPU must have one, see
/// [`has_fma`]), else by Dekker's splits. Both give the exact error term of the product (no
/// overflow or underflow here: the operands are bounded by the site validation), so the two
/// are the same bits and every double-double result below is the same on every CPU. (The
/// site validation bounds the coordinates' magnitudes to [2^-142, 2^201]: the products and
/// their error terms here stay far from the ends of the double range.)
#[inline(always)]
fn two_prod<const FMA: bool>(a: f64, b: f64) -> Dd {
    let p = a * b;
    let e = if FMA {
        a.mul_add(b, -p)
    } else {
        let (ah, al) = split(a);
        let (bh, bl) = split(b);
        ((ah * bh - p) + ah * bl + al * bh) + al * bl
    };
    Dd { hi: p, lo: e }
}

/// Whether the CPU has a fused multiply-add for [`two_prod`] (cached by the standard library).
#[inline]
fn has_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(target_arch = "aarch64")]
    {
        true
    }
    #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
    {
        false
    }
}

impl Dd {
    #[inline(always)]
    fn diff(a: f64, b: f64) -> Dd {
        let (hi, lo) = two_sum(a, -b);
        Dd { hi, lo }
    }
    #[inline(always)]
    fn add(self, o: Dd) -> Dd {
        let (s, e) = two_sum(self.hi, o.hi);
        fast_two_sum(s, e + (self.lo + o.lo))
    }
    #[inline(always)]
    fn neg(self) -> Dd {
        Dd {
            hi: -self.hi,
            lo: -self.lo,
        }
    }
    #[inline(always)]
    fn mul<const FMA: bool>(self, o: Dd) -> Dd {
        let p = two_prod::<FMA>(self.hi, o.hi);
        fast_two_sum(p.hi, p.lo + (self.hi * o.lo + self.lo * o.hi))
    }
    #[inline(always)]
    fn div<const FMA: bool>(self, o: Dd) -> Dd {
        let q1 = self.hi / o.hi;
        let r = self.add(o.mul::<FMA>(Dd { hi: q1, lo: 0.0 }).neg());
        let q2 = r.hi / o.hi;
        let r = r.add(o.mul::<FMA>(Dd { hi: q2, lo: 0.0 }).neg());
        let q3 = r.hi / o.hi;
        let q = fast_two_sum(q1, q2);
        q.add(Dd { hi: q3, lo: 0.0 })
    }
}

/// The circumcentre of `(s, b, c)` relative to `s` in double-double arithmetic, with a bound of
/// its error per coordinate; `None` when the triangle is too flat for it. With the CPU's fused
/// multiply-add when it has one (the same bits, about twice as fast).
fn circumcenter_dd(s: Point, b: Point, c: Point) -> Option<(Dd, Dd, f64, f64)> {
    with_fma_if_any!(circumcenter_dd_impl(s: Point, b: Point, c: Point) -> Option<(Dd, Dd, f64, f64)>)
}

#[inline(always)]
fn circumcenter_dd_impl<const F: bool>(s: Point, b: Point, c: Point) -> Option<(Dd, Dd, f64, f64)> {
    let (ux, uy) = (Dd::diff(b.x, s.x), Dd::diff(b.y, s.y));
    let (vx, vy) = (Dd::diff(c.x, s.x), Dd::diff(c.y, s.y));
    let u2 = ux.mul::<F>(ux).add(uy.mul::<F>(uy));
    let v2 = vx.mul::<F>(vx).add(vy.mul::<F>(vy));
    let d = ux.mul::<F>(vy).add(uy.mul::<F>(vx).neg());
    let d = Dd {
        hi: 2.0 * d.hi,
        lo: 2.0 * d.lo,
    };
    let nx = vy.mul::<F>(u2).add(uy.mul::<F>(v2).neg());
    let ny = ux.mul::<F>(v2).add(vx.mul::<F>(u2).neg());
    // Magnitudes of the terms, for the error bound (each dd operation errs by a few u^2 of its
    // operands' magnitude).
    let md = 2.0 * ((ux.hi * vy.hi).abs() + (uy.hi * vx.hi).abs());
    let mx = vy.hi.abs() * u2.hi + uy.hi.abs() * v2.hi;
    let my = ux.hi.abs() * v2.hi + vx.hi.abs() * u2.hi;
    let ad = d.hi.abs();
    let rd = 64.0 * U * U * md / ad;
    if rd.is_nan() || rd >= 1e-6 {
        return None;
    }
    let cx = nx.div::<F>(d);
    let cy = ny.div::<F>(d);
    let k = 1.1 * (1.0 + 2.0 * rd);
    let ex = k * (64.0 * U * U * mx / ad + cx.hi.abs() * rd) + 8.0 * U * U * cx.hi.abs();
    let ey = k * (64.0 * U * U * my / ad + cy.hi.abs() * rd) + 8.0 * U * U * cy.hi.abs();
    Some((cx, cy, ex, ey))
}

/// The intersection of the bisector of `s` and `w` with the vertical line `x = x`: its `y`
/// relative to `s` in double-double arithmetic, with an error bound (`None` when the bisector
/// is parallel to the line).
fn bisector_dd(s: Point, w: Point, x: f64) -> Option<(Dd, f64)> {
    with_fma_if_any!(bisector_dd_impl(s: Point, w: Point, x: f64) -> Option<(Dd, f64)>)
}

#[inline(always)]
fn bisector_dd_impl<const F: bool>(s: Point, w: Point, x: f64) -> Option<(Dd, f64)> {
    let (dx, dy) = (Dd::diff(w.x, s.x), Dd::diff(w.y, s.y));
    if dy.hi == 0.0 {
        return None;
    }
    let t = Dd::diff(x, s.x);
    let h = dx.mul::<F>(dx).add(dy.mul::<F>(dy));
    let half = Dd {
        hi: 0.5 * h.hi,
        lo: 0.5 * h.lo,
    };
    let n = half.add(dx.mul::<F>(t).neg());
    let y = n.div::<F>(dy);
    let mn = half.hi.abs() + (dx.hi * t.hi).abs();
    let ey = 1.1 * (64.0 * U * U * mn / dy.hi.abs() + 8.0 * U * U * y.hi.abs());
    Some((y, ey))
}

/// The double nearest to `a + b*` when `b = hi + lo` is within `e` of `b*`, if that can be
/// certified.
#[inline]
fn certify_dd(a: f64, b: Dd, e: f64) -> Option<f64> {
    let (hi, lo1) = two_sum(a, b.hi);
    let lo = lo1 + b.lo;
    certify(hi, lo, e + U * lo.abs())
}

/// Statistics of the constructions of one worker.
#[derive(Default, Clone, Copy, Debug)]
pub(crate) struct Counts {
    /// Vertices computed in exact arithmetic.
    pub exact: usize,
    /// Circumcentres certified in double-double arithmetic.
    pub double_double: usize,
}

/// The circumcentre of `(o, p, q)` relative to `o` in double, with a bound of the error of each
/// coordinate; `None` when the triangle is too flat for the bound to hold.
#[inline]
fn circum_fast(o: Point, p: Point, q: Point) -> Option<(f64, f64, f64, f64)> {
    let (ux, uy) = (p.x - o.x, p.y - o.y);
    let (vx, vy) = (q.x - o.x, q.y - o.y);
    let d = 2.0 * (ux * vy - uy * vx);
    let md = 2.0 * ((ux * vy).abs() + (uy * vx).abs());
    // One division: the quotients are products with 1/d (one more rounding, in the bound).
    let inv = 1.0 / d;
    let ainv = inv.abs();
    let rd = 5.0 * U * md * ainv;
    if rd.is_nan() || rd >= 1e-3 {
        return None;
    }
    let u2 = ux * ux + uy * uy;
    let v2 = vx * vx + vy * vy;
    let (cx, cy) = ((vy * u2 - uy * v2) * inv, (ux * v2 - vx * u2) * inv);
    let mx = vy.abs() * u2 + uy.abs() * v2;
    let my = ux.abs() * v2 + vx.abs() * u2;
    let k = 1.1 * (1.0 + 2.0 * rd);
    let ex = k * (8.0 * U * mx * ainv + cx.abs() * rd) + 2.0 * U * cx.abs();
    let ey = k * (8.0 * U * my * ainv + cy.abs() * rd) + 2.0 * U * cy.abs();
    Some((cx, cy, ex, ey))
}

/// The spacing of the doubles at `a` (its ulp; 0 for 0 and subnormals).
#[inline]
fn ulp(a: f64) -> f64 {
    f64::from_bits(a.to_bits() & 0x7ff0_0000_0000_0000) * f64::EPSILON
}

/// Lexicographic order of points (x, then y): the canonical order of a vertex's sites.
#[inline]
fn lex_less(a: Point, b: Point) -> bool {
    a.x < b.x || (a.x == b.x && a.y < b.y)
}

/// The canonical circumcentre of a triangle: computed from its three sites in lexicographic
/// order, in the frame of the smaller end of the shortest edge (where the construction is best
/// conditioned), so that it is a function of the triangle alone and every cell of the triangle
/// gets the same bits. `abs` is the absolute vertex, within `abs_err` of the exact one;
/// `c + lo` is within `e` of `vertex - o` per coordinate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Canonical {
    pub o: Point,
    pub c: Point,
    /// The low parts of `c` in double-double (`dd`), else 0.
    pub lo: Point,
    pub abs: Point,
    pub e: f64,
    pub abs_err: f64,
    /// Whether it took double-double arithmetic (then `abs` is correctly rounded).
    pub dd: bool,
}

/// The canonical circumcentre of the triangle `s`, `b`, `c` (in any order): in double when
/// that is within 1.5 ulps of the exact vertex, else correctly rounded in double-double;
/// `None` when neither certifies it (then the vertex is computed exactly).
#[inline]
pub(crate) fn canonical_circumcenter(s: Point, b: Point, c: Point) -> Option<Canonical> {
    let (mut t0, mut t1, mut t2) = (s, b, c);
    if lex_less(t1, t0) {
        std::mem::swap(&mut t0, &mut t1);
    }
    if lex_less(t2, t1) {
        std::mem::swap(&mut t1, &mut t2);
        if lex_less(t1, t0) {
            std::mem::swap(&mut t0, &mut t1);
        }
    }
    let (l01, l02, l12) = ((t1 - t0).norm2(), (t2 - t0).norm2(), (t2 - t1).norm2());
    let (o, p, q) = if l12 < l01 && l12 < l02 {
        (t1, t0, t2)
    } else {
        (t0, t1, t2)
    };
    if let Some((cx, cy, ex, ey)) = circum_fast(o, p, q) {
        let (ax, ay) = (o.x + cx, o.y + cy);
        let (gx, gy) = (ulp(ax), ulp(ay));
        if ex <= 1.5 * gx && ey <= 1.5 * gy {
            return Some(Canonical {
                o,
                c: Point::new(cx, cy),
                lo: Point::new(0.0, 0.0),
                abs: Point::new(ax, ay),
                e: ex.max(ey),
                abs_err: (ex + 0.5 * gx).max(ey + 0.5 * gy) * (1.0 + 8.0 * U),
                dd: false,
            });
        }
    }
    // Double-double (about 1e-31 relative), correctly rounded when certified.
    canonical_dd(o, p, q)
}

/// The second stage of [`canonical_circumcenter`], out of line (about one vertex in ten).
#[inline(never)]
fn canonical_dd(o: Point, p: Point, q: Point) -> Option<Canonical> {
    let (cx, cy, ex, ey) = circumcenter_dd(o, p, q)?;
    let big = cx.hi.abs().max(cy.hi.abs());
    if ex > REL_BOUND * big || ey > REL_BOUND * big {
        return None;
    }
    let ax = certify_dd(o.x, cx, ex)?;
    let ay = certify_dd(o.y, cy, ey)?;
    Some(Canonical {
        o,
        c: Point::new(cx.hi, cy.hi),
        lo: Point::new(cx.lo, cy.lo),
        abs: Point::new(ax, ay),
        e: ex.max(ey),
        abs_err: 0.0,
        dd: true,
    })
}

/// The circumcentre of `s`, `b`, `c` (a Delaunay triangle), as a vertex of the cell of `s`.
///
/// Unless `shared` (the vertex is shared by more than three cells: co-circular sites), it is
/// the canonical vertex ([`canonical_circumcenter`]): within 1.5 ulps of the exact vertex, or
/// correctly rounded. A shared vertex is always correctly rounded, so that cells that compute it
/// from different triangles of a co-circular fan agree.
pub(crate) fn circumcenter(
    s: Point,
    b: Point,
    c: Point,
    shared: bool,
    counts: &mut Counts,
) -> Vertex {
    if shared {
        rounded_circumcenter(s, b, c, counts)
    } else {
        from_canonical(canonical_circumcenter(s, b, c), s, b, c, counts)
    }
}

/// The vertex of the cell of `s` at the circumcentre of `s`, `b`, `c`, from the triangle's
/// canonical circumcentre `k` (as [`canonical_circumcenter`] gives it). Its coordinates relative
/// to `s` are `(o - s) + c`, in double-double when `k` is.
#[inline]
pub(crate) fn from_canonical(
    k: Option<Canonical>,
    s: Point,
    b: Point,
    c: Point,
    counts: &mut Counts,
) -> Vertex {
    let def = Def::Circum(b, c);
    let Some(k) = k else {
        return exact_circumcenter(s, b, c, counts);
    };
    let (rel, err) = if k.dd {
        counts.double_double += 1;
        if k.o == s {
            let r = Point::new(k.c.x + k.lo.x, k.c.y + k.lo.y);
            (r, k.e + U * k.c.x.abs().max(k.c.y.abs()))
        } else {
            let rx = Dd::diff(k.o.x, s.x).add(Dd {
                hi: k.c.x,
                lo: k.lo.x,
            });
            let ry = Dd::diff(k.o.y, s.y).add(Dd {
                hi: k.c.y,
                lo: k.lo.y,
            });
            let r = Point::new(rx.hi + rx.lo, ry.hi + ry.lo);
            // The sum errs by a few u^2 of its terms, the rounding to double by u.
            let m = (k.o.x - s.x).abs().max((k.o.y - s.y).abs()) + k.c.x.abs().max(k.c.y.abs());
            (r, k.e + 8.0 * U * U * m + U * r.x.abs().max(r.y.abs()))
        }
    } else if k.o == s {
        (k.c, k.e)
    } else {
        let (dx, dy) = (k.o.x - s.x, k.o.y - s.y);
        let r = Point::new(dx + k.c.x, dy + k.c.y);
        let e = k.e + U * (dx.abs().max(dy.abs()) + r.x.abs().max(r.y.abs()));
        (r, e)
    };
    if err <= REL_BOUND * rel.x.abs().max(rel.y.abs()) {
        return Vertex {
            abs: k.abs,
            rel,
            err,
            abs_err: k.abs_err,
            def,
        };
    }
    // The canonical value stands; the coordinates relative to this cell's site come from the
    // exact vertex.
    counts.exact += 1;
    let (_, rel) =
        exact::circumcenter_rounded(s, b, c).expect("a Delaunay triangle is not degenerate");
    Vertex {
        abs: k.abs,
        rel,
        err: U * rel.x.abs().max(rel.y.abs()),
        abs_err: k.abs_err,
        def,
    }
}

/// The circumcentre of `s`, `b`, `c`, correctly rounded: double relative to `s` with a
/// certificate, double-double, or exact rationals.
fn rounded_circumcenter(s: Point, b: Point, c: Point, counts: &mut Counts) -> Vertex {
    let def = Def::Circum(b, c);
    if let Some((cx, cy, ex, ey)) = circum_fast(s, b, c) {
        let big = cx.abs().max(cy.abs());
        if ex <= REL_BOUND * big && ey <= REL_BOUND * big {
            if let (Some(ax), Some(ay)) = (certify(s.x, cx, ex), certify(s.y, cy, ey)) {
                return Vertex {
                    abs: Point::new(ax, ay),
                    rel: Point::new(cx, cy),
                    err: ex.max(ey),
                    abs_err: 0.0,
                    def,
                };
            }
        }
    }
    // Second stage: double-double (about 1e-31 relative), certified the same way.
    if let Some((cx, cy, ex, ey)) = circumcenter_dd(s, b, c) {
        let big = cx.hi.abs().max(cy.hi.abs());
        if ex <= REL_BOUND * big && ey <= REL_BOUND * big {
            if let (Some(ax), Some(ay)) = (certify_dd(s.x, cx, ex), certify_dd(s.y, cy, ey)) {
                counts.double_double += 1;
                return Vertex {
                    abs: Point::new(ax, ay),
                    rel: Point::new(cx.hi + cx.lo, cy.hi + cy.lo),
                    err: ex.max(ey) + U * big,
                    abs_err: 0.0,
                    def,
                };
            }
        }
    }
    exact_circumcenter(s, b, c, counts)
}

/// The circumcentre of `s`, `b`, `c`, in exact arithmetic, rounded.
fn exact_circumcenter(s: Point, b: Point, c: Point, counts: &mut Counts) -> Vertex {
    counts.exact += 1;
    let (abs, rel) =
        exact::circumcenter_rounded(s, b, c).expect("a Delaunay triangle is not degenerate");
    Vertex {
        abs,
        rel,
        err: U * rel.x.abs().max(rel.y.abs()),
        abs_err: 0.0,
        def: Def::Circum(b, c),
    }
}

/// The intersection of the bisector of `s` and `w` with the vertical line `x = x` (`vertical`)
/// or the horizontal line `y = x`; `None` when the bisector is parallel to the line. Computed
/// canonically (in the frame of the lexicographically smaller site, so both cells of the
/// bisector get the same bits) and accepted within 2 ulps of the exact point, else correctly
/// rounded.
pub(crate) fn bisector_at(
    s: Point,
    w: Point,
    vertical: bool,
    x: f64,
    counts: &mut Counts,
) -> Option<Vertex> {
    // In the frame where the line is vertical: swap the axes for a horizontal line.
    let sw = |p: Point| if vertical { p } else { Point::new(p.y, p.x) };
    let (o, p) = if lex_less(w, s) { (w, s) } else { (s, w) };
    let (s1, o1, p1) = (sw(s), sw(o), sw(p));
    let (dx, dy) = (p1.x - o1.x, p1.y - o1.y);
    if dy == 0.0 {
        return None; // exact: a difference of doubles is 0 only when they are equal
    }
    let def = if vertical {
        Def::BisX(w, x)
    } else {
        Def::BisY(w, x)
    };
    let t = x - o1.x;
    let half = 0.5 * (dx * dx + dy * dy);
    let y = (half - dx * t) / dy;
    let mn = half + (dx * t).abs();
    let ey = 1.1 * (6.0 * U * mn / dy.abs() + 2.0 * U * y.abs());
    let ay = o1.y + y;
    let g = ulp(ay);
    if ey <= 1.5 * g {
        let abs_err = (ey + 0.5 * g) * (1.0 + 8.0 * U);
        let ts = x - s1.x;
        let (ry, err) = if o == s {
            (y, ey)
        } else {
            let d = o1.y - s1.y;
            let r = d + y;
            (r, ey + U * (d.abs() + r.abs()))
        };
        let err = err.max(U * ts.abs());
        if err <= REL_BOUND * ts.abs().max(ry.abs()) {
            return Some(Vertex {
                abs: sw(Point::new(x, ay)),
                rel: sw(Point::new(ts, ry)),
                err,
                abs_err,
                def,
            });
        }
    }
    // Correctly rounded: double-double in the frame of `s`, certified, else exact.
    if let Some((y, ey)) = bisector_dd(s1, sw(w), x) {
        let ts = x - s1.x;
        if let Some(ay) = certify_dd(s1.y, y, ey) {
            counts.double_double += 1;
            let ry = y.hi + y.lo;
            return Some(Vertex {
                abs: sw(Point::new(x, ay)),
                rel: sw(Point::new(ts, ry)),
                err: ey + U * ry.abs().max(ts.abs()),
                abs_err: 0.0,
                def,
            });
        }
    }
    counts.exact += 1;
    let e = exact::bisector_at(s, w, vertical, x).expect("not parallel");
    Some(from_exact(&e, s, def))
}

/// The domain corner `(x, y)` as a vertex of the cell of `s`.
pub(crate) fn corner(s: Point, x: f64, y: f64) -> Vertex {
    let rel = Point::new(x - s.x, y - s.y);
    Vertex {
        abs: Point::new(x, y),
        rel,
        err: U * rel.x.abs().max(rel.y.abs()),
        abs_err: 0.0,
        def: Def::Corner,
    }
}

/// A far-box point (relative to `s`) of a hull cell.
pub(crate) fn far(s: Point, rel: Point) -> Vertex {
    Vertex {
        abs: s + rel,
        rel,
        err: f64::INFINITY,
        abs_err: f64::INFINITY,
        def: Def::Far,
    }
}

fn from_exact(e: &QPoint, s: Point, def: Def) -> Vertex {
    let rel = exact::round_relative(e, s);
    Vertex {
        abs: exact::round_point(e),
        rel,
        err: U * rel.x.abs().max(rel.y.abs()),
        abs_err: 0.0,
        def,
    }
}

/// The exact position of a vertex of the cell of `s` (`None` for far points).
pub(crate) fn exact_point(s: Point, v: &Vertex) -> Option<QPoint> {
    match v.def {
        Def::Corner => Some(exact::qp(v.abs)),
        Def::Circum(b, c) => exact::circumcenter(s, b, c),
        Def::BisX(w, x) => exact::bisector_at(s, w, true, x),
        Def::BisY(w, y) => exact::bisector_at(s, w, false, y),
        Def::Far => None,
    }
}

/// The doubles that define a vertex of the cell of `s` (0 for unused places), for
/// [`exact::common_low`].
pub(crate) fn def_values(s: Point, v: &Vertex) -> [f64; 6] {
    match v.def {
        Def::Corner => [v.abs.x, v.abs.y, 0.0, 0.0, 0.0, 0.0],
        Def::Circum(b, c) => [s.x, s.y, b.x, b.y, c.x, c.y],
        Def::BisX(w, x) | Def::BisY(w, x) => [s.x, s.y, w.x, w.y, x, 0.0],
        Def::Far => [0.0; 6],
    }
}

/// The exact position of a vertex of the cell of `s` as integer homogeneous coordinates in
/// units of `2^low` (`low` at most the lowest bit of its [`def_values`]); `None` for far points.
pub(crate) fn exact_ipoint(s: Point, v: &Vertex, low: i64) -> Option<exact::IPoint> {
    match v.def {
        Def::Corner => Some(exact::ipoint(v.abs, low)),
        Def::Circum(b, c) => exact::icircumcenter(s, b, c, low),
        Def::BisX(w, x) => exact::ibisector_at(s, w, true, x, low),
        Def::BisY(w, y) => exact::ibisector_at(s, w, false, y, low),
        Def::Far => None,
    }
}

/// The exact sign of `v.x - x` (`vertical`) or `v.y - x`, for a vertex of the cell of `s`.
/// Far points are compared approximately (they lie far outside the domain).
pub(crate) fn cmp_axis(s: Point, v: &Vertex, vertical: bool, x: f64) -> Ordering {
    let pick = |p: Point| if vertical { p.x } else { p.y };
    if v.def == Def::Far {
        let o = if vertical { s.x } else { s.y };
        return pick(v.rel).total_cmp(&(x - o));
    }
    let a = pick(v.abs);
    if v.abs_err == 0.0 {
        // The nearest double of an exact value is monotonic in it: a strict order of the
        // rounded value is the exact order; only a tie needs the exact value.
        match a.partial_cmp(&x) {
            Some(Ordering::Equal) | None => {}
            Some(o) => return o,
        }
    } else if a - x > v.abs_err {
        return Ordering::Greater;
    } else if x - a > v.abs_err {
        return Ordering::Less;
    }
    match (v.def, vertical) {
        (Def::Corner, _) => a.total_cmp(&x),
        (Def::BisX(_, c), true) | (Def::BisY(_, c), false) => c.total_cmp(&x),
        _ => {
            let e = exact_point(s, v).expect("not a far point");
            let c = if vertical { e.x } else { e.y };
            c.cmp(&exact::q(x))
        }
    }
}

/// The exact sign of `|v - s|^2 - |v - w|^2` (negative: `v` is closer to `s`), for a vertex of
/// the cell of `s` that is not a far point.
pub(crate) fn cmp_bisector(s: Point, w: Point, v: &Vertex) -> Ordering {
    let d = w - s;
    // |v - s|^2 - |v - w|^2 = 2 d . rel - |d|^2, with rel = v - s.
    let f = 2.0 * d.dot(v.rel) - d.norm2();
    let m = 2.0 * (d.x * v.rel.x).abs() + 2.0 * (d.y * v.rel.y).abs() + d.norm2();
    if f.abs() > 64.0 * U * m + 1e-300 {
        return f.total_cmp(&0.0);
    }
    let e = exact_point(s, v).expect("not a far point");
    let (qs, qw) = (exact::qp(s), exact::qp(w));
    exact::dist2(&e, &qs).cmp(&exact::dist2(&e, &qw))
}

#[cfg(test)]
// The reproducers' coordinates are quoted as the issue gives them (17 digits).
#[allow(clippy::excessive_precision)]
mod tests {
    use super::*;

    use crate::tessellation::tests::uniform;

    fn exact_round(s: Point, b: Point, c: Point) -> Point {
        exact::round_point(&exact::circumcenter(s, b, c).unwrap())
    }

    #[test]
    fn min_gap_is_the_smaller_gap_or_less() {
        let mut r = uniform(3);
        let mut values = vec![0.0, -0.0, f64::MAX, -f64::MAX, 1.0, -1.0, 0.75, 3.0];
        values.extend([f64::MIN_POSITIVE, f64::from_bits(1), f64::from_bits(12345)]);
        values.extend((-1074..1024).map(|e| 2f64.powi(e)));
        values.extend((0..2000).map(|_| (r() - 0.5) * 2f64.powi((r() * 200.0) as i32 - 100)));
        for a in values {
            let want = (a.next_up() - a).min(a - a.next_down());
            let got = min_gap(a);
            if a.abs() == f64::MIN_POSITIVE {
                assert_eq!(got, 0.0);
            } else {
                assert_eq!(got, want, "{a:e}");
            }
        }
    }

    #[test]
    fn circumcentres_are_correctly_rounded_in_every_frame() {
        let mut r = uniform(11);
        let mut counts = Counts::default();
        for _ in 0..2000 {
            let a = Point::new(r() * 1000.0, r() * 1000.0);
            let b = Point::new(a.x + r() - 0.5, a.y + r() - 0.5);
            let c = Point::new(a.x + r() - 0.5, a.y + r() - 0.5);
            let (b, c) = if (b - a).cross(c - a) > 0.0 {
                (b, c)
            } else {
                (c, b)
            };
            let want = exact_round(a, b, c);
            for (s, p, q) in [(a, b, c), (b, c, a), (c, a, b)] {
                assert_eq!(circumcenter(s, p, q, true, &mut counts).abs, want);
            }
            // Canonical: the same bits in the three frames, within 2 ulps.
            let v = circumcenter(a, b, c, false, &mut counts).abs;
            for (s, p, q) in [(b, c, a), (c, a, b)] {
                assert_eq!(circumcenter(s, p, q, false, &mut counts).abs, v);
            }
            assert!((v.x - want.x).abs() <= 2.0 * ulp(want.x));
            assert!((v.y - want.y).abs() <= 2.0 * ulp(want.y));
        }
        // The certificates settle almost all of them without the exact path.
        assert!(counts.exact < 60, "{} exact of 6000", counts.exact);
        assert!(
            counts.double_double < 2000,
            "{} double-double of 6000",
            counts.double_double
        );
    }

    #[test]
    fn fused_and_split_products_give_the_same_double_doubles() {
        // The FMA path runs on CPUs that have one, Dekker's splits on the others: the
        // double-double constructions must be the same bits either way, at every scale the
        // site validation admits and for thin triangles.
        let mut r = uniform(5);
        let bits = |d: Dd| (d.hi.to_bits(), d.lo.to_bits());
        let same = |a: Option<(Dd, Dd, f64, f64)>, b: Option<(Dd, Dd, f64, f64)>| match (a, b) {
            (None, None) => true,
            (Some(a), Some(b)) => {
                (bits(a.0), bits(a.1), a.2.to_bits(), a.3.to_bits())
                    == (bits(b.0), bits(b.1), b.2.to_bits(), b.3.to_bits())
            }
            _ => false,
        };
        let mut compared = 0;
        for i in 0..20_000 {
            let scale = 2f64.powi((i % 60) * 6 - 140);
            let spread = 2f64.powi(-((i / 60) % 40));
            let a = Point::new((r() + 0.5) * scale, (r() + 0.5) * scale);
            let off = |r: &mut dyn FnMut() -> f64| (r() - 0.5) * scale * spread;
            let b = Point::new(a.x + off(&mut r), a.y + off(&mut r));
            let c = Point::new(b.x + off(&mut r) * 1e-3, b.y + off(&mut r));
            for (s, p, q) in [(a, b, c), (b, c, a), (c, a, b)] {
                let (f, d) = (
                    circumcenter_dd_impl::<true>(s, p, q),
                    circumcenter_dd_impl::<false>(s, p, q),
                );
                assert!(same(f, d), "circumcentre of {s:?} {p:?} {q:?}");
                compared += usize::from(f.is_some());
                let (f, d) = (
                    bisector_dd_impl::<true>(s, p, q.x),
                    bisector_dd_impl::<false>(s, p, q.x),
                );
                assert_eq!(
                    f.map(|(y, e)| (bits(y), e.to_bits())),
                    d.map(|(y, e)| (bits(y), e.to_bits())),
                    "bisector of {s:?} {p:?} at x = {}",
                    q.x
                );
            }
        }
        assert!(compared > 30_000, "{compared} circumcentres compared");
    }

    #[test]
    fn close_pair_reproducer_gets_the_exact_vertex() {
        // Issue 12, F1: a pair of sites 1e-12 apart and a far one.
        let a = Point::new(786.28303796307637, 26.918374125765784);
        let b = Point::new(802.94672933970435, 7.126603473491917);
        let c = Point::new(802.94672933970435, 7.1266034734929153);
        let mut counts = Counts::default();
        let (b, c) = if (b - a).cross(c - a) > 0.0 {
            (b, c)
        } else {
            (c, b)
        };
        let want = exact_round(a, b, c);
        assert!((want - Point::new(782.86135987629223, 7.1266034734924162)).norm2() < 1e-24);
        for (s, p, q) in [(a, b, c), (b, c, a), (c, a, b)] {
            let v = circumcenter(s, p, q, false, &mut counts);
            assert!(
                (v.abs - want).norm2().sqrt() <= 4.0 * ulp(want.x),
                "frame {s:?}"
            );
            let rel = v.abs - s;
            assert!((v.rel - rel).norm2().sqrt() < 1e-9);
        }
        // The frame of the close pair is well conditioned: no exact arithmetic needed, and the
        // three cells get the same bits.
        let v: Vec<Point> = [(a, b, c), (b, c, a), (c, a, b)]
            .iter()
            .map(|&(s, p, q)| circumcenter(s, p, q, false, &mut counts).abs)
            .collect();
        assert!(v[0] == v[1] && v[1] == v[2], "{v:?}");
    }

    #[test]
    fn bisector_intersections_and_signs() {
        let mut counts = Counts::default();
        let s = Point::new(0.1, 0.1);
        let w = Point::new(0.3, 0.2);
        let v = bisector_at(s, w, true, 0.0, &mut counts).unwrap();
        let e = exact::round_point(&exact::bisector_at(s, w, true, 0.0).unwrap());
        assert_eq!(v.abs, e);
        assert_eq!(v.abs.x, 0.0);
        let h = bisector_at(s, w, false, 0.0, &mut counts).unwrap();
        assert_eq!(h.abs.y, 0.0);
        assert_eq!(cmp_axis(s, &v, true, 0.0), Ordering::Equal);
        assert_eq!(cmp_axis(s, &h, false, 0.0), Ordering::Equal);
        assert_eq!(cmp_bisector(s, w, &v), Ordering::Equal);
        let k = corner(s, 0.0, 0.0);
        assert_eq!(cmp_bisector(s, w, &k), Ordering::Less);
        assert!(bisector_at(s, Point::new(0.1, 0.5), false, 0.0, &mut counts).is_none());
        // A circumcentre exactly on a line: the tie is settled exactly.
        let c = circumcenter(
            Point::new(0.0, 0.0),
            Point::new(2.0, 0.0),
            Point::new(0.0, 2.0),
            false,
            &mut counts,
        );
        assert_eq!(c.abs, Point::new(1.0, 1.0));
        assert_eq!(
            cmp_axis(Point::new(0.0, 0.0), &c, true, 1.0),
            Ordering::Equal
        );
    }
}
