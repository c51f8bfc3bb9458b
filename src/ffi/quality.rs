//! C API of the standalone quality measures.

use super::tessellation::{as_points, vq_point};
use super::{borrow_slice, guard, vq_status, write_out};
use crate::error::{check_finite, Error};
use crate::geometry::Point;
use crate::quality;

fn finite_points(p: &[vq_point]) -> Result<(), Error> {
    for (i, v) in p.iter().enumerate() {
        check_finite(v.x, || format!("vertex {i} x"))?;
        check_finite(v.y, || format!("vertex {i} y"))?;
    }
    Ok(())
}

fn pt(p: vq_point) -> Point {
    Point::new(p.x, p.y)
}

/// Quality `4 tan(pi/n) A / sum(l_i^2)` of a simple polygon of `n >= 3` vertices in order
/// (either orientation; A is the absolute area). 1 for a regular polygon.
#[no_mangle]
pub unsafe extern "C" fn vq_polygon_quality(
    vertices: *const vq_point,
    n: usize,
    out: *mut f64,
) -> vq_status {
    guard(|| {
        if n < 3 {
            return Err(Error::invalid(format!(
                "a polygon needs at least 3 vertices, got {n}"
            )));
        }
        let v = borrow_slice(vertices, n, "vertices")?;
        finite_points(v)?;
        write_out(out, quality::polygon_quality(as_points(v)), "out")
    })
}

/// The paper's triangle quality `Q3 = 4 sqrt(3) A / (l1^2 + l2^2 + l3^2)` (Verdict's
/// `tri_shape`); 1 for an equilateral triangle.
#[no_mangle]
pub unsafe extern "C" fn vq_triangle_quality(
    a: vq_point,
    b: vq_point,
    c: vq_point,
    out: *mut f64,
) -> vq_status {
    guard(|| {
        finite_points(&[a, b, c])?;
        write_out(out, quality::triangle_quality(pt(a), pt(b), pt(c)), "out")
    })
}

/// The paper's quadrilateral quality `Q4 = 4 A / (l1^2 + ... + l4^2)`, vertices in order;
/// 1 for a square.
#[no_mangle]
pub unsafe extern "C" fn vq_quad_quality(
    a: vq_point,
    b: vq_point,
    c: vq_point,
    d: vq_point,
    out: *mut f64,
) -> vq_status {
    guard(|| {
        finite_points(&[a, b, c, d])?;
        write_out(
            out,
            quality::quad_quality(pt(a), pt(b), pt(c), pt(d)),
            "out",
        )
    })
}

/// The paper's tetrahedron quality `6 sqrt(2) V / l_rms^3` of the vertices
/// `xyz[0..3], xyz[3..6], xyz[6..9], xyz[9..12]` (12 doubles). V is the signed volume
/// `det(b-a, c-a, d-a) / 6`: 1 for a regular, positively oriented tetrahedron, negative when
/// inverted (as Verdict's `tet_mean_ratio`; it equals 1 / `tet_aspect_gamma` for positive ones).
#[no_mangle]
pub unsafe extern "C" fn vq_tetrahedron_quality(xyz: *const f64, out: *mut f64) -> vq_status {
    guard(|| {
        let v = borrow_slice(xyz, 12, "xyz")?;
        for (i, &c) in v.iter().enumerate() {
            check_finite(c, || format!("coordinate {i}"))?;
        }
        let p = [
            [v[0], v[1], v[2]],
            [v[3], v[4], v[5]],
            [v[6], v[7], v[8]],
            [v[9], v[10], v[11]],
        ];
        write_out(out, quality::tetrahedron_quality(p), "out")
    })
}
