//! C API of the site generators: corner response maps, goodFeaturesToTrack corners, Canny edge
//! maps and edge sites.

use super::image::{gray_view, out_buffer, vq_gray_view};
use super::points::{guard_points, vq_points};
use super::{borrow, guard, vq_status};
use crate::error::{Error, Result};
use crate::geometry::Point;
use crate::sites::{self, CannyParams, CornerMeasure, GfttParams, Thinning};

/// Parameters of the corner response maps (`cv::cornerHarris`, `cv::cornerMinEigenVal`).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct vq_corner_params {
    /// Neighbourhood (box) size, 1 to 255. Default 3.
    pub block_size: usize,
    /// Sobel aperture: 3, 5 or 7. Default 3.
    pub ksize: usize,
    /// Harris free parameter (ignored by the minimum eigenvalue). Default 0.04.
    pub harris_k: f64,
}

/// The default corner parameters: block 3, aperture 3, k 0.04.
#[no_mangle]
pub extern "C" fn vq_corner_params_default() -> vq_corner_params {
    vq_corner_params {
        block_size: 3,
        ksize: 3,
        harris_k: 0.04,
    }
}

/// Parameters of `vq_good_features_to_track` (those of `cv::goodFeaturesToTrack`, no mask).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct vq_gftt_params {
    /// At most this many corners, strongest first; 0 for no limit. Default 0.
    pub max_corners: usize,
    /// Relative threshold on the response, > 0 (values above 1 keep no corner, as in OpenCV,
    /// which accepts them too). Default 0.01.
    pub quality_level: f64,
    /// Minimum distance between corners, pixels. Default 1.
    pub min_distance: f64,
    /// Neighbourhood size. Default 3.
    pub block_size: usize,
    /// Sobel aperture of the derivatives: 3, 5 or 7. Default 3.
    pub gradient_size: usize,
    /// Use the Harris response instead of the minimum eigenvalue. Default false.
    pub use_harris: bool,
    /// Harris free parameter. Default 0.04.
    pub harris_k: f64,
}

/// The default parameters: `goodFeaturesToTrack(img, corners, 0, 0.01, 1, noArray(), 3, 3,
/// false, 0.04)`.
#[no_mangle]
pub extern "C" fn vq_gftt_params_default() -> vq_gftt_params {
    let p = GfttParams::default();
    vq_gftt_params {
        max_corners: p.max_corners,
        quality_level: p.quality_level,
        min_distance: p.min_distance,
        block_size: p.block_size,
        gradient_size: p.gradient_size,
        use_harris: p.use_harris,
        harris_k: p.k,
    }
}

/// How edge sites are thinned: one of the `VQ_THINNING_*` values. A plain integer rather than a
/// C enum, so that every value a caller stores can be checked: `vq_canny_sites` rejects any other
/// value with `VQ_STATUS_INVALID_ARGUMENT`.
pub type vq_thinning = u32;

/// All edge pixels.
pub const VQ_THINNING_NONE: vq_thinning = 0;
/// Every `thinning_value`-th edge pixel in raster order (value >= 1).
pub const VQ_THINNING_EVERY_KTH: vq_thinning = 1;
/// At most `thinning_value` edge pixels, spread evenly over the raster order.
pub const VQ_THINNING_AT_MOST: vq_thinning = 2;

/// The Rust thinning of a C value and its parameter, or an error naming `what`.
fn thinning_of(thinning: vq_thinning, value: usize, what: &str) -> Result<Thinning> {
    Ok(match thinning {
        VQ_THINNING_NONE => Thinning::None,
        VQ_THINNING_EVERY_KTH => Thinning::EveryKth(value),
        VQ_THINNING_AT_MOST => Thinning::AtMost(value),
        _ => {
            return Err(Error::invalid(format!(
                "`{what}` is {thinning}, not a vq_thinning (expected VQ_THINNING_NONE (0), \
                 VQ_THINNING_EVERY_KTH (1) or VQ_THINNING_AT_MOST (2))"
            )))
        }
    })
}

