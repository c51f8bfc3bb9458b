//! 8-bit grayscale images: borrowed views, owned images, colour conversion and file loading.
//!
//! * [`GrayView`] borrows rows of bytes with a stride, so a `cv::Mat` or an ROI of one (whose
//!   `step` exceeds its width) is read in place, without a copy. Every algorithm reads only
//!   the view's own pixels: on an ROI it behaves as OpenCV does on `roi.clone()`, not as
//!   OpenCV's filters do on the ROI itself (those read the parent's pixels beyond the ROI for
//!   their borders).
//! * [`GrayImage`] owns a contiguous buffer; [`FloatImage`] holds float32 response maps.
//! * [`gray_from_interleaved`] converts 8-bit RGB/BGR/RGBA/BGRA to gray exactly as OpenCV's
//!   `cvtColor(..., COLOR_BGR2GRAY)` does (OpenCV 4): fixed point with 15 fractional bits,
//!   weights R 9798, G 19235, B 3735 (summing to 2^15), rounded half up (`convert.rs`).
//! * [`GrayImage::load`] and [`GrayImage::decode`] read PNG, JPEG, PNM (PBM, PGM, PPM, PAM),
//!   TIFF, BMP and WebP files with decoding limits ([`LoadLimits`]), so that a tiny file
//!   declaring a huge size fails quickly with an [`ErrorKind::Decode`] error. The format is
//!   recognised from the file's first bytes (`decode.rs`). The goal is the gray image an
//!   OpenCV 4.6 pipeline gets from the same file, `cvtColor(imread(path), COLOR_BGR2GRAY)`
//!   (the same as `imread(path, IMREAD_GRAYSCALE)` for gray files):
//!   - JPEG through libjpeg (`jpeg.rs`: libjpeg-turbo's decoder, as OpenCV's), EXIF
//!     orientation applied as `imread` applies it (`orientation.rs`): bit-exact;
//!   - PBM, PGM, PPM with OpenCV's conventions (`pnm.rs`: binary samples not scaled to maxval,
//!     16-bit samples reduced to their high byte): bit-exact;
//!   - PNG: 8-bit samples as they are, 16-bit ones reduced to their high byte (libpng's
//!     `png_set_strip_16`, which OpenCV asks for), palettes expanded, alpha ignored: bit-exact;
//!   - TIFF, BMP, WebP and PAM through the `image` crate's decoders, 16-bit samples reduced to
//!     their high byte: lossless 8-bit files match OpenCV; lossy WebP (libwebp in OpenCV,
//!     image-webp here) and 16-bit TIFF need not;
//!   - colour converted with OpenCV's weights, alpha ignored; gray stored as colour comes back
//!     unchanged, since the weights sum to 2^15;
//!   - a multi-page TIFF or an animated WebP gives its first image.

use crate::error::{checked_mul, Error, ErrorKind, Result};
use std::path::Path;

mod check;
mod convert;
mod decode;
mod jpeg;
mod orientation;
mod png;
mod pnm;

pub(crate) use convert::gray_rows_into;
pub use convert::{gray_from_interleaved, gray_of, ChannelOrder};
use decode::{decode_impl, read_regular_file};
pub use decode::{read_image_file, LoadLimits, LoadOptions};

