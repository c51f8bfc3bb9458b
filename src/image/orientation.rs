//! The EXIF orientation of JPEG files, applied as OpenCV 4.6's `imread` applies it (unless
//! `IMREAD_IGNORE_ORIENTATION`; here unless [`LoadOptions::ignore_orientation`]).
//!
//! OpenCV reads the orientation from the first APP1 segment before the first scan, whatever it
//! holds (an XMP packet there means no orientation), skipping the six bytes of `"Exif\0\0"`,
//! then the tag 0x0112 of the TIFF structure's first directory (IFD0), a 16-bit value in the
//! file's byte order. Values 2 to 8 flip and transpose the image (`ApplyExifOrientation`); any
//! other value, or no tag, leaves it as it is.
//!
//! [`LoadOptions::ignore_orientation`]: super::LoadOptions::ignore_orientation

use super::GrayImage;
use crate::error::Result;

/// The orientation OpenCV would apply to a JPEG file (1 when none).
pub(super) fn jpeg_orientation(b: &[u8]) -> u16 {
    first_app1(b)
        .and_then(|seg| seg.get(6..))
        .and_then(tiff_orientation)
        .filter(|o| (1..=8).contains(o))
        .unwrap_or(1)
}

/// The payload of the first APP1 segment before the first scan.
fn first_app1(b: &[u8]) -> Option<&[u8]> {
    if b.get(..2)? != [0xff, 0xd8] {
        return None;
    }
    let mut i = 2;
    loop {
        // Fill bytes (0xff runs) before a marker code.
        while *b.get(i)? == 0xff && *b.get(i + 1)? == 0xff {
            i += 1;
        }
        if *b.get(i)? != 0xff {
            return None;
        }
        let m = *b.get(i + 1)?;
        match m {
            0xda | 0xd9 => return None,
            0x01 | 0xd0..=0xd7 => i += 2,
            _ => {
                let len = u16::from_be_bytes([*b.get(i + 2)?, *b.get(i + 3)?]) as usize;
                if len < 2 {
                    return None;
                }
                let seg = b.get(i + 4..i + 2 + len)?;
                if m == 0xe1 {
                    return Some(seg);
                }
                i += 2 + len;
            }
        }
    }
}

/// Tag 0x0112 of IFD0 of a TIFF structure.
fn tiff_orientation(t: &[u8]) -> Option<u16> {
    let big = match t.get(..2)? {
        b"II" => false,
        b"MM" => true,
        _ => return None,
    };
    let u16_at = |o: usize| -> Option<u16> {
        let b = [*t.get(o)?, *t.get(o + 1)?];
        Some(if big {
            u16::from_be_bytes(b)
        } else {
            u16::from_le_bytes(b)
        })
    };
    let u32_at = |o: usize| -> Option<u32> {
        let b = [*t.get(o)?, *t.get(o + 1)?, *t.get(o + 2)?, *t.get(o + 3)?];
        Some(if big {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        })
    };
    let ifd = u32_at(4)? as usize;
    let n = u16_at(ifd)? as usize;
    (0..n)
        .map(|k| ifd + 2 + 12 * k)
        .find(|&e| u16_at(e) == Some(0x0112))
        .and_then(|e| u16_at(e + 8))
}