/// Parameters of the Canny functions (those of `cv::Canny`, plus the site thinning).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct vq_canny_params {
    /// First hysteresis threshold. Default 50.
    pub low_threshold: f64,
    /// Second hysteresis threshold. Default 150.
    pub high_threshold: f64,
    /// Sobel aperture: 3, 5 or 7. Default 3.
    pub aperture_size: usize,
    /// L2 gradient magnitude instead of L1. Default false.
    pub l2_gradient: bool,
    /// Thinning of the edge sites, a `VQ_THINNING_*` value (`vq_canny_sites` only; `vq_canny`
    /// ignores it). Default `VQ_THINNING_NONE`.
    pub thinning: vq_thinning,
    /// The thinning's k or maximum count. Default 0.
    pub thinning_value: usize,
}

/// The default parameters: `Canny(img, edges, 50, 150, 3, false)`, no thinning.
#[no_mangle]
pub extern "C" fn vq_canny_params_default() -> vq_canny_params {
    vq_canny_params {
        low_threshold: 50.0,
        high_threshold: 150.0,
        aperture_size: 3,
        l2_gradient: false,
        thinning: VQ_THINNING_NONE,
        thinning_value: 0,
    }
}

unsafe fn corner_map(
    image: *const vq_gray_view,
    params: *const vq_corner_params,
    harris: bool,
    out: *mut f32,
    out_stride: usize,
    out_len: usize,
) -> Result<()> {
    let view = gray_view(image, "image")?;
    let p = borrow(params, "params")?;
    let buf = out_buffer(out, view.width(), view.height(), out_stride, out_len, "out")?;
    let measure = if harris {
        CornerMeasure::Harris { k: p.harris_k }
    } else {
        CornerMeasure::MinEigenVal
    };
    sites::corner_response_into(&view, p.block_size, p.ksize, measure, buf, out_stride)
}

/// The Harris response map of `cv::cornerHarris(image, dst, block_size, ksize, harris_k)`
/// (float32, BORDER_REFLECT_101) into `out`: rows `out_stride` floats apart, `out_len` floats
/// available (at least `out_stride * (height - 1) + width`).
#[no_mangle]
pub unsafe extern "C" fn vq_corner_harris(
    image: *const vq_gray_view,
    params: *const vq_corner_params,
    out: *mut f32,
    out_stride: usize,
    out_len: usize,
) -> vq_status {
    guard(|| corner_map(image, params, true, out, out_stride, out_len))
}

/// The minimum-eigenvalue map of `cv::cornerMinEigenVal(image, dst, block_size, ksize)` into
/// `out` (same buffer rules as `vq_corner_harris`).
#[no_mangle]
pub unsafe extern "C" fn vq_corner_min_eigen_val(
    image: *const vq_gray_view,
    params: *const vq_corner_params,
    out: *mut f32,
    out_stride: usize,
    out_len: usize,
) -> vq_status {
    guard(|| corner_map(image, params, false, out, out_stride, out_len))
}

/// The corners of `cv::goodFeaturesToTrack` (no mask), strongest first, as a new point array
/// in `*out` (set to NULL on failure). `params` may be NULL for the defaults.
#[no_mangle]
pub unsafe extern "C" fn vq_good_features_to_track(
    image: *const vq_gray_view,
    params: *const vq_gftt_params,
    out: *mut *mut vq_points,
) -> vq_status {
    guard_points(out, || {
        let view = gray_view(image, "image")?;
        let p = if params.is_null() {
            vq_gftt_params_default()
        } else {
            *params
        };
        let gp = GfttParams {
            max_corners: p.max_corners,
            quality_level: p.quality_level,
            min_distance: p.min_distance,
            block_size: p.block_size,
            gradient_size: p.gradient_size,
            use_harris: p.use_harris,
            k: p.harris_k,
        };
        sites::good_features_to_track(&view, &gp)
    })
}

