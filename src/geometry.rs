//! Points, rectangles and exact predicates.
//!
//! # Pixel coordinate convention
//!
//! Used everywhere in the library: the pixel in column `i`, row `j` is the unit square centred on
//! the point `(i, j)`. The domain of a `W x H` image is therefore the rectangle
//! `[-0.5, W - 0.5] x [-0.5, H - 0.5]` ([`Rect::for_image`]), `x` grows to the right and `y`
//! grows downwards (row index), and OpenCV's integer pixel coordinates (corners, edge pixels)
//! are pixel centres, used as they are. A polygon is counter-clockwise when its signed area
//! (the shoelace formula in these `x, y` coordinates) is positive.
//!
//! # Exactness
//!
//! Combinatorial decisions (is a point left of a line, are four points co-circular) are taken by
//! Shewchuk's adaptive exact predicates ([`orient2d`], [`incircle`]) on the input coordinates.
//! The tessellation's constructions (Voronoi vertices) are within 2 ulps of the exact ones and
//! its areas are computed relative to each cell's site (see `tessellation::construct`).

use crate::error::{Error, ErrorKind, Result};

/// A point or vector in the plane.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct Point {
    /// Horizontal coordinate (pixel column for images).
    pub x: f64,
    /// Vertical coordinate (pixel row for images).
    pub y: f64,
}

impl Point {
    /// A point from its coordinates.
    pub const fn new(x: f64, y: f64) -> Self {
        Point { x, y }
    }

    /// Dot product.
    #[inline]
    pub fn dot(self, o: Point) -> f64 {
        self.x * o.x + self.y * o.y
    }

    /// Squared Euclidean norm.
    #[inline]
    pub fn norm2(self) -> f64 {
        self.dot(self)
    }

    /// 2D cross product `self.x * o.y - self.y * o.x`.
    #[inline]
    pub fn cross(self, o: Point) -> f64 {
        self.x * o.y - self.y * o.x
    }

    /// Whether both coordinates are finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

impl std::ops::Sub for Point {
    type Output = Point;
    #[inline]
    fn sub(self, o: Point) -> Point {
        Point::new(self.x - o.x, self.y - o.y)
    }
}

impl std::ops::Add for Point {
    type Output = Point;
    #[inline]
    fn add(self, o: Point) -> Point {
        Point::new(self.x + o.x, self.y + o.y)
    }
}

/// An axis-aligned rectangle `[x_min, x_max] x [y_min, y_max]` (closed).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct Rect {
    /// Left bound.
    pub x_min: f64,
    /// Top bound (smallest `y`; the first image row).
    pub y_min: f64,
    /// Right bound.
    pub x_max: f64,
    /// Bottom bound.
    pub y_max: f64,
}

/// Spade's (and the exact predicates') supported coordinate range: magnitudes up to 2^201.
pub const MAX_COORDINATE: f64 = spade::MAX_ALLOWED_VALUE;
/// Smallest non-zero coordinate magnitude supported by the exact predicates (2^-142).
pub const MIN_COORDINATE: f64 = spade::MIN_ALLOWED_VALUE;

impl Rect {
    /// A rectangle from its bounds (not validated; see [`Rect::validate`]).
    pub const fn new(x_min: f64, y_min: f64, x_max: f64, y_max: f64) -> Self {
        Rect {
            x_min,
            y_min,
            x_max,
            y_max,
        }
    }

    /// The domain of a `width x height` image under the library's pixel convention:
    /// `[-0.5, width - 0.5] x [-0.5, height - 0.5]`.
    pub fn for_image(width: usize, height: usize) -> Self {
        Rect::new(-0.5, -0.5, width as f64 - 0.5, height as f64 - 0.5)
    }

    /// Width `x_max - x_min`.
    pub fn width(&self) -> f64 {
        self.x_max - self.x_min
    }

    /// Height `y_max - y_min`.
    pub fn height(&self) -> f64 {
        self.y_max - self.y_min
    }

    /// Area of the rectangle.
    pub fn area(&self) -> f64 {
        self.width() * self.height()
    }

