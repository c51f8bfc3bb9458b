//! 8-bit grayscale images: borrowed views, owned images, colour conversion and file loading.
//!
//! * [`GrayView`] borrows rows of bytes with a stride, so a `cv::Mat` or an ROI of one (whose
//!   `step` exceeds its width) is read in place, without a copy.
//! * [`GrayImage`] owns a contiguous buffer; [`FloatImage`] holds float32 response maps.
//! * [`gray_from_interleaved`] converts 8-bit RGB/BGR/RGBA/BGRA to gray exactly as OpenCV's
//!   `cvtColor(..., COLOR_BGR2GRAY)` does (OpenCV 4): fixed point with 15 fractional bits,
//!   weights R 9798, G 19235, B 3735 (summing to 2^15), rounded half up.
//! * [`GrayImage::load`] and [`GrayImage::decode`] read PNG, JPEG, PNM (PBM, PGM, PPM, PAM),
//!   TIFF, BMP and WebP (lossy and lossless) files with decoding limits ([`LoadLimits`]), so that
//!   a tiny file declaring a huge size fails quickly with an [`ErrorKind::Decode`] error. The
//!   format is recognised from the file's first bytes (the extension is only a fallback), and:
//!   - gray files are taken as they are; 16-bit samples (PNG, PNM, TIFF) are rounded to 8 bits,
//!     `round(v * 255 / 65535)`;
//!   - colour files (RGB, RGBA, paletted, 16-bit, CMYK TIFF as the decoder converts it to RGB)
//!     are converted with [`gray_from_interleaved`]'s OpenCV weights, alpha ignored; gray stored
//!     as colour (a paletted BMP, WebP, which is always colour) comes back unchanged, since the
//!     weights sum to 2^15;
//!   - lossy files (JPEG, lossy WebP) give the pixels of the pure-Rust decoders (zune-jpeg,
//!     image-webp), which need not match libjpeg's or libwebp's to the last bit;
//!   - a multi-page TIFF or an animated WebP gives its first image.

use crate::error::{checked_mul, Error, ErrorKind, Result};
use std::path::Path;

mod check;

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
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GrayImage {
    data: Vec<u8>,
    width: usize,
    height: usize,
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
    /// are taken as they are (16-bit samples rounded to 8 bits, `round(v * 255 / 65535)`);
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

/// Reads a whole regular file, refusing FIFOs, devices, directories and sockets before reading
/// (opened with `O_NONBLOCK`, then `fstat` on the open descriptor: no race with a rename;
/// [`ErrorKind::Io`]), and files larger than `max_size` bytes ([`ErrorKind::Decode`], before
/// reading). [`GrayImage::load_with_options`] reads its file with it; a tool that needs the
/// bytes too (to hash them) reads them with it and decodes them with
/// [`GrayImage::decode_with_options`].
pub fn read_image_file(path: impl AsRef<Path>, max_size: u64) -> Result<Vec<u8>> {
    read_regular_file(path.as_ref(), max_size)
}

fn read_regular_file(path: &Path, max_size: u64) -> Result<Vec<u8>> {
    use std::io::Read;
    let mut opts = std::fs::OpenOptions::new();
    opts.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        opts.custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY);
    }
    let file = opts.open(path).map_err(|e| {
        Error::new(
            ErrorKind::Io,
            format!("cannot open {}: {e}", path.display()),
        )
    })?;
    let meta = file.metadata().map_err(|e| {
        Error::new(
            ErrorKind::Io,
            format!("cannot stat {}: {e}", path.display()),
        )
    })?;
    if !meta.is_file() {
        let ft = meta.file_type();
        let what = if ft.is_dir() {
            "a directory"
        } else {
            "not a regular file (a FIFO, socket or device)"
        };
        return Err(Error::new(
            ErrorKind::Io,
            format!(
                "{} is {what}: only regular image files are read",
                path.display()
            ),
        ));
    }
    if meta.len() > max_size {
        return Err(Error::new(
            ErrorKind::Decode,
            format!(
                "{}: the file has {} bytes, above the decoding limit max_file_size = {max_size}",
                path.display(),
                meta.len()
            ),
        ));
    }
    let mut bytes = crate::limits::try_with_capacity::<u8>(meta.len() as usize, "image file")?;
    // `take`: a file growing while it is read stays within the limit.
    file.take(max_size.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| {
            Error::new(
                ErrorKind::Io,
                format!("cannot read {}: {e}", path.display()),
            )
        })?;
    if bytes.len() as u64 > max_size {
        return Err(Error::new(
            ErrorKind::Decode,
            format!(
                "{}: the file grew beyond the decoding limit max_file_size = {max_size} while it was read",
                path.display()
            ),
        ));
    }
    Ok(bytes)
}