/// The 3x3 local maxima of the Harris response (`params`) above `quality_level` times its
/// maximum, strongest first (ties: later raster position first), as a new point array.
#[no_mangle]
pub unsafe extern "C" fn vq_harris_maxima(
    image: *const vq_gray_view,
    params: *const vq_corner_params,
    quality_level: f64,
    out: *mut *mut vq_points,
) -> vq_status {
    guard_points(out, || {
        let view = gray_view(image, "image")?;
        let p = borrow(params, "params")?;
        crate::error::check_finite(quality_level, || "quality level".into())?;
        if quality_level <= 0.0 {
            return Err(Error::invalid("quality level must be positive"));
        }
        let map = sites::corner_harris(&view, p.block_size, p.ksize, p.harris_k)?;
        Ok(sites::response_maxima(&map, quality_level)
            .into_iter()
            .map(|(x, y)| Point::new(x as f64, y as f64))
            .collect())
    })
}

fn canny_params(p: &vq_canny_params) -> CannyParams {
    CannyParams {
        low: p.low_threshold,
        high: p.high_threshold,
        aperture_size: p.aperture_size,
        l2_gradient: p.l2_gradient,
    }
}

/// The edge map of `cv::Canny(image, edges, low, high, aperture_size, l2_gradient)` (0 or 255)
/// into `out`: rows `out_stride` bytes apart, `out_len` bytes available.
#[no_mangle]
pub unsafe extern "C" fn vq_canny(
    image: *const vq_gray_view,
    params: *const vq_canny_params,
    out: *mut u8,
    out_stride: usize,
    out_len: usize,
) -> vq_status {
    guard(|| {
        let view = gray_view(image, "image")?;
        let p = borrow(params, "params")?;
        let buf = out_buffer(out, view.width(), view.height(), out_stride, out_len, "out")?;
        sites::canny_into(&view, &canny_params(p), buf, out_stride)
    })
}

/// The Canny edge pixels in raster order, thinned as `params` says, as a new point array.
/// A `params->thinning` that is not a `VQ_THINNING_*` value is rejected with
/// `VQ_STATUS_INVALID_ARGUMENT`.
#[no_mangle]
pub unsafe extern "C" fn vq_canny_sites(
    image: *const vq_gray_view,
    params: *const vq_canny_params,
    out: *mut *mut vq_points,
) -> vq_status {
    guard_points(out, || {
        let view = gray_view(image, "image")?;
        let p = borrow(params, "params")?;
        let thinning = thinning_of(p.thinning, p.thinning_value, "params->thinning")?;
        sites::canny_sites(&view, &canny_params(p), thinning)
    })
}

