//! C API of the image stage: borrowed gray views, colour conversion, file loading.

use super::{borrow, check_out, guard, guard_new, null_error, vq_status, write_out};
use crate::error::{Error, ErrorKind, Result};
use crate::image::{gray_rows_into, ChannelOrder, GrayImage, GrayView, LoadLimits, LoadOptions};
use crate::limits::Limits;
use std::ffi::{c_char, CStr};

/// A borrowed 8-bit grayscale image: `height` rows of `width` bytes, row `y` starting at
/// `data + y * stride`. A `cv::Mat` of type `CV_8UC1`, or an ROI of one, is described without a
/// copy by `{ m.data, m.cols, m.rows, m.step }`. Only the view's pixels are read: on an ROI
/// every function behaves as OpenCV does on `roi.clone()`, whereas OpenCV's filters
/// (`cornerHarris`, `goodFeaturesToTrack`, `Canny`) on the ROI itself read the parent's pixels
/// beyond it for their borders.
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

/// The library-wide resource limits (`vq_set_limits`): every call that takes an image or a
/// count estimates the memory it needs before allocating and fails with
/// `VQ_STATUS_LIMIT_EXCEEDED` (the message names the limit) above them. Grows at its end:
/// set `struct_size = sizeof(vq_limits)` (`vq_limits_default()` does).
///
/// The estimates: the study 128 bytes per pixel (so the default 2 GiB admit the default
/// `max_pixels`, 4096 x 4096), SSIM 96, a Lloyd density 32, the corner and Canny detectors 48,
/// the keypoint detector 32, a tessellation 1024 bytes per site; the decoders check
/// `max_pixels` from the file's header, before decoding.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct vq_limits {
    /// `sizeof(vq_limits)` of the caller's header.
    pub struct_size: usize,
    /// Largest image in pixels (`width * height`) any call accepts, 1 to `UINT64_MAX` (no
    /// limit). Default 16777216 (4096^2).
    pub max_pixels: u64,
    /// Largest estimated memory of one call in bytes, 1 to `UINT64_MAX` (no limit). Default
    /// 2147483648 (2 GiB).
    pub max_memory: u64,
}

/// The size of the first version of `vq_limits`.
const LIMITS_V1_SIZE: usize = std::mem::size_of::<vq_limits>();

/// The default limits (16777216 pixels, 2 GiB), with `struct_size = sizeof(vq_limits)`.
#[no_mangle]
pub extern "C" fn vq_limits_default() -> vq_limits {
    let l = Limits::default();
    vq_limits {
        struct_size: std::mem::size_of::<vq_limits>(),
        max_pixels: l.max_pixels,
        max_memory: l.max_memory,
    }
}

fn check_struct_size(size: usize, first: usize, ours: usize, what: &str) -> Result<()> {
    if size < first || size > ours {
        return Err(Error::invalid(format!(
            "`{what}->struct_size` is {size}, expected {first} to {ours} (set it to \
             sizeof({what}) or start from its _default() function)"
        )));
    }
    Ok(())
}

/// Sets the library-wide limits, for every thread (calls already running keep theirs).
/// Errors: NULL `limits`; a bad `struct_size` or a zero limit (`VQ_STATUS_INVALID_ARGUMENT`).
#[no_mangle]
pub unsafe extern "C" fn vq_set_limits(limits: *const vq_limits) -> vq_status {
    guard(|| {
        let l = borrow(limits, "limits")?;
        check_struct_size(
            l.struct_size,
            LIMITS_V1_SIZE,
            std::mem::size_of::<vq_limits>(),
            "vq_limits",
        )?;
        crate::limits::set_limits(Limits {
            max_pixels: l.max_pixels,
            max_memory: l.max_memory,
        })
    })
}

/// Reads the limits in force into `*out`, whose `struct_size` the caller sets (the fields of
/// that version are written). Errors: NULL `out`, a bad `struct_size`.
#[no_mangle]
pub unsafe extern "C" fn vq_get_limits(out: *mut vq_limits) -> vq_status {
    guard(|| {
        check_out(out, "out")?;
        check_struct_size(
            (*out).struct_size,
            LIMITS_V1_SIZE,
            std::mem::size_of::<vq_limits>(),
            "vq_limits",
        )?;
        let l = crate::limits::limits();
        (*out).max_pixels = l.max_pixels;
        (*out).max_memory = l.max_memory;
        Ok(())
    })
}