/// `img` transformed as OpenCV's `ApplyExifOrientation(orientation, img)`.
pub(super) fn apply(img: GrayImage, orientation: u16) -> Result<GrayImage> {
    let (w, h) = (img.width(), img.height());
    let src = img.as_bytes();
    // (transpose, flip x, flip y) of the result, OpenCV's order: transpose first, then flip.
    let (transpose, fx, fy) = match orientation {
        2 => (false, true, false),
        3 => (false, true, true),
        4 => (false, false, true),
        5 => (true, false, false),
        6 => (true, true, false),
        7 => (true, true, true),
        8 => (true, false, true),
        _ => return Ok(img),
    };
    let (ow, oh) = if transpose { (h, w) } else { (w, h) };
    let mut out = crate::limits::try_vec(ow * oh, 0u8, "oriented image")?;
    for y in 0..oh {
        let sy = if fy { oh - 1 - y } else { y };
        let row = &mut out[y * ow..(y + 1) * ow];
        for (x, px) in row.iter_mut().enumerate() {
            let sx = if fx { ow - 1 - x } else { x };
            // (sx, sy) in the transposed image is (sy, sx) in the source.
            *px = if transpose {
                src[sx * w + sy]
            } else {
                src[sy * w + sx]
            };
        }
    }
    GrayImage::from_vec(out, ow, oh)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A JPEG prefix with an APP1 Exif segment holding `orientation` (byte order `big`).
    fn exif_jpeg(orientation: u16, big: bool) -> Vec<u8> {
        let mut t = Vec::new();
        let w16 = |t: &mut Vec<u8>, v: u16| {
            t.extend(if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            })
        };
        let w32 = |t: &mut Vec<u8>, v: u32| {
            t.extend(if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            })
        };
        t.extend(if big { b"MM" } else { b"II" });
        w16(&mut t, 42);
        w32(&mut t, 8);
        w16(&mut t, 2);
        // An unrelated tag first, then the orientation (SHORT, count 1).
        for (tag, v) in [(0x010f, 7), (0x0112, orientation)] {
            w16(&mut t, tag);
            w16(&mut t, 3);
            w32(&mut t, 1);
            w16(&mut t, v);
            w16(&mut t, 0);
        }
        w32(&mut t, 0);
        let mut seg = b"Exif\0\0".to_vec();
        seg.extend(t);
        let mut b = vec![0xff, 0xd8, 0xff, 0xe0, 0, 4, 0, 0, 0xff, 0xe1];
        b.extend(((seg.len() + 2) as u16).to_be_bytes());
        b.extend(seg);
        b.extend([0xff, 0xda, 0, 2]);
        b
    }

    #[test]
    fn reads_the_tag_in_both_byte_orders() {
        for o in 1..=8 {
            assert_eq!(jpeg_orientation(&exif_jpeg(o, false)), o);
            assert_eq!(jpeg_orientation(&exif_jpeg(o, true)), o);
        }
        assert_eq!(jpeg_orientation(&exif_jpeg(9, true)), 1);
        assert_eq!(jpeg_orientation(b"\xff\xd8\xff\xda"), 1);
        assert_eq!(jpeg_orientation(b"not a jpeg"), 1);
        // Cut anywhere: no panic, no orientation invented.
        let b = exif_jpeg(6, false);
        for cut in 0..b.len() {
            let o = jpeg_orientation(&b[..cut]);
            assert!(o == 1 || o == 6, "{o}");
        }
    }

    #[test]
    fn transforms_match_opencv() {
        // 3 x 2:  0 1 2 / 3 4 5
        let img = || GrayImage::from_vec((0..6).collect(), 3, 2).unwrap();
        let t = |o| {
            let r = apply(img(), o).unwrap();
            (r.width(), r.height(), r.as_bytes().to_vec())
        };
        assert_eq!(t(1), (3, 2, vec![0, 1, 2, 3, 4, 5]));
        assert_eq!(t(2), (3, 2, vec![2, 1, 0, 5, 4, 3]));
        assert_eq!(t(3), (3, 2, vec![5, 4, 3, 2, 1, 0]));
        assert_eq!(t(4), (3, 2, vec![3, 4, 5, 0, 1, 2]));
        assert_eq!(t(5), (2, 3, vec![0, 3, 1, 4, 2, 5]));
        // 6: 90 degrees clockwise.
        assert_eq!(t(6), (2, 3, vec![3, 0, 4, 1, 5, 2]));
        assert_eq!(t(7), (2, 3, vec![5, 2, 4, 1, 3, 0]));
        // 8: 90 degrees counter-clockwise.
        assert_eq!(t(8), (2, 3, vec![2, 5, 1, 4, 0, 3]));
    }
}
