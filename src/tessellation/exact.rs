//! Exact arithmetic for the rare Voronoi vertices whose floating-point error bound cannot
//! certify the rounding (see [`super::construct`]), and for the areas of cells too thin for
//! their bound: the inputs are doubles, hence exact dyadic rationals, and the vertex is a
//! rational function of them.
//!
//! The constructions work on integers: every input in units of the lowest set bit among them,
//! each point as integer homogeneous coordinates (`IPoint`), rounded once to the nearest double
//! by an integer division (ties to even). Rationals (`Q`, `QPoint`), normalised, serve the exact
//! comparisons of the clipping and the rounding beyond the integer path's exponent range.

use crate::geometry::Point;
use num_bigint::BigInt;
use num_integer::Integer;
use num_rational::BigRational;
use num_traits::{Signed, ToPrimitive, Zero};

/// An exact rational number.
pub(crate) type Q = BigRational;

/// A point with exact rational coordinates.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct QPoint {
    pub x: Q,
    pub y: Q,
}

/// The double `v` as an exact rational (`v` is finite: the sites and the domain are checked).
pub(crate) fn q(v: f64) -> Q {
    Q::from_float(v).expect("finite coordinate")
}

/// The point `p` as exact rationals.
pub(crate) fn qp(p: Point) -> QPoint {
    QPoint {
        x: q(p.x),
        y: q(p.y),
    }
}

/// The exact circumcentre of the triangle `(a, b, c)`, or `None` when the three points are
/// collinear.
pub(crate) fn circumcenter(a: Point, b: Point, c: Point) -> Option<QPoint> {
    let low = common_low([a.x, a.y, b.x, b.y, c.x, c.y]);
    icircumcenter(a, b, c, low).map(|p| p.to_rational(low))
}

/// A point with exact integer homogeneous coordinates: `(x / d, y / d)` in units of `2^low`
/// (the `low` its constructor was given), `d > 0`. Built without rational normalisation, for
/// the exact constructions that end in one rounding.
#[derive(Clone, Debug)]
pub(crate) struct IPoint {
    x: BigInt,
    y: BigInt,
    d: BigInt,
}

/// The exponent of the lowest set bit among the finite `values` (0 when all are 0): every one
/// of them is an integer multiple of `2^low`, the unit of [`IPoint`].
pub(crate) fn common_low(values: impl IntoIterator<Item = f64>) -> i64 {
    values
        .into_iter()
        .filter(|v| *v != 0.0)
        .map(lowest_bit)
        .min()
        .unwrap_or(0)
}

/// The point `p` (coordinates multiples of `2^low`) as an [`IPoint`].
pub(crate) fn ipoint(p: Point, low: i64) -> IPoint {
    IPoint {
        x: integer(p.x, low),
        y: integer(p.y, low),
        d: BigInt::from(1),
    }
}

/// The exact circumcentre of `(a, b, c)` as an [`IPoint`] (coordinates multiples of
/// `2^low`), or `None` when the points are collinear.
pub(crate) fn icircumcenter(a: Point, b: Point, c: Point, low: i64) -> Option<IPoint> {
    let [ax, ay, bx, by, cx, cy] = [a.x, a.y, b.x, b.y, c.x, c.y].map(|v| integer(v, low));
    let (ux, uy) = (&bx - &ax, &by - &ay);
    let (vx, vy) = (&cx - &ax, &cy - &ay);
    let d: BigInt = (&ux * &vy - &uy * &vx) * 2;
    if d.is_zero() {
        return None;
    }
    let u2 = &ux * &ux + &uy * &uy;
    let v2 = &vx * &vx + &vy * &vy;
    // a + n / d, n in units^3, d in units^2.
    let nx = &vy * &u2 - &uy * &v2;
    let ny = &ux * &v2 - &vx * &u2;
    Some(positive(IPoint {
        x: ax * &d + nx,
        y: ay * &d + ny,
        d,
    }))
}

