//! Histogram sites (section 4.5 of the paper): the pixels at the modal intensity `M`, at the
//! extreme intensities `M_1 = min I` and `M_2 = max I`, and at the displaced modal intensity
//! `M_d = M - a` (the paper's "dominant" sites).
//!
//! Images are borrowed 8-bit rasters `(data, width, height, stride)`: `height` rows of `stride`
//! bytes, the first `width` of each used. A site is a pixel centre `(column, row)` (the library's
//! pixel convention, see [`crate::geometry`]).
//!
//! Such pixel sets can be huge (a flat background), so every generator takes a [`SiteCap`]
//! applied deterministically in raster order (row by row, left to right).

use crate::centroidal::check_view;
use crate::error::{Error, Result};
use crate::geometry::Point;

/// A deterministic limit on the number of sites taken from a pixel set.
///
/// The candidates are the matching pixels in raster order. First, when `min_spacing > 0`, a
/// candidate is kept only if no kept site lies closer than `min_spacing` pixels (greedy, in
/// raster order). Then, when `max_count > 0` and more than `max_count` remain, `max_count`
/// of them are taken spread evenly over that order: the `k`-th kept site is the candidate of
/// index `floor(k * n / max_count)` of the `n` remaining.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SiteCap {
    /// At most this many sites (0: no limit).
    pub max_count: usize,
    /// Minimum distance between kept sites in pixels (0: no spacing rule).
    pub min_spacing: f64,
}

impl SiteCap {
    /// No limit.
    pub const fn none() -> Self {
        SiteCap {
            max_count: 0,
            min_spacing: 0.0,
        }
    }

    /// At most `n` sites, spread evenly.
    pub fn count(n: usize) -> Self {
        SiteCap {
            max_count: n,
            min_spacing: 0.0,
        }
    }

    /// Sites at least `d` pixels apart.
    pub fn spacing(d: f64) -> Self {
        SiteCap {
            max_count: 0,
            min_spacing: d,
        }
    }

    fn validate(&self) -> Result<()> {
        if !self.min_spacing.is_finite() || self.min_spacing < 0.0 {
            return Err(Error::invalid(format!(
                "site cap: min_spacing must be finite and >= 0, got {}",
                self.min_spacing
            )));
        }
        Ok(())
    }

    /// Applies the cap to candidates given in raster order.
    fn apply(&self, candidates: Vec<Point>) -> Vec<Point> {
        let spaced = if self.min_spacing > 0.0 {
            min_spacing(candidates, self.min_spacing)
        } else {
            candidates
        };
        let n = spaced.len();
        let m = self.max_count;
        if m == 0 || n <= m {
            return spaced;
        }
        (0..m)
            .map(|k| spaced[((k as u128 * n as u128) / m as u128) as usize])
            .collect()
    }
}

/// Greedy raster-order thinning with a background grid of cell size `d`.
fn min_spacing(candidates: Vec<Point>, d: f64) -> Vec<Point> {
    use std::collections::HashMap;
    let d2 = d * d;
    let key = |p: Point| ((p.x / d).floor() as i64, (p.y / d).floor() as i64);
    let mut grid: HashMap<(i64, i64), Vec<Point>> = HashMap::new();
    let mut out = Vec::new();
    for p in candidates {
        let (kx, ky) = key(p);
        let near = (-1..=1).any(|oy| {
            (-1..=1).any(|ox| {
                grid.get(&(kx + ox, ky + oy))
                    .is_some_and(|v| v.iter().any(|q| (*q - p).norm2() < d2))
            })
        });
        if !near {
            grid.entry((kx, ky)).or_default().push(p);
            out.push(p);
        }
    }
    out
}

/// The intensity histogram: `h[k]` = number of pixels of intensity `k`.
///
/// Errors: an empty image, a stride below the width, a buffer too small.
pub fn histogram(data: &[u8], width: usize, height: usize, stride: usize) -> Result<[u64; 256]> {
    check_view(data, width, height, stride)?;
    let mut h = [0u64; 256];
    for j in 0..height {
        for &v in &data[j * stride..j * stride + width] {
            h[v as usize] += 1;
        }
    }
    Ok(h)
}

/// The modal intensity `M` (the most frequent one; ties go to the smallest intensity).
pub fn modal_intensity(data: &[u8], width: usize, height: usize, stride: usize) -> Result<u8> {
    let h = histogram(data, width, height, stride)?;
    Ok(mode_of(&h))
}

