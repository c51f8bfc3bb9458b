//! Canny edges matching OpenCV 4.6's `cv::Canny(src, edges, low, high, apertureSize, L2gradient)`
//! on 8-bit images, and edge pixels as sites.
//!
//! OpenCV's conventions, reproduced: Sobel derivatives of aperture 3, 5 or 7 with
//! `BORDER_REPLICATE` as 16-bit integers (aperture 7 scaled by 1/16 with round-half-even, the
//! thresholds divided by 16 too); magnitude `|dx| + |dy|` (L1) or `dx^2 + dy^2` (L2, thresholds
//! clamped to 32767 and squared); thresholds swapped when `low > high` and floored to integers;
//! non-maximum suppression in four directions chosen by fixed-point tangent comparisons
//! (tan 22.5 deg = 13573 / 2^15), comparing strictly against one neighbour and non-strictly
//! against the other exactly as OpenCV does; magnitudes outside the image are zero; hysteresis
//! links candidates (local maxima above `low`) 8-connected to pixels above `high`.

use super::num_threads;
use crate::error::{check_finite, Error, ErrorKind, Result};
use crate::filters::{
    border_index, correlate_row, pad_row, row_chunks, sobel_kernels, Border, RowRing,
};
use crate::geometry::Point;
use crate::image::{GrayImage, GrayView};

/// Parameters of [`canny`], named as in OpenCV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CannyParams {
    /// First hysteresis threshold (the smaller of the two is used for linking).
    pub low: f64,
    /// Second hysteresis threshold (the larger starts edges).
    pub high: f64,
    /// Sobel aperture: 3, 5 or 7.
    pub aperture_size: usize,
    /// Use the L2 gradient magnitude instead of L1.
    pub l2_gradient: bool,
}

impl Default for CannyParams {
    /// `Canny(src, 50, 150, 3, false)`.
    fn default() -> Self {
        CannyParams {
            low: 50.0,
            high: 150.0,
            aperture_size: 3,
            l2_gradient: false,
        }
    }
}

/// Deterministic thinning of edge sites (edge pixels are many and clustered).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Thinning {
    /// Every edge pixel.
    #[default]
    None,
    /// Every k-th edge pixel in raster order, starting with the first (`k >= 1`).
    EveryKth(usize),
    /// At most `m` edge pixels spread evenly over the raster order: of `n > m` pixels, those of
    /// index `floor(i * n / m)`, `i = 0..m`.
    AtMost(usize),
}

/// The indices kept by `thinning` out of `n` items, increasing.
pub fn thin_indices(n: usize, thinning: Thinning) -> Result<Vec<usize>> {
    match thinning {
        Thinning::None => Ok((0..n).collect()),
        Thinning::EveryKth(0) => Err(Error::invalid("thinning step k must be at least 1")),
        Thinning::EveryKth(k) => Ok((0..n).step_by(k).collect()),
        Thinning::AtMost(m) if m >= n => Ok((0..n).collect()),
        Thinning::AtMost(m) => Ok((0..m)
            .map(|i| ((i as u128 * n as u128) / m as u128) as usize)
            .collect()),
    }
}

/// Integer thresholds as OpenCV derives them.
fn thresholds(p: &CannyParams) -> Result<(i32, i32)> {
    let mut low = check_finite(p.low, || "Canny low threshold".into())?;
    let mut high = check_finite(p.high, || "Canny high threshold".into())?;
    sobel_kernels(p.aperture_size)?;
    if p.aperture_size == 7 {
        low /= 16.0;
        high /= 16.0;
    }
    if low > high {
        std::mem::swap(&mut low, &mut high);
    }
    if p.l2_gradient {
        low = low.min(32767.0);
        high = high.min(32767.0);
        if low > 0.0 {
            low *= low;
        }
        if high > 0.0 {
            high *= high;
        }
    }
    let f = |v: f64| v.floor().clamp(i32::MIN as f64, i32::MAX as f64) as i32;
    Ok((f(low), f(high)))
}

/// The Canny edge map (0 or 255), as `cv::Canny`.
pub fn canny(view: &GrayView<'_>, params: &CannyParams) -> Result<GrayImage> {
    crate::limits::check_image(
        view.width(),
        view.height(),
        crate::limits::DETECTOR_BYTES_PER_PIXEL,
        "Canny",
    )?;
    let mut out = GrayImage::filled(view.width(), view.height(), 0)?;
    let w = view.width();
    canny_into(view, params, out.as_bytes_mut(), w)?;
    Ok(out)
}

