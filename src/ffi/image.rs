//! C API of the image stage: borrowed gray views, colour conversion, file loading.

use super::{borrow, check_out, guard, guard_new, null_error, vq_status, write_out};
use crate::error::{Error, ErrorKind, Result};
use crate::image::{gray_rows_into, ChannelOrder, GrayImage, GrayView, LoadLimits};
use std::ffi::{c_char, CStr};

/// A borrowed 8-bit grayscale image: `height` rows of `width` bytes, row `y` starting at
/// `data + y * stride`. A `cv::Mat` of type `CV_8UC1`, or an ROI of one, is described without a
/// copy by `{ m.data, m.cols, m.rows, m.step }`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct vq_gray_view {
    /// First pixel of the first row.
    pub data: *const u8,
    /// Width in pixels (> 0).
    pub width: usize,
    /// Height in pixels (> 0).
    pub height: usize,
    /// Bytes from one row to the next (>= width).
    pub stride: usize,
}

/// Checks a C view and borrows it as a [`GrayView`].
pub(crate) unsafe fn gray_view<'a>(v: *const vq_gray_view, name: &str) -> Result<GrayView<'a>> {
    let v = borrow(v, name)?;
    if v.data.is_null() {
        return Err(null_error(&format!("{name}.data")));
    }
    if v.width == 0 || v.height == 0 {
        return Err(Error::invalid(format!(
            "`{name}`: image size {} x {} must be positive",
            v.width, v.height
        )));
    }
    if v.stride < v.width {
        return Err(Error::invalid(format!(
            "`{name}`: stride {} is smaller than the width {}",
            v.stride, v.width
        )));
    }
    let len = v
        .stride
        .checked_mul(v.height)
        .filter(|&n| n <= isize::MAX as usize)
        .ok_or_else(|| Error::overflow(format!("`{name}`: stride * height overflows")))?;
    let len = len - v.stride + v.width;
    GrayView::new(
        std::slice::from_raw_parts(v.data, len),
        v.width,
        v.height,
        v.stride,
    )
}

/// Channel layout of interleaved 8-bit colour data: one of the `VQ_CHANNELS_*` values. A plain
/// integer rather than a C enum, so that every value a caller passes can be checked: any other
/// value is rejected with `VQ_STATUS_INVALID_ARGUMENT`.
pub type vq_channel_order = u32;

/// Red, green, blue.
pub const VQ_CHANNELS_RGB: vq_channel_order = 0;
/// Blue, green, red (OpenCV's default).
pub const VQ_CHANNELS_BGR: vq_channel_order = 1;
/// Red, green, blue, alpha (alpha ignored).
pub const VQ_CHANNELS_RGBA: vq_channel_order = 2;
/// Blue, green, red, alpha (alpha ignored).
pub const VQ_CHANNELS_BGRA: vq_channel_order = 3;

/// The Rust channel order of a C value, or an error naming `what`.
pub(crate) fn channel_order_of(order: vq_channel_order, what: &str) -> Result<ChannelOrder> {
    Ok(match order {
        VQ_CHANNELS_RGB => ChannelOrder::Rgb,
        VQ_CHANNELS_BGR => ChannelOrder::Bgr,
        VQ_CHANNELS_RGBA => ChannelOrder::Rgba,
        VQ_CHANNELS_BGRA => ChannelOrder::Bgra,
        _ => {
            return Err(Error::invalid(format!(
                "`{what}` is {order}, not a vq_channel_order (expected VQ_CHANNELS_RGB (0), \
                 VQ_CHANNELS_BGR (1), VQ_CHANNELS_RGBA (2) or VQ_CHANNELS_BGRA (3))"
            )))
        }
    })
}

/// Converts interleaved 8-bit colour (`width` pixels per row, rows `stride` bytes apart) into
/// gray exactly as OpenCV 4's `cvtColor(COLOR_BGR2GRAY)` (or RGB2GRAY, ...): weights 0.299,
/// 0.587, 0.114 in 15-bit fixed point, rounded. The result goes to `out` (rows `out_stride`
/// bytes apart, `out_len` bytes available). `order` is a `VQ_CHANNELS_*` value; any other is
/// rejected with `VQ_STATUS_INVALID_ARGUMENT`, before the pixels are read.
#[no_mangle]
pub unsafe extern "C" fn vq_gray_from_interleaved(
    data: *const u8,
    width: usize,
    height: usize,
    stride: usize,
    order: vq_channel_order,
    out: *mut u8,
    out_stride: usize,
    out_len: usize,
) -> vq_status {
    guard(|| {
        let order = channel_order_of(order, "order")?;
        let row_bytes = width
            .checked_mul(order.channels())
            .ok_or_else(|| Error::overflow("width * channels overflows"))?;
        let v = vq_gray_view {
            data,
            width: row_bytes,
            height,
            stride,
        };
        let src = gray_view(&v, "data")?;
        let out = out_buffer(out, width, height, out_stride, out_len, "out")?;
        gray_rows_into(&src, width, order, out, out_stride);
        Ok(())
    })
}

