//! Corner responses and corner sites, matching OpenCV 4.6's `cornerHarris`,
//! `cornerMinEigenVal` and `goodFeaturesToTrack` on 8-bit images.
//!
//! The response at a pixel comes from the gradient covariance matrix `M = [[a, b], [b, c]]`,
//! summed over a `block_size x block_size` box (anchor `block_size / 2`, un-normalised) of the
//! products of Sobel derivatives of aperture `ksize`, each derivative scaled by
//! `1 / (2^(ksize - 1) * block_size * 255)`; borders are `BORDER_REFLECT_101`. Harris is
//! `det M - k (tr M)^2`; the minimum eigenvalue is `(a + c)/2 - sqrt(((a - c)/2)^2 + b^2)`.
//!
//! The arithmetic follows OpenCV's float32 evaluation order (the Sobel kernels scaled in float,
//! fused multiply-adds where OpenCV's AVX2 code uses them, box sums in double), so responses
//! agree to the last bits in practice and the ranking of `goodFeaturesToTrack` is the same.
//! The work streams over rows through small ring buffers and is split into row bands over the
//! configured number of threads ([`super::set_num_threads`]).

use super::num_threads;
use crate::error::{Error, ErrorKind, Result};
use crate::filters::{border_index, pad_row, row_chunks, sobel_kernels, Border, RowRing};
use crate::geometry::Point;
use crate::image::{FloatImage, GrayView};

/// Which corner measure to compute.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CornerMeasure {
    /// Harris: `det M - k (tr M)^2` (`cv::cornerHarris`).
    Harris {
        /// The Harris free parameter (typically 0.04).
        k: f64,
    },
    /// The smaller eigenvalue of `M` (`cv::cornerMinEigenVal`, Shi-Tomasi).
    MinEigenVal,
}

fn validate(
    view: &GrayView<'_>,
    block_size: usize,
    ksize: usize,
    measure: CornerMeasure,
) -> Result<()> {
    if block_size == 0 || block_size > 255 {
        return Err(Error::invalid(format!(
            "block size {block_size} must be between 1 and 255"
        )));
    }
    sobel_kernels(ksize)?;
    if let CornerMeasure::Harris { k } = measure {
        crate::error::check_finite(k, || "Harris k".into())?;
    }
    let _ = view;
    Ok(())
}

/// The Harris response map of `cv::cornerHarris(src, dst, block_size, ksize, k)`.
pub fn corner_harris(
    view: &GrayView<'_>,
    block_size: usize,
    ksize: usize,
    k: f64,
) -> Result<FloatImage> {
    corner_response(view, block_size, ksize, CornerMeasure::Harris { k })
}

/// The response map of `cv::cornerMinEigenVal(src, dst, block_size, ksize)`.
pub fn corner_min_eigen_val(
    view: &GrayView<'_>,
    block_size: usize,
    ksize: usize,
) -> Result<FloatImage> {
    corner_response(view, block_size, ksize, CornerMeasure::MinEigenVal)
}

/// A response map of either measure.
pub fn corner_response(
    view: &GrayView<'_>,
    block_size: usize,
    ksize: usize,
    measure: CornerMeasure,
) -> Result<FloatImage> {
    crate::limits::check_image(
        view.width(),
        view.height(),
        crate::limits::DETECTOR_BYTES_PER_PIXEL,
        "the corner response",
    )?;
    let mut out = FloatImage::zeros(view.width(), view.height())?;
    let w = view.width();
    corner_response_into(view, block_size, ksize, measure, out.as_mut_slice(), w)?;
    Ok(out)
}

/// Writes a response map into `out`, row `y` at `out[y * out_stride ..]` (`out_stride >= width`,
/// `out.len() >= out_stride * (height - 1) + width`).
///
/// Errors: a bad block or aperture size, a non-finite Harris `k`, and a response that is not
/// finite (a Harris `k` so large that `k * trace^2` overflows float32: `VQ_STATUS_NON_FINITE`).
pub fn corner_response_into(
    view: &GrayView<'_>,
    block_size: usize,
    ksize: usize,
    measure: CornerMeasure,
    out: &mut [f32],
    out_stride: usize,
) -> Result<()> {
    response_into_unchecked(view, block_size, ksize, measure, out, out_stride)?;
    let (w, h) = (view.width(), view.height());
    for y in 0..h {
        let row = &out[y * out_stride..y * out_stride + w];
        // A branch-free count first (a vector loop); the position only when one is found.
        let non_finite = row
            .iter()
            .map(|v| u32::from(v.to_bits() & 0x7f80_0000 == 0x7f80_0000))
            .sum::<u32>();
        if non_finite == 0 {
            continue;
        }
        if let Some(x) = row.iter().position(|v| !v.is_finite()) {
            return Err(Error::non_finite(format!(
                "the corner response at pixel ({x}, {y}) is {}, not finite{}",
                row[x],
                match measure {
                    CornerMeasure::Harris { k } => format!(" (Harris k = {k} is too large)"),
                    _ => String::new(),
                }
            )));
        }
    }
    Ok(())
}