/// Options of `vq_image_load_with_options` and `vq_image_decode`. Grows at its end: start
/// from `vq_load_options_default()`, which sets `struct_size = sizeof(vq_load_options)`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct vq_load_options {
    /// `sizeof(vq_load_options)` of the caller's header.
    pub struct_size: usize,
    /// The decoder's limits (default `vq_load_limits_default()`).
    pub limits: vq_load_limits,
    /// Largest file read, in bytes (default 1 GiB); a larger one is `VQ_STATUS_DECODE` before
    /// it is read.
    pub max_file_size: u64,
    /// `false` (the default): strict decoding, a truncated or inconsistent file is
    /// `VQ_STATUS_DECODE` with a message saying what is wrong (a JPEG without its end marker or
    /// with less entropy-coded data than its frame needs, a PNG CRC or Adler-32 error, a PNG
    /// without IEND, a PNM sample above maxval). `true`: lenient, as the decoders are on their
    /// own (missing JPEG rows filled with gray, CRCs and Adler-32 unchecked, samples clamped). Metadata (ICC profiles,
    /// text chunks) is skipped unread in both modes. Strict mode also makes libjpeg's warnings
    /// (corrupt entropy-coded data) errors.
    pub lenient: bool,
    /// `false` (the default): a JPEG file's EXIF orientation is applied, as `cv::imread`
    /// applies it; `true`: the pixels are kept in stored order (OpenCV's
    /// `IMREAD_IGNORE_ORIENTATION`). Read only when `struct_size` covers `max_scans` (a caller
    /// built with an older header gets the default).
    pub ignore_orientation: bool,
    /// Largest number of scans of a progressive JPEG (default 500); a file with more is
    /// `VQ_STATUS_DECODE`. Read when `struct_size` covers it.
    pub max_scans: u64,
}

/// `sizeof(vq_load_options)` of the first layout (up to `lenient`).
const LOAD_OPTIONS_V1_SIZE: usize = (std::mem::offset_of!(vq_load_options, lenient) + 1)
    .next_multiple_of(std::mem::align_of::<vq_load_options>());
/// The size that covers `ignore_orientation` and `max_scans`.
const LOAD_OPTIONS_V2_SIZE: usize =
    std::mem::offset_of!(vq_load_options, max_scans) + std::mem::size_of::<u64>();

/// The default load options (default limits, 1 GiB files, strict), with `struct_size` set.
#[no_mangle]
pub extern "C" fn vq_load_options_default() -> vq_load_options {
    let o = LoadOptions::default();
    vq_load_options {
        struct_size: std::mem::size_of::<vq_load_options>(),
        limits: vq_load_limits_default(),
        max_file_size: o.max_file_size,
        lenient: o.lenient,
        ignore_orientation: o.ignore_orientation,
        max_scans: u64::from(o.max_scans),
    }
}

unsafe fn load_options_of(options: *const vq_load_options) -> Result<LoadOptions> {
    if options.is_null() {
        return Ok(LoadOptions::default());
    }
    check_struct_size(
        (*options).struct_size,
        LOAD_OPTIONS_V1_SIZE,
        std::mem::size_of::<vq_load_options>(),
        "vq_load_options",
    )?;
    let o = &*options;
    let mut out = LoadOptions {
        limits: limits_of(&o.limits),
        max_file_size: o.max_file_size,
        lenient: o.lenient,
        ..LoadOptions::default()
    };
    // Fields of the second layout only when the caller's struct has them (the first layout's
    // padding may hold anything).
    if o.struct_size >= LOAD_OPTIONS_V2_SIZE {
        out.ignore_orientation = o.ignore_orientation;
        if o.max_scans == 0 || o.max_scans > u64::from(u32::MAX) {
            return Err(Error::invalid(format!(
                "`vq_load_options->max_scans` is {}, must be 1 to {}",
                o.max_scans,
                u32::MAX
            )));
        }
        out.max_scans = o.max_scans as u32;
    }
    Ok(out)
}

fn limits_of(l: &vq_load_limits) -> LoadLimits {
    LoadLimits {
        max_width: l.max_width,
        max_height: l.max_height,
        max_alloc: l.max_alloc,
    }
}