/// Writes the edge map into `out`, row `y` at `out[y * out_stride ..]`.
pub fn canny_into(
    view: &GrayView<'_>,
    params: &CannyParams,
    out: &mut [u8],
    out_stride: usize,
) -> Result<()> {
    let (w, h) = (view.width(), view.height());
    crate::limits::check_image(w, h, crate::limits::DETECTOR_BYTES_PER_PIXEL, "Canny")?;
    if out_stride < w {
        return Err(Error::invalid(format!(
            "output stride {out_stride} is smaller than the width {w}"
        )));
    }
    let needed = out_stride
        .checked_mul(h - 1)
        .and_then(|n| n.checked_add(w))
        .ok_or_else(|| Error::overflow("output stride * height overflows"))?;
    if out.len() < needed {
        return Err(Error::new(
            ErrorKind::BufferTooSmall,
            format!("output buffer has {} bytes, {needed} needed", out.len()),
        ));
    }
    let (map, ms) = edge_map(view, params)?;
    for y in 0..h {
        let src = &map[(y + 1) * ms + 1..(y + 1) * ms + 1 + w];
        let dst = &mut out[y * out_stride..y * out_stride + w];
        for (d, &m) in dst.iter_mut().zip(src) {
            *d = if m == 2 { 255 } else { 0 };
        }
    }
    Ok(())
}

/// The edge pixels of [`canny`] in raster order, as `(column, row)`.
pub fn canny_pixels(view: &GrayView<'_>, params: &CannyParams) -> Result<Vec<(u32, u32)>> {
    if view.width() > u32::MAX as usize || view.height() > u32::MAX as usize {
        return Err(Error::overflow(
            "image too large for 32-bit pixel coordinates",
        ));
    }
    let (map, ms) = edge_map(view, params)?;
    let mut out = Vec::new();
    for y in 0..view.height() {
        let row = &map[(y + 1) * ms + 1..(y + 1) * ms + 1 + view.width()];
        for (x, &m) in row.iter().enumerate() {
            if m == 2 {
                out.push((x as u32, y as u32));
            }
        }
    }
    Ok(out)
}

/// Edge pixels as sites (pixel centres), thinned deterministically.
pub fn canny_sites(
    view: &GrayView<'_>,
    params: &CannyParams,
    thinning: Thinning,
) -> Result<Vec<Point>> {
    let px = canny_pixels(view, params)?;
    Ok(thin_indices(px.len(), thinning)?
        .into_iter()
        .map(|i| Point::new(px[i].0 as f64, px[i].1 as f64))
        .collect())
}

/// The fewest pixels of a band worth a thread of its own.
const BAND_PIXELS: usize = 1 << 18;

/// The hysteresis map, `(w + 2) x (h + 2)` with a border of 1: 0 candidate, 1 not an edge,
/// 2 edge. Returns the map and its row step.
fn edge_map(view: &GrayView<'_>, params: &CannyParams) -> Result<(Vec<u8>, usize)> {
    let (low, high) = thresholds(params)?;
    let (w, h) = (view.width(), view.height());
    let ms = w + 2;
    let total = crate::error::checked_mul(ms, h + 2, "Canny map size")?;
    if total > u32::MAX as usize {
        return Err(Error::overflow("image too large for the Canny map"));
    }
    let mut map = vec![1u8; total];
    // Bands of at least BAND_PIXELS: at 512x512 (0.8 ms on one thread) waking a second
    // thread cost more than it saved (1.06 ms on two).
    let chunks = row_chunks(h, num_threads(), (BAND_PIXELS / w.max(1)).max(32));
    let mut seeds: Vec<u32>;
    {
        let body = &mut map[ms..(h + 1) * ms];
        if chunks.len() == 1 {
            seeds = Vec::new();
            nms_band(view, params, low, high, 0, h, body, &mut seeds);
        } else {
            let mut bands = Vec::new();
            let mut rest: &mut [u8] = body;
            for &(y0, y1) in &chunks {
                let (band, tail) = std::mem::take(&mut rest).split_at_mut((y1 - y0) * ms);
                rest = tail;
                bands.push((y0, y1, band, Vec::new()));
            }
            rayon::scope(|s| {
                for (y0, y1, band, seeds) in bands.iter_mut() {
                    let (y0, y1) = (*y0, *y1);
                    s.spawn(move |_| nms_band(view, params, low, high, y0, y1, band, seeds));
                }
            });
            seeds = bands.into_iter().flat_map(|b| b.3).collect();
        }
    }
    // Hysteresis: grow edges from the seeds through 8-connected candidates.
    let mut stack = seeds;
    let offs = [
        -(ms as isize) - 1,
        -(ms as isize),
        -(ms as isize) + 1,
        -1,
        1,
        ms as isize - 1,
        ms as isize,
        ms as isize + 1,
    ];
    // Every index on the stack is an interior pixel of the map (a seed, or a candidate: the
    // one-pixel border is 1, never a candidate), so its eight neighbours are inside the map.
    debug_assert!(stack.iter().all(|&i| {
        let (x, y) = (i as usize % ms, i as usize / ms);
        x >= 1 && x <= w && y >= 1 && y <= h
    }));
    let cells = map.as_mut_ptr();
    while let Some(i) = stack.pop() {
        for &o in &offs {
            let n = (i as isize + o) as usize;
            // SAFETY: `i` is interior (above), so `n = i + o` is in `0..map.len()`.
            unsafe {
                if *cells.add(n) == 0 {
                    *cells.add(n) = 2;
                    stack.push(n as u32);
                }
            }
        }
    }
    Ok((map, ms))
}

