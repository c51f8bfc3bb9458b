//! JPEG files, decoded by libjpeg as OpenCV 4.6's `cv::imread` decodes them.
//!
//! OpenCV's JPEG decoder (`grfmt_jpeg.cpp`) hands the file to libjpeg (libjpeg-turbo on Debian)
//! with the library's defaults, the accurate integer inverse DCT (`JDCT_ISLOW`) and "fancy"
//! (triangular) chroma upsampling, and asks for RGB (BGR) output, or for CMYK when the frame
//! has four components, which it converts with `icvCvt_CMYK2BGR_8u_C4C3R`. This module does the
//! same through `jpeg.c` over the libjpeg of `mozjpeg-sys` (MozJPEG 4, whose decoder is
//! libjpeg-turbo 2.1's C code, bit-exact with its SIMD paths), so the gray image is
//! `cvtColor(imread(path), COLOR_BGR2GRAY)` to the last bit:
//! * one component (gray JPEG): libjpeg's gray output, as `IMREAD_GRAYSCALE` (the same values
//!   `cvtColor` gives back from the replicated BGR of `IMREAD_COLOR`);
//! * three components (YCbCr or RGB): libjpeg's RGB, then OpenCV's gray weights;
//! * four components (CMYK, YCCK): libjpeg's CMYK, then OpenCV's conversion to BGR
//!   (`c' = k - ((255 - c) k >> 8)`, Adobe's inverted CMYK taken as it is, as OpenCV does), then
//!   the gray weights.
//!
//! Strict mode (the default) also makes libjpeg's warnings fatal (corrupt entropy-coded data,
//! a premature end), after the container checks of `check.rs`; lenient mode decodes on as
//! libjpeg and OpenCV do. libjpeg's own memory is bounded by the decoding limit `max_alloc`,
//! and a progressive file by `max_scans`.

use super::convert::{gray_from_interleaved, gray_of, ChannelOrder};
use super::{GrayImage, LoadOptions};
use crate::error::{checked_mul, Error, ErrorKind, Result};
use std::os::raw::{c_char, c_int, c_uint, c_ulong};

// The libjpeg the shim calls (linked statically by mozjpeg-sys).
use mozjpeg_sys as _;

/// libjpeg's `JMSG_LENGTH_MAX`.
const JMSG_LENGTH_MAX: usize = 200;

/// `vq_jpeg_shim_info` of jpeg.c.
#[repr(C)]
struct ShimInfo {
    width: c_uint,
    height: c_uint,
    components: c_int,
    color_space: c_int,
    progressive: c_int,
    warnings: c_uint,
    scans: c_uint,
    error_code: c_int,
    message: [c_char; JMSG_LENGTH_MAX + 96],
}

/// `error_code` of a failure outside libjpeg's memory limit (`VQ_JPEG_MEMORY`).
const SHIM_MEMORY: c_int = -2;

extern "C" {
    fn vq_jpeg_shim_decode(
        data: *const u8,
        len: usize,
        out_components: c_int,
        out: *mut u8,
        out_len: usize,
        strict: c_int,
        max_scans: c_ulong,
        max_memory: c_ulong,
        info: *mut ShimInfo,
    ) -> c_int;
    fn vq_jpeg_shim_info_size() -> usize;
}

impl ShimInfo {
    fn new() -> Self {
        ShimInfo {
            width: 0,
            height: 0,
            components: 0,
            color_space: 0,
            progressive: 0,
            warnings: 0,
            scans: 0,
            error_code: 0,
            message: [0; JMSG_LENGTH_MAX + 96],
        }
    }

    fn message(&self) -> String {
        let bytes: Vec<u8> = self
            .message
            .iter()
            .take_while(|&&c| c != 0)
            .map(|&c| c as u8)
            .collect();
        String::from_utf8_lossy(&bytes).into_owned()
    }
}

/// The frame of a JPEG file, from its header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Header {
    pub width: u32,
    pub height: u32,
    /// Components of the frame (1 gray, 3 colour, 4 CMYK/YCCK).
    pub components: u32,
    pub progressive: bool,
}