/// A path from C: bytes on Unix (any non-NUL bytes, UTF-8 or not), UTF-8 elsewhere.
unsafe fn path_of(path: *const c_char) -> Result<std::path::PathBuf> {
    if path.is_null() {
        return Err(null_error("path"));
    }
    let bytes = CStr::from_ptr(path).to_bytes();
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        Ok(std::ffi::OsStr::from_bytes(bytes).into())
    }
    #[cfg(not(unix))]
    {
        std::str::from_utf8(bytes)
            .map(Into::into)
            .map_err(|_| Error::invalid("`path` is not valid UTF-8"))
    }
}

/// An owned 8-bit grayscale image (from `vq_image_load`).
pub struct vq_image {
    inner: GrayImage,
}

/// Loads a PNG, JPEG, PNM, TIFF, BMP or WebP file (the format is read from the bytes) as 8-bit
/// gray: the pixels OpenCV 4.6 gives, `cvtColor(imread(path), COLOR_BGR2GRAY)` (for gray files
/// the same as `imread(path, IMREAD_GRAYSCALE)`), bit for bit for JPEG (libjpeg-turbo's
/// decoder, EXIF orientation applied), PNG (16-bit samples reduced to their high byte), PBM,
/// PGM and PPM (OpenCV's conventions: binary samples not scaled to maxval), and lossless 8-bit
/// TIFF, BMP and WebP; lossy WebP and 16-bit TIFF may differ. `limits` may be NULL for `vq_load_limits_default()`; a file
/// exceeding them fails with `VQ_STATUS_DECODE` before its pixels are allocated, as does a
/// truncated or undecodable file (strict decoding: see `vq_load_options`); `VQ_STATUS_IO`
/// means the file could not be opened or read, or is not a regular file (a FIFO or a device is
/// refused without blocking). `VQ_STATUS_LIMIT_EXCEEDED`: the image has more pixels than the
/// library-wide `max_pixels` (`vq_set_limits`). On Unix the path is any bytes (UTF-8 or not).
/// Free the image with `vq_image_free`.
#[no_mangle]
pub unsafe extern "C" fn vq_image_load(
    path: *const c_char,
    limits: *const vq_load_limits,
    out: *mut *mut vq_image,
) -> vq_status {
    guard_new(out, || {
        let path = path_of(path)?;
        let limits = if limits.is_null() {
            LoadLimits::default()
        } else {
            limits_of(&*limits)
        };
        Ok(vq_image {
            inner: GrayImage::load_with_limits(path, &limits)?,
        })
    })
}

/// `vq_image_load` with `vq_load_options` (NULL: `vq_load_options_default()`): the limits,
/// the largest file read and strict or lenient decoding. Errors as `vq_image_load`, and a bad
/// `options->struct_size` (`VQ_STATUS_INVALID_ARGUMENT`).
#[no_mangle]
pub unsafe extern "C" fn vq_image_load_with_options(
    path: *const c_char,
    options: *const vq_load_options,
    out: *mut *mut vq_image,
) -> vq_status {
    guard_new(out, || {
        let path = path_of(path)?;
        let options = load_options_of(options)?;
        Ok(vq_image {
            inner: GrayImage::load_with_options(path, &options)?,
        })
    })
}

/// Decodes an image file held in memory (`len` bytes at `data`) as `vq_image_load` does a
/// file, with `options` (NULL: the defaults). Every failure of the bytes is
/// `VQ_STATUS_DECODE`; `VQ_STATUS_LIMIT_EXCEEDED` and `VQ_STATUS_OUT_OF_MEMORY` as for a file.
#[no_mangle]
pub unsafe extern "C" fn vq_image_decode(
    data: *const u8,
    len: usize,
    options: *const vq_load_options,
    out: *mut *mut vq_image,
) -> vq_status {
    guard_new(out, || {
        let bytes = super::borrow_slice(data, len, "data")?;
        let options = load_options_of(options)?;
        if bytes.len() as u64 > options.max_file_size {
            return Err(Error::new(
                ErrorKind::Decode,
                format!(
                    "{len} bytes, above the decoding limit max_file_size = {}",
                    options.max_file_size
                ),
            ));
        }
        Ok(vq_image {
            inner: GrayImage::decode_with_options(bytes, &options)?,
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
