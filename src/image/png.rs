//! PNG decoding with the `png` crate (the decoder the `image` crate wraps), configured as
//! OpenCV's PNG decoder configures libpng: palettes and low bit depths expanded to 8 bits,
//! 16-bit samples reduced to their high byte (`png_set_strip_16`), alpha ignored, colour
//! converted to gray with OpenCV's weights.
//!
//! In strict mode every chunk's CRC-32 and the zlib stream's Adler-32 have been verified before
//! (`check.rs`: the PNG decoders stop reading once they have the pixels, so they miss a stream
//! cut before its checksum and any chunk after the image data), so the decoder checks neither;
//! lenient mode ignores both. Text and ICC chunks are never inflated.

use super::convert::{gray_from_interleaved, gray_rows_into, ChannelOrder};
use super::decode::{check_declared, LoadOptions};
use super::GrayImage;
use crate::error::{Error, ErrorKind, Result};
use crate::image::GrayView;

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

/// Strict mode's decoding of the common PNG files in one pass over their image data: 8-bit gray,
/// gray + alpha, RGB or RGBA, not interlaced, without `tRNS`. The zlib stream (`idat`, the IDAT
/// chunks' data) is inflated once, with the checks of [`super::check::zlib_stream_complete`]
/// (their messages), into the filtered rows, which are unfiltered and converted to gray here, as
/// the png crate and libpng do (the PNG specification's five filters; unfiltering is exact, so
/// the pixels are [`decode`]'s).
///
/// `Ok(None)` where [`decode`] should decode the file after the stream's check: another kind
/// of PNG, a header [`decode`] refuses, a size beyond the limits, image data that is not
/// exactly the rows (more or fewer bytes, an unknown filter type). Then the stream is inflated
/// again, as before, so every error and every decoded pixel stays [`decode`]'s.
pub(super) fn decode_direct(
    bytes: &[u8],
    idat: &[&[u8]],
    label: &str,
    options: &LoadOptions,
) -> Result<Option<GrayImage>> {
    // IHDR is the first chunk (strict mode checked it and its CRC): 13 bytes after its header.
    let Some(h) = bytes.get(16..29) else {
        return Ok(None);
    };
    let be = |k: usize| u32::from_be_bytes([h[k], h[k + 1], h[k + 2], h[k + 3]]);
    if &bytes[12..16] != b"IHDR"
        || u32::from_be_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) != 13
    {
        return Ok(None);
    }
    let (w, ht) = (be(0), be(4));
    let (depth, color, compression, filter, interlace) = (h[8], h[9], h[10], h[11], h[12]);
    let channels = match color {
        0 => 1usize,
        4 => 2,
        2 => 3,
        6 => 4,
        _ => return Ok(None),
    };
    if depth != 8 || compression != 0 || filter != 0 || interlace != 0 || w == 0 || ht == 0 {
        return Ok(None);
    }
    // PNG allows at most 2^31 - 1 in either dimension.
    if w > 0x7fff_ffff || ht > 0x7fff_ffff || check_declared(label, &options.limits, w, ht).is_err()
    {
        return Ok(None);
    }
    let (w, ht) = (w as usize, ht as usize);
    let Some(row) = w.checked_mul(channels) else {
        return Ok(None);
    };
    let line = row + 1;
    let Some(size) = line.checked_mul(ht) else {
        return Ok(None);
    };
    if w as u64 * ht as u64 * channels as u64 > options.limits.max_alloc {
        return Ok(None);
    }
    // One byte more than the rows: a stream that ends exactly after them leaves it unwritten
    // (it has room to read its end and checksum); one that writes it holds more data than rows.
    // Where even that cannot be allocated, the png crate's path gives its own error.
    let Ok(mut buf) = crate::limits::try_with_capacity::<u8>(size + 1, "PNG image data") else {
        return Ok(None);
    };
    buf.resize(size + 1, 0);
    let written = super::check::inflate_idat(idat, &mut buf)
        .map_err(|m| Error::new(ErrorKind::Decode, format!("{label}: {m}")))?;
    if written != Some(size) {
        return Ok(None);
    }
    buf.truncate(size);
    let ok = match channels {
        1 => unfilter_rows::<1>(&mut buf, line),
        2 => unfilter_rows::<2>(&mut buf, line),
        3 => unfilter_rows::<3>(&mut buf, line),
        _ => unfilter_rows::<4>(&mut buf, line),
    };
    if !ok {
        return Ok(None);
    }
    if channels <= 2 {
        // Gray: each row's first bytes moved down over the filter bytes and the alpha, in place
        // (pixel x of row y goes from `y * line + 1 + x * channels` to `y * w + x`, never
        // ahead of what is still to be read), so that no second image is allocated.
        for y in 0..ht {
            let from = y * line + 1;
            if channels == 1 {
                buf.copy_within(from..from + w, y * w);
            } else {
                for x in 0..w {
                    buf[y * w + x] = buf[from + 2 * x];
                }
            }
        }
        buf.truncate(w * ht);
        return GrayImage::from_vec(buf, w, ht).map(Some);
    }
    // Colour: the rows start after their filter byte, a view of `row` bytes with stride `line`.
    let rows = GrayView::new(&buf[1..], row, ht, line)?;
    let mut out = GrayImage::filled(w, ht, 0)?;
    let order = if channels == 3 {
        ChannelOrder::Rgb
    } else {
        ChannelOrder::Rgba
    };
    gray_rows_into(&rows, w, order, out.as_bytes_mut(), w);
    Ok(Some(out))
}