    /// Whether `p` lies in the closed rectangle.
    pub fn contains(&self, p: Point) -> bool {
        p.x >= self.x_min && p.x <= self.x_max && p.y >= self.y_min && p.y <= self.y_max
    }

    /// Checks that the bounds are finite, within the supported range, and that the rectangle
    /// has positive width and height.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("x_min", self.x_min),
            ("y_min", self.y_min),
            ("x_max", self.x_max),
            ("y_max", self.y_max),
        ] {
            if !v.is_finite() {
                return Err(Error::non_finite(format!(
                    "domain {name} is {v}, not finite"
                )));
            }
            check_coordinate_range(v, || format!("domain {name}"))?;
        }
        if !(self.x_min < self.x_max && self.y_min < self.y_max) {
            return Err(Error::invalid(format!(
                "domain [{}, {}] x [{}, {}] is empty or inverted (need x_min < x_max and y_min < y_max)",
                self.x_min, self.x_max, self.y_min, self.y_max
            )));
        }
        if !self.width().is_finite() || !self.height().is_finite() || !self.area().is_finite() {
            return Err(Error::overflow("domain size overflows f64".to_string()));
        }
        Ok(())
    }

    /// The four corners in counter-clockwise order (in a y-up frame; see the module docs):
    /// `(x_min, y_min)`, `(x_max, y_min)`, `(x_max, y_max)`, `(x_min, y_max)`.
    pub fn corners(&self) -> [Point; 4] {
        [
            Point::new(self.x_min, self.y_min),
            Point::new(self.x_max, self.y_min),
            Point::new(self.x_max, self.y_max),
            Point::new(self.x_min, self.y_max),
        ]
    }
}

/// Checks a coordinate against the exact predicates' range (zero is allowed).
pub(crate) fn check_coordinate_range(v: f64, what: impl FnOnce() -> String) -> Result<()> {
    let a = v.abs();
    if a > MAX_COORDINATE || (a != 0.0 && a < MIN_COORDINATE) {
        return Err(Error::new(
            ErrorKind::InvalidArgument,
            format!(
                "{} = {v:e} is outside the supported coordinate range (0 or {MIN_COORDINATE:e} <= |v| <= {MAX_COORDINATE:e})",
                what()
            ),
        ));
    }
    Ok(())
}

#[inline]
fn coord(p: Point) -> robust::Coord<f64> {
    robust::Coord { x: p.x, y: p.y }
}

/// Exact orientation: positive when `a, b, c` turn counter-clockwise, negative when clockwise,
/// zero exactly when collinear. The magnitude approximates twice the triangle's signed area.
#[inline]
pub fn orient2d(a: Point, b: Point, c: Point) -> f64 {
    robust::orient2d(coord(a), coord(b), coord(c))
}

/// Exact in-circle test: positive when `d` lies inside the circle through the counter-clockwise
/// triangle `a, b, c`, negative outside, zero exactly when the four points are co-circular.
#[inline]
pub fn incircle(a: Point, b: Point, c: Point, d: Point) -> f64 {
    // The vendored robust (vendor/robust/PATCHED.md) returns its first stage's determinant
    // when that was evaluated exactly (co-circular lattice quads), and evaluates it in integer
    // arithmetic when the coordinate differences are exact (nearby points), without the
    // adaptive stages.
    robust::incircle(coord(a), coord(b), coord(c), coord(d))
}