#[allow(clippy::too_many_arguments)]
fn nms_band(
    view: &GrayView<'_>,
    p: &CannyParams,
    low: i32,
    high: i32,
    y0: usize,
    y1: usize,
    band: &mut [u8],
    seeds: &mut Vec<u32>,
) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2.
            unsafe { nms_band_avx2(view, p, low, high, y0, y1, band, seeds) };
            return;
        }
    }
    nms_band_generic(view, p, low, high, y0, y1, band, seeds);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn nms_band_avx2(
    view: &GrayView<'_>,
    p: &CannyParams,
    low: i32,
    high: i32,
    y0: usize,
    y1: usize,
    band: &mut [u8],
    seeds: &mut Vec<u32>,
) {
    nms_band_generic(view, p, low, high, y0, y1, band, seeds);
}

/// Round half to even of `v / 16` (OpenCV's rounding of the aperture-7 derivatives).
#[inline(always)]
fn div16_round_even(v: i32) -> i32 {
    let q = v >> 4;
    let r = v & 15;
    if r > 8 || (r == 8 && (q & 1) == 1) {
        q + 1
    } else {
        q
    }
}

struct Rows<'v, 'a> {
    view: &'v GrayView<'a>,
    ksize: usize,
    smooth: &'static [i32],
    deriv: &'static [i32],
    /// Per source row: `[horizontal derivative (w) | horizontal smoothing (w)]`.
    hrows: RowRing<i32>,
    /// Per image row: `[0, magnitude (w), 0 | dx (w) | dy (w)]`.
    grad: RowRing<i32>,
    pad: Vec<i32>,
    l2: bool,
}

impl Rows<'_, '_> {
    #[inline(always)]
    fn hrow(&mut self, r: usize) {
        let w = self.view.width();
        pad_row(
            self.view.row(r),
            self.ksize / 2,
            Border::Replicate,
            &mut self.pad,
        );
        let dst = self.hrows.claim(r);
        let (d, s) = dst.split_at_mut(w);
        correlate_row(&self.pad, self.deriv, d);
        correlate_row(&self.pad, self.smooth, s);
    }