/// The exact intersection of the bisector of `s` and `w` with the line `x = x` (`vertical`) or
/// `y = x` as an [`IPoint`] (coordinates multiples of `2^low`), or `None` when the bisector is
/// parallel to the line. The same point as [`bisector_at`].
pub(crate) fn ibisector_at(s: Point, w: Point, vertical: bool, x: f64, low: i64) -> Option<IPoint> {
    let sw = |p: Point| if vertical { p } else { Point::new(p.y, p.x) };
    let (s, w) = (sw(s), sw(w));
    let [sx, sy, wx, wy, x0] = [s.x, s.y, w.x, w.y, x].map(|v| integer(v, low));
    let (dx, dy) = (&wx - &sx, &wy - &sy);
    if dy.is_zero() {
        return None;
    }
    // (w - s) . p = (|w|^2 - |s|^2) / 2 on the line x = x0: y = (|w|^2 - |s|^2 - 2 dx x0) / (2 dy).
    let d: BigInt = dy * 2;
    let y = &wx * &wx + &wy * &wy - &sx * &sx - &sy * &sy - dx * &x0 * 2;
    let x = x0 * &d;
    Some(positive(if vertical {
        IPoint { x, y, d }
    } else {
        IPoint { x: y, y: x, d }
    }))
}

impl IPoint {
    /// The point as exact rationals (its coordinates in units of `2^low`).
    fn to_rational(&self, low: i64) -> QPoint {
        let q = |n: &BigInt| {
            if low >= 0 {
                Q::new(n << (low as usize), self.d.clone())
            } else {
                Q::new(n.clone(), &self.d << ((-low) as usize))
            }
        };
        QPoint {
            x: q(&self.x),
            y: q(&self.y),
        }
    }
}

/// `p` with a positive denominator.
fn positive(p: IPoint) -> IPoint {
    if p.d.is_negative() {
        IPoint {
            x: -p.x,
            y: -p.y,
            d: -p.d,
        }
    } else {
        p
    }
}

/// Twice the signed area of the polygon `pts` (units `2^low`, as built), exactly, rounded to
/// the nearest double (ties to even); `None` when that would be subnormal or beyond the range
/// the integer rounding covers. See [`Area2`], which this feeds point by point.
#[cfg(test)]
pub(crate) fn area2_rounded(pts: &[IPoint], low: i64) -> Option<f64> {
    let mut a = Area2::new();
    for p in pts {
        a.push(p);
    }
    a.rounded(low)
}

/// Twice the signed area of a polygon whose vertices arrive one at a time as [`IPoint`]s, in
/// exact integers, holding no more than the first and the last vertex: the sum of the cross
/// products of consecutive vertices on one common denominator `C`, the product of the distinct
/// vertex denominators seen so far. The sum is kept over `C²` with every vertex scaled to
/// `C`; a new denominator `g` multiplies `C` by `g`, the sum by `g²` and the two kept vertices
/// by `g`. So the final integers are those of scaling every vertex to the final `C` at once,
/// and the rounding is the same whatever the order the denominators arrived in.
pub(crate) struct Area2 {
    distinct: Vec<BigInt>,
    common: BigInt,
    first: Option<(BigInt, BigInt)>,
    last: Option<(BigInt, BigInt)>,
    sum: BigInt,
}

impl Area2 {
    /// No vertex yet: `C = 1`, the product of no denominators.
    pub(crate) fn new() -> Area2 {
        Area2 {
            distinct: Vec::new(),
            common: BigInt::from(1),
            first: None,
            last: None,
            sum: BigInt::zero(),
        }
    }

    /// Adds the next vertex (counter-clockwise or clockwise, as the polygon runs).
    pub(crate) fn push(&mut self, p: &IPoint) {
        if !self.distinct.contains(&p.d) {
            let g = &p.d;
            self.common *= g;
            if !self.sum.is_zero() {
                self.sum *= g * g;
            }
            for v in [&mut self.first, &mut self.last].into_iter().flatten() {
                v.0 *= g;
                v.1 *= g;
            }
            self.distinct.push(p.d.clone());
        }
        let f = &self.common / &p.d;
        let s = (&p.x * &f, &p.y * &f);
        match self.last.take() {
            Some(l) => self.sum += &l.0 * &s.1 - &s.0 * &l.1,
            None => self.first = Some(s.clone()),
        }
        self.last = Some(s);
    }

