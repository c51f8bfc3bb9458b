//! Exact rational arithmetic for the rare Voronoi vertices whose floating-point error bound
//! cannot certify the rounding (see [`super::construct`]): the inputs are doubles, hence exact
//! dyadic rationals, and the vertex is a rational function of them.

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

/// The exact circumcentre of the triangle `(s, b, c)`, rounded to the nearest doubles (ties to
/// even): its absolute position and its position relative to `s`, or `None` when the points are
/// collinear. The same values as rounding [`circumcenter`] with [`round_point`] and
/// [`round_relative`], computed on integers (the coordinates in units of their smallest power
/// of two) with one division per coordinate, without rational normalisation.
pub(crate) fn circumcenter_rounded(s: Point, b: Point, c: Point) -> Option<(Point, Point)> {
    let coords = [s.x, s.y, b.x, b.y, c.x, c.y];
    let low = coords
        .iter()
        .filter(|v| **v != 0.0)
        .map(|&v| lowest_bit(v))
        .min()
        .unwrap_or(0);
    let [sx, sy, bx, by, cx, cy] = coords.map(|v| integer(v, low));
    let (ux, uy) = (&bx - &sx, &by - &sy);
    let (vx, vy) = (&cx - &sx, &cy - &sy);
    let mut d: BigInt = (&ux * &vy - &uy * &vx) * 2;
    if d.is_zero() {
        return None;
    }
    let u2 = &ux * &ux + &uy * &uy;
    let v2 = &vx * &vx + &vy * &vy;
    let mut nx = &vy * &u2 - &uy * &v2;
    let mut ny = &ux * &v2 - &vx * &u2;
    if d.is_negative() {
        d = -d;
        nx = -nx;
        ny = -ny;
    }
    // rel = n / d units of 2^low; abs = s + rel = (s d + n) / d.
    let ax = &sx * &d + &nx;
    let ay = &sy * &d + &ny;
    let r = |n: &BigInt, fallback: &dyn Fn() -> f64| {
        round_quotient(n, &d, low).unwrap_or_else(fallback)
    };
    let e = || circumcenter(s, b, c).expect("not collinear");
    let abs = Point::new(r(&ax, &|| round(&e().x)), r(&ay, &|| round(&e().y)));
    let rel = Point::new(
        r(&nx, &|| round(&(&e().x - q(s.x)))),
        r(&ny, &|| round(&(&e().y - q(s.y)))),
    );
    Some((abs, rel))
}

/// The exponent of the lowest set bit of the finite, non-zero double `v`.
fn lowest_bit(v: f64) -> i64 {
    let bits = v.to_bits();
    let e = ((bits >> 52) & 0x7ff) as i64;
    let frac = bits & ((1u64 << 52) - 1);
    let (m, e) = if e == 0 {
        (frac, -1074)
    } else {
        (frac | (1u64 << 52), e - 1075)
    };
    e + i64::from(m.trailing_zeros())
}

/// The finite double `v` (a multiple of `2^low`) in units of `2^low`.
fn integer(v: f64, low: i64) -> BigInt {
    if v == 0.0 {
        return BigInt::zero();
    }
    let bits = v.to_bits();
    let e = ((bits >> 52) & 0x7ff) as i64;
    let frac = bits & ((1u64 << 52) - 1);
    let (m, e) = if e == 0 {
        (frac, -1074)
    } else {
        (frac | (1u64 << 52), e - 1075)
    };
    let tz = m.trailing_zeros();
    let i = BigInt::from(m >> tz) << ((e + i64::from(tz) - low) as usize);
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
    fn integer_circumcentres_are_the_rounded_rational_ones() {
        // Random triangles at many scales and offsets, thin ones, hexagonal-lattice triangles
        // whose vertices are ties (halfway between two doubles), and integer triangles.
        let mut st = 11u64;
        let mut r = move || {
            st = st
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (st >> 11) as f64 / (1u64 << 53) as f64
        };
        let h = 3.0f64.sqrt() * 0.5;
        let mut ties = 0;
        for k in 0..3000 {
            let (s, b, c) = match k % 4 {
                0 => {
                    let (scale, off) = (
                        2f64.powi(k % 90 - 40),
                        2f64.powi(k % 50) * 3.0,
                    );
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
