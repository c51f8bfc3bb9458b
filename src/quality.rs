//! Cell quality measures of the paper (section 5) and summaries of a tessellation.
//!
//! * [`polygon_quality`]: `q = 4 tan(pi/n) A / sum(l_i^2)` for an `n`-gon, 1 exactly for a
//!   regular polygon. For `n = 3` it is the paper's `Q3 = 4 sqrt(3) A / sum(l^2)` (Verdict's
//!   `tri_shape`), for `n = 4` its `Q4 = 4 A / sum(l^2)`.
//! * [`tetrahedron_quality`]: `6 sqrt(2) V / l_rms^3` (Verdict's `tet_mean_ratio`,
//!   `1 / tet_aspect_gamma`).
//! * [`QualitySummary`]: the paper's `q_all` (mean cell quality), the same over interior cells,
//!   extremes, standard deviation and a histogram over `[0, 1]`.

use crate::error::{Error, Result};
use crate::geometry::{polygon_signed_area, Point};

/// Quality `4 tan(pi/n) A / sum(l_i^2)` of a simple polygon with `n >= 3` vertices, where `A` is
/// its area (absolute value of the signed area) and `l_i` its edge lengths. Returns 0 for fewer
/// than three vertices or zero total edge length.
///
/// The measure is scale invariant, and so is its computation: a polygon whose squared edge
/// lengths would overflow or underflow (sides above about 1e150 or below 1e-140) is
/// translated to its first vertex and scaled by a power of two first, so an equilateral
/// triangle of side 1e155 or 1e-200 gives 1 as one of side 1 does.
pub fn polygon_quality(vertices: &[Point]) -> f64 {
    let n = vertices.len();
    if n < 3 {
        return 0.0;
    }
    let direct = polygon_quality_raw(vertices);
    if direct.is_finite() && direct > 0.0 && !needs_rescale(vertices.iter().map(|p| [p.x, p.y])) {
        return direct;
    }
    let o = vertices[0];
    let Some(scale) = rescale_factor(vertices.iter().map(|p| [p.x - o.x, p.y - o.y])) else {
        return direct;
    };
    let scaled: Vec<Point> = vertices
        .iter()
        .map(|p| Point::new((p.x - o.x) * scale, (p.y - o.y) * scale))
        .collect();
    polygon_quality_raw(&scaled)
}

fn polygon_quality_raw(vertices: &[Point]) -> f64 {
    let n = vertices.len();
    let mut sum_l2 = 0.0;
    for i in 0..n {
        sum_l2 += (vertices[(i + 1) % n] - vertices[i]).norm2();
    }
    quality_from_parts(n, polygon_signed_area(vertices).abs(), sum_l2)
}

/// Whether coordinates (or their differences) are so large or small that squares of lengths
/// lose range.
fn needs_rescale<const D: usize>(coords: impl Iterator<Item = [f64; D]>) -> bool {
    let m = coords
        .flat_map(|c| c.into_iter())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    !(1e-140..=1e150).contains(&m)
}

/// A power of two bringing the largest absolute value of `coords` near 1 (exact scaling), or
/// `None` when they are all zero or not finite.
fn rescale_factor<const D: usize>(coords: impl Iterator<Item = [f64; D]>) -> Option<f64> {
    let m = coords
        .flat_map(|c| c.into_iter())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    if !(m.is_finite() && m > 0.0) {
        return None;
    }
    let e = m.log2().floor() as i32;
    // 2^-e in two factors, so that neither overflows nor underflows.
    let half = -e / 2;
    Some(2f64.powi(half) * 2f64.powi(-e - half))
}

/// `4 tan(pi/n) area / sum_l2`, the polygon quality from its parts (0 when degenerate).
pub fn quality_from_parts(n: usize, area: f64, sum_l2: f64) -> f64 {
    if n < 3 || sum_l2.is_nan() || sum_l2 <= 0.0 {
        return 0.0;
    }
    4.0 * tan_pi_over(n) * area / sum_l2
}

/// `tan(pi / n)`, correctly rounded for the common cell sizes (`tan(pi/4)` computed by `tan`
/// would be 0.9999999999999999, spoiling q = 1 for squares).
fn tan_pi_over(n: usize) -> f64 {
    match n {
        3 => 1.7320508075688772, // sqrt(3)
        4 => 1.0,
        6 => 0.5773502691896257,  // 1 / sqrt(3)
        8 => 0.41421356237309503, // sqrt(2) - 1
        _ => (std::f64::consts::PI / n as f64).tan(),
    }
}

/// The paper's `Q3 = 4 sqrt(3) A / (l1^2 + l2^2 + l3^2)` of a triangle (1 for equilateral).
pub fn triangle_quality(a: Point, b: Point, c: Point) -> f64 {
    polygon_quality(&[a, b, c])
}

/// The paper's `Q4 = 4 A / (l1^2 + ... + l4^2)` of a quadrilateral given in order (1 for a
/// square).
pub fn quad_quality(a: Point, b: Point, c: Point, d: Point) -> f64 {
    polygon_quality(&[a, b, c, d])
}