/// The decoding of every entry point: the container is checked (strict mode), metadata is
/// dropped unread, the declared size is checked against the limits, then the pixels decoded.
fn decode_impl(bytes: &[u8], label: &str, options: &LoadOptions) -> Result<GrayImage> {
    let limits = &options.limits;
    let format = image::guess_format(bytes).ok();
    let cleaned;
    let bytes: &[u8] = match format {
        Some(image::ImageFormat::Png) => {
            cleaned = check::png_critical_chunks(bytes, !options.lenient)
                .map_err(|m| Error::new(ErrorKind::Decode, format!("{label}: {m}")))?;
            cleaned.as_deref().unwrap_or(bytes)
        }
        Some(image::ImageFormat::Jpeg) if !options.lenient => {
            check::check_jpeg(bytes)
                .map_err(|m| Error::new(ErrorKind::Decode, format!("{label}: {m}")))?;
            bytes
        }
        Some(image::ImageFormat::Pnm) if !options.lenient => {
            check::check_pnm(bytes)
                .map_err(|m| Error::new(ErrorKind::Decode, format!("{label}: {m}")))?;
            bytes
        }
        _ => bytes,
    };
    let make_reader = || -> Result<image::ImageReader<std::io::Cursor<&[u8]>>> {
        let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| Error::new(ErrorKind::Decode, format!("{label}: cannot read: {e}")))?;
        let mut l = image::Limits::default();
        l.max_image_width = Some(limits.max_width);
        l.max_image_height = Some(limits.max_height);
        l.max_alloc = Some(limits.max_alloc);
        reader.limits(l);
        Ok(reader)
    };
    // The declared size first (headers only): the library-wide pixel limit, before any pixel
    // is allocated.
    let (w, h) = make_reader()?
        .into_dimensions()
        .map_err(|e| decode_error(label, limits, e))?;
    if w > limits.max_width || h > limits.max_height || w as u64 * h as u64 > limits.max_alloc {
        return Err(Error::new(
            ErrorKind::Decode,
            format!(
                "{label}: the declared {w} x {h} image exceeds the decoding limits (max {} x {} \
                 pixels, {} bytes)",
                limits.max_width, limits.max_height, limits.max_alloc
            ),
        ));
    }
    crate::limits::check_pixels(w as usize, h as usize, &format!("decoding {label}"))?;
    let img = make_reader()?
        .decode()
        .map_err(|e| decode_error(label, limits, e))?;
    from_dynamic(img, label)
}

/// Gray pixels of a decoded image: gray taken as it is, colour converted with OpenCV's weights.
fn from_dynamic(img: image::DynamicImage, label: &str) -> Result<GrayImage> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w == 0 || h == 0 {
        return Err(Error::new(
            ErrorKind::Decode,
            format!("{label}: image has zero size {w} x {h}"),
        ));
    }
    use image::DynamicImage as D;
    match img {
        D::ImageLuma8(g) => GrayImage::from_vec(g.into_raw(), w, h),
        D::ImageRgb8(rgb) => gray_from_interleaved(rgb.as_raw(), w, h, w * 3, ChannelOrder::Rgb),
        D::ImageRgba8(rgba) => {
            gray_from_interleaved(rgba.as_raw(), w, h, w * 4, ChannelOrder::Rgba)
        }
        other if !other.color().has_color() => {
            GrayImage::from_vec(other.to_luma8().into_raw(), w, h)
        }
        other => {
            let rgb = other.to_rgb8();
            gray_from_interleaved(rgb.as_raw(), w, h, w * 3, ChannelOrder::Rgb)
        }
    }
}

fn decode_error(label: &str, limits: &LoadLimits, e: image::ImageError) -> Error {
    match e {
        image::ImageError::Limits(l) => Error::new(
            ErrorKind::Decode,
            format!(
                "{label}: exceeds the decoding limits (max {} x {} pixels, {} bytes): {l}",
                limits.max_width, limits.max_height, limits.max_alloc
            ),
        ),
        // A file that ends too early is a bad image, not a failing disk (the decoders report it
        // as an I/O error, "failed to fill whole buffer").
        image::ImageError::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            Error::new(
                ErrorKind::Decode,
                format!("{label}: cannot decode: truncated file ({io})"),
            )
        }
        image::ImageError::IoError(io) => Error::new(ErrorKind::Io, format!("{label}: {io}")),
        other => Error::new(
            ErrorKind::Decode,
            format!("{label}: cannot decode: {other}"),
        ),
    }
}

/// Decoding limits for [`GrayImage::load_with_limits`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoadLimits {
    /// Largest accepted width in pixels.
    pub max_width: u32,
    /// Largest accepted height in pixels.
    pub max_height: u32,
    /// Largest allocation the decoder may make, in bytes.
    pub max_alloc: u64,
}