/// Runs the shim: the header only when `out` is `None`.
fn run(
    bytes: &[u8],
    label: &str,
    options: &LoadOptions,
    out: Option<(&mut [u8], c_int)>,
) -> Result<ShimInfo> {
    assert_eq!(
        // SAFETY: a pure function of the C compiler's layout.
        unsafe { vq_jpeg_shim_info_size() },
        std::mem::size_of::<ShimInfo>(),
        "jpeg.c and jpeg.rs disagree on vq_jpeg_shim_info"
    );
    let mut info = ShimInfo::new();
    let (ptr, len, layout) = match out {
        Some((buf, layout)) => (buf.as_mut_ptr(), buf.len(), layout),
        None => (std::ptr::null_mut(), 0, 0),
    };
    // SAFETY: `bytes` and the output buffer are valid for their lengths for the call; the shim
    // writes at most `len` bytes to `ptr`, and fills `info`.
    let status = unsafe {
        vq_jpeg_shim_decode(
            bytes.as_ptr(),
            bytes.len(),
            layout,
            ptr,
            len,
            c_int::from(!options.lenient),
            c_ulong::from(options.max_scans),
            c_ulong::try_from(options.limits.max_alloc).unwrap_or(c_ulong::MAX),
            &mut info,
        )
    };
    if status == 0 {
        return Ok(info);
    }
    let what = if info.error_code == SHIM_MEMORY {
        format!(
            "{label}: {} ({} bytes)",
            info.message(),
            options.limits.max_alloc
        )
    } else {
        format!("{label}: cannot decode JPEG: {}", info.message())
    };
    Err(Error::new(ErrorKind::Decode, what))
}

/// The frame's size and components (the header only).
pub(super) fn header(bytes: &[u8], label: &str, options: &LoadOptions) -> Result<Header> {
    let info = run(bytes, label, options, None)?;
    Ok(Header {
        width: info.width,
        height: info.height,
        components: info.components.max(0) as u32,
        progressive: info.progressive != 0,
    })
}

/// Decodes a JPEG file whose header is `h` (checked against the limits by the caller) to the
/// gray pixels of `cvtColor(imread(path), COLOR_BGR2GRAY)`.
pub(super) fn decode(
    bytes: &[u8],
    label: &str,
    options: &LoadOptions,
    h: &Header,
) -> Result<GrayImage> {
    let (w, ht) = (h.width as usize, h.height as usize);
    let layout: usize = match h.components {
        1 => 1,
        4 => 4,
        _ => 3,
    };
    let len = checked_mul(
        checked_mul(w, ht, "JPEG width * height")?,
        layout,
        "JPEG pixels * components",
    )?;
    let mut buf = crate::limits::try_vec(len, 0u8, "decoded JPEG")?;
    run(bytes, label, options, Some((&mut buf, layout as c_int)))?;
    match layout {
        1 => GrayImage::from_vec(buf, w, ht),
        3 => gray_from_interleaved(&buf, w, ht, w * 3, ChannelOrder::Rgb),
        _ => {
            let mut gray = crate::limits::try_vec(w * ht, 0u8, "gray image")?;
            for (g, p) in gray.iter_mut().zip(buf.chunks_exact(4)) {
                let (r, gr, b) = cmyk_to_rgb(p[0], p[1], p[2], p[3]);
                *g = gray_of(r, gr, b);
            }
            drop(buf);
            GrayImage::from_vec(gray, w, ht)
        }
    }
}

/// OpenCV's `icvCvt_CMYK2BGR_8u_C4C3R` (libjpeg's CMYK as it comes, Adobe's inverted values
/// included): `x' = k - ((255 - x) k >> 8)` for x = c, m, y giving red, green, blue.
#[inline]
pub(super) fn cmyk_to_rgb(c: u8, m: u8, y: u8, k: u8) -> (u8, u8, u8) {
    let k = k as i32;
    let f = |x: u8| (k - (((255 - x as i32) * k) >> 8)) as u8;
    (f(c), f(m), f(y))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cmyk_follows_opencv() {
        // k = 255: nearly the channel itself (255 - (245 * 255 >> 8) = 11); k = 0: black.
        assert_eq!(cmyk_to_rgb(10, 128, 255, 255), (11, 129, 255));
        assert_eq!(cmyk_to_rgb(10, 128, 255, 0), (0, 0, 0));
        // 200 - ((255 - 100) * 200 >> 8) = 200 - 121 = 79.
        assert_eq!(cmyk_to_rgb(100, 255, 0, 200), (79, 200, 1));
    }

    #[test]
    fn garbage_and_truncation_are_decode_errors() {
        let o = LoadOptions::default();
        let e = header(b"\xff\xd8\xff\xe0garbage", "x", &o).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Decode, "{e}");
        assert!(e.message().contains("cannot decode JPEG"), "{e}");
        let e = header(b"", "x", &o).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Decode, "{e}");
    }
}