fn response_into_unchecked(
    view: &GrayView<'_>,
    block_size: usize,
    ksize: usize,
    measure: CornerMeasure,
    out: &mut [f32],
    out_stride: usize,
) -> Result<()> {
    validate(view, block_size, ksize, measure)?;
    let (w, h) = (view.width(), view.height());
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
            format!("output buffer has {} floats, {needed} needed", out.len()),
        ));
    }
    let chunks = row_chunks(h, num_threads(), 16);
    let cfg = Config::new(w, h, block_size, ksize, measure);
    if chunks.len() == 1 {
        run_band(view, &cfg, 0, h, out, out_stride);
        return Ok(());
    }
    // Disjoint output bands, one per chunk.
    let mut bands = Vec::with_capacity(chunks.len());
    let mut rest: &mut [f32] = out;
    let mut consumed = 0;
    for &(y0, y1) in &chunks {
        let start = y0 * out_stride - consumed;
        let len = if y1 == h {
            (y1 - y0 - 1) * out_stride + w
        } else {
            (y1 - y0) * out_stride
        };
        let (_, tail) = std::mem::take(&mut rest).split_at_mut(start);
        let (band, tail) = tail.split_at_mut(len);
        rest = tail;
        consumed = y0 * out_stride + len;
        bands.push((y0, y1, band));
    }
    rayon::scope(|s| {
        for (y0, y1, band) in bands {
            let cfg = &cfg;
            s.spawn(move |_| run_band(view, cfg, y0, y1, band, out_stride));
        }
    });
    Ok(())
}

struct Config {
    w: usize,
    h: usize,
    bs: usize,
    anchor: usize,
    ksize: usize,
    /// Row kernel of the x derivative (integer derivative kernel).
    deriv_i: &'static [i32],
    /// Column kernel of the x derivative: the smoothing kernel times the scale, in float.
    smooth_col: Vec<f32>,
    /// Row kernel of the y derivative: the smoothing kernel times the scale, in float.
    smooth_row: Vec<f32>,
    /// Column kernel of the y derivative (integer derivative kernel, as float).
    deriv_col: Vec<f32>,
    measure: CornerMeasure,
    /// Pixels of raster index below these use OpenCV's 8-lane, then 4-lane Harris formulas;
    /// the rest its scalar double formula.
    harris_lane8_end: usize,
    harris_lane4_end: usize,
}

impl Config {
    fn new(w: usize, h: usize, bs: usize, ksize: usize, measure: CornerMeasure) -> Self {
        let (smooth, deriv) = sobel_kernels(ksize).expect("validated");
        let scale = 1.0 / ((1u32 << (ksize - 1)) as f64 * bs as f64 * 255.0);
        let sf = scale as f32;
        let scaled: Vec<f32> = smooth.iter().map(|&c| c as f32 * sf).collect();
        let n = w * h;
        let lane8 = n / 8 * 8;
        let lane4 = if n - lane8 >= 4 { lane8 + 4 } else { lane8 };
        Config {
            w,
            h,
            bs,
            anchor: bs / 2,
            ksize,
            deriv_i: deriv,
            smooth_col: scaled.clone(),
            smooth_row: scaled,
            deriv_col: deriv.iter().map(|&c| c as f32).collect(),
            measure,
            harris_lane8_end: lane8,
            harris_lane4_end: lane4,
        }
    }
}

fn run_band(
    view: &GrayView<'_>,
    cfg: &Config,
    y0: usize,
    y1: usize,
    out: &mut [f32],
    stride: usize,
) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports the features enabled on the callee.
            unsafe { run_band_avx2(view, cfg, y0, y1, out, stride) };
            return;
        }
    }
    run_band_generic::<false>(view, cfg, y0, y1, out, stride);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn run_band_avx2(
    view: &GrayView<'_>,
    cfg: &Config,
    y0: usize,
    y1: usize,
    out: &mut [f32],
    stride: usize,
) {
    run_band_generic::<true>(view, cfg, y0, y1, out, stride);
}

/// `a * b + c`, fused when `FMA` (OpenCV's AVX2 code uses fused multiply-adds).
#[inline(always)]
fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// Per-band state: ring buffers of horizontally filtered source rows and of covariance rows.
struct Band<'v, 'a> {
    view: &'v GrayView<'a>,
    /// Per source row: `[dx row pass (w) | dy row pass (w)]`.
    hrows: RowRing<f32>,
    /// Per image row: `[a (w) | b (w) | c (w)]`.
    cov: RowRing<f32>,
    pad: Vec<i32>,
    tmp: Vec<i32>,
}