impl Default for LoadLimits {
    /// 16384 x 16384 pixels, 1 GiB.
    fn default() -> Self {
        LoadLimits {
            max_width: 16384,
            max_height: 16384,
            max_alloc: 1 << 30,
        }
    }
}

/// How a file is decoded: the [`LoadLimits`], the largest file read, strict or lenient.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoadOptions {
    /// The decoder's size and allocation limits.
    pub limits: LoadLimits,
    /// Largest file read, in bytes (default 1 GiB); a larger one is refused before it is read.
    pub max_file_size: u64,
    /// `false` (the default): strict decoding, a truncated or inconsistent file is an
    /// [`ErrorKind::Decode`] error saying what is wrong (a JPEG without its end marker or with
    /// less entropy-coded data than its frame needs, a PNG chunk CRC error, a missing IEND,
    /// a PNM sample above its maxval). `true`: lenient, as the decoders are on their own (a
    /// truncated JPEG's missing rows filled, CRCs not checked, samples clamped).
    pub lenient: bool,
}

impl Default for LoadOptions {
    /// Default limits, 1 GiB files, strict.
    fn default() -> Self {
        LoadOptions {
            limits: LoadLimits::default(),
            max_file_size: 1 << 30,
            lenient: false,
        }
    }
}

/// Channel layout of an interleaved 8-bit colour buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelOrder {
    /// Red, green, blue.
    Rgb,
    /// Blue, green, red (OpenCV's default).
    Bgr,
    /// Red, green, blue, alpha (alpha ignored).
    Rgba,
    /// Blue, green, red, alpha (alpha ignored).
    Bgra,
}

impl ChannelOrder {
    /// Bytes per pixel.
    pub fn channels(self) -> usize {
        match self {
            ChannelOrder::Rgb | ChannelOrder::Bgr => 3,
            ChannelOrder::Rgba | ChannelOrder::Bgra => 4,
        }
    }

    fn red_first(self) -> bool {
        matches!(self, ChannelOrder::Rgb | ChannelOrder::Rgba)
    }
}

/// Fixed-point gray weights of OpenCV 4's `cvtColor` for 8-bit data (`gray_shift = 15`,
/// `R2Y = 9798, G2Y = 19235, B2Y = 3735` in imgproc's color_rgb). The 14-bit weights of
/// OpenCV 2/3 (4899, 9617, 1868) differ by one on pixels near a half, e.g. BGR (75, 131, 47).
const GRAY_SHIFT: u32 = 15;
const R_WEIGHT: u32 = 9798;
const G_WEIGHT: u32 = 19235;
const B_WEIGHT: u32 = 3735;

/// Gray value of one pixel, as OpenCV's `COLOR_BGR2GRAY` / `COLOR_RGB2GRAY` computes it.
#[inline]
pub fn gray_of(r: u8, g: u8, b: u8) -> u8 {
    let s =
        r as u32 * R_WEIGHT + g as u32 * G_WEIGHT + b as u32 * B_WEIGHT + (1 << (GRAY_SHIFT - 1));
    (s >> GRAY_SHIFT) as u8
}

/// Converts interleaved 8-bit colour (`stride` bytes per row, at least `width * channels`) to
/// gray with OpenCV's weights and rounding.
pub fn gray_from_interleaved(
    data: &[u8],
    width: usize,
    height: usize,
    stride: usize,
    order: ChannelOrder,
) -> Result<GrayImage> {
    let cn = order.channels();
    let row_bytes = checked_mul(width, cn, "image width * channels")?;
    let src = GrayView::new(data, row_bytes, height, stride)?;
    let mut out = GrayImage::filled(width, height, 0)?;
    gray_rows_into(&src, width, order, out.as_bytes_mut(), width);
    Ok(out)
}

/// Converts an interleaved colour view (whose `width` is in bytes) into `out` (row stride
/// `out_stride`, at least `width` pixels). The caller checks the sizes.
pub(crate) fn gray_rows_into(
    src: &GrayView<'_>,
    width: usize,
    order: ChannelOrder,
    out: &mut [u8],
    out_stride: usize,
) {
    let cn = order.channels();
    let (ri, bi) = if order.red_first() { (0, 2) } else { (2, 0) };
    for y in 0..src.height() {
        let row = src.row(y);
        let dst = &mut out[y * out_stride..y * out_stride + width];
        for (d, px) in dst.iter_mut().zip(row.chunks_exact(cn)) {
            *d = gray_of(px[ri], px[1], px[bi]);
        }
    }
}

