//! Keypoint sites: Lowe's difference-of-Gaussian (DoG) scale-space extrema with sub-pixel
//! refinement, reproducing the detector of OpenCV 4.6's `cv::SIFT` (`sift.dispatch.cpp`,
//! `sift.simd.hpp`), without descriptors and orientations.
//!
//! The conventions followed:
//! * the 8-bit image is converted to float (values 0..255, no fixed-point scaling), optionally
//!   upsampled 2x by bilinear interpolation (`INTER_LINEAR`: replicated borders, weights
//!   1/4, 3/4), then blurred by `sqrt(max(sigma^2 - 4 * 0.5^2, 0.01))` (`sqrt(max(sigma^2 -
//!   0.5^2, 0.01))` without upsampling), the camera blur being 0.5;
//! * `round(log2(min(W, H)) - 2) + 1` octaves for a `W x H` base (`+ 0` without upsampling);
//!   `nOctaveLayers + 3` Gaussian levels per octave, level `i` obtained from level `i - 1` by
//!   the incremental blur `sigma_i = sqrt((k^i sigma)^2 - (k^(i-1) sigma)^2) `, `k =
//!   2^(1/nOctaveLayers)`, with OpenCV's Gaussian kernels (`cvRound(8 sigma + 1) | 1` taps,
//!   `BORDER_REFLECT_101`); the base of the next octave is level `nOctaveLayers` decimated by 2
//!   (`INTER_NEAREST`: pixel `(2x, 2y)`);
//! * extrema of the DoG layers `1..=nOctaveLayers` at least 5 pixels from the border, with
//!   `|D| > floor(0.5 * contrastThreshold / nOctaveLayers * 255)` and `D >=` (maxima) or `<=`
//!   (minima) all 26 neighbours;
//! * up to 5 Newton steps on the 3x3 Hessian of `D / 255` (Cramer's rule; a singular Hessian
//!   gives a zero step), moving by the rounded offset until every component is below 0.5,
//!   rejecting points that leave the layers or the border; contrast `|D(x^)| * nOctaveLayers
//!   >= contrastThreshold`; edge test `tr^2 * r < (r + 1)^2 * det`, `det > 0`;
//! * `x = (c + xc) 2^o`, `y = (r + xr) 2^o`, `size = 2 sigma 2^((layer + xi) / nOctaveLayers)
//!   2^o` in the octave's pixels, halved when the image was upsampled (see the coordinates
//!   below); `response = |D(x^)|`.
//!
//! Coordinates: OpenCV's keypoint coordinates are pixel-centre coordinates, as the library's,
//! except that with the 2x upsampling OpenCV reports upsampled pixel `X` at `X / 2` while its
//! centre lies at `X / 2 - 1/4` of the input (bilinear `INTER_LINEAR` resize). Keypoints here
//! are in the library's convention: OpenCV's `pt` plus [`UPSAMPLE_SHIFT`] (`-1/4`) in both
//! coordinates when upsampling, unchanged otherwise. A blob centred on `(x, y)` is found at
//! `(x, y)`, not at `(x + 1/4, y + 1/4)`.
//!
//! Memory: one octave at a time; the DoG layer `i` replaces Gaussian level `i` as soon as level
//! `i + 1` exists, and the last level of an octave is never stored, so an octave holds
//! `nOctaveLayers + 2` float images plus the next octave's base (a quarter image).

use super::num_threads;
use crate::error::{checked_mul, Error, Result};
use crate::filters::{gaussian_kernel_f32, gaussian_stream, row_chunks, zeroed_f32, StreamMode};
use crate::geometry::Point;
use crate::image::GrayView;

/// OpenCV's `SIFT_IMG_BORDER`: extrema closer to the border are ignored.
const IMG_BORDER: usize = 5;
/// OpenCV's `SIFT_MAX_INTERP_STEPS`.
const MAX_INTERP_STEPS: usize = 5;
/// OpenCV's `SIFT_INIT_SIGMA`: the blur assumed in the input image.
const INIT_SIGMA: f32 = 0.5;
/// Position of upsampled pixel 0 in input pixels: the 2x bilinear upsampling puts the centre of
/// upsampled pixel `X` at input coordinate `X / 2 - 1/4`, which OpenCV reports as `X / 2`.
pub const UPSAMPLE_SHIFT: f64 = -0.25;