#[inline(always)]
fn run_band_generic<const FMA: bool>(
    view: &GrayView<'_>,
    cfg: &Config,
    y0: usize,
    y1: usize,
    out: &mut [f32],
    stride: usize,
) {
    let w = cfg.w;
    let kr = cfg.ksize / 2;
    let mut band = Band {
        view,
        hrows: RowRing::new(cfg.ksize + 2, 2 * w),
        cov: RowRing::new(cfg.bs + 2, 3 * w),
        pad: vec![0; w + 2 * kr],
        tmp: vec![0; w],
    };
    let pad = cfg.bs - 1;
    let mut vsum = vec![0f64; 3 * (w + pad)];
    let mut scratch = ResponseScratch::new(w, cfg.bs);
    let mut rows: Vec<usize> = Vec::with_capacity(cfg.bs);
    for y in y0..y1 {
        rows.clear();
        for i in 0..cfg.bs {
            let r = border_index(
                y as isize - cfg.anchor as isize + i as isize,
                cfg.h,
                Border::Reflect101,
            );
            if !band.cov.has(r) {
                cov_row::<FMA>(&mut band, cfg, r);
            }
            rows.push(r);
        }
        // Vertical box sums in double, then horizontal ones, as OpenCV's boxFilter on CV_32F.
        for ch in 0..3 {
            let v = &mut vsum[ch * (w + pad)..(ch + 1) * (w + pad)];
            let inner = &mut v[cfg.anchor..cfg.anchor + w];
            let row = |k: usize| &band.cov.row(rows[k])[ch * w..(ch + 1) * w];
            if cfg.bs == 3 {
                // The common block size in one pass: the same sums, in the same order.
                let (r0, r1, r2) = (row(0), row(1), row(2));
                for (((o, &a), &b), &c) in inner.iter_mut().zip(r0).zip(r1).zip(r2) {
                    *o = (a as f64 + b as f64) + c as f64;
                }
            } else {
                for (o, &a) in inner.iter_mut().zip(row(0)) {
                    *o = a as f64;
                }
                for k in 1..rows.len() {
                    for (o, &a) in inner.iter_mut().zip(row(k)) {
                        *o += a as f64;
                    }
                }
            }
            for i in 0..cfg.anchor {
                v[i] = v[cfg.anchor
                    + border_index(i as isize - cfg.anchor as isize, w, Border::Reflect101)];
            }
            for i in 0..pad - cfg.anchor {
                v[cfg.anchor + w + i] =
                    v[cfg.anchor + border_index((w + i) as isize, w, Border::Reflect101)];
            }
        }
        let dst = &mut out[(y - y0) * stride..(y - y0) * stride + w];
        response_row(cfg, &vsum, w + pad, y, &mut scratch, dst);
    }
}

/// Horizontal Sobel passes of source row `r` into the ring.
#[inline(always)]
fn hrow<const FMA: bool>(band: &mut Band<'_, '_>, cfg: &Config, r: usize) {
    let w = cfg.w;
    let kr = cfg.ksize / 2;
    pad_row(band.view.row(r), kr, Border::Reflect101, &mut band.pad);
    crate::filters::correlate_row(&band.pad, cfg.deriv_i, &mut band.tmp);
    let dst = band.hrows.claim(r);
    let (dxr, dyr) = dst.split_at_mut(w);
    for (o, &v) in dxr.iter_mut().zip(&band.tmp) {
        *o = v as f32;
    }
    // The y derivative's row kernel is the scaled smoothing kernel, accumulated in order.
    let k0 = cfg.smooth_row[0];
    for (o, &p) in dyr.iter_mut().zip(&band.pad[..w]) {
        *o = p as f32 * k0;
    }
    for (k, &c) in cfg.smooth_row.iter().enumerate().skip(1) {
        for (o, &p) in dyr.iter_mut().zip(&band.pad[k..k + w]) {
            *o = madd::<FMA>(p as f32, c, *o);
        }
    }
}