/// The paper's tetrahedron quality `6 sqrt(2) V / l_rms^3`, `l_rms = sqrt(sum(l_i^2) / 6)` over
/// the six edges. `V` is the signed volume `det(b-a, c-a, d-a) / 6`, so the result is 1 for a
/// regular tetrahedron, 0 for a flat one and negative when the vertices are negatively
/// oriented (inverted), as Verdict's `tet_mean_ratio`.
///
/// Scale invariant in its computation too: tetrahedra too large or too small for the squares
/// of their edges (and the cube of `l_rms`) are translated and scaled by a power of two first.
pub fn tetrahedron_quality(p: [[f64; 3]; 4]) -> f64 {
    let direct = tetrahedron_quality_raw(p);
    if direct.is_finite() && direct != 0.0 && !needs_rescale(p.iter().copied()) {
        return direct;
    }
    let o = p[0];
    let rel = p.map(|v| [v[0] - o[0], v[1] - o[1], v[2] - o[2]]);
    let Some(s) = rescale_factor(rel.iter().copied()) else {
        return direct;
    };
    tetrahedron_quality_raw(rel.map(|v| [v[0] * s, v[1] * s, v[2] * s]))
}

fn tetrahedron_quality_raw(p: [[f64; 3]; 4]) -> f64 {
    let sub = |u: [f64; 3], v: [f64; 3]| [u[0] - v[0], u[1] - v[1], u[2] - v[2]];
    let dot = |u: [f64; 3], v: [f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    let (e1, e2, e3) = (sub(p[1], p[0]), sub(p[2], p[0]), sub(p[3], p[0]));
    let det = e1[0] * (e2[1] * e3[2] - e2[2] * e3[1]) - e1[1] * (e2[0] * e3[2] - e2[2] * e3[0])
        + e1[2] * (e2[0] * e3[1] - e2[1] * e3[0]);
    let volume = det / 6.0;
    let mut sum_l2 = 0.0;
    for i in 0..4 {
        for j in i + 1..4 {
            let e = sub(p[j], p[i]);
            sum_l2 += dot(e, e);
        }
    }
    if sum_l2.is_nan() || sum_l2 <= 0.0 {
        return 0.0;
    }
    let l_rms = (sum_l2 / 6.0).sqrt();
    6.0 * std::f64::consts::SQRT_2 * volume / (l_rms * l_rms * l_rms)
}

/// Summary statistics of cell qualities.
#[derive(Debug, Clone, PartialEq)]
pub struct QualitySummary {
    /// Number of cells.
    pub count: usize,
    /// The paper's `q_all`: mean quality over all cells.
    pub mean: f64,
    /// Number of interior cells (cells with no edge on the domain border).
    pub interior_count: usize,
    /// Mean quality over interior cells (0 when there are none).
    pub interior_mean: f64,
    /// Smallest cell quality.
    pub min: f64,
    /// Largest cell quality.
    pub max: f64,
    /// Population standard deviation of the cell qualities (divides by `count`).
    pub std_dev: f64,
    /// Cell counts per bin over `[0, 1]`: bin `k` holds `k/B <= q < (k+1)/B`, the last bin
    /// also holds `q = 1` (values are clamped into `[0, 1]` first).
    pub histogram: Vec<u64>,
}

impl QualitySummary {
    /// Summarises `qualities` (with `interior[i]` telling whether cell `i` is interior) using
    /// `bins` histogram bins (0 for no histogram).
    pub fn from_qualities(qualities: &[f64], interior: &[bool], bins: usize) -> Result<Self> {
        if qualities.len() != interior.len() {
            return Err(Error::invalid(
                "qualities and interior flags differ in length",
            ));
        }
        if qualities.is_empty() {
            return Err(Error::invalid("cannot summarise zero cells"));
        }
        let n = qualities.len();
        let mut sum = 0.0;
        let mut isum = 0.0;
        let mut icount = 0usize;
        let mut min = f64::INFINITY;
        let mut max = f64::NEG_INFINITY;
        crate::limits::check_count(bins, 8, "the quality histogram's bins")?;
        let mut histogram = crate::limits::try_vec(bins, 0u64, "the quality histogram's bins")?;
        for (&q, &inside) in qualities.iter().zip(interior) {
            sum += q;
            if inside {
                isum += q;
                icount += 1;
            }
            min = min.min(q);
            max = max.max(q);
            if bins > 0 {
                let b = (q.clamp(0.0, 1.0) * bins as f64) as usize;
                histogram[b.min(bins - 1)] += 1;
            }
        }
        let mean = sum / n as f64;
        let var = qualities
            .iter()
            .map(|&q| (q - mean) * (q - mean))
            .sum::<f64>()
            / n as f64;
        Ok(QualitySummary {
            count: n,
            mean,
            interior_count: icount,
            interior_mean: if icount > 0 {
                isum / icount as f64
            } else {
                0.0
            },
            min,
            max,
            std_dev: var.sqrt(),
            histogram,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standalone_qualities_are_scale_invariant() {
        let h = 3f64.sqrt() / 2.0;
        for s in [1.0, 1e155, 1e-200, 1e300, 1e-300, 3.7e-170] {
            let q = triangle_quality(
                Point::new(0.0, 0.0),
                Point::new(s, 0.0),
                Point::new(0.5 * s, h * s),
            );
            assert!((q - 1.0).abs() < 1e-12, "side {s}: {q}");
            let q = quad_quality(
                Point::new(1e3 * s, 0.0),
                Point::new(1e3 * s + s, 0.0),
                Point::new(1e3 * s + s, s),
                Point::new(1e3 * s, s),
            );
            assert!((q - 1.0).abs() < 1e-9, "square {s}: {q}");
            let r = [[s, s, s], [s, -s, -s], [-s, s, -s], [-s, -s, s]];
            let q = tetrahedron_quality(r);
            assert!((q.abs() - 1.0).abs() < 1e-12, "tetrahedron {s}: {q}");
        }
        // Degenerate ones stay 0.
        let p = Point::new(1e200, 1e200);
        assert_eq!(triangle_quality(p, p, p), 0.0);
        assert_eq!(tetrahedron_quality([[0.0; 3]; 4]), 0.0);
    }

    fn regular(n: usize, r: f64, phase: f64) -> Vec<Point> {
        (0..n)
            .map(|k| {
                let a = phase + 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                Point::new(3.0 + r * a.cos(), -7.0 + r * a.sin())
            })
            .collect()
    }

    #[test]
    fn regular_polygons_have_quality_one() {
        for n in 3..12 {
            let q = polygon_quality(&regular(n, 2.5, 0.3));
            assert!((q - 1.0).abs() < 1e-12, "n={n} q={q}");
        }
    }

    #[test]
    fn tangent_table_is_correct() {
        for n in [3usize, 4, 6, 8] {
            let t = (std::f64::consts::PI / n as f64).tan();
            assert!(
                (tan_pi_over(n) - t).abs() <= 2.0 * f64::EPSILON * t,
                "n={n}"
            );
        }
        assert_eq!(quality_from_parts(4, 1.0, 4.0), 1.0);
    }

    #[test]
    fn paper_formulas() {
        let (a, b, c) = (Point::new(0., 0.), Point::new(1., 0.), Point::new(0., 1.));
        // Right isosceles triangle: A = 1/2, sum l^2 = 4 -> Q3 = 4 sqrt3 * 0.5 / 4 = sqrt3/2.
        assert!((triangle_quality(a, b, c) - 3f64.sqrt() / 2.0).abs() < 1e-15);
        // 2x1 rectangle: A = 2, sum l^2 = 10 -> Q4 = 0.8.
        let r = quad_quality(
            Point::new(0., 0.),
            Point::new(2., 0.),
            Point::new(2., 1.),
            Point::new(0., 1.),
        );
        assert!((r - 0.8).abs() < 1e-15);
        let s = 1.0 / 2f64.sqrt();
        let reg = [[1., 0., -s], [-1., 0., -s], [0., 1., s], [0., -1., s]];
        let q = tetrahedron_quality(reg);
        assert!((q.abs() - 1.0).abs() < 1e-12, "{q}");
        let flat = [[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [1., 1., 0.]];
        assert_eq!(tetrahedron_quality(flat), 0.0);
        let unit = [[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [0., 0., 1.]];
        let mut inv = unit;
        inv.swap(1, 2);
        assert!(tetrahedron_quality(unit) > 0.0);
        assert_eq!(tetrahedron_quality(inv), -tetrahedron_quality(unit));
    }

    #[test]
    fn quality_is_scale_and_translation_invariant() {
        let p = [
            Point::new(0.3, 0.1),
            Point::new(2.0, 0.4),
            Point::new(1.1, 1.9),
            Point::new(-0.2, 1.0),
        ];
        let q0 = polygon_quality(&p);
        let moved: Vec<_> = p
            .iter()
            .map(|v| Point::new(1e6 + 37.0 * v.x, -5e5 + 37.0 * v.y))
            .collect();
        assert!((polygon_quality(&moved) - q0).abs() < 1e-9);
    }

    #[test]
    fn summary_and_histogram() {
        let q = [0.0, 0.25, 0.5, 1.0];
        let s = QualitySummary::from_qualities(&q, &[true, false, true, false], 4).unwrap();
        assert_eq!(s.count, 4);
        assert_eq!(s.mean, 0.4375);
        assert_eq!(s.interior_count, 2);
        assert_eq!(s.interior_mean, 0.25);
        assert_eq!((s.min, s.max), (0.0, 1.0));
        assert_eq!(s.histogram, vec![1, 1, 1, 1]);
        assert!(QualitySummary::from_qualities(&[], &[], 3).is_err());
    }
}
