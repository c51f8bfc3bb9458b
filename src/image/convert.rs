//! Colour to gray, bit for bit as OpenCV 4's `cvtColor(..., COLOR_BGR2GRAY)`.

use super::{GrayImage, GrayView};
use crate::error::{checked_mul, Result};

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

#[cfg(test)]
mod tests {
    use super::*;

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
}