/// Covariance products of image row `r` into the ring.
#[inline(always)]
fn cov_row<const FMA: bool>(band: &mut Band<'_, '_>, cfg: &Config, r: usize) {
    let w = cfg.w;
    let kr = cfg.ksize / 2;
    let mut src_rows = [0usize; 7];
    for (i, s) in src_rows.iter_mut().enumerate().take(cfg.ksize) {
        let sr = border_index(
            r as isize - kr as isize + i as isize,
            cfg.h,
            Border::Reflect101,
        );
        if !band.hrows.has(sr) {
            hrow::<FMA>(band, cfg, sr);
        }
        *s = sr;
    }
    // Move the cov buffer out of the ring temporarily to borrow hrows at the same time.
    let mut cov = std::mem::replace(&mut band.cov, RowRing::new(0, 0));
    {
        let dst = cov.claim(r);
        let (a, rest) = dst.split_at_mut(w);
        let (b, c) = rest.split_at_mut(w);
        let h = &band.hrows;
        let row = |i: usize| h.row(src_rows[i]);
        // dx: column pass of the x row pass with the scaled smoothing kernel (symmetric):
        // centre term first, then the pairs, fused.
        // dy: column pass of the y row pass with the derivative kernel (antisymmetric).
        let centre = row(kr);
        let f0 = cfg.smooth_col[kr];
        for x in 0..w {
            a[x] = centre[x] * f0;
        }
        for k in 1..=kr {
            let (up, dn) = (row(kr - k), row(kr + k));
            let f = cfg.smooth_col[kr + k];
            for x in 0..w {
                a[x] = madd::<FMA>(up[x] + dn[x], f, a[x]);
            }
        }
        {
            let (up, dn) = (&row(kr - 1)[w..], &row(kr + 1)[w..]);
            let f = cfg.deriv_col[kr + 1];
            for x in 0..w {
                b[x] = (dn[x] - up[x]) * f;
            }
        }
        for k in 2..=kr {
            let (up, dn) = (&row(kr - k)[w..], &row(kr + k)[w..]);
            let f = cfg.deriv_col[kr + k];
            for x in 0..w {
                b[x] = madd::<FMA>(dn[x] - up[x], f, b[x]);
            }
        }
        // Products: a = dx*dx, b = dx*dy, c = dy*dy.
        for x in 0..w {
            let (dx, dy) = (a[x], b[x]);
            a[x] = dx * dx;
            b[x] = dx * dy;
            c[x] = dy * dy;
        }
    }
    band.cov = cov;
}

/// Scratch rows of [`response_row`]: a double accumulator (block sizes other than 3, which
/// sums in one pass without it) and the three box sums in float.
struct ResponseScratch {
    acc: Vec<f64>,
    sums: Vec<f32>,
}

impl ResponseScratch {
    fn new(w: usize, bs: usize) -> Self {
        ResponseScratch {
            acc: vec![0.0; if bs == 3 { 0 } else { w }],
            sums: vec![0.0; 3 * w],
        }
    }
}

/// The horizontal box sums of the three vertical-sum rows (in double, in OpenCV's order
/// `((v[x] + v[x+1]) + v[x+2]) + ...`, rounded to float once), then the response. Whole-row
/// passes so that each loop is a plain vector loop.
#[inline(always)]
fn response_row(
    cfg: &Config,
    vsum: &[f64],
    vlen: usize,
    y: usize,
    scratch: &mut ResponseScratch,
    dst: &mut [f32],
) {
    let w = cfg.w;
    let bs = cfg.bs;
    let ResponseScratch { acc, sums } = scratch;
    for ch in 0..3 {
        let v = &vsum[ch * vlen..(ch + 1) * vlen];
        let out = &mut sums[ch * w..(ch + 1) * w];
        if bs == 3 {
            // One pass for the common block size (the same sums in the same order).
            let (v0, v1, v2) = (&v[..w], &v[1..w + 1], &v[2..w + 2]);
            for (((o, &a), &b), &c) in out.iter_mut().zip(v0).zip(v1).zip(v2) {
                *o = ((a + b) + c) as f32;
            }
            continue;
        }
        acc.copy_from_slice(&v[..w]);
        for i in 1..bs {
            for (s, &t) in acc.iter_mut().zip(&v[i..i + w]) {
                *s += t;
            }
        }
        for (o, &s) in out.iter_mut().zip(acc.iter()) {
            *o = s as f32;
        }
    }
    let (sa, rest) = sums.split_at(w);
    let (sb, sc) = rest.split_at(w);
    match cfg.measure {
        CornerMeasure::MinEigenVal => {
            for (((d, &a), &b), &c) in dst.iter_mut().zip(sa).zip(sb).zip(sc) {
                let a = a * 0.5;
                let c = c * 0.5;
                let t = a - c;
                let t = b * b + t * t;
                *d = (a + c) - t.sqrt();
            }
        }
        CornerMeasure::Harris { k } => {
            let kf = k as f32;
            let base = y * w;
            let split8 = cfg.harris_lane8_end.saturating_sub(base).min(w);
            for (((d, &a), &b), &c) in dst[..split8].iter_mut().zip(sa).zip(sb).zip(sc) {
                let t = a + c;
                *d = (a * c - b * b) - kf * (t * t);
            }
            for x in split8..w {
                let (a, b, c) = (sa[x], sb[x], sc[x]);
                dst[x] = if base + x < cfg.harris_lane4_end {
                    let t = a + c;
                    (a * c - b * b) - kf * t * t
                } else {
                    let t = (a + c) as f64;
                    ((a * c - b * b) as f64 - k * t * t) as f32
                };
            }
        }
    }
}