    /// Row `y` of the gradient for aperture 3, straight from the three source rows in one
    /// pass: `dx = sum [1 2 1]_k (r_k[x+1] - r_k[x-1])`, `dy = sum [-1 0 1]_k (r_k[x-1] +
    /// 2 r_k[x] + r_k[x+1])`, replicated borders. Exact integers (|dx|, |dy| <= 1020, so no
    /// clamping to 16 bits), the same values as the separable passes.
    #[inline(always)]
    fn grad_row3(&mut self, y: usize) {
        let (w, h) = (self.view.width(), self.view.height());
        let r0 = self
            .view
            .row(border_index(y as isize - 1, h, Border::Replicate));
        let r1 = self.view.row(y);
        let r2 = self
            .view
            .row(border_index(y as isize + 1, h, Border::Replicate));
        let l2 = self.l2;
        let dst = self.grad.claim(y);
        dst[0] = 0;
        dst[w + 1] = 0;
        let (mag, rest) = dst.split_at_mut(w + 2);
        let (dx, dy) = rest.split_at_mut(w);
        let mag = &mut mag[1..w + 1];
        let px = |x: usize, xl: usize, xr: usize| {
            let (a0, b0, c0) = (r0[xl] as i32, r0[x] as i32, r0[xr] as i32);
            let (a1, c1) = (r1[xl] as i32, r1[xr] as i32);
            let (a2, b2, c2) = (r2[xl] as i32, r2[x] as i32, r2[xr] as i32);
            let gx = (c0 - a0) + 2 * (c1 - a1) + (c2 - a2);
            let gy = (a2 + 2 * b2 + c2) - (a0 + 2 * b0 + c0);
            let m = if l2 {
                gx * gx + gy * gy
            } else {
                gx.abs() + gy.abs()
            };
            (gx, gy, m)
        };
        let mut edge = |x: usize| {
            let (gx, gy, m) = px(x, x.saturating_sub(1), (x + 1).min(w - 1));
            dx[x] = gx;
            dy[x] = gy;
            mag[x] = m;
        };
        edge(0);
        if w > 1 {
            edge(w - 1);
        }
        if w > 2 {
            let n = w - 2;
            let (r0, r1, r2) = (&r0[..w], &r1[..w], &r2[..w]);
            let (dx, dy, mag) = (&mut dx[1..w - 1], &mut dy[1..w - 1], &mut mag[1..w - 1]);
            // One vector loop, L1 and L2 apart.
            macro_rules! interior {
                ($m:expr) => {
                    for i in 0..n {
                        let (a0, b0, c0) = (r0[i] as i32, r0[i + 1] as i32, r0[i + 2] as i32);
                        let (a1, c1) = (r1[i] as i32, r1[i + 2] as i32);
                        let (a2, b2, c2) = (r2[i] as i32, r2[i + 1] as i32, r2[i + 2] as i32);
                        let gx = (c0 - a0) + 2 * (c1 - a1) + (c2 - a2);
                        let gy = (a2 + 2 * b2 + c2) - (a0 + 2 * b0 + c0);
                        dx[i] = gx;
                        dy[i] = gy;
                        mag[i] = $m(gx, gy);
                    }
                };
            }
            if l2 {
                interior!(|a: i32, b: i32| a * a + b * b);
            } else {
                interior!(|a: i32, b: i32| a.abs() + b.abs());
            }
        }
    }

