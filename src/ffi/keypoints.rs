//! C API of the keypoint sites: OpenCV SIFT's DoG detector.

use super::image::{gray_view, vq_gray_view};
use super::points::{guard_points, vq_points};
use super::{borrow, guard_new, guard_value, vq_status};
use crate::error::Result;
use crate::sites::{self, Keypoint, SiftParams};

/// Position of upsampled pixel 0 in input pixels (-1/4): OpenCV's `KeyPoint::pt` is a
/// keypoint's `(x, y)` minus this when the image is upsampled (see `vq_keypoint`).
pub const VQ_UPSAMPLE_SHIFT: f64 = -0.25;
const _: () = assert!(VQ_UPSAMPLE_SHIFT == crate::sites::keypoints::UPSAMPLE_SHIFT);

/// Parameters of the keypoint detector (those of `cv::SIFT::create`, plus the upsampling).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct vq_sift_params {
    /// Keep the `n_features` strongest keypoints (ties at the cut kept); 0 keeps all. Default 0.
    pub n_features: usize,
    /// Layers per octave, 1 to 32. Default 3.
    pub n_octave_layers: usize,
    /// Contrast threshold (>= 0). Default 0.04.
    pub contrast_threshold: f64,
    /// Edge threshold of the curvature-ratio test (> 0). Default 10.
    pub edge_threshold: f64,
    /// Blur of each octave's base, in (0, 32]. Default 1.6.
    pub sigma: f64,
    /// Upsample the image 2x first (OpenCV's first octave -1). Default true.
    pub upsample: bool,
}

/// The defaults of `cv::SIFT::create(0, 3, 0.04, 10, 1.6)`, with the 2x upsampling.
#[no_mangle]
pub extern "C" fn vq_sift_params_default() -> vq_sift_params {
    let p = SiftParams::default();
    vq_sift_params {
        n_features: p.n_features,
        n_octave_layers: p.n_octave_layers,
        contrast_threshold: p.contrast_threshold,
        edge_threshold: p.edge_threshold,
        sigma: p.sigma,
        upsample: p.upsample,
    }
}

/// One keypoint, in the library's pixel convention (pixel (i, j) centred on (i, j)). OpenCV's
/// `KeyPoint::pt` is `(x + 0.25, y + 0.25)` when the image is upsampled (OpenCV puts upsampled
/// pixel X at X / 2 instead of X / 2 - 1/4), `(x, y)` otherwise.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct vq_keypoint {
    /// Column, sub-pixel.
    pub x: f64,
    /// Row, sub-pixel.
    pub y: f64,
    /// Scale: Gaussian sigma in input pixels (`size / 2`).
    pub sigma: f64,
    /// OpenCV's `KeyPoint::size`.
    pub size: f64,
    /// Octave in OpenCV's numbering (-1 for the upsampled first octave).
    pub octave: i32,
    /// DoG layer within the octave (1 to `n_octave_layers`).
    pub layer: i32,
    /// Interpolated DoG contrast `|D|` (OpenCV's `KeyPoint::response`).
    pub response: f64,
    /// Orientation in degrees, [0, 360), OpenCV's `KeyPoint::angle` (a patch brighter towards +x
    /// has angle 0, brighter towards +y, i.e. down, 90). A keypoint with several dominant
    /// gradient directions appears once per direction, as in OpenCV.
    pub angle: f64,
    /// OpenCV's packed `KeyPoint::octave`: `(octave & 255) | layer << 8 | cvRound((xi + 0.5) *
    /// 255) << 16` (`xi` the refined layer offset; the octave byte is 255 for the upsampled
    /// first octave).
    pub packed_octave: i32,
}

impl From<&vq_keypoint> for Keypoint {
    fn from(k: &vq_keypoint) -> Self {
        Keypoint {
            x: k.x,
            y: k.y,
            sigma: k.sigma,
            size: k.size,
            octave: k.octave,
            layer: k.layer,
            response: k.response,
            angle: k.angle,
            packed_octave: k.packed_octave,
        }
    }
}

impl From<&Keypoint> for vq_keypoint {
    fn from(k: &Keypoint) -> Self {
        vq_keypoint {
            x: k.x,
            y: k.y,
            sigma: k.sigma,
            size: k.size,
            octave: k.octave,
            layer: k.layer,
            response: k.response,
            angle: k.angle,
            packed_octave: k.packed_octave,
        }
    }
}

/// An owned array of keypoints (opaque), from `vq_keypoints_detect`: read it with
/// `vq_keypoints_count` and `vq_keypoints_data`, release it with `vq_keypoints_free`.
pub struct vq_keypoints {
    inner: Vec<vq_keypoint>,
}

unsafe fn params_of(params: *const vq_sift_params) -> SiftParams {
    let p = if params.is_null() {
        vq_sift_params_default()
    } else {
        *params
    };
    SiftParams {
        n_features: p.n_features,
        n_octave_layers: p.n_octave_layers,
        contrast_threshold: p.contrast_threshold,
        edge_threshold: p.edge_threshold,
        sigma: p.sigma,
        upsample: p.upsample,
        orientations: true,
    }
}

unsafe fn detect(
    image: *const vq_gray_view,
    params: *const vq_sift_params,
) -> Result<Vec<Keypoint>> {
    let view = gray_view(image, "image")?;
    sites::detect_keypoints(&view, &params_of(params))
}