/// Parameters of [`good_features_to_track`], named as in OpenCV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GfttParams {
    /// At most this many corners (the strongest); 0 means no limit.
    pub max_corners: usize,
    /// Corners weaker than `quality_level * max response` are dropped; > 0 (above 1 no corner
    /// is kept, as in OpenCV, which accepts such values too; the study's parameter is checked
    /// to (0, 1]).
    pub quality_level: f64,
    /// Minimum Euclidean distance between returned corners, in pixels (>= 0).
    pub min_distance: f64,
    /// Size of the averaging block.
    pub block_size: usize,
    /// Sobel aperture of the derivatives (OpenCV's `gradientSize`, 3 by default).
    pub gradient_size: usize,
    /// Harris response instead of the minimum eigenvalue.
    pub use_harris: bool,
    /// Harris free parameter.
    pub k: f64,
}

impl Default for GfttParams {
    /// OpenCV's defaults with no corner limit: `(0, 0.01, 1, blockSize 3, gradientSize 3,
    /// minimum eigenvalue, k 0.04)`.
    fn default() -> Self {
        GfttParams {
            max_corners: 0,
            quality_level: 0.01,
            min_distance: 1.0,
            block_size: 3,
            gradient_size: 3,
            use_harris: false,
            k: 0.04,
        }
    }
}

/// `cv::goodFeaturesToTrack` without a mask: the corner pixels, strongest first.
///
/// The response map is thresholded at `quality_level * max` (values not above it become 0),
/// non-zero pixels equal to the maximum of their 3x3 neighbourhood (image border rows and
/// columns excluded) are candidates, sorted by decreasing response (ties: later raster
/// position first, as OpenCV's pointer tie-break), then accepted greedily when no accepted
/// corner is closer than `min_distance` (OpenCV's grid of cells of `round(min_distance)`),
/// until `max_corners`.
pub fn good_features_to_track(view: &GrayView<'_>, params: &GfttParams) -> Result<Vec<Point>> {
    Ok(gftt_pixels(view, params)?
        .into_iter()
        .map(|(x, y)| Point::new(x as f64, y as f64))
        .collect())
}

/// As [`good_features_to_track`], as integer pixel coordinates `(column, row)`.
pub fn gftt_pixels(view: &GrayView<'_>, params: &GfttParams) -> Result<Vec<(u32, u32)>> {
    let q = crate::error::check_finite(params.quality_level, || "quality level".into())?;
    if q <= 0.0 {
        return Err(Error::invalid(format!(
            "quality level {q} must be positive"
        )));
    }
    let md = crate::error::check_finite(params.min_distance, || "minimum distance".into())?;
    if md < 0.0 {
        return Err(Error::invalid(format!(
            "minimum distance {md} must be >= 0"
        )));
    }
    crate::error::check_finite(params.k, || "Harris k".into())?;
    if view.width() > u32::MAX as usize || view.height() > u32::MAX as usize {
        return Err(Error::overflow(
            "image too large for 32-bit pixel coordinates",
        ));
    }
    let measure = if params.use_harris {
        CornerMeasure::Harris { k: params.k }
    } else {
        CornerMeasure::MinEigenVal
    };
    let map = corner_response(view, params.block_size, params.gradient_size, measure)?;
    Ok(select_corners(&map, params))
}