/// Unfilters the rows of `buf` in place (`line` bytes each: the filter type, then the row's
/// bytes; `BPP` bytes a pixel), row `k` predicted from row `k - 1` (zeros above the first).
/// False at an unknown filter type.
fn unfilter_rows<const BPP: usize>(buf: &mut [u8], line: usize) -> bool {
    let zeros = vec![0u8; line - 1];
    let mut rest: &mut [u8] = buf;
    let mut prev: &[u8] = &zeros;
    while !rest.is_empty() {
        let (cur, tail) = std::mem::take(&mut rest).split_at_mut(line);
        let (f, x) = cur.split_first_mut().expect("a line holds its filter byte");
        // Two Paeth rows of colour pixels: side by side, the second a pixel behind.
        #[cfg(target_arch = "x86_64")]
        if BPP >= 3 && *f == 4 && tail.first() == Some(&4) {
            let (next, tail) = tail.split_at_mut(line);
            let x1 = &mut next[1..];
            // SAFETY: SSE2 is part of x86-64.
            unsafe { paeth2_sse2::<BPP>(x, x1, prev) };
            prev = x1;
            rest = tail;
            continue;
        }
        if !unfilter::<BPP>(*f, x, prev) {
            return false;
        }
        prev = x;
        rest = tail;
    }
    true
}

/// Unfilters one row `x` with filter type `f`, `prev` the row above (unfiltered). False at an
/// unknown filter type. The left pixel (and for Paeth the upper-left one) is carried in
/// registers from pixel to pixel rather than read back from the row just written.
#[inline]
fn unfilter<const BPP: usize>(f: u8, x: &mut [u8], prev: &[u8]) -> bool {
    debug_assert_eq!(prev.len(), x.len());
    let px = x.chunks_exact_mut(BPP).zip(prev.chunks_exact(BPP));
    match f {
        0 => {}
        // Sub: the byte of the pixel to the left.
        1 => {
            let mut a = [0u8; BPP];
            for (x, _) in px {
                for k in 0..BPP {
                    a[k] = x[k].wrapping_add(a[k]);
                    x[k] = a[k];
                }
            }
        }
        // Up: the byte above.
        2 => {
            for (v, &b) in x.iter_mut().zip(prev) {
                *v = v.wrapping_add(b);
            }
        }
        // Average of the left and upper bytes, rounded down.
        3 => {
            let mut a = [0u8; BPP];
            for (x, up) in px {
                for k in 0..BPP {
                    let m = ((u16::from(a[k]) + u16::from(up[k])) >> 1) as u8;
                    a[k] = x[k].wrapping_add(m);
                    x[k] = a[k];
                }
            }
        }
        // Paeth: of left, up and upper-left, the nearest to left + up - upper-left (ties in
        // that order).
        #[cfg(target_arch = "x86_64")]
        4 if BPP >= 3 => {
            // SAFETY: SSE2 is part of x86-64.
            unsafe { paeth_sse2::<BPP>(x, prev) }
        }
        4 => {
            let (mut a, mut c) = ([0i16; BPP], [0i16; BPP]);
            for (x, up) in px {
                for k in 0..BPP {
                    let b = i16::from(up[k]);
                    let pa = (b - c[k]).abs();
                    let pb = (a[k] - c[k]).abs();
                    let pc = (a[k] + b - c[k] - c[k]).abs();
                    let p = if pa <= pb && pa <= pc {
                        a[k]
                    } else if pb <= pc {
                        b
                    } else {
                        c[k]
                    };
                    let v = x[k].wrapping_add(p as u8);
                    x[k] = v;
                    a[k] = i16::from(v);
                    c[k] = b;
                }
            }
        }
        _ => return false,
    }
    true
}