    /// The closed polygon's twice signed area, rounded as [`round_quotient`] (units `2^low`).
    pub(crate) fn rounded(mut self, low: i64) -> Option<f64> {
        let (Some(first), Some(last)) = (self.first, self.last) else {
            return Some(0.0);
        };
        self.sum += &last.0 * &first.1 - &first.0 * &last.1;
        round_quotient(&self.sum, &(&self.common * &self.common), 2 * low)
    }
}

/// The exact circumcentre of the triangle `(s, b, c)`, rounded to the nearest doubles (ties to
/// even): its absolute position and its position relative to `s`, or `None` when the points are
/// collinear. The same values as rounding [`circumcenter`] with [`round_point`] and
/// [`round_relative`], computed on integers (the coordinates in units of their smallest power
/// of two) with one division per coordinate, without rational normalisation.
pub(crate) fn circumcenter_rounded(s: Point, b: Point, c: Point) -> Option<(Point, Point)> {
    let low = common_low([s.x, s.y, b.x, b.y, c.x, c.y]);
    let p = icircumcenter(s, b, c, low)?;
    let (sx, sy) = (integer(s.x, low), integer(s.y, low));
    let rx = &p.x - sx * &p.d;
    let ry = &p.y - sy * &p.d;
    let r = |n: &BigInt, fallback: &dyn Fn() -> f64| {
        round_quotient(n, &p.d, low).unwrap_or_else(fallback)
    };
    let e = || circumcenter(s, b, c).expect("not collinear");
    let abs = Point::new(r(&p.x, &|| round(&e().x)), r(&p.y, &|| round(&e().y)));
    let rel = Point::new(
        r(&rx, &|| round(&(&e().x - q(s.x)))),
        r(&ry, &|| round(&(&e().y - q(s.y)))),
    );
    Some((abs, rel))
}

/// The finite, non-zero double `v` as `m 2^e` with `m` odd.
fn odd_significand(v: f64) -> (u64, i64) {
    let bits = v.to_bits();
    let e = ((bits >> 52) & 0x7ff) as i64;
    let frac = bits & ((1u64 << 52) - 1);
    let (m, e) = if e == 0 {
        (frac, -1074)
    } else {
        (frac | (1u64 << 52), e - 1075)
    };
    let tz = m.trailing_zeros();
    (m >> tz, e + i64::from(tz))
}

/// The exponent of the lowest set bit of the finite, non-zero double `v`.
fn lowest_bit(v: f64) -> i64 {
    odd_significand(v).1
}

/// The finite double `v` (a multiple of `2^low`) in units of `2^low`.
fn integer(v: f64, low: i64) -> BigInt {
    if v == 0.0 {
        return BigInt::zero();
    }
    let (m, e) = odd_significand(v);
    let i = BigInt::from(m) << ((e - low) as usize);
    if v < 0.0 {
        -i
    } else {
        i
    }
}

/// `n / d * 2^low` (`d > 0`) rounded to the nearest double, ties to even; `None` when the
/// result would be subnormal or beyond the double range (the caller's slower path then
/// decides).
fn round_quotient(n: &BigInt, d: &BigInt, low: i64) -> Option<f64> {
    if n.is_zero() {
        return Some(0.0);
    }
    let (nb, db) = (n.bits() as i64, d.bits() as i64);
    // (|n| 2^k) / d lies in [2^54, 2^56).
    let k = 55 - (nb - db);
    let num = n.magnitude().clone();
    let (q, r) = if k >= 0 {
        (num << (k as usize)).div_rem(d.magnitude())
    } else {
        num.div_rem(&(d.magnitude() << ((-k) as usize)))
    };
    let q = q.to_u64()?;
    let qb = 64 - i64::from(q.leading_zeros());
    let shift = qb - 53;
    let mut m = q >> shift;
    let rest = q & ((1u64 << shift) - 1);
    let half = 1u64 << (shift - 1);
    if rest > half || (rest == half && (!r.is_zero() || m & 1 == 1)) {
        m += 1;
    }
    // The value is m 2^(shift + low - k); m <= 2^53.
    let scale = shift + low - k;
    if !(-1000..=900).contains(&scale) {
        return None;
    }
    let v = m as f64 * f64::from_bits(((scale + 1023) as u64) << 52);
    Some(if n.is_negative() { -v } else { v })
}

