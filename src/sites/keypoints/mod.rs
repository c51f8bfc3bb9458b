//! Keypoint sites: Lowe's difference-of-Gaussian (DoG) scale-space extrema with sub-pixel
//! refinement, reproducing the detector of OpenCV 4.6's `cv::SIFT` (`sift.dispatch.cpp`,
//! `sift.simd.hpp`), with its orientations (module `orientation`), without descriptors.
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
//! Memory: no Gaussian level and no DoG layer is stored whole. Each octave is one streamed pass
//! (`scale_space`): the levels flow row by row through rings, the extrema of a row are found
//! as soon as its 3x3x3 neighbourhoods exist and refined once 24 more rows exist; the rare
//! refinement that wanders farther is redone on patches of the scale space computed around it
//! (bit for bit the same values). An octave holds the rings, its base and the next octave's
//! base (a quarter image): at 3840x2160 about 50 MB, against OpenCV's 1.9 GB.
//!
//! Orientations: a refined keypoint's histogram is computed on its Gaussian level (not the DoG)
//! right after the refinement, from the rows the DoG stages keep of their input levels (with
//! orientations on, the rings of levels `1..=nOctaveLayers` also keep the orientation window,
//! `cvRound(4.5 * 1.5 sigma_octave)` rows, up to 17 with the defaults, above and below); a window
//! that is not at hand (a refinement that moved far, a band edge) is redone on a block of the
//! level computed around the keypoint, with the same values bit for bit, so the angles do not
//! depend on threads or bands either.

use super::num_threads;
use crate::error::{checked_mul, Error, Result};
use crate::filters::{gaussian_kernel_f32, Isa};
use scale_space::{
    orient_on_patches, refine_on_patches, run_band, BandFound, BandMode, BandOut, OctavePlan,
    Source, REFINE_MARGIN,
};

mod orientation;
mod scale_space;
use crate::geometry::Point;
use crate::image::GrayView;
use crate::pool::Pooled;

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
    /// Assign orientations (OpenCV's `calcOrientationHist`): each keypoint is repeated once per
    /// dominant gradient direction, as OpenCV's `detect` does, and `n_features` counts the
    /// repeated list. Without them each location and scale appears once, with angle -1, and
    /// `n_features` counts that shorter list. Default true.
    pub orientations: bool,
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
            orientations: true,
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
    /// Orientation in degrees, `[0, 360)`, OpenCV's `KeyPoint::angle` (`360 - ` the
    /// interpolated peak of the gradient-direction histogram, directions measured with the y axis
    /// pointing up: a patch brighter towards +x has angle 0, brighter towards +y (down) 90).
    /// -1 (OpenCV's "not applicable") when [`SiftParams::orientations`] is off.
    pub angle: f64,
    /// OpenCV's packed `KeyPoint::octave`: `(octave & 255) | layer << 8 | cvRound((xi + 0.5) *
    /// 255) << 16`, `octave` in OpenCV's numbering (255 for the upsampled first octave) and `xi`
    /// the refined layer offset.
    pub packed_octave: i32,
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
        // `pow`, as OpenCV (`powi` multiplies, which differs in the last bit for some `i`).
        let prev = k.powf((i - 1) as f64) * p.sigma;
        let total = prev * k;
        *s = (total * total - prev * prev).sqrt();
    }
    sig
}

/// Read access to the DoG values of an octave (`w` x `h`).
trait DogRows {
    /// The 3x3x3 values around `(layer, r, c)`: `[layer - 1 ..= layer + 1][r - 1 ..= r + 1][c -
    /// 1 ..= c + 1]`, or `None` when they are not at hand.
    fn cube(&self, layer: usize, r: usize, c: usize) -> Option<scale_space::Cube>;
    fn width(&self) -> usize;
    fn height(&self) -> usize;
}

/// The cube of [`DogRows::cube`] from a row accessor.
#[inline]
fn cube_of<'a>(
    row: impl Fn(usize, usize) -> Option<&'a [f32]>,
    layer: usize,
    r: usize,
    c: usize,
) -> Option<[[[f32; 3]; 3]; 3]> {
    let mut q = [[[0f32; 3]; 3]; 3];
    for (li, rows) in q.iter_mut().enumerate() {
        for (ri, v) in rows.iter_mut().enumerate() {
            let row = row(layer + li - 1, r + ri - 1)?;
            v.copy_from_slice(row.get(c - 1..c + 2)?);
        }
    }
    Some(q)
}