/// An owned float32 map (corner responses), row-major and contiguous.
#[derive(Debug, Clone, PartialEq)]
pub struct FloatImage {
    data: Vec<f32>,
    width: usize,
    height: usize,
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

    #[test]
    fn gray_matches_opencv_fixed_point() {
        // Reference values computed by hand from OpenCV's convention:
        // (R*9798 + G*19235 + B*3735 + 16384) >> 15.
        assert_eq!(gray_of(255, 255, 255), 255);
        assert_eq!(gray_of(0, 0, 0), 0);
        assert_eq!(gray_of(255, 0, 0), 76); // 2498490 + 16384 = 2514874 >> 15 = 76
        assert_eq!(gray_of(0, 255, 0), 150); // 4904925 + 16384 >> 15 = 150
        assert_eq!(gray_of(0, 0, 255), 29); // 952425 + 16384 >> 15 = 29

        // cv::cvtColor(COLOR_BGR2GRAY) of OpenCV 4.6 on pixels where the 14-bit weights of
        // OpenCV 3 round the other way.
        assert_eq!(gray_of(47, 131, 75), 100);
        assert_eq!(gray_of(105, 210, 174), 175);
        assert_eq!(gray_of(109, 106, 199), 117);
        assert_eq!(gray_of(110, 148, 24), 123);
        let rgb = [255u8, 0, 0, 0, 255, 0, 9, 9, 9];
        let g = gray_from_interleaved(&rgb, 3, 1, 9, ChannelOrder::Rgb).unwrap();
        assert_eq!(g.as_bytes(), &[76, 150, 9]);
        let bgra = [0u8, 0, 255, 7, 255, 0, 0, 7];
        let g = gray_from_interleaved(&bgra, 2, 1, 8, ChannelOrder::Bgra).unwrap();
        assert_eq!(g.as_bytes(), &[76, 29]);
        assert!(gray_from_interleaved(&rgb, 3, 1, 8, ChannelOrder::Rgb).is_err());
    }

    #[test]
    fn loads_test_images() {
        let root = env!("CARGO_MANIFEST_DIR");
        let g = GrayImage::load(format!("{root}/tests/data/astronaut_face_181x241.png")).unwrap();
        assert_eq!((g.width(), g.height()), (181, 241));
        let bytes = std::fs::read(format!("{root}/tests/data/astronaut_face_181x241.png")).unwrap();
        assert_eq!(GrayImage::decode(&bytes).unwrap(), g);
        assert_eq!(
            GrayImage::decode(b"not an image").unwrap_err().kind(),
            ErrorKind::Decode
        );
        let e = GrayImage::load(format!("{root}/tests/data/no_such_file.png")).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Io);
    }

    #[test]
    fn truncated_files_are_decode_errors() {
        // The decoders report a short file as an I/O error (unexpected end of file); it is the
        // image that is bad, so it is a decode error, from a file as from memory.
        let root = env!("CARGO_MANIFEST_DIR");
        let bytes = std::fs::read(format!("{root}/tests/data/astronaut_face_181x241.png")).unwrap();
        let dir = std::env::temp_dir().join(format!("vq_image_trunc_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for cut in [20, 100, bytes.len() / 2] {
            let e = GrayImage::decode(&bytes[..cut]).unwrap_err();
            assert_eq!(e.kind(), ErrorKind::Decode, "cut at {cut}: {e}");
            let path = dir.join(format!("cut{cut}.png"));
            std::fs::write(&path, &bytes[..cut]).unwrap();
            let e = GrayImage::load(&path).unwrap_err();
            assert_eq!(e.kind(), ErrorKind::Decode, "cut at {cut}: {e}");
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn huge_declared_size_fails_fast() {
        let dir = std::env::temp_dir().join(format!("vq_image_test_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("huge.pgm");
        let mut bytes = b"P5\n100000 100000\n255\n".to_vec();
        bytes.extend_from_slice(&[0u8; 16]);
        std::fs::write(&path, &bytes).unwrap();
        let t = std::time::Instant::now();
        let e = GrayImage::load(&path).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Decode, "{e}");
        assert!(e.message().contains("limit"), "{e}");
        assert!(t.elapsed().as_secs_f64() < 1.0);
        // Within the size limits but above the allocation limit.
        let limits = LoadLimits {
            max_width: 200_000,
            max_height: 200_000,
            max_alloc: 1 << 20,
        };
        let e = GrayImage::load_with_limits(&path, &limits).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Decode, "{e}");
        // Garbage is a decode error too.
        let bad = dir.join("bad.png");
        std::fs::write(&bad, b"\x89PNG\r\n\x1a\nnot really").unwrap();
        assert_eq!(GrayImage::load(&bad).unwrap_err().kind(), ErrorKind::Decode);
        std::fs::remove_dir_all(&dir).ok();
    }
}