fn mode_of(h: &[u64; 256]) -> u8 {
    let mut best = 0;
    for k in 1..256 {
        if h[k] > h[best] {
            best = k;
        }
    }
    best as u8
}

/// Pixel centres whose intensity satisfies `pred`, in raster order.
fn pixels_where(
    data: &[u8],
    width: usize,
    height: usize,
    stride: usize,
    pred: impl Fn(u8) -> bool,
) -> Vec<Point> {
    let mut out = Vec::new();
    for j in 0..height {
        for (i, &v) in data[j * stride..j * stride + width].iter().enumerate() {
            if pred(v) {
                out.push(Point::new(i as f64, j as f64));
            }
        }
    }
    out
}

/// Modal sites: the pixels at the modal intensity `M` ([`modal_intensity`]), capped.
///
/// Errors: an empty image or bad view, a negative or non-finite spacing.
pub fn modal_sites(
    data: &[u8],
    width: usize,
    height: usize,
    stride: usize,
    cap: SiteCap,
) -> Result<Vec<Point>> {
    dominant_sites(data, width, height, stride, 0, cap)
}

/// Displaced-modal ("dominant") sites: the pixels at intensity `M_d = M - a`, capped. `a = 0`
/// gives the modal sites. The result is empty when no pixel has intensity `M - a`.
///
/// Errors: `a > M` (the message gives `M`), an empty image or bad view, a bad cap.
pub fn dominant_sites(
    data: &[u8],
    width: usize,
    height: usize,
    stride: usize,
    a: u32,
    cap: SiteCap,
) -> Result<Vec<Point>> {
    cap.validate()?;
    let m = modal_intensity(data, width, height, stride)? as u32;
    if a > m {
        return Err(Error::invalid(format!(
            "displaced modal sites: a = {a} exceeds the modal intensity M = {m} (M - a must be >= 0)"
        )));
    }
    let target = (m - a) as u8;
    Ok(cap.apply(pixels_where(data, width, height, stride, |v| v == target)))
}