/// A borrowed 8-bit single-channel image: `height` rows of `width` bytes, row `y` starting at
/// byte `y * stride` of `data`.
#[derive(Debug, Clone, Copy)]
pub struct GrayView<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a> GrayView<'a> {
    /// A view of `data`. Fails when a size is zero, when `stride < width`, when `stride * height`
    /// overflows, or when `data` is shorter than `stride * (height - 1) + width` bytes.
    pub fn new(data: &'a [u8], width: usize, height: usize, stride: usize) -> Result<Self> {
        if width == 0 || height == 0 {
            return Err(Error::invalid(format!(
                "image size {width} x {height}: width and height must be positive"
            )));
        }
        if stride < width {
            return Err(Error::invalid(format!(
                "image stride {stride} is smaller than its width {width}"
            )));
        }
        checked_mul(stride, height, "image stride * height")?;
        let needed = stride * (height - 1) + width;
        if data.len() < needed {
            return Err(Error::new(
                ErrorKind::BufferTooSmall,
                format!(
                    "image buffer has {} bytes, a {width} x {height} image with stride {stride} needs {needed}",
                    data.len()
                ),
            ));
        }
        Ok(GrayView {
            data,
            width,
            height,
            stride,
        })
    }

    /// A view of a contiguous buffer (`stride == width`).
    pub fn contiguous(data: &'a [u8], width: usize, height: usize) -> Result<Self> {
        Self::new(data, width, height, width)
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Distance between the starts of two consecutive rows, in bytes.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// Row `y` (`width` bytes). Panics when `y >= height`.
    #[inline]
    pub fn row(&self, y: usize) -> &'a [u8] {
        assert!(y < self.height, "row {y} out of range");
        &self.data[y * self.stride..y * self.stride + self.width]
    }

    /// The pixel in column `x`, row `y`.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> u8 {
        self.row(y)[x]
    }

    /// A sub-rectangle (an ROI) of this view, without copying.
    pub fn roi(&self, x: usize, y: usize, width: usize, height: usize) -> Result<GrayView<'a>> {
        if x.checked_add(width).is_none_or(|e| e > self.width)
            || y.checked_add(height).is_none_or(|e| e > self.height)
        {
            return Err(Error::invalid(format!(
                "ROI {width} x {height} at ({x}, {y}) exceeds the {} x {} image",
                self.width, self.height
            )));
        }
        if width == 0 || height == 0 {
            return Err(Error::invalid("ROI width and height must be positive"));
        }
        let start = y * self.stride + x;
        GrayView::new(&self.data[start..], width, height, self.stride)
    }

    /// A contiguous copy.
    pub fn to_image(&self) -> GrayImage {
        self.try_to_image()
            .unwrap_or_else(|_| std::alloc::handle_alloc_error(std::alloc::Layout::new::<u8>()))
    }

    /// A contiguous copy, or [`ErrorKind::OutOfMemory`] when it cannot be allocated.
    pub fn try_to_image(&self) -> Result<GrayImage> {
        let mut data = crate::limits::try_with_capacity(self.width * self.height, "image copy")?;
        for y in 0..self.height {
            data.extend_from_slice(self.row(y));
        }
        Ok(GrayImage {
            data,
            width: self.width,
            height: self.height,
        })
    }
}

/// An owned, contiguous 8-bit grayscale image.
#[derive(Clone, PartialEq, Eq)]
pub struct GrayImage {
    data: Vec<u8>,
    width: usize,
    height: usize,
}

/// The size and the first pixels, not the whole buffer (a failing test or a log line must not
/// print 16 million numbers).
fn debug_pixels<T: std::fmt::Debug>(
    f: &mut std::fmt::Formatter<'_>,
    name: &str,
    data: &[T],
    width: usize,
    height: usize,
) -> std::fmt::Result {
    const SHOWN: usize = 16;
    let head = &data[..data.len().min(SHOWN)];
    let more = if data.len() > SHOWN { ", ..." } else { "" };
    write!(
        f,
        "{name} {{ width: {width}, height: {height}, data: {head:?}{more} }}"
    )
}

impl std::fmt::Debug for GrayImage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        debug_pixels(f, "GrayImage", &self.data, self.width, self.height)
    }
}

impl GrayImage {
    /// An image from a contiguous row-major buffer of exactly `width * height` bytes.
    pub fn from_vec(data: Vec<u8>, width: usize, height: usize) -> Result<Self> {
        if width == 0 || height == 0 {
            return Err(Error::invalid(format!(
                "image size {width} x {height}: width and height must be positive"
            )));
        }
        let n = checked_mul(width, height, "image width * height")?;
        if data.len() != n {
            return Err(Error::invalid(format!(
                "image buffer has {} bytes, expected {width} * {height} = {n}",
                data.len()
            )));
        }
        Ok(GrayImage {
            data,
            width,
            height,
        })
    }

    /// A `width x height` image filled with `value`.
    pub fn filled(width: usize, height: usize, value: u8) -> Result<Self> {
        let n = checked_mul(width, height, "image width * height")?;
        Self::from_vec(crate::limits::try_vec(n, value, "image")?, width, height)
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The pixels, row-major, `width * height` bytes.
    pub fn as_bytes(&self) -> &[u8] {
        &self.data
    }

    /// Mutable pixels.
    pub fn as_bytes_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }

    /// The pixels, consuming the image.
    pub fn into_vec(self) -> Vec<u8> {
        self.data
    }