/// The exact intersection of the bisector of `s` and `w` with the line `x = x` (when `vertical`)
/// or `y = x` (otherwise), or `None` when the bisector is parallel to that line.
pub(crate) fn bisector_at(s: Point, w: Point, vertical: bool, x: f64) -> Option<QPoint> {
    let low = common_low([s.x, s.y, w.x, w.y, x]);
    ibisector_at(s, w, vertical, x, low).map(|p| p.to_rational(low))
}

/// `v` rounded to the nearest double, ties to even (infinite beyond the double range).
pub(crate) fn round(v: &Q) -> f64 {
    let mut a = v.to_f64().unwrap_or(if v.is_negative() {
        f64::NEG_INFINITY
    } else {
        f64::INFINITY
    });
    if !a.is_finite() {
        return a;
    }
    // `to_f64` is close; step to the double whose rounding interval holds `v`.
    for _ in 0..8 {
        let up = a.next_up();
        let down = a.next_down();
        if !up.is_finite() || !down.is_finite() {
            return a;
        }
        let qa = q(a);
        let hi = (&qa + q(up)) / Q::from_integer(BigInt::from(2));
        let lo = (&qa + q(down)) / Q::from_integer(BigInt::from(2));
        if *v > hi {
            a = up;
        } else if *v < lo {
            a = down;
        } else if *v == hi {
            return if is_even(a) { a } else { up };
        } else if *v == lo {
            return if is_even(a) { a } else { down };
        } else {
            return a;
        }
    }
    a
}

/// Whether the last bit of `a`'s significand is 0.
fn is_even(a: f64) -> bool {
    a.to_bits() & 1 == 0
}

/// The exact point rounded coordinate-wise.
pub(crate) fn round_point(p: &QPoint) -> Point {
    Point::new(round(&p.x), round(&p.y))
}

/// `p - s`, exactly, then rounded.
pub(crate) fn round_relative(p: &QPoint, s: Point) -> Point {
    Point::new(round(&(&p.x - q(s.x))), round(&(&p.y - q(s.y))))
}