/// Parameters of the detector, those of `cv::SIFT::create` plus the upsampling switch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SiftParams {
    /// Keep only the `n_features` strongest keypoints (largest response; ties at the cut are
    /// kept, as OpenCV's `retainBest`); 0 keeps all. Default 0.
    pub n_features: usize,
    /// Layers per octave (1 to 32). Default 3.
    pub n_octave_layers: usize,
    /// Contrast threshold (finite, >= 0). Default 0.04.
    pub contrast_threshold: f64,
    /// Edge threshold `r` of the principal-curvature ratio test (finite, > 0). Default 10.
    pub edge_threshold: f64,
    /// Blur of the octave base (finite, in (0, 32]). Default 1.6.
    pub sigma: f64,
    /// Upsample the image 2x first (OpenCV's first octave -1). Default true.
    pub upsample: bool,
}

impl Default for SiftParams {
    /// `cv::SIFT::create(0, 3, 0.04, 10, 1.6)`.
    fn default() -> Self {
        SiftParams {
            n_features: 0,
            n_octave_layers: 3,
            contrast_threshold: 0.04,
            edge_threshold: 10.0,
            sigma: 1.6,
            upsample: true,
        }
    }
}

/// A detected keypoint, in the input image's pixel-centre coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Keypoint {
    /// Column (sub-pixel).
    pub x: f64,
    /// Row (sub-pixel).
    pub y: f64,
    /// Scale: the Gaussian sigma of the keypoint in input pixels (`size / 2`).
    pub sigma: f64,
    /// OpenCV's `KeyPoint::size` (diameter, `2 * sigma`).
    pub size: f64,
    /// Octave, OpenCV's numbering: -1 for the upsampled first octave, then 0, 1, ...
    pub octave: i32,
    /// DoG layer within the octave after refinement (1 to `n_octave_layers`).
    pub layer: i32,
    /// `|D(x^)|`, the interpolated DoG contrast (OpenCV's `KeyPoint::response`).
    pub response: f64,
}

fn check_params(p: &SiftParams) -> Result<()> {
    if !(1..=32).contains(&p.n_octave_layers) {
        return Err(Error::invalid(format!(
            "n_octave_layers is {}, must be between 1 and 32",
            p.n_octave_layers
        )));
    }
    let finite =
        |v: f64, what: &str| crate::error::check_finite(v, || what.to_string()).map(|_| ());
    finite(p.contrast_threshold, "contrast_threshold")?;
    finite(p.edge_threshold, "edge_threshold")?;
    finite(p.sigma, "sigma")?;
    if p.contrast_threshold < 0.0 {
        return Err(Error::invalid(format!(
            "contrast_threshold is {}, must be >= 0",
            p.contrast_threshold
        )));
    }
    if p.edge_threshold <= 0.0 {
        return Err(Error::invalid(format!(
            "edge_threshold is {}, must be > 0",
            p.edge_threshold
        )));
    }
    if !(p.sigma > 0.0 && p.sigma <= 32.0) {
        return Err(Error::invalid(format!(
            "sigma is {}, must be in (0, 32]",
            p.sigma
        )));
    }
    Ok(())
}

/// The incremental blurs of the levels `1..nOctaveLayers + 3` of an octave (`sig[0]` unused).
fn level_sigmas(p: &SiftParams) -> Vec<f64> {
    let n = p.n_octave_layers;
    let mut sig = vec![p.sigma; n + 3];
    let k = 2f64.powf(1.0 / n as f64);
    for (i, s) in sig.iter_mut().enumerate().skip(1) {
        let prev = k.powi(i as i32 - 1) * p.sigma;
        let total = prev * k;
        *s = (total * total - prev * prev).sqrt();
    }
    sig
}

/// Runs `f(band_index, start, end)` over row bands, in parallel when there are several.
fn for_bands<T: Send>(bands: &[(usize, usize)], f: impl Fn(usize, usize) -> T + Sync) -> Vec<T> {
    use rayon::prelude::*;
    if bands.len() <= 1 {
        bands.iter().map(|&(a, b)| f(a, b)).collect()
    } else {
        bands.par_iter().map(|&(a, b)| f(a, b)).collect()
    }
}