/// A refined keypoint, in its octave's pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Refined {
    x: f32,
    y: f32,
    /// OpenCV's `size` in the octave's pixels times `2^o`.
    size: f32,
    layer: usize,
    response: f32,
    /// The integer position the refinement ended at (row, column).
    r: usize,
    c: usize,
    /// The layer offset.
    xi: f32,
}

/// A refined keypoint and one of its orientations (degrees; -1 when not computed).
type Oriented = (Refined, f32);

/// The outcome of [`adjust`].
enum Adjusted {
    Found(Refined),
    Rejected,
    /// The refinement needed the cube around row `r`, column `c`, which was not at hand.
    Missing(usize, usize),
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
    /// Assign orientations.
    orientations: bool,
}

/// OpenCV's `adjustLocalExtrema`: the refined keypoint in octave `o`'s pixels, rejected, or
/// missing a DoG row of `dogs` (the result is the same whatever rows `dogs` has at hand, as
/// long as it has those the refinement visits).
fn adjust(
    dogs: &impl DogRows,
    o: usize,
    mut layer: usize,
    mut r: usize,
    mut c: usize,
    k: &Refine,
) -> Adjusted {
    const IMG_SCALE: f32 = 1.0 / 255.0;
    const DERIV: f32 = IMG_SCALE * 0.5;
    const SECOND: f32 = IMG_SCALE;
    const CROSS: f32 = IMG_SCALE * 0.25;
    let (w, h) = (dogs.width(), dogs.height());
    // The 3x3x3 values around (layer, r, 1): [0] the layer below, [1] this one, [2] above;
    // rows r - 1, r, r + 1; columns c - 1, c, c + 1.
    let (mut xi, mut xr, mut xc) = (0f32, 0f32, 0f32);
    let mut converged = false;
    let mut q = match dogs.cube(layer, r, c) {
        Some(q) => q,
        None => return Adjusted::Missing(r, c),
    };
    for _ in 0..MAX_INTERP_STEPS {
        let v = |l: usize, rr: usize, cc: usize| q[l][rr][cc];
        let (p, m, n) = (0, 1, 2);
        let d = [
            (v(m, 1, 2) - v(m, 1, 0)) * DERIV,
            (v(m, 2, 1) - v(m, 0, 1)) * DERIV,
            (v(n, 1, 1) - v(p, 1, 1)) * DERIV,
        ];
        let v2 = v(m, 1, 1) * 2.0;
        let dxx = (v(m, 1, 2) + v(m, 1, 0) - v2) * SECOND;
        let dyy = (v(m, 2, 1) + v(m, 0, 1) - v2) * SECOND;
        let dss = (v(n, 1, 1) + v(p, 1, 1) - v2) * SECOND;
        let dxy = (v(m, 2, 2) - v(m, 2, 0) - v(m, 0, 2) + v(m, 0, 0)) * CROSS;
        let dxs = (v(n, 1, 2) - v(n, 1, 0) - v(p, 1, 2) + v(p, 1, 0)) * CROSS;
        let dys = (v(n, 2, 1) - v(n, 0, 1) - v(p, 2, 1) + v(p, 0, 1)) * CROSS;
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
            return Adjusted::Rejected;
        }
        let nc = c as i64 + xc.round_ties_even() as i64;
        let nr = r as i64 + xr.round_ties_even() as i64;
        let nl = layer as i64 + xi.round_ties_even() as i64;
        if nl < 1
            || nl > k.n_layers as i64
            || nc < IMG_BORDER as i64
            || nc >= (w - IMG_BORDER) as i64
            || nr < IMG_BORDER as i64
            || nr >= (h - IMG_BORDER) as i64
        {
            return Adjusted::Rejected;
        }
        c = nc as usize;
        r = nr as usize;
        layer = nl as usize;
        q = match dogs.cube(layer, r, c) {
            Some(q) => q,
            None => return Adjusted::Missing(r, c),
        };
    }
    if !converged {
        return Adjusted::Rejected;
    }
    let v = |l: usize, rr: usize, cc: usize| q[l][rr][cc];
    let (p, m, n) = (0, 1, 2);
    let d = [
        (v(m, 1, 2) - v(m, 1, 0)) * DERIV,
        (v(m, 2, 1) - v(m, 0, 1)) * DERIV,
        (v(n, 1, 1) - v(p, 1, 1)) * DERIV,
    ];
    let t = d[0] * xc + d[1] * xr + d[2] * xi;
    let contr = v(m, 1, 1) * IMG_SCALE + t * 0.5;
    if contr.abs() * (k.n_layers as f32) < k.contrast_threshold {
        return Adjusted::Rejected;
    }
    let v2 = v(m, 1, 1) * 2.0;
    let dxx = (v(m, 1, 2) + v(m, 1, 0) - v2) * SECOND;
    let dyy = (v(m, 2, 1) + v(m, 0, 1) - v2) * SECOND;
    let dxy = (v(m, 2, 2) - v(m, 2, 0) - v(m, 0, 2) + v(m, 0, 0)) * CROSS;
    let tr = dxx + dyy;
    let det = dxx * dyy - dxy * dxy;
    let e = k.edge_threshold;
    if det <= 0.0 || tr * tr * e >= (e + 1.0) * (e + 1.0) * det {
        return Adjusted::Rejected;
    }
    let scale = (1u64 << o) as f32;
    let x = (c as f32 + xc) * scale;
    let y = (r as f32 + xr) * scale;
    let size = k.sigma * 2f32.powf((layer as f32 + xi) / k.n_layers as f32) * scale * 2.0;
    Adjusted::Found(Refined {
        x,
        y,
        size,
        layer,
        response: contr.abs(),
        r,
        c,
        xi,
    })
}

