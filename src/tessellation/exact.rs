//! Exact rational arithmetic for the rare Voronoi vertices whose floating-point error bound
//! cannot certify the rounding (see [`super::construct`]): the inputs are doubles, hence exact
//! dyadic rationals, and the vertex is a rational function of them.

use crate::geometry::Point;
use num_bigint::BigInt;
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
    let (a, b, c) = (qp(a), qp(b), qp(c));
    let (ux, uy) = (&b.x - &a.x, &b.y - &a.y);
    let (vx, vy) = (&c.x - &a.x, &c.y - &a.y);
    let d = (&ux * &vy - &uy * &vx) * Q::from_integer(BigInt::from(2));
    if d.is_zero() {
        return None;
    }
    let u2 = &ux * &ux + &uy * &uy;
    let v2 = &vx * &vx + &vy * &vy;
    let nx = &vy * &u2 - &uy * &v2;
    let ny = &ux * &v2 - &vx * &u2;
    Some(QPoint {
        x: a.x + nx / &d,
        y: a.y + ny / d,
    })
}

/// The exact intersection of the bisector of `s` and `w` with the line `x = x` (when `vertical`)
/// or `y = x` (otherwise), or `None` when the bisector is parallel to that line.
pub(crate) fn bisector_at(s: Point, w: Point, vertical: bool, x: f64) -> Option<QPoint> {
    // Points p with (w - s) . p = (|w|^2 - |s|^2) / 2.
    let (s, w) = if vertical {
        (qp(s), qp(w))
    } else {
        // Swap the axes, solve for the vertical line, swap back.
        (qp(Point::new(s.y, s.x)), qp(Point::new(w.y, w.x)))
    };
    let dx = &w.x - &s.x;
    let dy = &w.y - &s.y;
    if dy.is_zero() {
        return None;
    }
    let half = Q::new(BigInt::from(1), BigInt::from(2));
    let c = (&w.x * &w.x + &w.y * &w.y - &s.x * &s.x - &s.y * &s.y) * half;
    let xq = q(x);
    let y = (c - &dx * &xq) / dy;
    Some(if vertical {
        QPoint { x: xq, y }
    } else {
        QPoint { x: y, y: xq }
    })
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