/// Sets the number of threads of the site generators (0: all cores, the default; 1: the
/// calling thread only; values above 256 are capped to 256).
#[no_mangle]
pub extern "C" fn vq_sites_set_num_threads(n: usize) {
    sites::set_num_threads(n);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ffi::points::{vq_points_count, vq_points_data, vq_points_free};

    #[test]
    fn c_api_round_trip() {
        let (w, h) = (32usize, 24usize);
        let mut img = vec![10u8; w * h];
        for y in 8..16 {
            for x in 8..20 {
                img[y * w + x] = 200;
            }
        }
        let v = vq_gray_view {
            data: img.as_ptr(),
            width: w,
            height: h,
            stride: w,
        };
        unsafe {
            let mut pts = std::ptr::null_mut();
            assert_eq!(
                vq_good_features_to_track(&v, std::ptr::null(), &mut pts),
                vq_status::VQ_STATUS_OK
            );
            assert!(vq_points_count(pts) >= 4);
            let xy = vq_points_data(pts) as *const f64;
            assert!(!xy.is_null());
            vq_points_free(pts);
            let cp = vq_canny_params_default();
            let mut edges = vec![0u8; w * h];
            assert_eq!(
                vq_canny(&v, &cp, edges.as_mut_ptr(), w, edges.len()),
                vq_status::VQ_STATUS_OK
            );
            let n = edges.iter().filter(|&&e| e == 255).count();
            let mut pts = std::ptr::null_mut();
            let mut cp2 = cp;
            cp2.thinning = VQ_THINNING_AT_MOST;
            cp2.thinning_value = 5;
            assert_eq!(vq_canny_sites(&v, &cp2, &mut pts), vq_status::VQ_STATUS_OK);
            assert_eq!(vq_points_count(pts), n.min(5));
            vq_points_free(pts);
            let p = vq_corner_params_default();
            let mut map = vec![0f32; w * h];
            assert_eq!(
                vq_corner_harris(&v, &p, map.as_mut_ptr(), w, map.len() - 1),
                vq_status::VQ_STATUS_BUFFER_TOO_SMALL
            );
            assert_eq!(
                vq_corner_min_eigen_val(&v, &p, map.as_mut_ptr(), w, map.len()),
                vq_status::VQ_STATUS_OK
            );
            let mut bad = p;
            bad.ksize = 4;
            assert_eq!(
                vq_corner_harris(&v, &bad, map.as_mut_ptr(), w, map.len()),
                vq_status::VQ_STATUS_INVALID_ARGUMENT
            );
            let mut pts = std::ptr::null_mut();
            assert_eq!(
                vq_good_features_to_track(std::ptr::null(), std::ptr::null(), &mut pts),
                vq_status::VQ_STATUS_NULL_POINTER
            );
            assert!(pts.is_null());
            assert_eq!(vq_points_count(std::ptr::null()), 0);
        }
    }

    #[test]
    fn thinning_values_are_checked() {
        let msg = || {
            unsafe { std::ffi::CStr::from_ptr(crate::ffi::vq_last_error_message()) }
                .to_string_lossy()
                .into_owned()
        };
        let (w, h) = (24usize, 20usize);
        let img: Vec<u8> = (0..w * h)
            .map(|p| if (p % w) >= 12 { 220 } else { 20 })
            .collect();
        let v = vq_gray_view {
            data: img.as_ptr(),
            width: w,
            height: h,
            stride: w,
        };
        let count = |thinning: vq_thinning, value: usize| unsafe {
            let mut cp = vq_canny_params_default();
            cp.thinning = thinning;
            cp.thinning_value = value;
            let mut pts = std::ptr::null_mut();
            let st = vq_canny_sites(&v, &cp, &mut pts);
            let n = vq_points_count(pts);
            vq_points_free(pts);
            (st, n, pts.is_null())
        };
        assert_eq!(vq_canny_params_default().thinning, VQ_THINNING_NONE);
        let (st, all, _) = count(VQ_THINNING_NONE, 0);
        assert_eq!(st, vq_status::VQ_STATUS_OK);
        assert!(all >= 10, "{all} edge pixels");
        assert_eq!(
            count(VQ_THINNING_EVERY_KTH, 2),
            (vq_status::VQ_STATUS_OK, all.div_ceil(2), false)
        );
        assert_eq!(
            count(VQ_THINNING_AT_MOST, 3),
            (vq_status::VQ_STATUS_OK, 3, false)
        );
        for bad in [3u32, 99, u32::MAX] {
            let (st, n, null) = count(bad, 3);
            assert_eq!(
                (st, n, null),
                (vq_status::VQ_STATUS_INVALID_ARGUMENT, 0, true)
            );
            let m = msg();
            assert!(
                m.contains(&format!("`params->thinning` is {bad}")) && m.contains("vq_thinning"),
                "{m}"
            );
            // vq_canny ignores the thinning.
            let mut cp = vq_canny_params_default();
            cp.thinning = bad;
            let mut edges = vec![0u8; w * h];
            assert_eq!(
                unsafe { vq_canny(&v, &cp, edges.as_mut_ptr(), w, edges.len()) },
                vq_status::VQ_STATUS_OK
            );
        }
    }
}
