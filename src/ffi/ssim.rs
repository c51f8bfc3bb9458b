//! C API of SSIM (Wang et al. 2004, as scikit-image's `structural_similarity` with Gaussian
//! weights; see [`crate::ssim`]).

use super::image::{gray_view, out_buffer, vq_gray_view};
use super::{check_out, guard, vq_status, write_out};
use crate::ssim;

/// SSIM of two 8-bit images of the same size (at least 11 x 11): 11x11 Gaussian window, sigma
/// 1.5, K1 0.01, K2 0.03, L 255, population covariances, reflected borders, as scikit-image's
/// `structural_similarity(a, b, gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
/// data_range=255)`. Writes the mean SSIM (over the pixels at least 5 from the border) to
/// `*mean`. `map` may be NULL; otherwise it receives the SSIM of every pixel, `height` rows of
/// `width` floats `map_stride` floats apart, in a buffer of `map_len` floats
/// (`map_len >= map_stride * (height - 1) + width`).
#[no_mangle]
pub unsafe extern "C" fn vq_ssim(
    a: *const vq_gray_view,
    b: *const vq_gray_view,
    mean: *mut f64,
    map: *mut f32,
    map_stride: usize,
    map_len: usize,
) -> vq_status {
    guard(|| {
        let a = gray_view(a, "a")?;
        let b = gray_view(b, "b")?;
        check_out(mean, "mean")?;
        let out = if map.is_null() {
            None
        } else {
            Some(out_buffer(
                map,
                a.width(),
                a.height(),
                map_stride,
                map_len,
                "map",
            )?)
        };
        let s = ssim::ssim(&a, &b)?;
        if let Some(out) = out {
            for (y, row) in s.map.chunks_exact(s.width).enumerate() {
                let dst = &mut out[y * map_stride..y * map_stride + s.width];
                for (d, &v) in dst.iter_mut().zip(row) {
                    *d = v as f32;
                }
            }
        }
        write_out(mean, s.mean, "mean")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vq_ssim_mean_and_map() {
        let (w, h) = (16usize, 12usize);
        let a: Vec<u8> = (0..w * h).map(|i| (i * 37 % 251) as u8).collect();
        let b: Vec<u8> = a.iter().map(|&v| v / 2 + 10).collect();
        let va = vq_gray_view {
            data: a.as_ptr(),
            width: w,
            height: h,
            stride: w,
        };
        let vb = vq_gray_view {
            data: b.as_ptr(),
            ..va
        };
        let mut mean = f64::NAN;
        let mut map = vec![-9.0f32; 20 * h];
        unsafe {
            assert_eq!(
                vq_ssim(&va, &va, &mut mean, std::ptr::null_mut(), 0, 0),
                vq_status::VQ_STATUS_OK
            );
            assert!((mean - 1.0).abs() < 1e-12);
            assert_eq!(
                vq_ssim(&va, &vb, &mut mean, map.as_mut_ptr(), 20, map.len()),
                vq_status::VQ_STATUS_OK
            );
            let ga = crate::image::GrayView::contiguous(&a, w, h).unwrap();
            let gb = crate::image::GrayView::contiguous(&b, w, h).unwrap();
            let s = ssim::ssim(&ga, &gb).unwrap();
            assert_eq!(mean, s.mean);
            assert_eq!(map[20 + 3], s.map[w + 3] as f32);
            assert_eq!(map[20 + w], -9.0); // padding untouched
            assert_eq!(
                vq_ssim(&va, &vb, &mut mean, map.as_mut_ptr(), 20, 10),
                vq_status::VQ_STATUS_BUFFER_TOO_SMALL
            );
            assert_eq!(
                vq_ssim(&va, &vb, std::ptr::null_mut(), std::ptr::null_mut(), 0, 0),
                vq_status::VQ_STATUS_NULL_POINTER
            );
            let small = vq_gray_view {
                width: 8,
                height: 8,
                stride: w,
                ..va
            };
            assert_eq!(
                vq_ssim(&small, &small, &mut mean, std::ptr::null_mut(), 0, 0),
                vq_status::VQ_STATUS_INVALID_ARGUMENT
            );
        }
    }
}