/// The exact squared distance between two points.
pub(crate) fn dist2(a: &QPoint, b: &QPoint) -> Q {
    let dx = &a.x - &b.x;
    let dy = &a.y - &b.y;
    &dx * &dx + &dy * &dy
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tessellation::tests::uniform;

    #[test]
    fn rounding_is_to_nearest_even() {
        for v in [0.1, 1.0, -3.5, 1e300, 5e-324, 123456.789] {
            assert_eq!(round(&q(v)), v);
        }
        // 1 + 2^-53 is halfway between 1 and 1 + 2^-52: ties to even gives 1.
        let half_ulp = Q::new(BigInt::from(1), BigInt::from(1u64 << 53));
        assert_eq!(round(&(q(1.0) + &half_ulp)), 1.0);
        let three_halves = &half_ulp * Q::from_integer(BigInt::from(3));
        assert_eq!(round(&(q(1.0) + three_halves)), 1.0 + 2.0 * f64::EPSILON);
        let third = Q::new(BigInt::from(1), BigInt::from(3));
        assert_eq!(round(&third), 1.0 / 3.0);
    }

    /// The circumcentre by Cramer's rule on `2 (b - a) . p = |b|^2 - |a|^2`,
    /// `2 (c - a) . p = |c|^2 - |a|^2`, in rationals: a reference independent of
    /// [`icircumcenter`].
    fn cramer_circumcenter(a: Point, b: Point, c: Point) -> Option<QPoint> {
        let (a, b, c) = (qp(a), qp(b), qp(c));
        let two = Q::from_integer(BigInt::from(2));
        let n2 = |p: &QPoint| &p.x * &p.x + &p.y * &p.y;
        let (a11, a12, r1) = (&two * (&b.x - &a.x), &two * (&b.y - &a.y), n2(&b) - n2(&a));
        let (a21, a22, r2) = (&two * (&c.x - &a.x), &two * (&c.y - &a.y), n2(&c) - n2(&a));
        let det = &a11 * &a22 - &a12 * &a21;
        if det.is_zero() {
            return None;
        }
        Some(QPoint {
            x: (&r1 * &a22 - &a12 * &r2) / &det,
            y: (&a11 * &r2 - &r1 * &a21) / &det,
        })
    }

    /// The bisector point solved directly in rationals: a reference independent of
    /// [`ibisector_at`].
    fn direct_bisector_at(s: Point, w: Point, vertical: bool, x: f64) -> Option<QPoint> {
        let (s, w, x) = (qp(s), qp(w), q(x));
        let half = Q::new(BigInt::from(1), BigInt::from(2));
        let c = (&w.x * &w.x + &w.y * &w.y - &s.x * &s.x - &s.y * &s.y) * half;
        let (dx, dy) = (&w.x - &s.x, &w.y - &s.y);
        if vertical {
            (!dy.is_zero()).then(|| QPoint {
                y: (c - &dx * &x) / dy,
                x,
            })
        } else {
            (!dx.is_zero()).then(|| QPoint {
                x: (c - &dy * &x) / dx,
                y: x,
            })
        }
    }

    #[test]
    fn integer_constructions_are_the_rational_ones() {
        let mut r = uniform(7);
        for k in 0..2000 {
            let (scale, off) = (
                [1.0, 1e-6, 512.0, 3e5][k % 4],
                [0.0, 7.0, -100.0, 2e6][k / 4 % 4],
            );
            let mut p = || Point::new(off + r() * scale, off + (r() * 64.0).floor() * scale / 64.0);
            let (s, b, c, w) = (p(), p(), p(), p());
            assert_eq!(
                circumcenter(s, b, c),
                cramer_circumcenter(s, b, c),
                "{s:?} {b:?} {c:?}"
            );
            for vertical in [true, false] {
                let x = off + scale * 0.5;
                assert_eq!(
                    bisector_at(s, w, vertical, x),
                    direct_bisector_at(s, w, vertical, x),
                    "{s:?} {w:?} {vertical} {x}"
                );
            }
        }
        // Collinear points, a bisector parallel to the line.
        let (a, b) = (Point::new(1.0, 1.0), Point::new(2.0, 2.0));
        assert!(circumcenter(a, b, Point::new(3.0, 3.0)).is_none());
        assert!(bisector_at(a, Point::new(1.0, 5.0), false, 0.0).is_none());
    }

    #[test]
    fn integer_circumcentres_are_the_rounded_rational_ones() {
        // Random triangles at many scales and offsets, thin ones, hexagonal-lattice triangles
        // whose vertices are ties (halfway between two doubles), and integer triangles.
        let mut r = uniform(11);
        let h = 3.0f64.sqrt() * 0.5;
        let mut ties = 0;
        for k in 0..3000 {
            let (s, b, c) = match k % 4 {
                0 => {
                    let (scale, off) = (2f64.powi(k % 90 - 40), 2f64.powi(k % 50) * 3.0);
                    let mut p = || Point::new(off + r() * scale, -off + r() * scale);
                    (p(), p(), p())
                }
                1 => {
                    let j = (k / 4 % 200) as f64 * 2.0;
                    (
                        Point::new(0.0, j * h),
                        Point::new(0.5, (j + 1.0) * h),
                        Point::new(0.0, (j + 2.0) * h),
                    )
                }
                2 => {
                    let mut p = || Point::new((r() * 512.0).floor(), (r() * 512.0).floor());
                    (p(), p(), p())
                }
                _ => {
                    let a = Point::new(100.0 + r(), 7.0 + r());
                    let d = Point::new(r() * 1e-9, r() * 1e-9);
                    (
                        a,
                        Point::new(a.x + 1.0, a.y + 1e-7),
                        Point::new(a.x + 0.5 + d.x, a.y + d.y),
                    )
                }
            };
            let Some(e) = circumcenter(s, b, c) else {
                assert!(circumcenter_rounded(s, b, c).is_none());
                continue;
            };
            let (abs, rel) = circumcenter_rounded(s, b, c).unwrap();
            assert_eq!(abs, round_point(&e), "{s:?} {b:?} {c:?}");
            assert_eq!(rel, round_relative(&e, s), "{s:?} {b:?} {c:?}");
            // A tie: the exact coordinate is the midpoint of two doubles.
            let a = q(abs.y);
            let two = Q::from_integer(BigInt::from(2));
            ties += (e.y != a
                && (e.y == (&a + q(abs.y.next_up())) / &two
                    || e.y == (&a + q(abs.y.next_down())) / &two)) as usize;
        }
        assert!(ties > 100, "{ties} ties");
    }

    #[test]
    fn integer_areas_are_the_rounded_rational_ones() {
        // Polygons of corners, circumcentres and bisector points (any order: the identity
        // holds for any closed polyline), at several scales, thin strips included.
        let mut r = uniform(3);
        for k in 0..2000 {
            let (scale, off) = (
                [1.0, 1e-6, 512.0, 3e5][k % 4],
                [0.0, 7.0, 100.0, -2e6][k / 4 % 4],
            );
            let v: Vec<f64> = (0..11).map(|_| off + r() * scale).collect();
            let pt = |i: usize| Point::new(v[i], v[i + 1]);
            let (s, b, c, w, corner) = (pt(0), pt(2), pt(4), pt(6), pt(8));
            let x = v[10];
            let defs: Vec<u8> = (0..3 + k % 4).map(|j| ((k + j * 7) % 4) as u8).collect();
            let mut qs = Vec::new();
            let low = common_low(v.iter().copied());
            let mut is = Vec::new();
            for &dk in &defs {
                let (qp_, ip) = match dk {
                    0 => (Some(qp(corner)), Some(ipoint(corner, low))),
                    1 => (circumcenter(s, b, c), icircumcenter(s, b, c, low)),
                    2 => (bisector_at(s, w, true, x), ibisector_at(s, w, true, x, low)),
                    _ => (
                        bisector_at(s, w, false, x),
                        ibisector_at(s, w, false, x, low),
                    ),
                };
                assert_eq!(qp_.is_some(), ip.is_some());
                if let (Some(a), Some(b)) = (qp_, ip) {
                    qs.push(a);
                    is.push(b);
                }
            }
            let n = qs.len();
            let mut a2 = Q::default();
            for j in 0..n {
                let (p, q) = (&qs[j], &qs[(j + 1) % n]);
                a2 += &p.x * &q.y - &q.x * &p.y;
            }
            assert_eq!(area2_rounded(&is, low), Some(round(&a2)), "case {k}");
            // Streamed, the denominators arrive in another order from every starting vertex:
            // the same integers, the same rounding.
            for r in 1..is.len() {
                is.rotate_left(1);
                assert_eq!(area2_rounded(&is, low), Some(round(&a2)), "case {k}, {r}");
            }
        }
    }

    #[test]
    fn circumcentre_and_bisector() {
        let c = circumcenter(
            Point::new(0.0, 0.0),
            Point::new(2.0, 0.0),
            Point::new(0.0, 2.0),
        )
        .unwrap();
        assert_eq!(round_point(&c), Point::new(1.0, 1.0));
        let b = bisector_at(Point::new(0.0, 0.0), Point::new(2.0, 2.0), true, 0.0).unwrap();
        assert_eq!(round_point(&b), Point::new(0.0, 2.0));
        let b = bisector_at(Point::new(0.0, 0.0), Point::new(2.0, 2.0), false, 0.5).unwrap();
        assert_eq!(round_point(&b), Point::new(1.5, 0.5));
        assert!(bisector_at(Point::new(0.0, 0.0), Point::new(2.0, 0.0), true, 1.0).is_none());
    }
}