/// A 3- or 4-byte pixel in the low four 16-bit lanes.
///
/// # Safety
/// The CPU has SSE2 (every x86-64 CPU).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn load_pixel<const BPP: usize>(s: &[u8]) -> std::arch::x86_64::__m128i {
    use std::arch::x86_64::*;
    let mut t = [0u8; 4];
    t[..BPP].copy_from_slice(s);
    _mm_unpacklo_epi8(
        _mm_cvtsi32_si128(i32::from_le_bytes(t)),
        _mm_setzero_si128(),
    )
}

/// One Paeth step on every 16-bit lane: the byte `d` plus the predictor of the left, upper and
/// upper-left bytes `a`, `b`, `c` (the nearest to `a + b - c`, ties in that order), modulo 256.
///
/// # Safety
/// The CPU has SSE2 (every x86-64 CPU).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn paeth_step(
    a: std::arch::x86_64::__m128i,
    b: std::arch::x86_64::__m128i,
    c: std::arch::x86_64::__m128i,
    d: std::arch::x86_64::__m128i,
) -> std::arch::x86_64::__m128i {
    use std::arch::x86_64::*;
    let zero = _mm_setzero_si128();
    let abs = |v: __m128i| _mm_max_epi16(v, _mm_sub_epi16(zero, v));
    let pa = abs(_mm_sub_epi16(b, c));
    let pb = abs(_mm_sub_epi16(a, c));
    let pc = abs(_mm_sub_epi16(_mm_add_epi16(a, b), _mm_add_epi16(c, c)));
    // Not a: pa > pb or pa > pc; then c rather than b: pb > pc.
    let not_a = _mm_or_si128(_mm_cmpgt_epi16(pa, pb), _mm_cmpgt_epi16(pa, pc));
    let c_not_b = _mm_cmpgt_epi16(pb, pc);
    let bc = _mm_or_si128(_mm_and_si128(c_not_b, c), _mm_andnot_si128(c_not_b, b));
    let p = _mm_or_si128(_mm_and_si128(not_a, bc), _mm_andnot_si128(not_a, a));
    _mm_and_si128(_mm_add_epi16(d, p), _mm_set1_epi16(0xff))
}

/// The Paeth filter of a row of 3- or 4-byte pixels (RGB, RGBA) with the channels of a pixel in
/// the 16-bit lanes of one SSE2 register: [`unfilter`]'s operations, the same bytes.
///
/// # Safety
/// The CPU has SSE2 (every x86-64 CPU).
#[cfg(target_arch = "x86_64")]
#[inline]
unsafe fn paeth_sse2<const BPP: usize>(x: &mut [u8], prev: &[u8]) {
    use std::arch::x86_64::*;
    debug_assert!(BPP == 3 || BPP == 4);
    let (mut a, mut c) = (_mm_setzero_si128(), _mm_setzero_si128());
    for (xp, up) in x.chunks_exact_mut(BPP).zip(prev.chunks_exact(BPP)) {
        let b = load_pixel::<BPP>(up);
        let v = paeth_step(a, b, c, load_pixel::<BPP>(xp));
        let out = (_mm_cvtsi128_si32(_mm_packus_epi16(v, v)) as u32).to_le_bytes();
        xp.copy_from_slice(&out[..BPP]);
        a = v;
        c = b;
    }
}