    #[inline(always)]
    fn grad_row(&mut self, y: usize) {
        let w = self.view.width();
        let h = self.view.height();
        let kr = self.ksize / 2;
        if self.ksize == 3 {
            self.grad_row3(y);
            return;
        }
        let mut src = [0usize; 7];
        for (i, s) in src.iter_mut().enumerate().take(self.ksize) {
            let r = border_index(y as isize - kr as isize + i as isize, h, Border::Replicate);
            if !self.hrows.has(r) {
                self.hrow(r);
            }
            *s = r;
        }
        let mut grad = std::mem::replace(&mut self.grad, RowRing::new(0, 0));
        {
            let dst = grad.claim(y);
            let (mag, rest) = dst.split_at_mut(w + 2);
            let (dx, dy) = rest.split_at_mut(w);
            dx.fill(0);
            dy.fill(0);
            for (k, &sr) in src.iter().enumerate().take(self.ksize) {
                let row = self.hrows.row(sr);
                let (hd, hs) = row.split_at(w);
                let (cs, cd) = (self.smooth[k], self.deriv[k]);
                for (o, &v) in dx.iter_mut().zip(hd) {
                    *o += cs * v;
                }
                if cd != 0 {
                    for (o, &v) in dy.iter_mut().zip(hs) {
                        *o += cd * v;
                    }
                }
            }
            // Separate loops (not a chained iterator) so that they vectorise.
            for d in [&mut *dx, &mut *dy] {
                if self.ksize == 7 {
                    for v in d.iter_mut() {
                        *v = div16_round_even(*v);
                    }
                }
                for v in d.iter_mut() {
                    *v = (*v).clamp(i16::MIN as i32, i16::MAX as i32);
                }
            }
            mag[0] = 0;
            mag[w + 1] = 0;
            let m = &mut mag[1..w + 1];
            if self.l2 {
                for ((o, &a), &b) in m.iter_mut().zip(dx.iter()).zip(dy.iter()) {
                    *o = a * a + b * b;
                }
            } else {
                for ((o, &a), &b) in m.iter_mut().zip(dx.iter()).zip(dy.iter()) {
                    *o = a.abs() + b.abs();
                }
            }
        }
        self.grad = grad;
    }
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn nms_band_generic(
    view: &GrayView<'_>,
    p: &CannyParams,
    low: i32,
    high: i32,
    y0: usize,
    y1: usize,
    band: &mut [u8],
    seeds: &mut Vec<u32>,
) {
    let (w, h) = (view.width(), view.height());
    let ms = w + 2;
    let (smooth, deriv) = sobel_kernels(p.aperture_size).expect("validated");
    let mut rows = Rows {
        view,
        ksize: p.aperture_size,
        smooth,
        deriv,
        // Aperture 3 reads the source rows directly (`grad_row3`).
        hrows: RowRing::new(
            p.aperture_size + 2,
            if p.aperture_size == 3 { 0 } else { 2 * w },
        ),
        grad: RowRing::new(4, 3 * w + 2),
        pad: vec![
            0;
            if p.aperture_size == 3 {
                0
            } else {
                w + 2 * (p.aperture_size / 2)
            }
        ],
        l2: p.l2_gradient,
    };
    let zero = vec![0i32; w + 2];
    for y in y0..y1 {
        for r in [y.wrapping_sub(1), y, y + 1] {
            if r < h && !rows.grad.has(r) {
                rows.grad_row(r);
            }
        }
        let cur = rows.grad.row(y);
        let mag_a = &cur[..w + 2];
        let dx = &cur[w + 2..2 * w + 2];
        let dy = &cur[2 * w + 2..3 * w + 2];
        let mag_p = if y > 0 {
            &rows.grad.row(y - 1)[..w + 2]
        } else {
            &zero[..]
        };
        let mag_n = if y + 1 < h {
            &rows.grad.row(y + 1)[..w + 2]
        } else {
            &zero[..]
        };
        let mrow = &mut band[(y - y0) * ms..(y - y0 + 1) * ms];
        let base = ((y + 1) * ms + 1) as u32;
        let out = &mut mrow[1..w + 1];
        // Spans of 32 pixels: one with no magnitude above `low` (most of a smooth image) is
        // all "not an edge"; the others go through the vector loop, then give their seeds.
        let mut j0 = 0;
        while j0 < w {
            let j1 = (j0 + 32).min(w);
            let span = &mut out[j0..j1];
            if !mag_a[j0 + 1..j1 + 1]
                .iter()
                .fold(false, |acc, &m| acc | (m > low))
            {
                span.fill(1);
            } else {
                suppress_span(
                    &mag_p[j0..j1 + 2],
                    &mag_a[j0..j1 + 2],
                    &mag_n[j0..j1 + 2],
                    &dx[j0..j1],
                    &dy[j0..j1],
                    low,
                    high,
                    span,
                );
                // A bit per strong pixel of the span, then its set bits.
                let mut strong = span
                    .iter()
                    .enumerate()
                    .fold(0u32, |m, (i, &v)| m | (u32::from(v == 2) << i));
                while strong != 0 {
                    seeds.push(base + (j0 + strong.trailing_zeros() as usize) as u32);
                    strong &= strong - 1;
                }
            }
            j0 = j1;
        }
    }
}

/// Non-maximum suppression of a span of a row, branch-free so that it is one vector loop: 1
/// not an edge, 0 a candidate (a local maximum above `low`), 2 a local maximum above `high`.
///
/// `mag_*` are the magnitudes of the rows above, at and below from one pixel left of the span
/// to one right (`w + 2` values, zero outside the image); `dx`, `dy` the span's derivatives. The direction is OpenCV's: horizontal
/// when `|dy| 2^15 < |dx| tan(22.5) 2^15`, vertical when above `|dx| tan(67.5) 2^15`, else the
/// diagonal whose sign is that of `dx dy`; the maximum is strict against the first neighbour
/// and, horizontally and vertically, non-strict against the second.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn suppress_span(
    mag_p: &[i32],
    mag_a: &[i32],
    mag_n: &[i32],
    dx: &[i32],
    dy: &[i32],
    low: i32,
    high: i32,
    out: &mut [u8],
) {
    const TG22: i32 = 13573;
    let w = out.len();
    let (mag_p, mag_a, mag_n) = (&mag_p[..w + 2], &mag_a[..w + 2], &mag_n[..w + 2]);
    let (dx, dy) = (&dx[..w], &dy[..w]);
    for j in 0..w {
        let m = mag_a[j + 1];
        let (xs, ys) = (dx[j], dy[j]);
        let x = xs.wrapping_abs();
        let yy = ys.wrapping_abs() << 15;
        let tg22x = x.wrapping_mul(TG22);
        let tg67x = tg22x.wrapping_add(x << 16);
        // All-ones / all-zero masks, selections by bit operations: the compiler makes index
        // selections (`if c { a[j] } else { b[j] }`) into per-lane gathers.
        let horizontal = -i32::from(yy < tg22x);
        let vertical = !horizontal & -i32::from(yy > tg67x);
        let diagonal = !horizontal & !vertical;
        let differ = (xs ^ ys) >> 31;
        let sel = |mask: i32, a: i32, b: i32| (a & mask) | (b & !mask);
        let (left, right) = (mag_a[j], mag_a[j + 2]);
        let (up_left, up, up_right) = (mag_p[j], mag_p[j + 1], mag_p[j + 2]);
        let (down_left, down, down_right) = (mag_n[j], mag_n[j + 1], mag_n[j + 2]);
        let diag_first = sel(differ, up_right, up_left);
        let diag_second = sel(differ, down_left, down_right);
        let first = sel(horizontal, left, sel(vertical, up, diag_first));
        let second = sel(horizontal, right, sel(vertical, down, diag_second));
        // `m > second` on the diagonal is `m >= second + 1`: no magnitude is 2^31 - 1 (L1 ones
        // are below 2^17, and a sum of two squares is never 3 mod 4).
        let keep = (m > low) & (m > first) & (m >= second.wrapping_add(diagonal & 1));
        let strong = m > high;
        out[j] = if keep { u8::from(strong) * 2 } else { 1 };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_image_has_no_edges() {
        let img = GrayImage::filled(33, 21, 200).unwrap();
        let e = canny(&img.view(), &CannyParams::default()).unwrap();
        assert!(e.as_bytes().iter().all(|&v| v == 0));
        assert!(
            canny_sites(&img.view(), &CannyParams::default(), Thinning::None)
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn step_edge_is_one_pixel_wide() {
        let (w, h) = (40, 30);
        let mut v = vec![0u8; w * h];
        for y in 0..h {
            for x in 20..w {
                v[y * w + x] = 200;
            }
        }
        let img = GrayImage::from_vec(v, w, h).unwrap();
        for ap in [3, 5, 7] {
            for l2 in [false, true] {
                let p = CannyParams {
                    aperture_size: ap,
                    l2_gradient: l2,
                    ..CannyParams::default()
                };
                let px = canny_pixels(&img.view(), &p).unwrap();
                assert_eq!(px.len(), h, "aperture {ap} l2 {l2}: {px:?}");
                let x0 = px[0].0;
                assert!(x0 == 19 || x0 == 20);
                assert!(px.iter().all(|&(x, _)| x == x0));
            }
        }
    }

    #[test]
    fn thresholds_follow_opencv() {
        let p = CannyParams {
            low: 150.0,
            high: 50.5,
            ..CannyParams::default()
        };
        assert_eq!(thresholds(&p).unwrap(), (50, 150));
        let p = CannyParams {
            l2_gradient: true,
            low: 10.5,
            high: 40000.0,
            ..CannyParams::default()
        };
        assert_eq!(thresholds(&p).unwrap(), (110, 32767 * 32767));
        let p = CannyParams {
            aperture_size: 7,
            low: 100.0,
            high: 300.0,
            ..CannyParams::default()
        };
        assert_eq!(thresholds(&p).unwrap(), (6, 18));
        assert!(thresholds(&CannyParams {
            aperture_size: 4,
            ..CannyParams::default()
        })
        .is_err());
        assert_eq!(
            thresholds(&CannyParams {
                low: f64::NAN,
                ..CannyParams::default()
            })
            .unwrap_err()
            .kind(),
            ErrorKind::NonFinite
        );
    }

    #[test]
    fn rounding_half_even() {
        assert_eq!(div16_round_even(8), 0);
        assert_eq!(div16_round_even(24), 2);
        assert_eq!(div16_round_even(25), 2);
        assert_eq!(div16_round_even(-8), 0);
        assert_eq!(div16_round_even(-24), -2);
        assert_eq!(div16_round_even(-25), -2);
        assert_eq!(div16_round_even(-23), -1);
    }

    /// The fused aperture-3 gradient against the Sobel sums written out, with replicated
    /// borders, on every small shape (1 to 5 pixels wide) and both magnitudes.
    #[test]
    fn aperture3_gradient_is_the_sobel_sum() {
        let mut s = 5u32;
        for (w, h) in [
            (1, 1),
            (1, 3),
            (2, 1),
            (2, 2),
            (3, 2),
            (4, 5),
            (5, 3),
            (37, 4),
        ] {
            let v: Vec<u8> = (0..w * h)
                .map(|_| {
                    s = s.wrapping_mul(1664525).wrapping_add(1013904223);
                    (s >> 24) as u8
                })
                .collect();
            let img = GrayImage::from_vec(v, w, h).unwrap();
            let view = img.view();
            let at = |x: isize, y: isize| {
                view.get(
                    x.clamp(0, w as isize - 1) as usize,
                    y.clamp(0, h as isize - 1) as usize,
                ) as i32
            };
            for l2 in [false, true] {
                let (smooth, deriv) = sobel_kernels(3).unwrap();
                let mut rows = Rows {
                    view: &view,
                    ksize: 3,
                    smooth,
                    deriv,
                    hrows: RowRing::new(5, 0),
                    grad: RowRing::new(4, 3 * w + 2),
                    pad: Vec::new(),
                    l2,
                };
                for y in 0..h {
                    rows.grad_row(y);
                    let g = rows.grad.row(y);
                    assert_eq!((g[0], g[w + 1]), (0, 0));
                    for x in 0..w {
                        let (xi, yi) = (x as isize, y as isize);
                        let mut gx = 0;
                        let mut gy = 0;
                        for k in -1..=1isize {
                            let sk = [1, 2, 1][(k + 1) as usize];
                            gx += sk * (at(xi + 1, yi + k) - at(xi - 1, yi + k));
                            gy += sk * (at(xi + k, yi + 1) - at(xi + k, yi - 1));
                        }
                        let m = if l2 {
                            gx * gx + gy * gy
                        } else {
                            gx.abs() + gy.abs()
                        };
                        let got = (g[x + 1], g[w + 2 + x], g[2 * w + 2 + x]);
                        assert_eq!(got, (m, gx, gy), "{w}x{h} at ({x}, {y}), l2 {l2}");
                    }
                }
            }
        }
    }

    #[test]
    fn thinning_is_deterministic() {
        assert_eq!(
            thin_indices(10, Thinning::EveryKth(3)).unwrap(),
            vec![0, 3, 6, 9]
        );
        assert_eq!(
            thin_indices(10, Thinning::AtMost(4)).unwrap(),
            vec![0, 2, 5, 7]
        );
        assert_eq!(thin_indices(3, Thinning::AtMost(4)).unwrap(), vec![0, 1, 2]);
        assert!(thin_indices(3, Thinning::EveryKth(0)).is_err());
    }

    #[test]
    fn bands_and_roi_agree() {
        // Tall enough for two bands of BAND_PIXELS (with two or more threads).
        let (w, h) = (300, 1800);
        assert!(row_chunks(h, 2, (BAND_PIXELS / w).max(32)).len() == 2);
        let mut s = 99u32;
        let v: Vec<u8> = (0..w * h)
            .map(|i| {
                s = s.wrapping_mul(1664525).wrapping_add(1013904223);
                (((i % w) * 2 + (i / w)) as u32 ^ (s >> 28)) as u8
            })
            .collect();
        let img = GrayImage::from_vec(v, w, h).unwrap();
        let p = CannyParams {
            low: 20.0,
            high: 60.0,
            ..CannyParams::default()
        };
        let a = canny(&img.view(), &p).unwrap();
        super::super::set_num_threads(1);
        let b = canny(&img.view(), &p).unwrap();
        super::super::set_num_threads(0);
        assert_eq!(a, b);
        let roi = img.view().roi(10, 7, 80, 60).unwrap();
        assert_eq!(
            canny(&roi, &p).unwrap(),
            canny(&roi.to_image().view(), &p).unwrap()
        );
        let mut small = vec![0u8; 10];
        assert_eq!(
            canny_into(&img.view(), &p, &mut small, w)
                .unwrap_err()
                .kind(),
            ErrorKind::BufferTooSmall
        );
    }
}
