//! Reading image files: regular files only, decoding limits, strict or lenient decoding, and
//! the dispatch to the decoders (libjpeg for JPEG, the `png` crate for PNG, OpenCV's PxM
//! conventions for PBM/PGM/PPM, the `image` crate for the others).

use super::convert::{gray_from_interleaved, ChannelOrder};
use super::{check, jpeg, orientation, png, pnm, GrayImage};
use crate::error::{Error, ErrorKind, Result};
use std::path::Path;

/// Reads a whole regular file, refusing FIFOs, devices, directories and sockets before reading
/// (opened with `O_NONBLOCK`, then `fstat` on the open descriptor: no race with a rename;
/// [`ErrorKind::Io`]), and files larger than `max_size` bytes ([`ErrorKind::Decode`], before
/// reading). [`GrayImage::load_with_options`] reads its file with it; a tool that needs the
/// bytes too (to hash them) reads them with it and decodes them with
/// [`GrayImage::decode_with_options`].
pub fn read_image_file(path: impl AsRef<Path>, max_size: u64) -> Result<Vec<u8>> {
    read_regular_file(path.as_ref(), max_size)
}

pub(super) fn read_regular_file(path: &Path, max_size: u64) -> Result<Vec<u8>> {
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
/// dropped unread, the declared size is checked against the limits, then the pixels decoded
/// (see the [module documentation](super) for which decoder reads which format), then the
/// EXIF orientation of a JPEG file applied.
pub(super) fn decode_impl(bytes: &[u8], label: &str, options: &LoadOptions) -> Result<GrayImage> {
    if bytes.is_empty() {
        return Err(Error::new(
            ErrorKind::Decode,
            format!("{label}: empty file (0 bytes): not an image"),
        ));
    }
    if options.max_scans == 0 {
        return Err(Error::invalid("max_scans is 0, must be at least 1"));
    }
    let strict = !options.lenient;
    let check = |r: std::result::Result<(), String>| {
        r.map_err(|m| Error::new(ErrorKind::Decode, format!("{label}: {m}")))
    };
    match image::guess_format(bytes).ok() {
        Some(image::ImageFormat::Jpeg) => {
            if strict {
                check(check::check_jpeg(bytes))?;
            }
            let h = jpeg::header(bytes, label, options)?;
            check_declared(label, &options.limits, h.width, h.height)?;
            let img = jpeg::decode(bytes, label, options, &h)?;
            if options.ignore_orientation {
                Ok(img)
            } else {
                orientation::apply(img, orientation::jpeg_orientation(bytes))
            }
        }
        Some(image::ImageFormat::Pnm) => {
            if strict {
                check(check::check_pnm(bytes))?;
            }
            match pnm::header(bytes, label)? {
                Some(h) => {
                    check_declared(
                        label,
                        &options.limits,
                        h.width.min(u32::MAX as usize) as u32,
                        h.height.min(u32::MAX as usize) as u32,
                    )?;
                    pnm::decode(bytes, label, &h)
                }
                // PAM (P7): the image crate's decoder.
                None => decode_with_image_crate(bytes, label, options),
            }
        }
        Some(image::ImageFormat::Png) => {
            let chunks = check::png_critical_chunks(bytes, strict)
                .map_err(|m| Error::new(ErrorKind::Decode, format!("{label}: {m}")))?;
            if strict {
                // The common files (8-bit, not interlaced, no palette or tRNS) are inflated
                // once, checked as they are inflated; the others are checked, then decoded.
                if !chunks.trns {
                    if let Some(img) = png::decode_direct(bytes, &chunks.idat, label, options)? {
                        return Ok(img);
                    }
                }
                check(check::zlib_stream_complete(&chunks.idat))?;
            }
            png::decode(chunks.cleaned().as_deref().unwrap_or(bytes), label, options)
        }
        Some(_) => decode_with_image_crate(bytes, label, options),
        None => {
            let head: Vec<String> = bytes.iter().take(8).map(|b| format!("{b:02x}")).collect();
            Err(Error::new(
                ErrorKind::Decode,
                format!(
                    "{label}: not an image this library reads (PNG, JPEG, PNM, TIFF, BMP, WebP): \
                     it starts with the bytes {}",
                    head.join(" ")
                ),
            ))
        }
    }
}

/// The declared size against the decoding limits and the library-wide pixel limit, before any
/// pixel is allocated.
pub(super) fn check_declared(label: &str, limits: &LoadLimits, w: u32, h: u32) -> Result<()> {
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
    if w == 0 || h == 0 {
        return Err(Error::new(
            ErrorKind::Decode,
            format!("{label}: image has zero size {w} x {h}"),
        ));
    }
    crate::limits::check_pixels(w as usize, h as usize, &format!("decoding {label}"))
}

/// PNG, PAM, TIFF, BMP and WebP through the `image` crate's decoders.
fn decode_with_image_crate(bytes: &[u8], label: &str, options: &LoadOptions) -> Result<GrayImage> {
    let limits = &options.limits;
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
    // The declared size first (headers only).
    let (w, h) = make_reader()?
        .into_dimensions()
        .map_err(|e| decode_error(label, limits, e))?;
    check_declared(label, limits, w, h)?;
    let img = make_reader()?
        .decode()
        .map_err(|e| decode_error(label, limits, e))?;
    from_dynamic(img, label)
}

/// Gray pixels of a decoded image: gray taken as it is, colour converted with OpenCV's weights,
/// 16-bit samples reduced to their high byte (libpng's `png_set_strip_16`, which OpenCV's PNG
/// decoder asks for), alpha ignored.
fn from_dynamic(img: image::DynamicImage, label: &str) -> Result<GrayImage> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w == 0 || h == 0 {
        return Err(Error::new(
            ErrorKind::Decode,
            format!("{label}: image has zero size {w} x {h}"),
        ));
    }
    use image::DynamicImage as D;
    let high = |v: &[u16]| -> Vec<u8> { v.iter().map(|&s| (s >> 8) as u8).collect() };
    match img {
        D::ImageLuma8(g) => GrayImage::from_vec(g.into_raw(), w, h),
        D::ImageRgb8(rgb) => gray_from_interleaved(rgb.as_raw(), w, h, w * 3, ChannelOrder::Rgb),
        D::ImageRgba8(rgba) => {
            gray_from_interleaved(rgba.as_raw(), w, h, w * 4, ChannelOrder::Rgba)
        }
        D::ImageLumaA8(g) => {
            GrayImage::from_vec(g.as_raw().iter().step_by(2).copied().collect(), w, h)
        }
        D::ImageLuma16(g) => GrayImage::from_vec(high(g.as_raw()), w, h),
        D::ImageLumaA16(g) => {
            let v: Vec<u16> = g.as_raw().iter().step_by(2).copied().collect();
            GrayImage::from_vec(high(&v), w, h)
        }
        D::ImageRgb16(rgb) => {
            gray_from_interleaved(&high(rgb.as_raw()), w, h, w * 3, ChannelOrder::Rgb)
        }
        D::ImageRgba16(rgba) => {
            gray_from_interleaved(&high(rgba.as_raw()), w, h, w * 4, ChannelOrder::Rgba)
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
        // The bytes are in memory: no I/O can fail, a reader error is the file's.
        image::ImageError::IoError(io) => {
            Error::new(ErrorKind::Decode, format!("{label}: cannot decode: {io}"))
        }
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
    /// less entropy-coded data than its frame needs, a PNG chunk CRC error, a PNG image data
    /// stream cut short or with a wrong Adler-32, a missing IEND, a PNM sample above its
    /// maxval). `true`: lenient, as the decoders are on their own (a truncated JPEG's missing
    /// rows filled, CRCs and Adler-32 not checked, samples clamped). Strict mode
    /// also makes libjpeg's warnings (corrupt entropy-coded data) errors.
    pub lenient: bool,
    /// `false` (the default): a JPEG file's EXIF orientation is applied, as `cv::imread`
    /// applies it; `true`: the pixels are kept in stored order, as with OpenCV's
    /// `IMREAD_IGNORE_ORIENTATION`.
    pub ignore_orientation: bool,
    /// Largest number of scans of a progressive JPEG file (default 500, TurboJPEG's limit): a
    /// small file of many scans costs a full pass over the image per scan.
    pub max_scans: u32,
}

impl Default for LoadOptions {
    /// Default limits, 1 GiB files, strict, EXIF orientation applied, 500 scans.
    fn default() -> Self {
        LoadOptions {
            limits: LoadLimits::default(),
            max_file_size: 1 << 30,
            lenient: false,
            ignore_orientation: false,
            max_scans: 500,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        eprintln!("100000 x 100000 PGM header refused in {:?}", t.elapsed());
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