/// The DoG extrema of one row: pushes to `found` every column `c` in `c0..c1` where the value
/// `v` of the middle row of the middle layer of `rows` (three layers of three consecutive rows,
/// `rows[3 * layer + row]`) has `|v| > t` and is `>=` (for `v > 0`) or `<=` (for `v < 0`) all
/// its 26 neighbours, OpenCV's test. As the 3x3x3 block contains `v` itself, that is `v` being
/// the block's maximum (or minimum): 27 vector maxima and minima per block of columns, exact on
/// every instruction set.
fn row_extrema(isa: Isa, rows: [&[f32]; 9], c0: usize, c1: usize, t: f32, found: &mut Vec<usize>) {
    assert!(c0 >= 1 && c1 < rows[0].len() && rows.iter().all(|r| r.len() == rows[0].len()));
    let mut c = c0;
    #[cfg(target_arch = "x86_64")]
    match isa {
        // SAFETY: the CPU supports the instruction set; columns c - 1 ..= c1 exist.
        Isa::Avx512 => c = unsafe { row_extrema_avx512(&rows, c0, c1, t, found) },
        Isa::Avx2 => c = unsafe { row_extrema_avx2(&rows, c0, c1, t, found) },
        Isa::Generic { .. } => {}
    }
    for c in c..c1 {
        let (mut mx, mut mn) = (f32::NEG_INFINITY, f32::INFINITY);
        for row in &rows {
            for &v in &row[c - 1..=c + 1] {
                mx = if v > mx { v } else { mx };
                mn = if v < mn { v } else { mn };
            }
        }
        let v = rows[4][c];
        if (v > t && v >= mx) || (v < -t && v <= mn) {
            found.push(c);
        }
    }
}

