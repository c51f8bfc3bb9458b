//! PNG decoding with the `png` crate (the decoder the `image` crate wraps), configured as
//! OpenCV's PNG decoder configures libpng: palettes and low bit depths expanded to 8 bits,
//! 16-bit samples reduced to their high byte (`png_set_strip_16`), alpha ignored, colour
//! converted to gray with OpenCV's weights.
//!
//! In strict mode every chunk's CRC-32 and the zlib stream's Adler-32 have been verified before
//! (`check.rs`: the PNG decoders stop reading once they have the pixels, so they miss a stream
//! cut before its checksum and any chunk after the image data), so the decoder checks neither;
//! lenient mode ignores both. Text and ICC chunks are never inflated.

use super::convert::{gray_from_interleaved, ChannelOrder};
use super::decode::{check_declared, LoadOptions};
use super::GrayImage;
use crate::error::{Error, ErrorKind, Result};

/// Decodes a PNG file (its critical chunks already walked by [`super::check`]).
pub(super) fn decode(bytes: &[u8], label: &str, options: &LoadOptions) -> Result<GrayImage> {
    let limits = &options.limits;
    let fail = |what: &str, e: ::png::DecodingError| -> Error {
        let msg = match e {
            ::png::DecodingError::LimitsExceeded => format!(
                "{label}: exceeds the decoding limit max_alloc = {} bytes",
                limits.max_alloc
            ),
            e => format!("{label}: {what}: {e}"),
        };
        Error::new(ErrorKind::Decode, msg)
    };
    let max_bytes = usize::try_from(limits.max_alloc).unwrap_or(usize::MAX);
    let mut decoder = ::png::Decoder::new_with_limits(
        std::io::Cursor::new(bytes),
        ::png::Limits { bytes: max_bytes },
    );
    decoder.set_transformations(::png::Transformations::EXPAND | ::png::Transformations::STRIP_16);
    // Strict mode has verified every CRC and the Adler-32 already (check.rs); lenient mode
    // ignores them.
    decoder.ignore_checksums(true);
    decoder.set_ignore_text_chunk(true);
    decoder.set_ignore_iccp_chunk(true);
    let mut reader = decoder
        .read_info()
        .map_err(|e| fail("cannot read the header", e))?;
    let (w, h) = reader.info().size();
    check_declared(label, limits, w, h)?;
    let (color, depth) = reader.output_color_type();
    if depth != ::png::BitDepth::Eight {
        return Err(Error::new(
            ErrorKind::Internal,
            format!("{label}: the PNG decoder gives {depth:?}-bit samples, not 8"),
        ));
    }
    let size = reader.output_buffer_size().ok_or_else(|| {
        Error::new(
            ErrorKind::Decode,
            format!("{label}: {w} x {h} pixels do not fit in memory"),
        )
    })?;
    if size as u64 > limits.max_alloc {
        return Err(Error::new(
            ErrorKind::Decode,
            format!(
                "{label}: {w} x {h} pixels need {size} bytes, above the decoding limit \
                 max_alloc = {}",
                limits.max_alloc
            ),
        ));
    }
    let mut buf = crate::limits::try_with_capacity::<u8>(size, "PNG pixels")?;
    buf.resize(size, 0);
    let frame = reader
        .next_frame(&mut buf)
        .map_err(|e| fail("cannot decode the image data", e))?;
    let (w, h, line) = (w as usize, h as usize, frame.line_size);
    use ::png::ColorType as C;
    match color {
        C::Grayscale if line == w => {
            buf.truncate(w * h);
            GrayImage::from_vec(buf, w, h)
        }
        C::Grayscale | C::GrayscaleAlpha => {
            let step = if color == C::Grayscale { 1 } else { 2 };
            let gray = buf
                .chunks_exact(line)
                .take(h)
                .flat_map(|row| row.iter().step_by(step).take(w).copied())
                .collect();
            GrayImage::from_vec(gray, w, h)
        }
        C::Rgb => gray_from_interleaved(&buf, w, h, line, ChannelOrder::Rgb),
        C::Rgba => gray_from_interleaved(&buf, w, h, line, ChannelOrder::Rgba),
        C::Indexed => Err(Error::new(
            ErrorKind::Internal,
            format!("{label}: the PNG decoder did not expand the palette"),
        )),
    }
}