/// The selection stage of `goodFeaturesToTrack` on a response map.
pub fn select_corners(map: &FloatImage, params: &GfttParams) -> Vec<(u32, u32)> {
    let (w, h) = (map.width(), map.height());
    let eig = map.as_slice();
    let max = max_response(eig);
    let thr = (max as f64 * params.quality_level) as f32;
    let mut cand: Vec<(f32, u32)> = Vec::new();
    if w >= 3 && h >= 3 {
        if thr >= 0.0 {
            local_maxima_fast(eig, w, h, thr, &mut cand);
        } else {
            local_maxima(eig, w, h, thr, &mut cand);
        }
    }
    cand.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(b.1.cmp(&a.1)));
    let limit = if params.max_corners == 0 {
        usize::MAX
    } else {
        params.max_corners
    };
    let mut out = Vec::new();
    // Distinct pixels are at least 1 apart, so a distance of 1 or less refuses none of them
    // (OpenCV's grid test is `d^2 < min_distance^2`): then every candidate is kept, without the
    // grid.
    if params.min_distance > 1.0 {
        let cell = (params.min_distance.round() as usize).max(1);
        let gw = w.div_ceil(cell);
        let gh = h.div_ceil(cell);
        // The accepted corners of each grid cell, as linked lists in flat arrays (`head` per
        // cell, `next` per corner; 0 ends a list, corner k is k + 1): at the default distance
        // of 1 the grid has a cell per pixel, and a vector per cell cost more than the rest of
        // the selection. `head` is the thread's pooled buffer (no fresh pages a call).
        const NONE: i32 = 0;
        let mut head = crate::pool::Pooled::<i32>::zeroed(gw * gh);
        let mut next: Vec<i32> = Vec::new();
        let md2 = params.min_distance * params.min_distance;
        for &(_, idx) in &cand {
            let (x, y) = (idx as usize % w, idx as usize / w);
            let (cx, cy) = (x / cell, y / cell);
            let (x1, y1) = (cx.saturating_sub(1), cy.saturating_sub(1));
            let (x2, y2) = ((cx + 1).min(gw - 1), (cy + 1).min(gh - 1));
            let mut good = true;
            'outer: for yy in y1..=y2 {
                for xx in x1..=x2 {
                    let mut k = head[yy * gw + xx];
                    while k != NONE {
                        let (px, py) = out[k as usize - 1];
                        let dx = x as f32 - px as f32;
                        let dy = y as f32 - py as f32;
                        if ((dx * dx + dy * dy) as f64) < md2 {
                            good = false;
                            break 'outer;
                        }
                        k = next[k as usize - 1];
                    }
                }
            }
            if good {
                let c = cy * gw + cx;
                next.push(head[c]);
                out.push((x as u32, y as u32));
                head[c] = out.len() as i32;
                if out.len() == limit {
                    break;
                }
            }
        }
    } else {
        for &(_, idx) in cand.iter().take(limit) {
            out.push(((idx as usize % w) as u32, (idx as usize / w) as u32));
        }
    }
    out
}

/// The largest response (NaN ignored; minus infinity for none), in eight lanes so that the scan
/// vectorises; each lane and the lanes' reduction keep the first of equal values, as a plain
/// fold does (the two zeros, the only equal values that differ, give the same threshold).
fn max_response(eig: &[f32]) -> f32 {
    let pick = |m: f32, v: f32| if v > m { v } else { m };
    let mut lanes = [f32::NEG_INFINITY; 8];
    let mut chunks = eig.chunks_exact(8);
    for c in &mut chunks {
        for k in 0..8 {
            lanes[k] = pick(lanes[k], c[k]);
        }
    }
    let m = lanes.iter().fold(f32::NEG_INFINITY, |m, &v| pick(m, v));
    chunks.remainder().iter().fold(m, |m, &v| pick(m, v))
}

/// Candidates of `goodFeaturesToTrack`: the inner pixels whose thresholded value (0 at or below
/// `thr`) is non-zero and equal to the largest thresholded value of their 3x3 neighbourhood, as
/// OpenCV's dilate-and-compare finds them.
fn local_maxima(eig: &[f32], w: usize, h: usize, thr: f32, cand: &mut Vec<(f32, u32)>) {
    let t = |v: f32| if v > thr { v } else { 0.0 };
    for y in 1..h - 1 {
        let (r0, r1, r2) = (
            &eig[(y - 1) * w..y * w],
            &eig[y * w..(y + 1) * w],
            &eig[(y + 1) * w..(y + 2) * w],
        );
        for x in 1..w - 1 {
            let v = t(r1[x]);
            if v == 0.0 {
                continue;
            }
            let mut m = v;
            for r in [r0, r1, r2] {
                for &n in &r[x - 1..x + 2] {
                    let n = t(n);
                    if n > m {
                        m = n;
                    }
                }
            }
            if v == m {
                cand.push((v, (y * w + x) as u32));
            }
        }
    }
}