/// [`row_extrema`] for the blocks of 16 columns from `c0`; returns the first column left.
///
/// # Safety
/// AVX-512F; every row has columns `c0 - 1 ..= c1`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn row_extrema_avx512(
    rows: &[&[f32]; 9],
    c0: usize,
    c1: usize,
    t: f32,
    found: &mut Vec<usize>,
) -> usize {
    use std::arch::x86_64::*;
    let p = rows.map(|r| r.as_ptr());
    let (tp, tn) = (_mm512_set1_ps(t), _mm512_set1_ps(-t));
    let mut c = c0;
    while c + 16 <= c1 {
        // The threshold and the 6 face neighbours first: most blocks stop here.
        let v = _mm512_loadu_ps(p[4].add(c));
        let mut hi = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(v, tp);
        let mut lo = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(v, tn);
        if hi | lo == 0 {
            c += 16;
            continue;
        }
        for q in [
            p[4].add(c - 1),
            p[4].add(c + 1),
            p[3].add(c),
            p[5].add(c),
            p[1].add(c),
            p[7].add(c),
        ] {
            let n = _mm512_loadu_ps(q);
            hi &= _mm512_cmp_ps_mask::<_CMP_GE_OQ>(v, n);
            lo &= _mm512_cmp_ps_mask::<_CMP_LE_OQ>(v, n);
        }
        if hi | lo == 0 {
            c += 16;
            continue;
        }
        let mut mx = _mm512_loadu_ps(p[0].add(c - 1));
        let mut mn = mx;
        for q in p {
            for d in 0..3 {
                let v = _mm512_loadu_ps(q.add(c - 1 + d));
                mx = _mm512_max_ps(mx, v);
                mn = _mm512_min_ps(mn, v);
            }
        }
        hi &= _mm512_cmp_ps_mask::<_CMP_GE_OQ>(v, mx);
        lo &= _mm512_cmp_ps_mask::<_CMP_LE_OQ>(v, mn);
        let mut bits = (hi | lo) as u32;
        while bits != 0 {
            found.push(c + bits.trailing_zeros() as usize);
            bits &= bits - 1;
        }
        c += 16;
    }
    c
}

/// [`row_extrema`] for the blocks of 8 columns from `c0`; returns the first column left.
///
/// # Safety
/// AVX2; every row has columns `c0 - 1 ..= c1`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn row_extrema_avx2(
    rows: &[&[f32]; 9],
    c0: usize,
    c1: usize,
    t: f32,
    found: &mut Vec<usize>,
) -> usize {
    use std::arch::x86_64::*;
    let p = rows.map(|r| r.as_ptr());
    let (tp, tn) = (_mm256_set1_ps(t), _mm256_set1_ps(-t));
    let mut c = c0;
    while c + 8 <= c1 {
        // The threshold and the 6 face neighbours first: most blocks stop here.
        let v = _mm256_loadu_ps(p[4].add(c));
        let mut hi = _mm256_cmp_ps::<_CMP_GT_OQ>(v, tp);
        let mut lo = _mm256_cmp_ps::<_CMP_LT_OQ>(v, tn);
        if _mm256_movemask_ps(_mm256_or_ps(hi, lo)) == 0 {
            c += 8;
            continue;
        }
        for q in [
            p[4].add(c - 1),
            p[4].add(c + 1),
            p[3].add(c),
            p[5].add(c),
            p[1].add(c),
            p[7].add(c),
        ] {
            let n = _mm256_loadu_ps(q);
            hi = _mm256_and_ps(hi, _mm256_cmp_ps::<_CMP_GE_OQ>(v, n));
            lo = _mm256_and_ps(lo, _mm256_cmp_ps::<_CMP_LE_OQ>(v, n));
        }
        if _mm256_movemask_ps(_mm256_or_ps(hi, lo)) == 0 {
            c += 8;
            continue;
        }
        let mut mx = _mm256_loadu_ps(p[0].add(c - 1));
        let mut mn = mx;
        for q in p {
            for d in 0..3 {
                let v = _mm256_loadu_ps(q.add(c - 1 + d));
                mx = _mm256_max_ps(mx, v);
                mn = _mm256_min_ps(mn, v);
            }
        }
        let hi = _mm256_and_ps(hi, _mm256_cmp_ps::<_CMP_GE_OQ>(v, mx));
        let lo = _mm256_and_ps(lo, _mm256_cmp_ps::<_CMP_LE_OQ>(v, mn));
        let mut bits = _mm256_movemask_ps(_mm256_or_ps(hi, lo)) as u32;
        while bits != 0 {
            found.push(c + bits.trailing_zeros() as usize);
            bits &= bits - 1;
        }
        c += 8;
    }
    c
}