/// The float base image before its blur: the pixels, upsampled 2x bilinearly when asked.
fn base_image(img: &GrayView<'_>, upsample: bool, out: &mut [f32], threads: usize) {
    use rayon::prelude::*;
    let (w, h) = (img.width(), img.height());
    if !upsample {
        let rows: Vec<&mut [f32]> = out.chunks_mut(w).collect();
        let conv = |(y, row): (usize, &mut [f32])| {
            for (d, &s) in row.iter_mut().zip(img.row(y)) {
                *d = s as f32;
            }
        };
        if threads <= 1 {
            rows.into_iter().enumerate().for_each(conv);
        } else {
            rows.into_par_iter().enumerate().for_each(conv);
        }
        return;
    }
    let (bw, bh) = (2 * w, 2 * h);
    // Source index and weight of the second tap for output row d (INTER_LINEAR, 2x).
    let tap = |d: usize, n: usize| -> (usize, f32) {
        if d == 0 {
            (0, 0.0)
        } else if d % 2 == 0 {
            (d / 2 - 1, 0.75)
        } else if d / 2 + 1 < n {
            (d / 2, 0.25)
        } else {
            (n - 1, 0.0)
        }
    };
    // Horizontal 2x: out[2k] = s[k-1]/4 + 3 s[k]/4, out[2k+1] = 3 s[k]/4 + s[k+1]/4, the end
    // samples replicated (out[0] = s[0], out[2w-1] = s[w-1]).
    let hrow = |y: usize, out: &mut [f32]| {
        let src = img.row(y);
        out[0] = src[0] as f32;
        out[2 * w - 1] = src[w - 1] as f32;
        for (k, pair) in src.windows(2).enumerate() {
            let (a, b) = (pair[0] as f32, pair[1] as f32);
            out[2 * k + 1] = a * 0.75 + b * 0.25;
            out[2 * k + 2] = a * 0.25 + b * 0.75;
        }
    };
    let rows: Vec<(usize, &mut [f32])> = out.chunks_mut(bw).enumerate().collect();
    let _ = bh;
    let make = |r1: &mut Vec<f32>, (y, row): (usize, &mut [f32])| {
        let (sy, f) = tap(y, h);
        hrow(sy, row);
        if f != 0.0 {
            hrow(sy + 1, r1);
            for (d, &b) in row.iter_mut().zip(r1.iter()) {
                *d = *d * (1.0 - f) + b * f;
            }
        }
    };
    if threads <= 1 {
        let mut r1 = vec![0f32; bw];
        rows.into_iter().for_each(|row| make(&mut r1, row));
    } else {
        rows.into_par_iter()
            .with_min_len(16)
            .for_each_init(|| vec![0f32; bw], make);
    }
}

/// One octave's DoG layers, read-only, for the extremum search and refinement.
struct Octave<'a> {
    dogs: &'a [Vec<f32>],
    w: usize,
    h: usize,
}

impl Octave<'_> {
    #[inline(always)]
    fn at(&self, layer: usize, r: usize, c: usize) -> f32 {
        self.dogs[layer][r * self.w + c]
    }
}

/// The 3x3 solve of OpenCV's `Matx33f::solve(b, DECOMP_LU)` (Cramer's rule, zero when
/// singular).
fn solve3(a: [[f32; 3]; 3], b: [f32; 3]) -> [f32; 3] {
    let det = a[0][0] * (a[1][1] * a[2][2] - a[2][1] * a[1][2])
        - a[0][1] * (a[1][0] * a[2][2] - a[2][0] * a[1][2])
        + a[0][2] * (a[1][0] * a[2][1] - a[2][0] * a[1][1]);
    if det == 0.0 {
        return [0.0; 3];
    }
    let d = 1.0 / det;
    [
        d * (b[0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (b[1] * a[2][2] - a[1][2] * b[2])
            + a[0][2] * (b[1] * a[2][1] - a[1][1] * b[2])),
        d * (a[0][0] * (b[1] * a[2][2] - a[1][2] * b[2])
            - b[0] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * b[2] - b[1] * a[2][0])),
        d * (a[0][0] * (a[1][1] * b[2] - b[1] * a[2][1])
            - a[0][1] * (a[1][0] * b[2] - b[1] * a[2][0])
            + b[0] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])),
    ]
}

/// Constants of the refinement.
struct Refine {
    n_layers: usize,
    contrast_threshold: f32,
    edge_threshold: f32,
    sigma: f32,
}