/// Checks and borrows a caller output buffer of `height` rows of `width` elements.
pub(crate) unsafe fn out_buffer<'a, T>(
    out: *mut T,
    width: usize,
    height: usize,
    out_stride: usize,
    out_len: usize,
    name: &str,
) -> Result<&'a mut [T]> {
    check_out(out, name)?;
    if width == 0 || height == 0 {
        return Err(Error::invalid("image width and height must be positive"));
    }
    if out_stride < width {
        return Err(Error::invalid(format!(
            "`{name}`: stride {out_stride} is smaller than the width {width}"
        )));
    }
    let needed = out_stride
        .checked_mul(height - 1)
        .and_then(|n| n.checked_add(width))
        .ok_or_else(|| Error::overflow(format!("`{name}`: stride * height overflows")))?;
    if out_len < needed {
        return Err(Error::new(
            ErrorKind::BufferTooSmall,
            format!("`{name}` holds {out_len} elements, {needed} needed"),
        ));
    }
    super::borrow_slice_mut(out, out_len, name)
}

/// Decoding limits for `vq_image_load`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct vq_load_limits {
    /// Largest accepted width in pixels.
    pub max_width: u32,
    /// Largest accepted height in pixels.
    pub max_height: u32,
    /// Largest allocation the decoder may make, in bytes.
    pub max_alloc: u64,
}

/// The default limits: 16384 x 16384 pixels, 1 GiB.
#[no_mangle]
pub extern "C" fn vq_load_limits_default() -> vq_load_limits {
    let l = LoadLimits::default();
    vq_load_limits {
        max_width: l.max_width,
        max_height: l.max_height,
        max_alloc: l.max_alloc,
    }
}

/// An owned 8-bit grayscale image (from `vq_image_load`).
pub struct vq_image {
    inner: GrayImage,
}

/// Loads a PNG, JPEG, PNM, TIFF, BMP or WebP file (the format is read from the bytes) as 8-bit
/// gray (colour converted with OpenCV's weights, 16-bit samples reduced as the docs of
/// `GrayImage::load` say). `limits` may be NULL for `vq_load_limits_default()`; a file
/// exceeding them fails with `VQ_STATUS_DECODE` before its pixels are allocated, as does a
/// truncated or undecodable file; `VQ_STATUS_IO` means the file could not be opened or read.
/// Free the image with `vq_image_free`.
#[no_mangle]
pub unsafe extern "C" fn vq_image_load(
    path: *const c_char,
    limits: *const vq_load_limits,
    out: *mut *mut vq_image,
) -> vq_status {
    guard_new(out, || {
        if path.is_null() {
            return Err(null_error("path"));
        }
        let path = CStr::from_ptr(path)
            .to_str()
            .map_err(|_| Error::invalid("`path` is not valid UTF-8"))?;
        let limits = if limits.is_null() {
            LoadLimits::default()
        } else {
            let l = &*limits;
            LoadLimits {
                max_width: l.max_width,
                max_height: l.max_height,
                max_alloc: l.max_alloc,
            }
        };
        Ok(vq_image {
            inner: GrayImage::load_with_limits(path, &limits)?,
        })
    })
}

/// A view of the image's pixels, valid until the image is freed.
#[no_mangle]
pub unsafe extern "C" fn vq_image_view(
    image: *const vq_image,
    out: *mut vq_gray_view,
) -> vq_status {
    guard(|| {
        let img = &borrow(image, "image")?.inner;
        write_out(
            out,
            vq_gray_view {
                data: img.as_bytes().as_ptr(),
                width: img.width(),
                height: img.height(),
                stride: img.width(),
            },
            "out",
        )
    })
}

