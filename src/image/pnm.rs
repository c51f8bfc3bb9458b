//! PBM, PGM and PPM files (`P1` to `P6`), read as OpenCV 4.6's `PxMDecoder` reads them, so a
//! file gives the pixels of `cvtColor(imread(path), COLOR_BGR2GRAY)`:
//! * binary 8-bit samples (`P5`, `P6`, maxval below 256) are taken as they are, **not** scaled
//!   to maxval (a `P5` of maxval 100 keeps its values 0 to 100);
//! * ASCII 8-bit samples (`P2`, `P3`) are clamped to maxval and scaled, `v * 255 / maxval`
//!   rounded down;
//! * 16-bit samples (maxval 256 to 65535, binary big-endian or ASCII) keep their high byte,
//!   `v >> 8`, not scaled to maxval either (ASCII ones clamped to maxval first);
//! * bitmaps (`P1` one digit per pixel, `P4` eight pixels per byte, most significant bit
//!   first): 1 is black (0), 0 is white (255);
//! * colour (`P3`, `P6`) through OpenCV's gray weights.
//!
//! Header tokens are separated by whitespace and may be interleaved with `#` comments; one
//! byte (whitespace) separates the header from binary data. Strict mode has checked the samples
//! against maxval before (`check.rs`); a file with fewer samples than its header declares is a
//! decode error in both modes, as it is for OpenCV (which returns an empty image).

use super::convert::gray_of;
use super::GrayImage;
use crate::error::{checked_mul, Error, ErrorKind, Result};

/// The header of a PNM file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Header {
    /// `b'1'` to `b'6'`.
    kind: u8,
    pub width: usize,
    pub height: usize,
    maxval: u32,
    /// Offset of the first sample.
    data: usize,
}

impl Header {
    fn binary(&self) -> bool {
        self.kind >= b'4'
    }
    fn colour(&self) -> bool {
        matches!(self.kind, b'3' | b'6')
    }
}

/// OpenCV's `ReadNumber`: skips whitespace and comments, reads up to `max_digits` digits (0:
/// any), and consumes the byte after the number unless the digit count stopped it.
struct Reader<'a> {
    b: &'a [u8],
    pos: usize,
}

impl Reader<'_> {
    fn number(&mut self, max_digits: usize) -> std::result::Result<u64, String> {
        loop {
            let Some(&c) = self.b.get(self.pos) else {
                return Err(format!("truncated at byte {}: a number expected", self.pos));
            };
            if c.is_ascii_digit() {
                break;
            }
            if c == b'#' {
                while self.pos < self.b.len() && !matches!(self.b[self.pos], b'\n' | b'\r') {
                    self.pos += 1;
                }
            } else if c.is_ascii_whitespace() || c == 0x0b {
                self.pos += 1;
            } else {
                return Err(format!(
                    "byte {} is {:?} where a number is expected",
                    self.pos, c as char
                ));
            }
        }
        let mut v: u64 = 0;
        let mut digits = 0;
        while let Some(&c) = self.b.get(self.pos) {
            if !c.is_ascii_digit() {
                // The terminating byte is consumed, as OpenCV's stream reads it.
                self.pos += 1;
                break;
            }
            v = v * 10 + u64::from(c - b'0');
            if v > i32::MAX as u64 {
                return Err(format!("a number above {} at byte {}", i32::MAX, self.pos));
            }
            self.pos += 1;
            digits += 1;
            if max_digits != 0 && digits >= max_digits {
                break;
            }
        }
        Ok(v)
    }
}

fn bad(label: &str, m: impl std::fmt::Display) -> Error {
    Error::new(
        ErrorKind::Decode,
        format!("{label}: cannot decode PNM: {m}"),
    )
}

/// The header of a `P1`..`P6` file (`None` for other files, `P7` PAM included).
pub(super) fn header(b: &[u8], label: &str) -> Result<Option<Header>> {
    if b.len() < 2 || b[0] != b'P' || !(b'1'..=b'6').contains(&b[1]) {
        return Ok(None);
    }
    let kind = b[1];
    let mut r = Reader { b, pos: 2 };
    let width = r.number(0).map_err(|m| bad(label, m))?;
    let height = r.number(0).map_err(|m| bad(label, m))?;
    let maxval = if matches!(kind, b'1' | b'4') {
        1
    } else {
        r.number(0).map_err(|m| bad(label, m))?
    };
    if width == 0 || height == 0 {
        return Err(bad(label, format!("zero size {width} x {height}")));
    }
    if maxval == 0 || maxval > 65535 {
        return Err(bad(label, format!("maxval {maxval}, must be 1 to 65535")));
    }
    Ok(Some(Header {
        kind,
        width: width as usize,
        height: height as usize,
        maxval: maxval as u32,
        data: r.pos,
    }))
}