/// OpenCV's `adjustLocalExtrema`: the refined keypoint in octave `o`'s pixels (position,
/// size, layer, response), or `None` when rejected.
fn adjust(
    oct: &Octave<'_>,
    o: usize,
    mut layer: usize,
    mut r: usize,
    mut c: usize,
    k: &Refine,
) -> Option<(f32, f32, f32, usize, f32)> {
    const IMG_SCALE: f32 = 1.0 / 255.0;
    const DERIV: f32 = IMG_SCALE * 0.5;
    const SECOND: f32 = IMG_SCALE;
    const CROSS: f32 = IMG_SCALE * 0.25;
    let (mut xi, mut xr, mut xc) = (0f32, 0f32, 0f32);
    let mut converged = false;
    for _ in 0..MAX_INTERP_STEPS {
        let v = |l: usize, rr: usize, cc: usize| oct.at(l, rr, cc);
        let (p, n) = (layer - 1, layer + 1);
        let d = [
            (v(layer, r, c + 1) - v(layer, r, c - 1)) * DERIV,
            (v(layer, r + 1, c) - v(layer, r - 1, c)) * DERIV,
            (v(n, r, c) - v(p, r, c)) * DERIV,
        ];
        let v2 = v(layer, r, c) * 2.0;
        let dxx = (v(layer, r, c + 1) + v(layer, r, c - 1) - v2) * SECOND;
        let dyy = (v(layer, r + 1, c) + v(layer, r - 1, c) - v2) * SECOND;
        let dss = (v(n, r, c) + v(p, r, c) - v2) * SECOND;
        let dxy = (v(layer, r + 1, c + 1) - v(layer, r + 1, c - 1) - v(layer, r - 1, c + 1)
            + v(layer, r - 1, c - 1))
            * CROSS;
        let dxs = (v(n, r, c + 1) - v(n, r, c - 1) - v(p, r, c + 1) + v(p, r, c - 1)) * CROSS;
        let dys = (v(n, r + 1, c) - v(n, r - 1, c) - v(p, r + 1, c) + v(p, r - 1, c)) * CROSS;
        let x = solve3([[dxx, dxy, dxs], [dxy, dyy, dys], [dxs, dys, dss]], d);
        xi = -x[2];
        xr = -x[1];
        xc = -x[0];
        if xi.abs() < 0.5 && xr.abs() < 0.5 && xc.abs() < 0.5 {
            converged = true;
            break;
        }
        let big = (i32::MAX / 3) as f32;
        if xi.abs() > big || xr.abs() > big || xc.abs() > big {
            return None;
        }
        let nc = c as i64 + xc.round_ties_even() as i64;
        let nr = r as i64 + xr.round_ties_even() as i64;
        let nl = layer as i64 + xi.round_ties_even() as i64;
        if nl < 1
            || nl > k.n_layers as i64
            || nc < IMG_BORDER as i64
            || nc >= (oct.w - IMG_BORDER) as i64
            || nr < IMG_BORDER as i64
            || nr >= (oct.h - IMG_BORDER) as i64
        {
            return None;
        }
        c = nc as usize;
        r = nr as usize;
        layer = nl as usize;
    }
    if !converged {
        return None;
    }
    let v = |l: usize, rr: usize, cc: usize| oct.at(l, rr, cc);
    let (p, n) = (layer - 1, layer + 1);
    let d = [
        (v(layer, r, c + 1) - v(layer, r, c - 1)) * DERIV,
        (v(layer, r + 1, c) - v(layer, r - 1, c)) * DERIV,
        (v(n, r, c) - v(p, r, c)) * DERIV,
    ];
    let t = d[0] * xc + d[1] * xr + d[2] * xi;
    let contr = v(layer, r, c) * IMG_SCALE + t * 0.5;
    if contr.abs() * (k.n_layers as f32) < k.contrast_threshold {
        return None;
    }
    let v2 = v(layer, r, c) * 2.0;
    let dxx = (v(layer, r, c + 1) + v(layer, r, c - 1) - v2) * SECOND;
    let dyy = (v(layer, r + 1, c) + v(layer, r - 1, c) - v2) * SECOND;
    let dxy = (v(layer, r + 1, c + 1) - v(layer, r + 1, c - 1) - v(layer, r - 1, c + 1)
        + v(layer, r - 1, c - 1))
        * CROSS;
    let tr = dxx + dyy;
    let det = dxx * dyy - dxy * dxy;
    let e = k.edge_threshold;
    if det <= 0.0 || tr * tr * e >= (e + 1.0) * (e + 1.0) * det {
        return None;
    }
    let scale = (1u64 << o) as f32;
    let x = (c as f32 + xc) * scale;
    let y = (r as f32 + xr) * scale;
    let size = k.sigma * 2f32.powf((layer as f32 + xi) / k.n_layers as f32) * scale * 2.0;
    Some((x, y, size, layer, contr.abs()))
}