    /// A borrowed view of the whole image.
    pub fn view(&self) -> GrayView<'_> {
        GrayView {
            data: &self.data,
            width: self.width,
            height: self.height,
            stride: self.width,
        }
    }

    /// Loads a PNG, JPEG, PNM, TIFF, BMP or WebP file as 8-bit gray with the default
    /// [`LoadOptions`] (strict decoding, default [`LoadLimits`]; see the
    /// [module documentation](self) for the conversions).
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        Self::load_with_options(path, &LoadOptions::default())
    }

    /// Loads a PNG, JPEG, PNM, TIFF, BMP or WebP file as 8-bit gray, its format recognised from
    /// its first bytes, with strict decoding ([`LoadOptions`] with these `limits`). Gray files
    /// are taken as they are (16-bit samples reduced to their high byte, as OpenCV does);
    /// colour files are converted with [`gray_from_interleaved`] (OpenCV's weights, alpha
    /// ignored). Files exceeding `limits` fail with [`ErrorKind::Decode`] before their pixels
    /// are allocated; a file that cannot be opened or read, or that is not a regular file (a
    /// FIFO, a device), fails with [`ErrorKind::Io`], one that is not a valid image (truncated
    /// or inconsistent ones included) with [`ErrorKind::Decode`].
    pub fn load_with_limits(path: impl AsRef<Path>, limits: &LoadLimits) -> Result<Self> {
        Self::load_with_options(
            path,
            &LoadOptions {
                limits: *limits,
                ..LoadOptions::default()
            },
        )
    }

    /// Loads an image file with explicit [`LoadOptions`] (limits, strict or lenient decoding).
    /// The path is refused before it is opened for reading when it is not a regular file (it
    /// is opened non-blocking and checked with `fstat`, so a FIFO never blocks), and a file
    /// larger than `options.max_file_size` is refused before it is read.
    pub fn load_with_options(path: impl AsRef<Path>, options: &LoadOptions) -> Result<Self> {
        let path = path.as_ref();
        let bytes = read_regular_file(path, options.max_file_size)?;
        decode_impl(&bytes, &path.display().to_string(), options)
    }

    /// Decodes an in-memory PNG, JPEG, PNM, TIFF, BMP or WebP file as 8-bit gray, as
    /// [`GrayImage::load`] does a file (the format is recognised from the bytes; default
    /// [`LoadOptions`]; every failure is [`ErrorKind::Decode`], or
    /// [`ErrorKind::LimitExceeded`] / [`ErrorKind::OutOfMemory`] for the budget).
    pub fn decode(bytes: &[u8]) -> Result<Self> {
        Self::decode_with_options(bytes, &LoadOptions::default())
    }

    /// [`GrayImage::decode`] with explicit [`LoadOptions`].
    pub fn decode_with_options(bytes: &[u8], options: &LoadOptions) -> Result<Self> {
        decode_impl(bytes, "<memory>", options).map_err(|e| match e.kind() {
            // In memory there is no I/O to fail: every error is the bytes'.
            ErrorKind::Io => Error::new(ErrorKind::Decode, e.message()),
            _ => e,
        })
    }
}

/// An owned float32 map (corner responses), row-major and contiguous.
#[derive(Clone, PartialEq)]
pub struct FloatImage {
    data: Vec<f32>,
    width: usize,
    height: usize,
}

impl std::fmt::Debug for FloatImage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        debug_pixels(f, "FloatImage", &self.data, self.width, self.height)
    }
}

impl FloatImage {
    /// A zero map.
    pub fn zeros(width: usize, height: usize) -> Result<Self> {
        let n = checked_mul(width, height, "map width * height")?;
        Ok(FloatImage {
            data: crate::limits::try_vec(n, 0.0, "float map")?,
            width,
            height,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The values, row-major.
    pub fn as_slice(&self) -> &[f32] {
        &self.data
    }

    /// Mutable values.
    pub fn as_mut_slice(&mut self) -> &mut [f32] {
        &mut self.data
    }

    /// The value at column `x`, row `y`.
    pub fn get(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn view_rejects_bad_sizes() {
        let buf = [0u8; 100];
        assert_eq!(
            GrayView::new(&buf, 0, 5, 10).unwrap_err().kind(),
            ErrorKind::InvalidArgument
        );
        assert_eq!(
            GrayView::new(&buf, 5, 0, 10).unwrap_err().kind(),
            ErrorKind::InvalidArgument
        );
        let e = GrayView::new(&buf, 10, 5, 9).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InvalidArgument);
        assert!(e.message().contains("stride"), "{e}");
        assert_eq!(
            GrayView::new(&buf, 2, usize::MAX / 2, 3)
                .unwrap_err()
                .kind(),
            ErrorKind::Overflow
        );
        assert_eq!(
            GrayView::new(&buf, 10, 11, 10).unwrap_err().kind(),
            ErrorKind::BufferTooSmall
        );
        // The last row need not be padded to the stride (an ROI at the end of a buffer).
        let v = GrayView::new(&buf, 4, 10, 10).unwrap();
        assert_eq!(v.row(9).len(), 4);
        let v = GrayView::new(&buf[..94], 4, 10, 10).unwrap();
        assert_eq!(v.height(), 10);
        assert!(GrayView::new(&buf[..93], 4, 10, 10).is_err());
    }

    #[test]
    fn roi_reads_in_place() {
        let buf: Vec<u8> = (0..100).collect();
        let v = GrayView::contiguous(&buf, 10, 10).unwrap();
        let r = v.roi(2, 3, 4, 5).unwrap();
        assert_eq!(r.stride(), 10);
        assert_eq!(r.get(0, 0), 32);
        assert_eq!(r.get(3, 4), 75);
        assert!(v.roi(8, 0, 3, 1).is_err());
        assert_eq!(r.to_image().as_bytes()[..4], [32, 33, 34, 35]);
    }
}