/// Detects DoG keypoints as OpenCV 4.6's `SIFT::detect` does: with
/// [`SiftParams::orientations`], one keypoint per dominant orientation (OpenCV's duplicates),
/// otherwise one per location and scale (angle -1). Keypoints with identical position, size and
/// angle are merged (the strongest kept, OpenCV's `removeDuplicatedSorted`), then `n_features`
/// keeps the strongest (`retainBest`); the result is sorted by `x`, `y`, `size`, `angle`.
///
/// Errors: bad parameters; an image (after the optional upsampling) smaller than the largest
/// Gaussian kernel of the first octave; sizes that overflow.
pub fn detect_keypoints(img: &GrayView<'_>, params: &SiftParams) -> Result<Vec<Keypoint>> {
    crate::limits::check_image(
        img.width(),
        img.height(),
        crate::limits::KEYPOINT_BYTES_PER_PIXEL,
        "the keypoint detector",
    )?;
    detect_with_margin(img, params, REFINE_MARGIN)
}

/// [`detect_keypoints`] with the rows the bands keep around an extremum for its refinement
/// (the result does not depend on it).
fn detect_with_margin(
    img: &GrayView<'_>,
    params: &SiftParams,
    margin: usize,
) -> Result<Vec<Keypoint>> {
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
        orientations: params.orientations,
    };

    let isa = Isa::best();
    let half = |k: &[f32]| k[k.len() / 2..].to_vec();
    let base_half = half(&base_kernel);
    let level_halves: Vec<Vec<f32>> = kernels.iter().map(|k| half(k)).collect();
    // base: the current octave's base (after the first); next: the next octave's base. The DoG
    // layers live in the bands' rings; they are stored whole only to redo the rare refinements
    // that moved beyond the rings.
    let mut base = Pooled::<f32>::zeroed(0);
    let mut next = Pooled::<f32>::zeroed(0);
    let mut out: Vec<Keypoint> = Vec::new();
    let (mut ow, mut oh) = (bw, bh);
    for o in 0..n_octaves {
        let last_octave = o + 1 == n_octaves || ow / 2 == 0 || oh / 2 == 0;
        let (nw, nh) = (ow / 2, oh / 2);
        next.reset(if last_octave { 0 } else { nw * nh });
        let mut stage_kernels: Vec<&[f32]> = Vec::with_capacity(nl + 3);
        if o == 0 {
            stage_kernels.push(&base_half);
        }
        stage_kernels.extend(level_halves.iter().map(|k| k.as_slice()));
        let plan = OctavePlan {
            w: ow,
            h: oh,
            kernels: &stage_kernels,
            base_blur: o == 0,
            seed_level: (!last_octave).then_some(nl),
            layers: nl,
            threshold,
            border: IMG_BORDER,
            margin,
        };
        let src = if o == 0 {
            Source::Image {
                img,
                upsample: params.upsample,
            }
        } else {
            Source::Base(&base)
        };
        // Row bands (even boundaries, so that each band seeds whole rows of the next base),
        // each recomputing the rows its chain reaches beyond it: worth it for tall octaves only.
        let reach: usize = stage_kernels.iter().map(|k| k.len() - 1).sum();
        let parts = if threads > 1 && oh >= threads * 4 * reach.max(16) {
            threads
        } else {
            1
        };
        let per = oh.div_ceil(parts).next_multiple_of(2);
        let bands: Vec<(usize, usize)> = (0..parts)
            .map(|i| ((i * per).min(oh), ((i + 1) * per).min(oh)))
            .filter(|(a, b)| a < b)
            .collect();
        let mut band_outs: Vec<BandOut<'_>> = bands
            .iter()
            .map(|&(a, b)| BandOut {
                a,
                b,
                mode: BandMode::Search {
                    refine: &k,
                    octave: o,
                },
                next: None,
            })
            .collect();
        if !last_octave {
            let mut rest: &mut [f32] = &mut next;
            for bo in band_outs.iter_mut() {
                let rows = (bo.b.div_ceil(2).min(nh)).saturating_sub(bo.a / 2);
                let (head, tail) = rest.split_at_mut(rows * nw);
                bo.next = Some(head);
                rest = tail;
            }
        }
        let found: Vec<BandFound> = if band_outs.len() == 1 {
            let bo = band_outs.pop().expect("one band");
            vec![run_band(&plan, &src, isa, bo)]
        } else {
            use rayon::prelude::*;
            band_outs
                .into_par_iter()
                .map(|bo| run_band(&plan, &src, isa, bo))
                .collect()
        };
        let mut oriented: Vec<Oriented> = Vec::new();
        let mut unoriented: Vec<Refined> = Vec::new();
        let (mut missing, mut known) = (Vec::new(), Vec::new());
        for f in found {
            oriented.extend(f.keypoints);
            unoriented.extend(f.unoriented);
            missing.extend(f.missing);
            known.extend(f.known);
        }
        if !missing.is_empty() {
            let more = refine_on_patches(&plan, &src, isa, o, &k, &missing, &known);
            if k.orientations {
                unoriented.extend(more);
            } else {
                oriented.extend(more.into_iter().map(|kp| (kp, -1.0)));
            }
        }
        if !unoriented.is_empty() {
            oriented.extend(orient_on_patches(&plan, &src, isa, o, &unoriented));
        }
        {
            let octave = o as i32 + first_octave as i32;
            let s = if params.upsample { 0.5f32 } else { 1.0 };
            let shift = if params.upsample { UPSAMPLE_SHIFT } else { 0.0 };
            for (kp, angle) in oriented {
                let size = kp.size * s;
                // OpenCV's packing, then its first-octave adjustment of the low byte.
                let packed = o as i32
                    + ((kp.layer as i32) << 8)
                    + ((((kp.xi as f64 + 0.5) * 255.0).round_ties_even() as i32) << 16);
                let packed = (packed & !255) | ((packed + first_octave as i32) & 255);
                out.push(Keypoint {
                    x: (kp.x * s) as f64 + shift,
                    y: (kp.y * s) as f64 + shift,
                    sigma: size as f64 * 0.5,
                    size: size as f64,
                    octave,
                    layer: kp.layer as i32,
                    response: kp.response as f64,
                    angle: angle as f64,
                    packed_octave: packed,
                });
            }
        }
        if last_octave {
            break;
        }
        std::mem::swap(&mut base, &mut next);
        ow = nw;
        oh = nh;
    }
    // OpenCV's KeyPointsFilter::removeDuplicatedSorted (equal position, size and angle; the
    // strongest kept), then retainBest (ties at the cut kept).
    out.sort_by(|a, b| {
        a.x.total_cmp(&b.x)
            .then(a.y.total_cmp(&b.y))
            .then(a.size.total_cmp(&b.size))
            .then(a.angle.total_cmp(&b.angle))
            .then(b.response.total_cmp(&a.response))
    });
    out.dedup_by(|b, a| a.x == b.x && a.y == b.y && a.size == b.size && a.angle == b.angle);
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