/// Extrema sites: the pixels at the minimum intensity `M_1`, then those at the maximum `M_2`,
/// each group capped separately (so a unique extremum is never dropped by the cap of the other
/// group). A constant image has `M_1 = M_2` and gives one group.
///
/// Errors: an empty image or bad view, a bad cap.
pub fn extrema_sites(
    data: &[u8],
    width: usize,
    height: usize,
    stride: usize,
    cap: SiteCap,
) -> Result<Vec<Point>> {
    cap.validate()?;
    let h = histogram(data, width, height, stride)?;
    let lo = (0..256).find(|&k| h[k] > 0).expect("non-empty image") as u8;
    let hi = (0..256).rev().find(|&k| h[k] > 0).expect("non-empty image") as u8;
    let mut out = cap.apply(pixels_where(data, width, height, stride, |v| v == lo));
    if hi != lo {
        out.extend(cap.apply(pixels_where(data, width, height, stride, |v| v == hi)));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::ErrorKind;
    use crate::geometry::Rect;

    /// 6 x 4 image with stride 8 (padding bytes 99 must be ignored).
    fn img() -> (Vec<u8>, usize, usize, usize) {
        let rows: [[u8; 6]; 4] = [
            [5, 5, 7, 9, 5, 1],
            [5, 3, 3, 5, 200, 5],
            [7, 7, 3, 5, 5, 1],
            [5, 9, 9, 3, 3, 200],
        ];
        let stride = 8;
        let mut d = vec![99u8; stride * 4];
        for (j, r) in rows.iter().enumerate() {
            d[j * stride..j * stride + 6].copy_from_slice(r);
        }
        (d, 6, 4, stride)
    }

    #[test]
    fn modal_extrema_and_dominant() {
        let (d, w, h, s) = img();
        let hist = histogram(&d, w, h, s).unwrap();
        assert_eq!(hist.iter().sum::<u64>(), 24);
        assert_eq!(hist[99], 0);
        assert_eq!(modal_intensity(&d, w, h, s).unwrap(), 5);
        let m = modal_sites(&d, w, h, s, SiteCap::none()).unwrap();
        assert_eq!(m.len(), 9);
        assert_eq!(m[0], Point::new(0.0, 0.0));
        assert_eq!(m[3], Point::new(0.0, 1.0));
        assert_eq!(m[4], Point::new(3.0, 1.0));
        let e = extrema_sites(&d, w, h, s, SiteCap::none()).unwrap();
        assert_eq!(
            e,
            vec![
                Point::new(5.0, 0.0),
                Point::new(5.0, 2.0),
                Point::new(4.0, 1.0),
                Point::new(5.0, 3.0)
            ]
        );
        // M - 2 = 3: five pixels.
        let dm = dominant_sites(&d, w, h, s, 2, SiteCap::none()).unwrap();
        assert_eq!(dm.len(), 5);
        assert!(dm.iter().all(|p| d[p.y as usize * s + p.x as usize] == 3));
        // M - 1 = 4: no pixel.
        assert!(dominant_sites(&d, w, h, s, 1, SiteCap::none())
            .unwrap()
            .is_empty());
        let dom = Rect::for_image(w, h);
        assert!(m.iter().chain(&e).chain(&dm).all(|&p| dom.contains(p)));
    }

    #[test]
    fn ties_go_to_the_smallest_intensity() {
        let d = [4u8, 4, 2, 2, 9];
        assert_eq!(modal_intensity(&d, 5, 1, 5).unwrap(), 2);
        // Constant image: one extrema group.
        assert_eq!(
            extrema_sites(&[7u8; 6], 3, 2, 3, SiteCap::none())
                .unwrap()
                .len(),
            6
        );
    }

    #[test]
    fn caps_are_deterministic() {
        // 100 x 50 image, all pixels at the mode.
        let d = vec![0u8; 100 * 50];
        let all = modal_sites(&d, 100, 50, 100, SiteCap::none()).unwrap();
        assert_eq!(all.len(), 5000);
        let c = modal_sites(&d, 100, 50, 100, SiteCap::count(7)).unwrap();
        assert_eq!(c.len(), 7);
        assert_eq!(c, modal_sites(&d, 100, 50, 100, SiteCap::count(7)).unwrap());
        let idx: Vec<usize> = c
            .iter()
            .map(|p| p.y as usize * 100 + p.x as usize)
            .collect();
        assert_eq!(idx, (0..7).map(|k| k * 5000 / 7).collect::<Vec<_>>());
        let sp = modal_sites(&d, 100, 50, 100, SiteCap::spacing(10.0)).unwrap();
        for (k, a) in sp.iter().enumerate() {
            for b in &sp[k + 1..] {
                assert!((*a - *b).norm2() >= 100.0);
            }
        }
        // Greedy thinning is maximal: every candidate pixel is within the spacing of a kept site.
        assert!(all
            .iter()
            .all(|p| sp.iter().any(|q| (*q - *p).norm2() < 100.0)));
        assert_eq!(sp[1], Point::new(10.0, 0.0));
        assert_eq!(
            sp,
            modal_sites(&d, 100, 50, 100, SiteCap::spacing(10.0)).unwrap()
        );
        let both = modal_sites(
            &d,
            100,
            50,
            100,
            SiteCap {
                max_count: 5,
                min_spacing: 10.0,
            },
        )
        .unwrap();
        assert_eq!(
            both,
            (0..5).map(|k| sp[k * sp.len() / 5]).collect::<Vec<_>>()
        );
        // Each extrema group is capped separately: the unique maximum survives.
        let mut e = vec![0u8; 1000];
        e[999] = 255;
        let x = extrema_sites(&e, 1000, 1, 1000, SiteCap::count(3)).unwrap();
        assert_eq!(x.len(), 4);
        assert_eq!(x[3], Point::new(999.0, 0.0));
    }

    #[test]
    fn bad_input_gives_clear_errors() {
        let e = modal_sites(&[], 0, 0, 0, SiteCap::none()).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InvalidArgument);
        assert!(e.message().contains("empty image"), "{e}");
        let (d, w, h, s) = img();
        let e = dominant_sites(&d, w, h, s, 6, SiteCap::none()).unwrap_err();
        assert!(e.message().contains("M = 5"), "{e}");
        assert_eq!(
            histogram(&d, w, h, 5).unwrap_err().kind(),
            ErrorKind::InvalidArgument
        );
        assert_eq!(
            histogram(&d[..20], w, h, s).unwrap_err().kind(),
            ErrorKind::BufferTooSmall
        );
        assert!(modal_sites(&d, w, h, s, SiteCap::spacing(-1.0)).is_err());
        assert!(extrema_sites(&d, w, h, s, SiteCap::spacing(f64::NAN)).is_err());
    }
}