/// Frees an image from `vq_image_load` (NULL is allowed).
#[no_mangle]
pub unsafe extern "C" fn vq_image_free(image: *mut vq_image) {
    if !image.is_null() {
        drop(Box::from_raw(image));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_are_checked() {
        let buf = [1u8; 64];
        let mut v = vq_gray_view {
            data: buf.as_ptr(),
            width: 8,
            height: 8,
            stride: 8,
        };
        unsafe {
            assert!(gray_view(&v, "v").is_ok());
            v.stride = 7;
            assert_eq!(
                gray_view(&v, "v").unwrap_err().kind(),
                ErrorKind::InvalidArgument
            );
            v.stride = usize::MAX;
            assert_eq!(gray_view(&v, "v").unwrap_err().kind(), ErrorKind::Overflow);
            v.stride = 8;
            v.width = 0;
            assert_eq!(
                gray_view(&v, "v").unwrap_err().kind(),
                ErrorKind::InvalidArgument
            );
            v.width = 8;
            v.data = std::ptr::null();
            assert_eq!(
                gray_view(&v, "v").unwrap_err().kind(),
                ErrorKind::NullPointer
            );
            assert_eq!(
                gray_view(std::ptr::null(), "v").unwrap_err().kind(),
                ErrorKind::NullPointer
            );
        }
    }

    #[test]
    fn load_and_convert_through_c() {
        let path = std::ffi::CString::new(format!(
            "{}/tests/data/astronaut_face_181x241.png",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap();
        let mut img = std::ptr::null_mut();
        unsafe {
            assert_eq!(
                vq_image_load(path.as_ptr(), std::ptr::null(), &mut img),
                vq_status::VQ_STATUS_OK
            );
            let mut v = std::mem::zeroed::<vq_gray_view>();
            assert_eq!(vq_image_view(img, &mut v), vq_status::VQ_STATUS_OK);
            assert_eq!((v.width, v.height), (181, 241));
            vq_image_free(img);
            let bgr = [255u8, 0, 0, 0, 0, 255];
            let mut out = [0u8; 2];
            assert_eq!(
                vq_gray_from_interleaved(
                    bgr.as_ptr(),
                    2,
                    1,
                    6,
                    VQ_CHANNELS_BGR,
                    out.as_mut_ptr(),
                    2,
                    2
                ),
                vq_status::VQ_STATUS_OK
            );
            assert_eq!(out, [29, 76]);
            assert_eq!(
                vq_gray_from_interleaved(
                    bgr.as_ptr(),
                    2,
                    1,
                    6,
                    VQ_CHANNELS_BGR,
                    out.as_mut_ptr(),
                    2,
                    1
                ),
                vq_status::VQ_STATUS_BUFFER_TOO_SMALL
            );
        }
    }

    #[test]
    fn channel_orders_are_checked() {
        let msg = || {
            unsafe { CStr::from_ptr(crate::ffi::vq_last_error_message()) }
                .to_string_lossy()
                .into_owned()
        };
        // One red pixel then one blue, with room for a fourth channel.
        let px = [255u8, 0, 0, 7, 0, 0, 255, 7];
        let expected = [
            (VQ_CHANNELS_RGB, 3, [76u8, 29]),
            (VQ_CHANNELS_BGR, 3, [29, 76]),
            (VQ_CHANNELS_RGBA, 4, [76, 29]),
            (VQ_CHANNELS_BGRA, 4, [29, 76]),
        ];
        for (order, channels, gray) in expected {
            assert_eq!(channel_order_of(order, "o").unwrap().channels(), channels);
            let src: Vec<u8> = if channels == 3 {
                [&px[0..3], &px[4..7]].concat()
            } else {
                px.to_vec()
            };
            let mut out = [0u8; 2];
            let st = unsafe {
                vq_gray_from_interleaved(
                    src.as_ptr(),
                    2,
                    1,
                    src.len(),
                    order,
                    out.as_mut_ptr(),
                    2,
                    2,
                )
            };
            assert_eq!(st, vq_status::VQ_STATUS_OK, "{order}: {}", msg());
            assert_eq!(out, gray, "order {order}");
        }
        for bad in [4u32, 99, u32::MAX] {
            let mut out = [42u8; 2];
            let st = unsafe {
                vq_gray_from_interleaved(px.as_ptr(), 2, 1, 8, bad, out.as_mut_ptr(), 2, 2)
            };
            assert_eq!(st, vq_status::VQ_STATUS_INVALID_ARGUMENT);
            let m = msg();
            assert!(
                m.contains(&format!("`order` is {bad}")) && m.contains("vq_channel_order"),
                "{m}"
            );
            assert_eq!(out, [42, 42], "nothing written");
            // Checked before the pointers: a bad order with NULL data is still that error.
            let st = unsafe {
                vq_gray_from_interleaved(std::ptr::null(), 2, 1, 8, bad, out.as_mut_ptr(), 2, 2)
            };
            assert_eq!(st, vq_status::VQ_STATUS_INVALID_ARGUMENT);
        }
    }
}