/// Keypoint sites of an image: [`detect_keypoints`] then [`sites_of_keypoints`]. The
/// orientations are computed only when `n_features` needs them (the sites do not depend on them
/// otherwise).
pub fn keypoint_sites(img: &GrayView<'_>, params: &SiftParams) -> Result<Vec<Point>> {
    let p = SiftParams {
        orientations: params.orientations && params.n_features > 0,
        ..*params
    };
    Ok(sites_of_keypoints(&detect_keypoints(img, &p)?))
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
    fn bands_and_patches_do_not_change_the_result() {
        let root = env!("CARGO_MANIFEST_DIR");
        let img = GrayImage::load(format!("{root}/tests/data/camera.png")).unwrap();
        let p = SiftParams::default();
        crate::sites::set_num_threads(1);
        let one = detect_with_margin(&img.view(), &p, REFINE_MARGIN).unwrap();
        // Margins of 1 and 3 rows send most refinements to the patches; 200 rows none.
        for margin in [1, 3, 200] {
            let m = detect_with_margin(&img.view(), &p, margin).unwrap();
            assert!(
                m == one,
                "margin {margin}: {} keypoints, not {}",
                m.len(),
                one.len()
            );
        }
        // Two and three row bands (camera's first octave is 1024 rows high).
        for threads in [2, 3] {
            crate::sites::set_num_threads(threads);
            let t = detect_with_margin(&img.view(), &p, REFINE_MARGIN).unwrap();
            let t1 = detect_with_margin(&img.view(), &p, 1).unwrap();
            crate::sites::set_num_threads(0);
            assert!(t == one, "{threads} threads");
            assert!(t1 == one, "{threads} threads, margin 1");
        }
        crate::sites::set_num_threads(0);
        assert_eq!(one.len(), 791);
    }

    #[test]
    fn extremum_rows_agree_with_the_26_comparisons_on_every_instruction_set() {
        // Values on a coarse grid, so that ties with neighbours are frequent.
        let w = 70;
        let mut s = 7u64;
        let mut rnd = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 33) as u32
        };
        let data: Vec<Vec<f32>> = (0..9)
            .map(|_| (0..w).map(|_| (rnd() % 9) as f32 - 4.0).collect())
            .collect();
        let rows: [&[f32]; 9] = std::array::from_fn(|k| data[k].as_slice());
        for t in [0.0f32, 1.0, 2.5] {
            // OpenCV's test, written out: |v| > t and v >= (or <=) each of the 26 neighbours.
            let want: Vec<usize> = (1..w - 1)
                .filter(|&c| {
                    let v = rows[4][c];
                    let others = (0..9).flat_map(|k| (c - 1..=c + 1).map(move |x| (k, x)));
                    let mut n = others.filter(|&(k, x)| !(k == 4 && x == c));
                    if v > t {
                        n.all(|(k, x)| v >= rows[k][x])
                    } else if v < -t {
                        n.all(|(k, x)| v <= rows[k][x])
                    } else {
                        false
                    }
                })
                .collect();
            assert!(!want.is_empty(), "threshold {t}: some extrema");
            for isa in Isa::available() {
                let mut got = Vec::new();
                row_extrema(isa, rows, 1, w - 1, t, &mut got);
                assert_eq!(got, want, "{isa:?}, threshold {t}");
            }
        }
    }

    /// Smooth blobs over noise, from a fixed seed.
    fn blobs(w: usize, h: usize, seed: u64) -> GrayImage {
        let mut s = seed;
        let mut rnd = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 33) as u32
        };
        let spots: Vec<(f64, f64, f64, f64)> = (0..12)
            .map(|_| {
                let cx = (rnd() % w as u32) as f64;
                let cy = (rnd() % h as u32) as f64;
                (
                    cx,
                    cy,
                    1.0 + (rnd() % 80) as f64 / 10.0,
                    (rnd() % 200) as f64,
                )
            })
            .collect();
        let mut data = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut v = 30.0 + (rnd() % 20) as f64;
                for &(cx, cy, sd, a) in &spots {
                    let d2 = (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2);
                    v += a * (-d2 / (2.0 * sd * sd)).exp();
                }
                data[y * w + x] = v.min(255.0) as u8;
            }
        }
        GrayImage::from_vec(data, w, h).unwrap()
    }

    #[test]
    fn odd_shapes_and_parameters_do_not_depend_on_bands_or_margin() {
        let params = [
            SiftParams::default(),
            SiftParams {
                upsample: false,
                n_octave_layers: 1,
                ..SiftParams::default()
            },
            SiftParams {
                n_octave_layers: 5,
                contrast_threshold: 0.01,
                ..SiftParams::default()
            },
            SiftParams {
                sigma: 0.8,
                edge_threshold: 3.0,
                ..SiftParams::default()
            },
        ];
        let mut total = 0;
        for (k, &(w, h)) in [
            (14, 14),
            (15, 40),
            (100, 7),
            (257, 129),
            (500, 31),
            (31, 500),
        ]
        .iter()
        .enumerate()
        {
            let img = blobs(w, h, k as u64 + 1);
            for p in &params {
                crate::sites::set_num_threads(1);
                let want = detect_with_margin(&img.view(), p, REFINE_MARGIN);
                for (threads, margin) in [(1, 1), (3, REFINE_MARGIN), (3, 2)] {
                    crate::sites::set_num_threads(threads);
                    let got = detect_with_margin(&img.view(), p, margin);
                    crate::sites::set_num_threads(0);
                    match (&want, &got) {
                        (Ok(a), Ok(b)) => assert!(
                            a == b,
                            "{w}x{h} {p:?}: {threads} threads, margin {margin}: {} vs {}",
                            b.len(),
                            a.len()
                        ),
                        (Err(a), Err(b)) => assert_eq!(a.kind(), b.kind()),
                        _ => panic!("{w}x{h} {p:?}: {want:?} vs {got:?}"),
                    }
                }
                total += want.map(|k| k.len()).unwrap_or(0);
            }
        }
        crate::sites::set_num_threads(0);
        assert!(total > 100, "{total} keypoints in all");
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