/// Detects the DoG keypoints of `image` as OpenCV 4.6's `SIFT::detect`, with their orientations
/// (a keypoint appears once per dominant orientation; identical keypoints merged; `n_features`
/// counts the keypoints with their repetitions, as OpenCV), sorted by x, y, size, angle.
/// `params` may be NULL for the defaults. On success `*out` receives a new array (possibly
/// empty); on failure it is set to NULL.
///
/// Errors: NULL `image` or `out`, bad parameters, an image smaller than the first octave's
/// largest Gaussian kernel (14 x 14 with the defaults, 27 x 27 without upsampling), overflow.
#[no_mangle]
pub unsafe extern "C" fn vq_keypoints_detect(
    image: *const vq_gray_view,
    params: *const vq_sift_params,
    out: *mut *mut vq_keypoints,
) -> vq_status {
    guard_new(out, || {
        let kps = detect(image, params)?;
        Ok(vq_keypoints {
            inner: kps.iter().map(vq_keypoint::from).collect(),
        })
    })
}

/// Number of keypoints in the array (0 for NULL).
#[no_mangle]
pub unsafe extern "C" fn vq_keypoints_count(keypoints: *const vq_keypoints) -> usize {
    guard_value(0, || keypoints.as_ref().map_or(0, |k| k.inner.len()))
}

/// The keypoints (`vq_keypoints_count` of them), valid until the array is freed; NULL when the
/// array is empty or NULL.
#[no_mangle]
pub unsafe extern "C" fn vq_keypoints_data(keypoints: *const vq_keypoints) -> *const vq_keypoint {
    guard_value(std::ptr::null(), || match keypoints.as_ref() {
        Some(k) if !k.inner.is_empty() => k.inner.as_ptr(),
        _ => std::ptr::null(),
    })
}

/// Frees a keypoint array (NULL is allowed).
#[no_mangle]
pub unsafe extern "C" fn vq_keypoints_free(keypoints: *mut vq_keypoints) {
    if !keypoints.is_null() {
        drop(Box::from_raw(keypoints));
    }
}

/// The sites of a keypoint array: the keypoint locations with exact duplicates merged, in
/// order of first appearance, as a new point array in `*out` (NULL on failure).
#[no_mangle]
pub unsafe extern "C" fn vq_keypoints_sites(
    keypoints: *const vq_keypoints,
    out: *mut *mut vq_points,
) -> vq_status {
    guard_points(out, || {
        let k = borrow(keypoints, "keypoints")?;
        let kps: Vec<Keypoint> = k.inner.iter().map(Keypoint::from).collect();
        Ok(sites::sites_of_keypoints(&kps))
    })
}

/// Keypoint sites of `image`: `vq_keypoints_detect` then `vq_keypoints_sites` in one call, as
/// a new point array in `*out` (NULL on failure). `params` may be NULL for the defaults. The
/// orientations are computed only when `n_features` needs them.
#[no_mangle]
pub unsafe extern "C" fn vq_keypoint_sites(
    image: *const vq_gray_view,
    params: *const vq_sift_params,
    out: *mut *mut vq_points,
) -> vq_status {
    guard_points(out, || {
        let view = gray_view(image, "image")?;
        sites::keypoint_sites(&view, &params_of(params))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ffi::points::{vq_points_count, vq_points_free};

    #[test]
    fn detect_and_sites_through_c() {
        let (w, h) = (96usize, 80usize);
        let mut data = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let d2 = (x as f64 - 40.0).powi(2) + (y as f64 - 38.0).powi(2);
                data[y * w + x] = (30.0 + 200.0 * (-d2 / 32.0).exp()) as u8;
            }
        }
        let v = vq_gray_view {
            data: data.as_ptr(),
            width: w,
            height: h,
            stride: w,
        };
        unsafe {
            let mut k = std::ptr::null_mut();
            assert_eq!(
                vq_keypoints_detect(&v, std::ptr::null(), &mut k),
                vq_status::VQ_STATUS_OK
            );
            let n = vq_keypoints_count(k);
            assert!(n >= 1);
            let kp = std::slice::from_raw_parts(vq_keypoints_data(k), n);
            assert!(kp
                .iter()
                .any(|p| (p.x - 40.0).abs() < 0.5 && (p.y - 38.0).abs() < 0.5));
            let mut s = std::ptr::null_mut();
            assert_eq!(vq_keypoints_sites(k, &mut s), vq_status::VQ_STATUS_OK);
            let ns = vq_points_count(s);
            assert!(ns >= 1 && ns <= n);
            vq_points_free(s);
            let mut s2 = std::ptr::null_mut();
            assert_eq!(
                vq_keypoint_sites(&v, std::ptr::null(), &mut s2),
                vq_status::VQ_STATUS_OK
            );
            assert_eq!(vq_points_count(s2), ns);
            vq_points_free(s2);
            vq_keypoints_free(k);
            let mut p = vq_sift_params_default();
            p.n_octave_layers = 0;
            let mut k = std::ptr::dangling_mut::<vq_keypoints>();
            assert_eq!(
                vq_keypoints_detect(&v, &p, &mut k),
                vq_status::VQ_STATUS_INVALID_ARGUMENT
            );
            assert!(k.is_null());
            assert_eq!(
                vq_keypoints_detect(std::ptr::null(), &p, &mut k),
                vq_status::VQ_STATUS_NULL_POINTER
            );
            assert_eq!(vq_keypoints_count(std::ptr::null()), 0);
            assert!(vq_keypoints_data(std::ptr::null()).is_null());
        }
    }
}