/// [`local_maxima`] for a threshold of at least 0: a kept value `v > thr >= 0` is positive, so a
/// neighbour at or below the threshold (thresholded to 0) never exceeds it, and the test is
/// `v > thr` and `v` at least every raw value of the neighbourhood (NaN ignored, as there): the
/// maxima of three rows, then of the columns, over whole rows, which vectorise.
fn local_maxima_fast(eig: &[f32], w: usize, h: usize, thr: f32, cand: &mut Vec<(f32, u32)>) {
    let hmax = |r: &[f32], out: &mut [f32]| {
        for ((o, a), (b, c)) in out[1..w - 1]
            .iter_mut()
            .zip(&r[..w - 2])
            .zip(r[1..w - 1].iter().zip(&r[2..]))
        {
            *o = a.max(*b).max(*c);
        }
    };
    let mut rows = [vec![0f32; w], vec![0f32; w], vec![0f32; w]];
    hmax(&eig[..w], &mut rows[0]);
    hmax(&eig[w..2 * w], &mut rows[1]);
    let mut m = vec![0f32; w];
    for y in 1..h - 1 {
        // rows[(y - 1) % 3], rows[y % 3] hold the row maxima of y - 1 and y; add y + 1.
        let (a, b, c) = ((y - 1) % 3, y % 3, (y + 1) % 3);
        let mut next = std::mem::take(&mut rows[c]);
        hmax(&eig[(y + 1) * w..(y + 2) * w], &mut next);
        rows[c] = next;
        for (((o, p), q), r) in m[1..w - 1]
            .iter_mut()
            .zip(&rows[a][1..w - 1])
            .zip(&rows[b][1..w - 1])
            .zip(&rows[c][1..w - 1])
        {
            *o = p.max(*q).max(*r);
        }
        // The test on 64 pixels at a time into a bit mask (no branch per pixel), then its bits.
        let r1 = &eig[y * w + 1..(y + 1) * w - 1];
        for (k, (vs, ms)) in r1.chunks(64).zip(m[1..w - 1].chunks(64)).enumerate() {
            let mut bits = 0u64;
            for (i, (&v, &mx)) in vs.iter().zip(ms).enumerate() {
                bits |= u64::from(v > thr && v >= mx) << i;
            }
            while bits != 0 {
                let x = 1 + 64 * k + bits.trailing_zeros() as usize;
                cand.push((eig[y * w + x], (y * w + x) as u32));
                bits &= bits - 1;
            }
        }
    }
}