/// The Paeth filter of two consecutive rows `x0` and `x1` (below `prev`) of 3- or 4-byte
/// pixels, in one SSE2 register: the low four 16-bit lanes hold pixel `i` of `x0`, the high four
/// pixel `i - 1` of `x1`, whose upper and upper-left neighbours are then pixels `i - 1` and
/// `i - 2` of `x0`, computed in the two steps before. The two rows' dependency chains (each
/// pixel waits for its left neighbour) run side by side: the same operations as
/// [`paeth_sse2`] on each lane, the same bytes, half the steps.
///
/// # Safety
/// The CPU has SSE2 (every x86-64 CPU).
#[cfg(target_arch = "x86_64")]
#[inline]
unsafe fn paeth2_sse2<const BPP: usize>(x0: &mut [u8], x1: &mut [u8], prev: &[u8]) {
    use std::arch::x86_64::*;
    debug_assert!(BPP == 3 || BPP == 4);
    let n = x0.len() / BPP;
    debug_assert!(x1.len() == n * BPP && prev.len() == n * BPP);
    let zero = _mm_setzero_si128();
    let px = |s: &[u8], k: usize| load_pixel::<BPP>(&s[k * BPP..][..BPP]);
    // v: the last step's pixels (a, the left neighbours); b_prev: its upper ones (this step's
    // upper-left).
    let (mut v, mut b_prev) = (zero, zero);
    for i in 0..=n {
        let up0 = if i < n { px(prev, i) } else { zero };
        let d0 = if i < n { px(x0, i) } else { zero };
        let d1 = if i > 0 { px(x1, i - 1) } else { zero };
        // Row 1's upper neighbour is row 0's pixel i - 1: the low lanes of the last step.
        let b = _mm_unpacklo_epi64(up0, v);
        v = paeth_step(v, b, b_prev, _mm_unpacklo_epi64(d0, d1));
        b_prev = b;
        let out = (_mm_cvtsi128_si64(_mm_packus_epi16(v, v)) as u64).to_le_bytes();
        if i < n {
            x0[i * BPP..][..BPP].copy_from_slice(&out[..BPP]);
        }
        if i > 0 {
            x1[(i - 1) * BPP..][..BPP].copy_from_slice(&out[4..4 + BPP]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A PNG of `w x h` pseudo-random pixels (`color`, 8-bit) written with `filter`.
    fn png_file(
        w: u32,
        h: u32,
        color: ::png::ColorType,
        filter: ::png::Filter,
        seed: u64,
    ) -> Vec<u8> {
        let cn = match color {
            ::png::ColorType::Grayscale => 1,
            ::png::ColorType::GrayscaleAlpha => 2,
            ::png::ColorType::Rgb => 3,
            _ => 4,
        };
        let mut st = seed;
        // Smooth gradients with noise, so that every filter's predictions matter.
        let data: Vec<u8> = (0..(w * h) as usize * cn)
            .map(|k| {
                st = st
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let (x, y) = ((k / cn) % w as usize, (k / cn) / w as usize);
                ((x * 3 + y * 5 + (k % cn) * 40) as u64 + (st >> 61)) as u8
            })
            .collect();
        let mut out = Vec::new();
        {
            let mut e = ::png::Encoder::new(&mut out, w, h);
            e.set_color(color);
            e.set_depth(::png::BitDepth::Eight);
            e.set_filter(filter);
            let mut wr = e.write_header().unwrap();
            wr.write_image_data(&data).unwrap();
        }
        out
    }

    fn both(bytes: &[u8]) -> (Option<GrayImage>, GrayImage) {
        let o = LoadOptions::default();
        let chunks = super::super::check::png_critical_chunks(bytes, true).unwrap();
        let direct = decode_direct(bytes, &chunks.idat, "t", &o).unwrap();
        (direct, decode(bytes, "t", &o).unwrap())
    }

    #[test]
    fn direct_decoding_is_the_png_crates_for_every_filter_and_colour() {
        use ::png::{ColorType as C, Filter as F};
        let mut n = 0;
        for color in [C::Grayscale, C::GrayscaleAlpha, C::Rgb, C::Rgba] {
            for filter in [F::NoFilter, F::Sub, F::Up, F::Avg, F::Paeth, F::Adaptive] {
                for (w, h) in [(1, 1), (1, 7), (5, 1), (3, 4), (37, 23), (64, 64)] {
                    let f = png_file(w, h, color, filter, (w * 31 + h) as u64);
                    let (direct, reference) = both(&f);
                    let direct = direct.expect("taken by the direct path");
                    assert_eq!(
                        direct.as_bytes(),
                        reference.as_bytes(),
                        "{color:?} {filter:?} {w}x{h}"
                    );
                    n += 1;
                }
            }
        }
        assert_eq!(n, 144);
    }

    /// The portable Paeth filter, for the SSE2 one to be compared with.
    fn paeth_portable<const BPP: usize>(x: &mut [u8], prev: &[u8]) {
        for i in 0..x.len() {
            let a = if i >= BPP { i16::from(x[i - BPP]) } else { 0 };
            let c = if i >= BPP {
                i16::from(prev[i - BPP])
            } else {
                0
            };
            let b = i16::from(prev[i]);
            let p = a + b - c;
            let (pa, pb, pc) = ((p - a).abs(), (p - b).abs(), (p - c).abs());
            let pred = if pa <= pb && pa <= pc {
                a
            } else if pb <= pc {
                b
            } else {
                c
            };
            x[i] = x[i].wrapping_add(pred as u8);
        }
    }

    /// Pseudo-random bytes, a quarter of them 0 and a quarter 255 (runs of equal values: the
    /// ties of the Paeth predictor).
    fn tie_bytes(seed: u64) -> impl FnMut() -> u8 {
        let mut st = seed;
        move || {
            st = st
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            match st >> 62 {
                0 => 0,
                1 => 255,
                _ => (st >> 40) as u8,
            }
        }
    }

    /// A random Paeth row of `n` pixels under a random row: [`unfilter`] against the portable
    /// filter.
    fn check_paeth_row<const BPP: usize>(n: usize, byte: &mut impl FnMut() -> u8) {
        let prev: Vec<u8> = (0..BPP * n).map(|_| byte()).collect();
        let row: Vec<u8> = (0..BPP * n).map(|_| byte()).collect();
        let (mut got, mut want) = (row.clone(), row);
        assert!(unfilter::<BPP>(4, &mut got, &prev));
        paeth_portable::<BPP>(&mut want, &prev);
        assert_eq!(got, want, "{BPP} bytes a pixel, {n} pixels");
    }

    #[test]
    fn paeth_of_every_kind_of_row_is_the_specifications() {
        let mut byte = tie_bytes(7);
        for n in [1usize, 2, 5, 17, 300] {
            for _ in 0..200 {
                check_paeth_row::<1>(n, &mut byte);
                check_paeth_row::<2>(n, &mut byte);
                check_paeth_row::<3>(n, &mut byte);
                check_paeth_row::<4>(n, &mut byte);
            }
        }
    }

    #[test]
    fn paeth_row_pairs_are_two_paeth_rows() {
        let mut byte = tie_bytes(11);
        for bpp in [3usize, 4] {
            for n in [1usize, 2, 3, 9, 100] {
                for _ in 0..100 {
                    // Three rows (a pair and one more) and one Sub row between pairs.
                    let line = n * bpp + 1;
                    let mut buf: Vec<u8> = (0..4 * line).map(|_| byte()).collect();
                    for (k, f) in [4u8, 4, 1, 4].iter().enumerate() {
                        buf[k * line] = *f;
                    }
                    let mut want = buf.clone();
                    let mut prev = vec![0u8; n * bpp];
                    for k in 0..4 {
                        let row = &mut want[k * line + 1..(k + 1) * line];
                        if buf[k * line] == 4 {
                            match bpp {
                                3 => paeth_portable::<3>(row, &prev),
                                _ => paeth_portable::<4>(row, &prev),
                            }
                        } else {
                            for i in bpp..row.len() {
                                row[i] = row[i].wrapping_add(row[i - bpp]);
                            }
                        }
                        prev = row.to_vec();
                    }
                    let ok = match bpp {
                        3 => unfilter_rows::<3>(&mut buf, line),
                        _ => unfilter_rows::<4>(&mut buf, line),
                    };
                    assert!(ok);
                    assert_eq!(buf, want, "bpp {bpp}, {n} pixels");
                }
            }
        }
    }

    /// The strict decoding before the direct path: the stream's check, then the png crate.
    fn decode_as_before(bytes: &[u8]) -> Result<GrayImage> {
        let fail = |m: String| Error::new(ErrorKind::Decode, format!("t: {m}"));
        let chunks = super::super::check::png_critical_chunks(bytes, true).map_err(fail)?;
        super::super::check::zlib_stream_complete(&chunks.idat).map_err(fail)?;
        decode(
            chunks.cleaned().as_deref().unwrap_or(bytes),
            "t",
            &LoadOptions::default(),
        )
    }

    #[test]
    fn damaged_files_give_the_errors_and_pixels_of_before() {
        use ::png::{ColorType as C, Filter as F};
        let mut st = 3u64;
        let mut next = |n: usize| {
            st = st
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (st >> 33) as usize % n.max(1)
        };
        let (mut same_ok, mut same_err) = (0, 0);
        for (k, color) in [C::Grayscale, C::GrayscaleAlpha, C::Rgb, C::Rgba]
            .into_iter()
            .enumerate()
        {
            let good = png_file(29, 17, color, F::Adaptive, k as u64);
            // The IDAT chunk: after the signature (8) and IHDR (25).
            let idat = 33;
            assert_eq!(&good[idat + 4..idat + 8], b"IDAT");
            let len = u32::from_be_bytes(good[idat..idat + 4].try_into().unwrap()) as usize;
            // The file with its IDAT data replaced by `chunks` (each made a chunk).
            let with_idat = |chunks: &[&[u8]]| {
                let mut g = good[..idat].to_vec();
                for c in chunks {
                    g.extend_from_slice(&(c.len() as u32).to_be_bytes());
                    let start = g.len();
                    g.extend_from_slice(b"IDAT");
                    g.extend_from_slice(c);
                    let crc = super::super::check::crc32(&g[start..]);
                    g.extend_from_slice(&crc.to_be_bytes());
                }
                g.extend_from_slice(&good[idat + 12 + len..]);
                g
            };
            let data = &good[idat + 8..idat + 8 + len];
            for round in 0..250 {
                let mut f = good.clone();
                match round % 5 {
                    // Bytes after the end of the stream (ignored, as libpng ignores them).
                    3 => {
                        let mut d = data.to_vec();
                        d.extend((0..1 + next(40)).map(|_| next(256) as u8));
                        f = with_idat(&[&d]);
                    }
                    // The stream split over two IDAT chunks.
                    4 => {
                        let at = next(len + 1);
                        f = with_idat(&[&data[..at], &data[at..]]);
                    }
                    // A changed byte of the compressed data, the CRC made right again: the
                    // zlib stream's own errors (or other rows).
                    0 | 1 => {
                        let at = idat + 8 + next(len);
                        f[at] ^= 1 << next(8);
                        let crc = super::super::check::crc32(&f[idat + 4..idat + 8 + len]);
                        f[idat + 8 + len..idat + 12 + len].copy_from_slice(&crc.to_be_bytes());
                    }
                    // The stream cut short inside its chunk (length and CRC made right).
                    _ => f = with_idat(&[&data[..1 + next(len - 1)]]),
                }
                let now = super::super::decode::decode_impl(&f, "t", &LoadOptions::default());
                match (now, decode_as_before(&f)) {
                    (Ok(a), Ok(b)) => {
                        assert_eq!(a.as_bytes(), b.as_bytes(), "{color:?} round {round}");
                        same_ok += 1;
                    }
                    (Err(a), Err(b)) => {
                        assert_eq!((a.kind(), a.message()), (b.kind(), b.message()));
                        same_err += 1;
                    }
                    (a, b) => panic!(
                        "{color:?} round {round}: now {:?}, before {:?}",
                        a.err(),
                        b.err()
                    ),
                }
            }
        }
        // Both kinds of outcome were met: the damaged files refused, the others decoded.
        assert!(
            same_err > 400 && same_ok >= 400,
            "{same_ok} decoded, {same_err} refused"
        );
    }

    #[test]
    fn other_files_and_odd_data_go_to_the_png_crate() {
        use ::png::{ColorType as C, Filter as F};
        // Interlaced, 16-bit, palette: not the direct path.
        let f = png_file(8, 8, C::Rgb, F::Paeth, 1);
        let (direct, _) = both(&f);
        assert!(direct.is_some());
        let mut interlaced = f.clone();
        // IHDR's interlace byte (offset 8 + 8 + 12), then its CRC.
        interlaced[28] = 1;
        let crc = super::super::check::crc32(&interlaced[12..29]);
        interlaced[29..33].copy_from_slice(&crc.to_be_bytes());
        let chunks = super::super::check::png_critical_chunks(&interlaced, true).unwrap();
        assert!(
            decode_direct(&interlaced, &chunks.idat, "t", &LoadOptions::default())
                .unwrap()
                .is_none()
        );
        // An unknown filter type: the png crate's error.
        let mut rows = vec![0u8; 3 * 2];
        rows[0] = 7;
        assert!(!unfilter_rows::<1>(&mut rows, 3));
    }
}