/// Signed area of a polygon (positive when counter-clockwise), by the shoelace formula taken
/// relative to the first vertex.
pub fn polygon_signed_area(poly: &[Point]) -> f64 {
    if poly.len() < 3 {
        return 0.0;
    }
    let o = poly[0];
    let mut s = 0.0;
    for w in poly[1..].windows(2) {
        s += (w[0] - o).cross(w[1] - o);
    }
    0.5 * s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn predicates_are_exact() {
        let a = Point::new(0.1, 0.1);
        let b = Point::new(0.2, 0.2);
        let c = Point::new(0.3, 0.3);
        assert_eq!(orient2d(a, b, c), 0.0);
        assert!(orient2d(Point::new(0., 0.), Point::new(1., 0.), Point::new(0., 1.)) > 0.0);
        let [p, q, r, s] = [(0., 0.), (1., 0.), (1., 1.), (0., 1.)].map(|(x, y)| Point::new(x, y));
        assert_eq!(incircle(p, q, r, s), 0.0);
    }

    #[test]
    fn incircle_agrees_with_exact_rationals() {
        // Small-integer and dyadic points (the vendored robust's exact shortcut), decimals and
        // near-lattices (its adaptive stages): the sign of the exact determinant, 0 exactly
        // when co-circular.
        use num_rational::BigRational;
        use num_traits::Signed;
        let q = |v: f64| BigRational::from_float(v).unwrap();
        let exact_sign = |a: Point, b: Point, c: Point, d: Point| {
            let (adx, ady) = (q(a.x) - q(d.x), q(a.y) - q(d.y));
            let (bdx, bdy) = (q(b.x) - q(d.x), q(b.y) - q(d.y));
            let (cdx, cdy) = (q(c.x) - q(d.x), q(c.y) - q(d.y));
            let al = &adx * &adx + &ady * &ady;
            let bl = &bdx * &bdx + &bdy * &bdy;
            let cl = &cdx * &cdx + &cdy * &cdy;
            let det = al * (&bdx * &cdy - &cdx * &bdy)
                + bl * (&cdx * &ady - &adx * &cdy)
                + cl * (&adx * &bdy - &bdx * &ady);
            det.is_positive() as i32 - det.is_negative() as i32
        };
        let sign = |v: f64| (v > 0.0) as i32 - (v < 0.0) as i32;
        let mut st = 5u64;
        let mut r = move |n: u64| {
            st = st
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (st >> 33) % n
        };
        let mut zeros = 0;
        for k in 0..20_000 {
            let (scale, off, jitter) = match k % 6 {
                0 => (1.0, 0.0, 0.0),
                1 => (0.125, 1024.0, 0.0),
                2 => (1.0, 3e5, 0.0),
                3 => (0.1, 7.0, 0.0),
                4 => (4096.0, -1e9, 0.0),
                _ => (1.0, 0.0, 1e-9),
            };
            let mut pt = || {
                let (i, j) = (r(9) as f64, r(9) as f64);
                Point::new(off + i * scale, off + j * scale + jitter * r(3) as f64)
            };
            let (a, b, c, d) = (pt(), pt(), pt(), pt());
            let want = exact_sign(a, b, c, d);
            assert_eq!(sign(incircle(a, b, c, d)), want, "{a:?} {b:?} {c:?} {d:?}");
            zeros += (want == 0) as usize;
        }
        assert!(zeros > 1000, "{zeros} co-circular");
        // Integer rectangles (co-circular) and their one-unit perturbations, with sides on
        // both sides of the small-integer test's 4096 and corners from -2^52 to 2^52: exact
        // signs whichever path decides them.
        for k in 0..4_000u64 {
            let w = [4094.0, 4095.0, 4096.0, 4097.0, 1.0, 3.0][(k % 6) as usize];
            let h = (1 + r(4100)) as f64;
            let x0 = [
                0.0,
                -7.0,
                2f64.powi(51),
                -(2f64.powi(52)) + 8192.0,
                2f64.powi(52) - 8192.0,
            ][(k / 6 % 5) as usize]
                + r(50) as f64;
            let y0 = -(r(100_000) as f64);
            let (a, b, c) = (
                Point::new(x0, y0),
                Point::new(x0 + w, y0),
                Point::new(x0 + w, y0 + h),
            );
            for dy in [0.0, 1.0, -1.0] {
                let d = Point::new(x0, y0 + h + dy);
                let want = exact_sign(a, b, c, d);
                assert_eq!(sign(incircle(a, b, c, d)), want, "{a:?} {b:?} {c:?} {d:?}");
                assert_eq!(want == 0, dy == 0.0, "{a:?} {b:?} {c:?} {d:?}");
            }
        }
        // Spread beyond the shortcut's 12 bits, a 1-ulp perturbation: still the exact sign.
        let (p0, p1) = (Point::new(0.0, 0.0), Point::new(8192.0, 0.0));
        let (p2, p3) = (
            Point::new(8192.0, 8192.0),
            Point::new(0.0, 1.0 + f64::EPSILON),
        );
        assert_eq!(sign(incircle(p0, p1, p2, p3)), exact_sign(p0, p1, p2, p3));
        assert_ne!(exact_sign(p0, p1, p2, p3), 0);

        // Exact differences spanning 13 to 62 bits (the vendored robust's integer
        // determinant): hexagonal lattices (rows sqrt(3)/2 apart, rounded; co-circular
        // isosceles trapezoids and near-co-circular rectangles), fine dyadic grids far from the
        // origin, and the same with one-ulp perturbations.
        let h = 3.0f64.sqrt() * 0.5;
        let (mut zeros, mut nonzeros) = (0, 0);
        for k in 0..40_000 {
            let row0 = [0.0, 100.0, 777.0, 1e4][k % 4] as u64;
            let mut pt = || -> Point {
                match (k / 4) % 3 {
                    0 => {
                        let (i, j) = (r(5) as f64, (row0 + r(4)) as f64);
                        Point::new(i + 0.5 * (j as u64 & 1) as f64, j * h)
                    }
                    1 => {
                        let g = [2f64.powi(-20), 2f64.powi(-40), 2f64.powi(-48)][k % 3];
                        Point::new(1.5 + r(6) as f64 * g, -3.25 + r(6) as f64 * g)
                    }
                    _ => {
                        let (i, j) = (r(5) as f64, (row0 + r(4)) as f64);
                        let p = Point::new(i + 0.5 * (j as u64 & 1) as f64, j * h);
                        // (Not at 0: the sites are validated away from subnormals.)
                        match r(4) {
                            0 if p.x != 0.0 => Point::new(p.x.next_up(), p.y),
                            1 if p.y != 0.0 => Point::new(p.x, p.y.next_down()),
                            _ => p,
                        }
                    }
                }
            };
            let (a, b, c, d) = (pt(), pt(), pt(), pt());
            let want = exact_sign(a, b, c, d);
            assert_eq!(sign(incircle(a, b, c, d)), want, "{a:?} {b:?} {c:?} {d:?}");
            zeros += (want == 0) as usize;
            nonzeros += (want != 0) as usize;
        }
        assert!(
            zeros > 2000 && nonzeros > 20_000,
            "{zeros} co-circular, {nonzeros} not"
        );
        // A regular hexagon of the lattice around (500, 600h): the axis-symmetric trapezoid of
        // four of its corners is co-circular; the rectangle of two opposite pairs is not
        // (4h^2 != 3 once h is rounded).
        let (cx, cy) = (500.0, 600.0 * h);
        let [e, ne, nw, w, sw, se] = [
            (1.0, 0.0),
            (0.5, h),
            (-0.5, h),
            (-1.0, 0.0),
            (-0.5, -h),
            (0.5, -h),
        ]
        .map(|(x, y)| Point::new(cx + x, cy + y));
        assert_eq!(incircle(e, ne, nw, w), 0.0);
        assert_eq!(exact_sign(e, ne, nw, w), 0);
        assert_eq!(sign(incircle(e, ne, w, sw)), exact_sign(e, ne, w, sw));
        assert_ne!(exact_sign(e, ne, w, sw), 0);
        assert_eq!(sign(incircle(se, e, nw, w)), exact_sign(se, e, nw, w));
    }

    #[test]
    fn rect_validation() {
        assert!(Rect::new(0., 0., 1., 1.).validate().is_ok());
        assert_eq!(
            Rect::new(1., 0., 1., 1.).validate().unwrap_err().kind(),
            ErrorKind::InvalidArgument
        );
        assert_eq!(
            Rect::new(0., 0., f64::NAN, 1.)
                .validate()
                .unwrap_err()
                .kind(),
            ErrorKind::NonFinite
        );
        assert_eq!(Rect::for_image(4, 3), Rect::new(-0.5, -0.5, 3.5, 2.5));
    }
}
