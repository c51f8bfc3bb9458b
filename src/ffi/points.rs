//! The owned point array every C site generator returns.

use super::tessellation::vq_point;
use super::{guard_value, vq_status};
use crate::error::Result;
use crate::geometry::Point;

/// An owned array of sites (opaque), returned by the site generators: read it with
/// `vq_points_count` and `vq_points_data`, release it with `vq_points_free`.
pub struct vq_points {
    inner: Vec<Point>,
}

/// Number of points in the array (0 for NULL).
#[no_mangle]
pub unsafe extern "C" fn vq_points_count(points: *const vq_points) -> usize {
    guard_value(0, || points.as_ref().map_or(0, |p| p.inner.len()))
}

/// The points (`vq_points_count` of them), valid until the array is freed; NULL when the
/// array is empty or NULL.
#[no_mangle]
pub unsafe extern "C" fn vq_points_data(points: *const vq_points) -> *const vq_point {
    guard_value(std::ptr::null(), || match points.as_ref() {
        Some(p) if !p.inner.is_empty() => super::tessellation::as_vq_points(&p.inner).as_ptr(),
        _ => std::ptr::null(),
    })
}

/// Frees a point array (NULL is allowed).
#[no_mangle]
pub unsafe extern "C" fn vq_points_free(points: *mut vq_points) {
    if !points.is_null() {
        drop(Box::from_raw(points));
    }
}

/// A site generator's C entry point: `make` computes the points, returned as a new
/// `vq_points` array in `*out` (NULL on failure), with the constructor protocol of
/// [`guard_new`](super::guard_new).
pub(crate) unsafe fn guard_points(
    out: *mut *mut vq_points,
    make: impl FnOnce() -> Result<Vec<Point>>,
) -> vq_status {
    super::guard_new(out, || Ok(vq_points { inner: make()? }))
}