/// The cheap necessary conditions of an extremum, for a row segment: `mask[i] = 1` when the
/// centre value `v = s[0][i]` passes `|v| > threshold` and is `>=` (for `v > 0`) or `<=` (for
/// `v < 0`) its left, right, upper and lower neighbours and the values above and below in
/// scale (`s[1..7]`). Compiled for AVX2 too, dispatched at run time.
fn candidate_mask(s: [&[f32]; 7], threshold: f32, mask: &mut [u8]) {
    #[cfg(target_arch = "x86_64")]
    if crate::filters::has_avx2() {
        // SAFETY: the CPU supports AVX2.
        unsafe { candidate_mask_avx2(s, threshold, mask) };
        return;
    }
    candidate_mask_impl(s, threshold, mask)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn candidate_mask_avx2(s: [&[f32]; 7], threshold: f32, mask: &mut [u8]) {
    candidate_mask_impl(s, threshold, mask)
}

#[inline(always)]
fn candidate_mask_impl(s: [&[f32]; 7], t: f32, mask: &mut [u8]) {
    let n = mask.len();
    let [v, a, b, c, d, e, f] = s.map(|x| &x[..n]);
    for i in 0..n {
        let x = v[i];
        let mx = (x > t)
            & (x >= a[i])
            & (x >= b[i])
            & (x >= c[i])
            & (x >= d[i])
            & (x >= e[i])
            & (x >= f[i]);
        let mn = (x < -t)
            & (x <= a[i])
            & (x <= b[i])
            & (x <= c[i])
            & (x <= d[i])
            & (x <= e[i])
            & (x <= f[i]);
        mask[i] = (mx | mn) as u8;
    }
}

/// Whether `val` at `(r, c)` of layer `l` is >= (maximum) or <= (minimum) its 26 neighbours.
#[inline(always)]
fn is_extremum(oct: &Octave<'_>, l: usize, r: usize, c: usize, val: f32) -> bool {
    let w = oct.w;
    let i = r * w + c;
    let cur = &oct.dogs[l];
    let prv = &oct.dogs[l - 1];
    let nxt = &oct.dogs[l + 1];
    let offs = [
        i - w - 1,
        i - w,
        i - w + 1,
        i - 1,
        i + 1,
        i + w - 1,
        i + w,
        i + w + 1,
    ];
    if val > 0.0 {
        offs.iter().all(|&j| val >= cur[j])
            && prv[i] <= val
            && nxt[i] <= val
            && offs.iter().all(|&j| val >= prv[j] && val >= nxt[j])
    } else {
        offs.iter().all(|&j| val <= cur[j])
            && prv[i] >= val
            && nxt[i] >= val
            && offs.iter().all(|&j| val <= prv[j] && val <= nxt[j])
    }
}

/// Detects DoG keypoints as OpenCV 4.6's `SIFT::detect` does (without orientations, so each
/// location and scale appears once). Keypoints with identical position and size are merged;
/// the result is sorted by `x`, then `y`, then `size`.
///
/// Errors: bad parameters; an image (after the optional upsampling) smaller than the largest
/// Gaussian kernel of the first octave; sizes that overflow.
pub fn detect_keypoints(img: &GrayView<'_>, params: &SiftParams) -> Result<Vec<Keypoint>> {
    check_params(params)?;
    let nl = params.n_octave_layers;
    let (w, h) = (img.width(), img.height());
    let f = if params.upsample { 2 } else { 1 };
    let (bw, bh) = (
        checked_mul(w, f, "image width * 2")?,
        checked_mul(h, f, "image height * 2")?,
    );
    let base_len = checked_mul(bw, bh, "base image size")?;
    checked_mul(base_len, 4 * (nl + 3), "scale-space memory")?;
    let sig = level_sigmas(params);
    let sigma_f = params.sigma as f32;
    let init = if params.upsample {
        INIT_SIGMA * INIT_SIGMA * 4.0
    } else {
        INIT_SIGMA * INIT_SIGMA
    };
    let sig_diff = (sigma_f * sigma_f - init).max(0.01).sqrt();
    let base_kernel = gaussian_kernel_f32(sig_diff as f64)?;
    let kernels: Vec<Vec<f32>> = sig[1..]
        .iter()
        .map(|&s| gaussian_kernel_f32(s))
        .collect::<Result<_>>()?;
    let largest = kernels
        .iter()
        .map(|k| k.len())
        .chain([base_kernel.len()])
        .max()
        .unwrap_or(1);
    if bw.min(bh) < largest {
        return Err(Error::invalid(format!(
            "image {w} x {h} is too small for the detector: its {}base {bw} x {bh} is \
             smaller than the {largest}-tap Gaussian kernel (sigma {})",
            if params.upsample { "2x upsampled " } else { "" },
            params.sigma
        )));
    }
    let first_octave: i64 = if params.upsample { -1 } else { 0 };
    let n_octaves =
        ((bw.min(bh) as f64).ln() / 2f64.ln() - 2.0).round_ties_even() as i64 - first_octave;
    let n_octaves = n_octaves.max(1) as usize;
    let threads = num_threads();
    let threshold = (0.5 * params.contrast_threshold / nl as f64 * 255.0).floor() as f32;
    let k = Refine {
        n_layers: nl,
        contrast_threshold: params.contrast_threshold as f32,
        edge_threshold: params.edge_threshold as f32,
        sigma: sigma_f,
    };

    // bufs[i]: Gaussian level i until level i + 1 exists, then DoG layer i.
    let mut bufs: Vec<Vec<f32>> = Vec::with_capacity(nl + 2);
    bufs.push(zeroed_f32(base_len));
    base_image(img, params.upsample, &mut bufs[0], threads);
    gaussian_stream(
        &mut bufs[0],
        None,
        bw,
        bh,
        &base_kernel,
        StreamMode::Blur,
        threads,
    );
    for _ in 1..nl + 2 {
        bufs.push(Vec::new());
    }
    let mut next_base: Vec<f32> = Vec::new();
    let mut out: Vec<Keypoint> = Vec::new();
    let (mut ow, mut oh) = (bw, bh);
    for o in 0..n_octaves {
        let n = ow * oh;
        for b in bufs.iter_mut().skip(1) {
            if b.is_empty() {
                *b = zeroed_f32(n);
            } else {
                b.truncate(n);
            }
        }
        let last_octave = o + 1 == n_octaves || ow / 2 == 0 || oh / 2 == 0;
        for i in 0..=nl + 1 {
            if i == nl && !last_octave {
                // Level nl seeds the next octave: keep every second pixel of every second row.
                let (nw, nh) = (ow / 2, oh / 2);
                next_base.clear();
                next_base.reserve_exact(nw * nh);
                let g = &bufs[nl];
                for y in 0..nh {
                    let row = &g[2 * y * ow..2 * y * ow + ow];
                    next_base.extend((0..nw).map(|x| row[2 * x]));
                }
            }
            if i <= nl {
                let (lo, hi) = bufs.split_at_mut(i + 1);
                gaussian_stream(
                    &mut lo[i],
                    Some(&mut hi[0]),
                    ow,
                    oh,
                    &kernels[i],
                    StreamMode::DogStep,
                    threads,
                );
            } else {
                gaussian_stream(
                    &mut bufs[i],
                    None,
                    ow,
                    oh,
                    &kernels[i],
                    StreamMode::DogLast,
                    threads,
                );
            }
        }
        if ow > 2 * IMG_BORDER && oh > 2 * IMG_BORDER {
            let oct = Octave {
                dogs: &bufs,
                w: ow,
                h: oh,
            };
            let rows = oh - 2 * IMG_BORDER;
            let bands: Vec<(usize, usize)> = row_chunks(rows, threads * 4, 16)
                .into_iter()
                .map(|(a, b)| (a + IMG_BORDER, b + IMG_BORDER))
                .collect();
            let found = for_bands(&bands, |a, b| {
                let mut kps = Vec::new();
                let (c0, c1) = (IMG_BORDER, ow - IMG_BORDER);
                let mut mask = vec![0u8; c1 - c0];
                for l in 1..=nl {
                    let (cur, prv, nxt) = (&oct.dogs[l], &oct.dogs[l - 1], &oct.dogs[l + 1]);
                    for r in a..b {
                        let i0 = r * ow;
                        candidate_mask(
                            [
                                &cur[i0 + c0..i0 + c1],
                                &cur[i0 + c0 - 1..i0 + c1 - 1],
                                &cur[i0 + c0 + 1..i0 + c1 + 1],
                                &cur[i0 - ow + c0..i0 - ow + c1],
                                &cur[i0 + ow + c0..i0 + ow + c1],
                                &prv[i0 + c0..i0 + c1],
                                &nxt[i0 + c0..i0 + c1],
                            ],
                            threshold,
                            &mut mask,
                        );
                        for (block, m8) in mask.chunks(8).enumerate() {
                            let any = match <[u8; 8]>::try_from(m8) {
                                Ok(b) => u64::from_ne_bytes(b) != 0,
                                Err(_) => m8.iter().any(|&m| m != 0),
                            };
                            if !any {
                                continue;
                            }
                            for (j, &m) in m8.iter().enumerate() {
                                if m == 0 {
                                    continue;
                                }
                                let c = c0 + block * 8 + j;
                                if !is_extremum(&oct, l, r, c, cur[i0 + c]) {
                                    continue;
                                }
                                if let Some(kp) = adjust(&oct, o, l, r, c, &k) {
                                    kps.push(kp);
                                }
                            }
                        }
                    }
                }
                kps
            });
            let octave = o as i32 + first_octave as i32;
            let s = if params.upsample { 0.5f32 } else { 1.0 };
            let shift = if params.upsample { UPSAMPLE_SHIFT } else { 0.0 };
            for (x, y, size, layer, resp) in found.into_iter().flatten() {
                let size = size * s;
                out.push(Keypoint {
                    x: (x * s) as f64 + shift,
                    y: (y * s) as f64 + shift,
                    sigma: size as f64 * 0.5,
                    size: size as f64,
                    octave,
                    layer: layer as i32,
                    response: resp as f64,
                });
            }
        }
        if last_octave {
            break;
        }
        bufs[0] = std::mem::take(&mut next_base);
        ow /= 2;
        oh /= 2;
    }
    drop(bufs);
    out.sort_by(|a, b| {
        a.x.total_cmp(&b.x)
            .then(a.y.total_cmp(&b.y))
            .then(a.size.total_cmp(&b.size))
            .then(b.response.total_cmp(&a.response))
    });
    out.dedup_by(|b, a| a.x == b.x && a.y == b.y && a.size == b.size);
    if params.n_features > 0 && out.len() > params.n_features {
        let mut resp: Vec<f64> = out.iter().map(|k| k.response).collect();
        let nth = params.n_features - 1;
        resp.select_nth_unstable_by(nth, |a, b| b.total_cmp(a));
        let cut = resp[nth];
        out.retain(|k| k.response >= cut);
    }
    Ok(out)
}

/// The sites of keypoints: their locations, exact duplicates merged (several scales at one
/// location are one site), in order of first appearance.
pub fn sites_of_keypoints(keypoints: &[Keypoint]) -> Vec<Point> {
    let mut seen = std::collections::HashSet::with_capacity(keypoints.len());
    keypoints
        .iter()
        .filter(|k| seen.insert((k.x.to_bits(), k.y.to_bits())))
        .map(|k| Point::new(k.x, k.y))
        .collect()
}

/// Keypoint sites of an image: [`detect_keypoints`] then [`sites_of_keypoints`].
pub fn keypoint_sites(img: &GrayView<'_>, params: &SiftParams) -> Result<Vec<Point>> {
    Ok(sites_of_keypoints(&detect_keypoints(img, params)?))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::ErrorKind;
    use crate::image::GrayImage;

    /// A dark background with one bright Gaussian blob of standard deviation `s` at `(cx, cy)`.
    fn blob(w: usize, h: usize, cx: f64, cy: f64, s: f64) -> GrayImage {
        let mut data = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let d2 = (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2);
                data[y * w + x] = (20.0 + 200.0 * (-d2 / (2.0 * s * s)).exp()).round() as u8;
            }
        }
        GrayImage::from_vec(data, w, h).unwrap()
    }

    #[test]
    fn single_blob_is_found_at_its_centre_and_scale() {
        for &(cx, cy, s) in &[(64.0, 60.0, 4.0), (70.3, 50.6, 6.0), (60.0, 64.0, 2.5)] {
            let img = blob(128, 120, cx, cy, s);
            let kps = detect_keypoints(&img.view(), &SiftParams::default()).unwrap();
            // The strongest keypoint is the blob: at its centre, with the blob's scale (the DoG
            // of a Gaussian of sigma s peaks near scale s, within the sampling of 3 layers).
            let best = kps
                .iter()
                .max_by(|a, b| a.response.total_cmp(&b.response))
                .expect("the blob is detected");
            let err = ((best.x - cx).powi(2) + (best.y - cy).powi(2)).sqrt();
            assert!(err < 0.3, "blob ({cx}, {cy}) s {s}: found {best:?}");
            let ratio = best.sigma / s;
            assert!(
                (0.8..1.25).contains(&ratio),
                "blob sigma {s}, keypoint sigma {}",
                best.sigma
            );
            assert!((best.size - 2.0 * best.sigma).abs() < 1e-9);
            let sites = sites_of_keypoints(&kps);
            assert!(sites.iter().any(|p| p.x == best.x && p.y == best.y));
        }
    }

    #[test]
    fn constant_image_has_no_keypoints() {
        for v in [0u8, 77, 255] {
            let img = GrayImage::filled(100, 80, v).unwrap();
            assert!(detect_keypoints(&img.view(), &SiftParams::default())
                .unwrap()
                .is_empty());
            let p = SiftParams {
                upsample: false,
                ..SiftParams::default()
            };
            assert!(keypoint_sites(&img.view(), &p).unwrap().is_empty());
        }
    }

    #[test]
    fn tiny_images_and_bad_parameters_are_errors() {
        let img = GrayImage::filled(13, 40, 9).unwrap();
        let e = detect_keypoints(&img.view(), &SiftParams::default()).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InvalidArgument);
        assert!(e.message().contains("too small"), "{e}");
        let img = GrayImage::filled(14, 14, 9).unwrap();
        assert!(detect_keypoints(&img.view(), &SiftParams::default()).is_ok());
        let p = SiftParams {
            upsample: false,
            ..SiftParams::default()
        };
        assert!(detect_keypoints(&img.view(), &p).is_err());
        let img = GrayImage::filled(64, 64, 9).unwrap();
        let bad = [
            SiftParams {
                n_octave_layers: 0,
                ..SiftParams::default()
            },
            SiftParams {
                n_octave_layers: 33,
                ..SiftParams::default()
            },
            SiftParams {
                contrast_threshold: -0.1,
                ..SiftParams::default()
            },
            SiftParams {
                edge_threshold: 0.0,
                ..SiftParams::default()
            },
            SiftParams {
                sigma: 0.0,
                ..SiftParams::default()
            },
            SiftParams {
                sigma: 40.0,
                ..SiftParams::default()
            },
        ];
        for p in bad {
            let e = detect_keypoints(&img.view(), &p).unwrap_err();
            assert_eq!(e.kind(), ErrorKind::InvalidArgument, "{p:?}");
        }
        let p = SiftParams {
            sigma: f64::NAN,
            ..SiftParams::default()
        };
        let e = detect_keypoints(&img.view(), &p).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::NonFinite);
        assert!(e.message().contains("sigma"));
    }

    #[test]
    fn n_features_keeps_the_strongest_and_threads_agree() {
        let root = env!("CARGO_MANIFEST_DIR");
        let img = GrayImage::load(format!("{root}/tests/data/astronaut_face_181x241.png")).unwrap();
        let all = detect_keypoints(&img.view(), &SiftParams::default()).unwrap();
        assert!(all.len() > 100, "{}", all.len());
        let p = SiftParams {
            n_features: 50,
            ..SiftParams::default()
        };
        let best = detect_keypoints(&img.view(), &p).unwrap();
        assert_eq!(best.len(), 50);
        let mut r: Vec<f64> = all.iter().map(|k| k.response).collect();
        r.sort_by(|a, b| b.total_cmp(a));
        assert!(best.iter().all(|k| k.response >= r[49]));
        // Banded filtering gives the same keypoints on one thread and on several.
        crate::sites::set_num_threads(1);
        let one = detect_keypoints(&img.view(), &SiftParams::default()).unwrap();
        crate::sites::set_num_threads(3);
        let three = detect_keypoints(&img.view(), &SiftParams::default()).unwrap();
        crate::sites::set_num_threads(0);
        assert_eq!(one, three);
        assert_eq!(one, all);
        // Sites merge the keypoints sharing a location.
        let sites = sites_of_keypoints(&all);
        assert!(sites.len() <= all.len() && sites.len() > all.len() / 2);
    }
}
