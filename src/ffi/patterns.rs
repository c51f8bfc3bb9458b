//! C ABI of [`crate::sites::histogram`] and [`crate::sites::patterns`]: site generators that
//! return a `vq_points` handle.

#![allow(non_camel_case_types)]
#![allow(clippy::missing_safety_doc)]

use super::centroidal::{borrow_raster, vq_rect};
use super::points::{guard_points, vq_points};
use super::{borrow, vq_status};
use crate::error::Result;
use crate::geometry::Point;
use crate::image::GrayView;
use crate::sites::histogram::{self, SiteCap};
use crate::sites::patterns;

/// A deterministic cap on histogram sites: first the minimum spacing (greedy, in raster order),
/// then at most `max_count` sites spread evenly over the image (evenly spaced along a Hilbert
/// curve, so every region keeps its share; the kept sites stay in raster order).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct vq_site_cap {
    /// At most this many sites (0: no limit).
    pub max_count: usize,
    /// Minimum distance between sites in pixels (0: none).
    pub min_spacing: f64,
}

fn emit(out: *mut *mut vq_points, make: impl FnOnce() -> Result<Vec<Point>>) -> vq_status {
    // SAFETY: the caller passes a writable out-parameter or NULL (checked by guard_points).
    unsafe { guard_points(out, make) }
}

unsafe fn cap_of(cap: *const vq_site_cap) -> SiteCap {
    if cap.is_null() {
        SiteCap::none()
    } else {
        let c = &*cap;
        SiteCap {
            max_count: c.max_count,
            min_spacing: c.min_spacing,
        }
    }
}

/// Modal sites: the pixel centres at the most frequent intensity M of the 8-bit image
/// (`height` rows of `stride` bytes, first `width` used; ties: the smallest intensity), capped
/// by `cap` (NULL: no cap).
#[no_mangle]
pub unsafe extern "C" fn vq_sites_modal(
    data: *const u8,
    width: usize,
    height: usize,
    stride: usize,
    cap: *const vq_site_cap,
    out: *mut *mut vq_points,
) -> vq_status {
    emit(out, || {
        let d = borrow_raster(data, width, height, stride, "data")?;
        histogram::modal_sites(&GrayView::new(d, width, height, stride)?, cap_of(cap))
    })
}

/// Extrema sites: the pixel centres at the minimum intensity, then those at the maximum, each
/// group capped separately by `cap` (NULL: no cap).
#[no_mangle]
pub unsafe extern "C" fn vq_sites_extrema(
    data: *const u8,
    width: usize,
    height: usize,
    stride: usize,
    cap: *const vq_site_cap,
    out: *mut *mut vq_points,
) -> vq_status {
    emit(out, || {
        let d = borrow_raster(data, width, height, stride, "data")?;
        histogram::extrema_sites(&GrayView::new(d, width, height, stride)?, cap_of(cap))
    })
}

/// Displaced-modal ("dominant") sites: the pixel centres at intensity `M_d = M - a`, or
/// `M + a` when `a > M` (the displacement goes up, so dominant sites are never the modal ones;
/// an empty set when `M + a > 255` too, or when no pixel has intensity `M_d`), capped by `cap`
/// (NULL: no cap).
#[no_mangle]
pub unsafe extern "C" fn vq_sites_dominant(
    data: *const u8,
    width: usize,
    height: usize,
    stride: usize,
    a: u32,
    cap: *const vq_site_cap,
    out: *mut *mut vq_points,
) -> vq_status {
    emit(out, || {
        let d = borrow_raster(data, width, height, stride, "data")?;
        histogram::dominant_sites(&GrayView::new(d, width, height, stride)?, a, cap_of(cap))
    })
}

/// `n` uniform random sites in `domain` from `seed` (SplitMix64; identical on every platform).
/// `n` sites take 16 bytes each: above the memory limit (`vq_set_limits`) the call fails with
/// `VQ_STATUS_LIMIT_EXCEEDED`, and an allocation the system refuses with
/// `VQ_STATUS_OUT_OF_MEMORY` (never an abort).
#[no_mangle]
pub unsafe extern "C" fn vq_sites_uniform_random(
    domain: *const vq_rect,
    n: usize,
    seed: u64,
    out: *mut *mut vq_points,
) -> vq_status {
    emit(out, || {
        patterns::uniform_random((*borrow(domain, "domain")?).into(), n, seed)
    })
}

/// A square grid with spacing `spacing`, centred in `domain`, row-major.
#[no_mangle]
pub unsafe extern "C" fn vq_sites_square_grid(
    domain: *const vq_rect,
    spacing: f64,
    out: *mut *mut vq_points,
) -> vq_status {
    emit(out, || {
        patterns::square_grid((*borrow(domain, "domain")?).into(), spacing)
    })
}

/// A hexagonal lattice with nearest-neighbour distance `spacing`, centred in `domain`.
#[no_mangle]
pub unsafe extern "C" fn vq_sites_hexagonal_lattice(
    domain: *const vq_rect,
    spacing: f64,
    out: *mut *mut vq_points,
) -> vq_status {
    emit(out, || {
        patterns::hexagonal_lattice((*borrow(domain, "domain")?).into(), spacing)
    })
}