/// Decodes the pixels of a file whose header `h` the caller checked against the limits.
pub(super) fn decode(b: &[u8], label: &str, h: &Header) -> Result<GrayImage> {
    let (w, ht) = (h.width, h.height);
    let n = checked_mul(w, ht, "PNM width * height")?;
    let mut out = crate::limits::try_vec(n, 0u8, "PNM pixels")?;
    let cn = if h.colour() { 3 } else { 1 };
    let wide = h.maxval > 255;
    let truncated = |row: usize| {
        bad(
            label,
            format!("truncated: the file ends in row {row} of {ht} ({w} x {ht} declared)"),
        )
    };
    if h.binary() && matches!(h.kind, b'4') {
        let pitch = w.div_ceil(8);
        for (y, row) in out.chunks_exact_mut(w).enumerate() {
            let src = b
                .get(h.data + y * pitch..h.data + (y + 1) * pitch)
                .ok_or_else(|| truncated(y))?;
            for (x, px) in row.iter_mut().enumerate() {
                let bit = (src[x / 8] >> (7 - x % 8)) & 1;
                *px = if bit == 1 { 0 } else { 255 };
            }
        }
    } else if h.binary() {
        let bytes = if wide { 2 } else { 1 };
        let pitch = checked_mul(w, cn * bytes, "PNM row bytes")?;
        for (y, row) in out.chunks_exact_mut(w).enumerate() {
            let start = checked_mul(y, pitch, "PNM offset")? + h.data;
            let src = b.get(start..start + pitch).ok_or_else(|| truncated(y))?;
            // 16 bits: the high byte (big-endian: the first).
            let sample = |i: usize| src[i * bytes];
            for (x, px) in row.iter_mut().enumerate() {
                *px = if cn == 3 {
                    gray_of(sample(3 * x), sample(3 * x + 1), sample(3 * x + 2))
                } else {
                    sample(x)
                };
            }
        }
    } else {
        let mut r = Reader { b, pos: h.data };
        let max_digits = if h.kind == b'1' { 1 } else { 0 };
        let maxval = h.maxval as u64;
        let mut level = |y: usize| -> Result<u8> {
            let v = r.number(max_digits).map_err(|_| truncated(y))?;
            Ok(if h.kind == b'1' {
                if v != 0 {
                    0
                } else {
                    255
                }
            } else {
                let v = v.min(maxval);
                if wide {
                    (v >> 8) as u8
                } else {
                    (v * 255 / maxval) as u8
                }
            })
        };
        for (y, row) in out.chunks_exact_mut(w).enumerate() {
            for px in row.iter_mut() {
                *px = if cn == 3 {
                    let (r, g, b) = (level(y)?, level(y)?, level(y)?);
                    gray_of(r, g, b)
                } else {
                    level(y)?
                };
            }
        }
    }
    GrayImage::from_vec(out, w, ht)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(b: &[u8]) -> Result<GrayImage> {
        let h = header(b, "t")?.expect("a P1-P6 file");
        decode(b, "t", &h)
    }

    #[test]
    fn opencv_conventions() {
        // Binary 8-bit: raw, not scaled to maxval.
        assert_eq!(load(b"P5 2 1 100\n\x00\x64").unwrap().as_bytes(), &[0, 100]);
        // ASCII 8-bit: clamped and scaled, rounded down.
        assert_eq!(
            load(b"P2\n# c\n3 1\n100\n0 50 255\n").unwrap().as_bytes(),
            &[0, 127, 255]
        );
        // 16-bit: the high byte, binary and ASCII.
        assert_eq!(
            load(b"P5 2 1 65535\n\x12\x34\xff\xff").unwrap().as_bytes(),
            &[0x12, 0xff]
        );
        assert_eq!(load(b"P2 2 1 1000 999 5000").unwrap().as_bytes(), &[3, 3]);
        // Bitmaps: 1 is black; P1 digits need no separators.
        assert_eq!(load(b"P1\n3 1\n101").unwrap().as_bytes(), &[0, 255, 0]);
        assert_eq!(
            load(b"P4\n10 1\n\xa0\x40").unwrap().as_bytes(),
            &[0, 255, 0, 255, 255, 255, 255, 255, 255, 0]
        );
        // Colour through the gray weights.
        assert_eq!(
            load(b"P6 1 1 255\n\xff\x00\x00").unwrap().as_bytes(),
            &[gray_of(255, 0, 0)]
        );
        assert_eq!(
            load(b"P3 1 1 255 0 255 0").unwrap().as_bytes(),
            &[gray_of(0, 255, 0)]
        );
    }

    #[test]
    fn bad_headers_and_truncation() {
        for b in [
            &b"P5 0 1 255\n"[..],
            b"P5 1 1 0\n\x00",
            b"P5 1 1 70000\n\x00",
            b"P5 1 x 255\n",
            b"P5 99999999999 1 255\n",
        ] {
            let e = header(b, "t").unwrap_err();
            assert_eq!(e.kind(), ErrorKind::Decode, "{e}");
        }
        let e = load(b"P5 2 2 255\n\x00\x01\x02").unwrap_err();
        assert!(e.message().contains("truncated"), "{e}");
        let e = load(b"P2 2 1 255 7").unwrap_err();
        assert!(e.message().contains("truncated"), "{e}");
        assert_eq!(header(b"P7\nWIDTH 1\n", "t").unwrap(), None);
    }
}