/// 3x3 local maxima of a response map above `quality_level * max`, strongest first (the Harris
/// sites of the paper: `goodFeaturesToTrack`'s selection without a distance constraint).
pub fn response_maxima(map: &FloatImage, quality_level: f64) -> Vec<(u32, u32)> {
    select_corners(
        map,
        &GfttParams {
            quality_level,
            min_distance: 0.0,
            ..GfttParams::default()
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::GrayImage;

    #[test]
    fn a_distance_of_one_keeps_adjacent_corners() {
        // Two adjacent maxima of equal value (a plateau) and a third corner further away.
        let mut m = FloatImage::zeros(9, 7).unwrap();
        m.as_mut_slice()[3 * 9 + 3] = 5.0;
        m.as_mut_slice()[3 * 9 + 4] = 5.0;
        m.as_mut_slice()[5 * 9 + 7] = 4.0;
        let p = |d: f64| GfttParams {
            min_distance: d,
            ..GfttParams::default()
        };
        assert_eq!(select_corners(&m, &p(1.0)), vec![(4, 3), (3, 3), (7, 5)]);
        assert_eq!(select_corners(&m, &p(0.5)), vec![(4, 3), (3, 3), (7, 5)]);
        // Beyond 1 the grid refuses the neighbour at distance 1.
        assert_eq!(select_corners(&m, &p(1.0 + 1e-9)), vec![(4, 3), (7, 5)]);
    }

    #[test]
    fn fast_local_maxima_are_the_thresholded_ones() {
        let mut st = 5u64;
        let mut next = || {
            st = st
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            st >> 33
        };
        for (w, h) in [(3usize, 3usize), (4, 7), (17, 5), (64, 48)] {
            for round in 0..60 {
                // Few distinct values (plateaus, ties), negatives, zeros, a NaN now and then.
                let eig: Vec<f32> = (0..w * h)
                    .map(|_| match next() % 23 {
                        0 if round % 3 == 0 => f32::NAN,
                        k => (k as f32 - 6.0) * if round % 2 == 0 { 1.0 } else { 0.37 },
                    })
                    .collect();
                let fold = eig
                    .iter()
                    .fold(f32::NEG_INFINITY, |m, &v| if v > m { v } else { m });
                assert_eq!(max_response(&eig).to_bits(), fold.to_bits());
                for thr in [0.0f32, 0.5, 3.0, 7.4, 100.0] {
                    let (mut a, mut b) = (Vec::new(), Vec::new());
                    local_maxima(&eig, w, h, thr, &mut a);
                    local_maxima_fast(&eig, w, h, thr, &mut b);
                    assert_eq!(a, b, "{w}x{h} round {round} thr {thr}");
                }
            }
        }
    }

    fn checkerboard(w: usize, h: usize, cell: usize) -> GrayImage {
        let mut v = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                v.push(if (x / cell + y / cell).is_multiple_of(2) {
                    30
                } else {
                    220
                });
            }
        }
        GrayImage::from_vec(v, w, h).unwrap()
    }

    #[test]
    fn constant_image_has_no_corners() {
        let img = GrayImage::filled(40, 30, 77).unwrap();
        let m = corner_harris(&img.view(), 3, 3, 0.04).unwrap();
        assert!(m.as_slice().iter().all(|&v| v == 0.0));
        let c = good_features_to_track(&img.view(), &GfttParams::default()).unwrap();
        assert!(c.is_empty());
    }

    #[test]
    fn checkerboard_corners_are_found() {
        let img = checkerboard(64, 64, 16);
        let c = gftt_pixels(
            &img.view(),
            &GfttParams {
                min_distance: 5.0,
                ..GfttParams::default()
            },
        )
        .unwrap();
        // The 3 x 3 interior grid corners at multiples of 16 (between pixels 15 and 16).
        assert_eq!(c.len(), 9, "{c:?}");
        for &(x, y) in &c {
            assert!(x % 16 == 15 || x % 16 == 0, "{x}");
            assert!(y % 16 == 15 || y % 16 == 0, "{y}");
        }
        let h = corner_harris(&img.view(), 2, 3, 0.04).unwrap();
        let max = h.as_slice().iter().cloned().fold(f32::MIN, f32::max);
        assert!(max > 0.0);
        // Along a straight edge Harris is negative (edge), far from edges it is zero.
        assert!(h.get(8, 16) < 0.0);
        assert_eq!(h.get(8, 8), 0.0);
    }

    #[test]
    fn roi_equals_copy_and_bands_agree() {
        let mut v = Vec::new();
        let mut s = 12345u32;
        for _ in 0..(90 * 70) {
            s = s.wrapping_mul(1664525).wrapping_add(1013904223);
            v.push((s >> 24) as u8);
        }
        let big = GrayImage::from_vec(v, 90, 70).unwrap();
        let roi = big.view().roi(7, 5, 61, 50).unwrap();
        let copy = roi.to_image();
        for ks in [3, 5, 7] {
            for bs in [1, 2, 3, 5] {
                let a = corner_min_eigen_val(&roi, bs, ks).unwrap();
                let b = corner_min_eigen_val(&copy.view(), bs, ks).unwrap();
                assert_eq!(a, b);
            }
        }
        let a = corner_harris(&big.view(), 3, 3, 0.04).unwrap();
        super::super::set_num_threads(1);
        let b = corner_harris(&big.view(), 3, 3, 0.04).unwrap();
        super::super::set_num_threads(0);
        assert_eq!(a, b);
    }

    #[test]
    fn bad_parameters_are_rejected() {
        let img = GrayImage::filled(10, 10, 0).unwrap();
        assert!(corner_harris(&img.view(), 0, 3, 0.04).is_err());
        assert!(corner_harris(&img.view(), 3, 4, 0.04).is_err());
        assert_eq!(
            corner_harris(&img.view(), 3, 3, f64::NAN)
                .unwrap_err()
                .kind(),
            ErrorKind::NonFinite
        );
        let p = GfttParams {
            quality_level: 0.0,
            ..GfttParams::default()
        };
        assert!(good_features_to_track(&img.view(), &p).is_err());
        let p = GfttParams {
            min_distance: -1.0,
            ..GfttParams::default()
        };
        assert!(good_features_to_track(&img.view(), &p).is_err());
        let mut small = vec![0f32; 50];
        let e = corner_response_into(
            &img.view(),
            3,
            3,
            CornerMeasure::MinEigenVal,
            &mut small,
            10,
        )
        .unwrap_err();
        assert_eq!(e.kind(), ErrorKind::BufferTooSmall);
        assert!(
            corner_response_into(&img.view(), 3, 3, CornerMeasure::MinEigenVal, &mut small, 5)
                .is_err()
        );
    }

    #[test]
    fn ties_prefer_later_pixels_and_distance_applies() {
        // Two equal isolated peaks: the later one in raster order comes first.
        let mut m = FloatImage::zeros(10, 10).unwrap();
        m.as_mut_slice()[2 * 10 + 2] = 1.0;
        m.as_mut_slice()[6 * 10 + 7] = 1.0;
        m.as_mut_slice()[4 * 10 + 4] = 0.5;
        let p = GfttParams::default();
        assert_eq!(select_corners(&m, &p), vec![(7, 6), (2, 2), (4, 4)]);
        let p = GfttParams {
            min_distance: 4.0,
            ..GfttParams::default()
        };
        assert_eq!(select_corners(&m, &p), vec![(7, 6), (2, 2)]);
        let p = GfttParams {
            max_corners: 1,
            ..GfttParams::default()
        };
        assert_eq!(select_corners(&m, &p), vec![(7, 6)]);
    }
}