/// A jittered grid: one site per grid cell of about `spacing` pixels, displaced from the cell
/// centre by up to `jitter / 2` cell sizes (`jitter` in [0, 1]) from `seed`.
#[no_mangle]
pub unsafe extern "C" fn vq_sites_jittered_grid(
    domain: *const vq_rect,
    spacing: f64,
    jitter: f64,
    seed: u64,
    out: *mut *mut vq_points,
) -> vq_status {
    emit(out, || {
        patterns::jittered_grid((*borrow(domain, "domain")?).into(), spacing, jitter, seed)
    })
}

/// Poisson-disk sites (Bridson) at least `radius` apart, `attempts` candidates per active
/// sample (30 is customary; 1 to 10000, else `VQ_STATUS_INVALID_ARGUMENT`), from `seed`. The
/// background grid (`ceil(W sqrt2 / radius) x ceil(H sqrt2 / radius)` cells, 24 bytes a cell
/// with the sites) must fit the memory limit (`vq_set_limits`), else
/// `VQ_STATUS_LIMIT_EXCEEDED`: this also bounds the time, at most `attempts` candidates per
/// site.
#[no_mangle]
pub unsafe extern "C" fn vq_sites_poisson_disk(
    domain: *const vq_rect,
    radius: f64,
    attempts: usize,
    seed: u64,
    out: *mut *mut vq_points,
) -> vq_status {
    emit(out, || {
        patterns::poisson_disk((*borrow(domain, "domain")?).into(), radius, attempts, seed)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ffi::points::{vq_points_count, vq_points_data, vq_points_free};
    use crate::ffi::tessellation::vq_point;

    unsafe fn take(set: *mut vq_points) -> Vec<vq_point> {
        let v = std::slice::from_raw_parts(vq_points_data(set), vq_points_count(set)).to_vec();
        vq_points_free(set);
        v
    }

    #[test]
    fn generators_through_the_c_abi() {
        let dom = vq_rect {
            x_min: -0.5,
            y_min: -0.5,
            x_max: 99.5,
            y_max: 49.5,
        };
        unsafe {
            let mut s = std::ptr::null_mut();
            assert_eq!(
                vq_sites_uniform_random(&dom, 10, 7, &mut s),
                vq_status::VQ_STATUS_OK
            );
            let a = take(s);
            assert_eq!(a.len(), 10);
            let r = patterns::uniform_random(dom.into(), 10, 7).unwrap();
            assert!(a.iter().zip(&r).all(|(p, q)| p.x == q.x && p.y == q.y));
            assert_eq!(
                vq_sites_square_grid(&dom, 10.0, &mut s),
                vq_status::VQ_STATUS_OK
            );
            assert_eq!(take(s).len(), 50);
            assert_eq!(
                vq_sites_hexagonal_lattice(&dom, 10.0, &mut s),
                vq_status::VQ_STATUS_OK
            );
            assert!(!take(s).is_empty());
            assert_eq!(
                vq_sites_jittered_grid(&dom, 10.0, 0.5, 1, &mut s),
                vq_status::VQ_STATUS_OK
            );
            assert_eq!(take(s).len(), 50);
            assert_eq!(
                vq_sites_poisson_disk(&dom, 5.0, 30, 1, &mut s),
                vq_status::VQ_STATUS_OK
            );
            assert!(!take(s).is_empty());
            assert_eq!(
                vq_sites_poisson_disk(&dom, 0.0, 30, 1, &mut s),
                vq_status::VQ_STATUS_INVALID_ARGUMENT
            );
            assert!(s.is_null());
            let img = [3u8, 3, 1, 9, 3, 9];
            let cap = vq_site_cap {
                max_count: 2,
                min_spacing: 0.0,
            };
            assert_eq!(
                vq_sites_modal(img.as_ptr(), 3, 2, 3, &cap, &mut s),
                vq_status::VQ_STATUS_OK
            );
            assert_eq!(take(s).len(), 2);
            assert_eq!(
                vq_sites_extrema(img.as_ptr(), 3, 2, 3, std::ptr::null(), &mut s),
                vq_status::VQ_STATUS_OK
            );
            assert_eq!(take(s).len(), 3);
            assert_eq!(
                vq_sites_dominant(img.as_ptr(), 3, 2, 3, 2, std::ptr::null(), &mut s),
                vq_status::VQ_STATUS_OK
            );
            let d = take(s);
            assert_eq!((d.len(), d[0].x, d[0].y), (1, 2.0, 0.0));
            // a = 6 > M = 3: M + a = 9, the two pixels at 9 (never the modal pixels).
            assert_eq!(
                vq_sites_dominant(img.as_ptr(), 3, 2, 3, 6, std::ptr::null(), &mut s),
                vq_status::VQ_STATUS_OK
            );
            let d = take(s);
            assert_eq!(d.len(), 2);
            assert_eq!((d[0].x, d[0].y, d[1].x, d[1].y), (0.0, 1.0, 2.0, 1.0));
            let bad = vq_site_cap {
                max_count: 0,
                min_spacing: -1.0,
            };
            assert_eq!(
                vq_sites_dominant(img.as_ptr(), 3, 2, 3, 4, &bad, &mut s),
                vq_status::VQ_STATUS_INVALID_ARGUMENT
            );
            assert_eq!(
                vq_sites_modal(std::ptr::null(), 3, 2, 3, std::ptr::null(), &mut s),
                vq_status::VQ_STATUS_NULL_POINTER
            );
            assert_eq!(vq_points_count(std::ptr::null()), 0);
            vq_points_free(std::ptr::null_mut());
        }
    }
}
