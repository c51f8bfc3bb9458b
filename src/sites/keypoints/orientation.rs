//! Orientation assignment of OpenCV 4.6's SIFT (`calcOrientationHist` in `sift.simd.hpp` and
//! the peak loop of `findScaleSpaceExtrema`), with the float arithmetic of Debian's OpenCV 4.6
//! build on x86-64 reproduced operation for operation:
//!
//! * the weights go through `cv::hal::exp32f` (table of 64 powers of two and a degree-4
//!   polynomial, fused multiply-adds), the angles through `cv::hal::fastAtan2` (degree-7
//!   polynomial in degrees, fused), the magnitudes through `cv::hal::magnitude32f` (`sqrt(fma(dx,
//!   dx, dy * dy))`). The library's dispatched code (AVX2) is compiled with contracted
//!   multiply-adds, so its scalar tails fuse too: an `atan` tail (arrays shorter than 16) computes
//!   `90 - p c` as one fused operation where the vector code rounds `p c` first. This was checked
//!   against `cv::hal` on 10^6 inputs (no difference);
//! * the histogram accumulation of `sift.simd.hpp` (AVX-512, 16 lanes): products `w * mag`
//!   rounded in the blocks of 16 samples, fused into the bin in the tail; the smoothing fused.

// OpenCV's constants as its sources write them.
#![allow(clippy::excessive_precision)]

/// Bins of the orientation histogram (`SIFT_ORI_HIST_BINS`).
const BINS: usize = 36;
/// `SIFT_ORI_RADIUS`: the window radius in units of the keypoint's octave scale.
const ORI_RADIUS: f32 = 4.5;
/// `SIFT_ORI_SIG_FCTR`: the Gaussian window's sigma in units of the octave scale.
const ORI_SIG_FCTR: f32 = 1.5;
/// `SIFT_ORI_PEAK_RATIO`.
const ORI_PEAK_RATIO: f32 = 0.8;

/// The window radius (`cvRound(4.5 * scl_octv)`) for the octave scale `scl_octv`.
pub(super) fn radius(scl_octv: f32) -> usize {
    (ORI_RADIUS * scl_octv).round_ties_even().max(0.0) as usize
}

/// The largest window radius of any keypoint: `scl_octv < sigma 2^((n_layers + 0.5) /
/// n_layers)`.
pub(super) fn max_radius(sigma: f32, n_layers: usize) -> usize {
    let s = sigma as f64 * 2f64.powf((n_layers as f64 + 0.5) / n_layers as f64);
    (ORI_RADIUS as f64 * s).ceil() as usize + 1
}

/// `EXPPOLY_32F_A0` and the polynomial of `cv::hal::exp32f`, as its sources write them.
const EXP_A0: f64 = 0.967_037_113_957_233_771_912_584_041_367_200_440_928_8e-2;
const EXP_A4: f32 = (1.000_000_000_000_002_438_532_970_795_181_890_933_776 / EXP_A0) as f32;
const EXP_A3: f32 = (0.693_147_180_552_144_819_680_066_961_586_477_314_464_1 / EXP_A0) as f32;
const EXP_A2: f32 = (0.240_226_510_951_330_149_010_337_242_268_653_552_657_3 / EXP_A0) as f32;
const EXP_A1: f32 = (0.555_033_936_675_312_521_191_532_204_700_466_693_912_8e-1 / EXP_A0) as f32;
/// `exp32f`'s scale to 64ths of a power of two, and its input clamp.
const EXP_PRE: f32 = (std::f64::consts::LOG2_E * 64.0) as f32;
const EXP_MAXV: f32 = (3000.0 * 64.0 / (std::f64::consts::LOG2_E * 64.0)) as f32;

/// `cv::hal::exp32f` (vector path, which the scalar tail equals on this build), with `tab` =
/// [`exp_table`].
#[inline(always)]
fn exp_cv(x: f32, tab: &[f32; 64]) -> f32 {
    let x = x.clamp(-EXP_MAXV, EXP_MAXV) * EXP_PRE;
    // SAFETY: |x| <= 3000 * 64, well inside i32.
    let xi: i32 = unsafe { x.round_ties_even().to_int_unchecked() };
    let xf = (x - xi as f32) * (1.0 / 64.0);
    let t = ((xi >> 6) + 127).clamp(0, 255) as u32;
    let y = tab[(xi & 63) as usize] * f32::from_bits(t << 23);
    let mut z = xf + EXP_A1;
    z = z.mul_add(xf, EXP_A2);
    z = z.mul_add(xf, EXP_A3);
    z = z.mul_add(xf, EXP_A4);
    z * y
}

/// OpenCV's `expTab_f`: `2^(i / 64) * EXPPOLY_32F_A0` in float.
fn exp_table() -> &'static [f32; 64] {
    static TAB: std::sync::OnceLock<[f32; 64]> = std::sync::OnceLock::new();
    TAB.get_or_init(|| std::array::from_fn(|i| (2f64.powf(i as f64 / 64.0) * EXP_A0) as f32))
}

/// The coefficients of `fastAtan2` (degrees).
const P1: f32 = 0.999_787_841_279_480_7_f32 * (180.0 / std::f64::consts::PI) as f32;
const P3: f32 = -0.325_808_397_464_097_5_f32 * (180.0 / std::f64::consts::PI) as f32;
const P5: f32 = 0.155_578_651_846_328_1_f32 * (180.0 / std::f64::consts::PI) as f32;
const P7: f32 = -0.044_326_555_547_921_28_f32 * (180.0 / std::f64::consts::PI) as f32;

/// `cv::hal::fastAtan2(y, x)` in degrees, `[0, 360)`: the vector path (`tail == false`) or the
/// contracted scalar tail (`tail == true`, arrays shorter than 16).
#[inline(always)]
fn atan_cv(y: f32, x: f32, tail: bool) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let c = ax.min(ay) / (ax.max(ay) + f64::EPSILON as f32);
    let cc = c * c;
    let p = cc.mul_add(P7, P5).mul_add(cc, P3).mul_add(cc, P1);
    let mut a = if ax >= ay {
        p * c
    } else if tail {
        (-p).mul_add(c, 90.0)
    } else {
        90.0 - p * c
    };
    if x < 0.0 {
        a = 180.0 - a;
    }
    if y < 0.0 {
        a = 360.0 - a;
    }
    a
}

/// Scratch buffers of [`orientations`].
#[derive(Default, Clone)]
pub(super) struct Scratch {
    dx: Vec<f32>,
    dy: Vec<f32>,
    w: Vec<f32>,
    mag: Vec<f32>,
    bin: Vec<u32>,
}

/// The orientations (degrees, OpenCV's convention) of a keypoint at integer position `(c, r)`
/// of an octave `w` x `h`, from its Gaussian level: `level(y)` gives row `y` of that level as a
/// slice whose index 0 is column `x0` (or `None` when the row is not at hand); `scl_octv` is the
/// keypoint's scale in octave pixels. Pushes one angle per histogram peak to `out`; returns
/// `false` (pushing nothing) when a needed row or column is not at hand.
#[allow(clippy::too_many_arguments)]
pub(super) fn orientations<'a>(
    level: impl Fn(usize) -> Option<&'a [f32]>,
    x0: usize,
    w: usize,
    h: usize,
    r: usize,
    c: usize,
    scl_octv: f32,
    scratch: &mut Scratch,
    out: &mut Vec<f32>,
) -> bool {
    let radius = radius(scl_octv) as i64;
    let sigma = ORI_SIG_FCTR * scl_octv;
    let expf_scale = -1.0 / (2.0 * sigma * sigma);
    let (r, c) = (r as i64, c as i64);
    let (w, h) = (w as i64, h as i64);
    // Rows and columns r - radius .. r + radius inside 1 .. h - 2 (w - 2).
    let (ylo, yhi) = ((r - radius).max(1), (r + radius).min(h - 2));
    let (xlo, xhi) = ((c - radius).max(1), (c + radius).min(w - 2));
    scratch.dx.clear();
    scratch.dy.clear();
    scratch.w.clear();
    if ylo <= yhi && xlo <= xhi {
        if (xlo - 1) < x0 as i64 {
            return false;
        }
        let (a, b) = ((xlo - 1) as usize - x0, (xhi + 1) as usize - x0);
        for y in ylo..=yhi {
            let (Some(up), Some(mid), Some(down)) = (
                level(y as usize - 1),
                level(y as usize),
                level(y as usize + 1),
            ) else {
                return false;
            };
            if b >= mid.len() || b >= up.len() || b >= down.len() {
                return false;
            }
            let i = y - r;
            let (jlo, jhi) = (xlo - c, xhi - c);
            let i2 = (i * i) as i32;
            scratch.dx.extend(
                mid[a + 2..=b]
                    .iter()
                    .zip(&mid[a..b - 1])
                    .map(|(p, q)| p - q),
            );
            scratch
                .dy
                .extend(up[a + 1..b].iter().zip(&down[a + 1..b]).map(|(p, q)| p - q));
            scratch
                .w
                .extend((jlo as i32..=jhi as i32).map(|j| (i2 + j * j) as f32 * expf_scale));
        }
    }
    let hist = histogram(scratch);
    let omax = hist.iter().copied().fold(hist[0], f32::max);
    let thr = omax * ORI_PEAK_RATIO;
    for j in 0..BINS {
        let l = if j > 0 { j - 1 } else { BINS - 1 };
        let r2 = if j < BINS - 1 { j + 1 } else { 0 };
        if hist[j] > hist[l] && hist[j] > hist[r2] && hist[j] >= thr {
            let n = BINS as f32;
            let mut bin =
                j as f32 + 0.5 * (hist[l] - hist[r2]) / (hist[l] - 2.0 * hist[j] + hist[r2]);
            bin = if bin < 0.0 {
                n + bin
            } else if bin >= n {
                bin - n
            } else {
                bin
            };
            let mut angle = (-(360.0 / n)).mul_add(bin, 360.0);
            if (angle - 360.0).abs() < f32::EPSILON {
                angle = 0.0;
            }
            out.push(angle);
        }
    }
    true
}

/// The smoothed histogram of the samples (`calcOrientationHist` after the gathering): the
/// weights replace `scratch.w`.
fn histogram(scratch: &mut Scratch) -> [f32; BINS] {
    let len = scratch.dx.len();
    scratch.mag.resize(len, 0.0);
    scratch.bin.resize(len, 0);
    #[cfg(target_arch = "x86_64")]
    if crate::filters::has_avx2() {
        // SAFETY: the CPU has AVX2 and FMA.
        unsafe { samples_fma(scratch) };
        return accumulate(scratch);
    }
    samples(scratch, 0);
    accumulate(scratch)
}

/// [`samples`] eight at a time: the same operations on every lane (the vector path of
/// `exp32f` and `fastAtan2`, so not for windows shorter than 16 samples, which take the scalar
/// tail's contraction), the last `len % 8` samples by [`samples`].
///
/// # Safety
/// The CPU has AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn samples_fma(scratch: &mut Scratch) {
    use std::arch::x86_64::*;
    let len = scratch.dx.len();
    if len < 16 {
        return samples(scratch, 0);
    }
    let tab = exp_table();
    let (dx, dy) = (scratch.dx.as_ptr(), scratch.dy.as_ptr());
    let w = scratch.w.as_mut_ptr();
    let mag = scratch.mag.as_mut_ptr();
    let bin = scratch.bin.as_mut_ptr();
    assert!(scratch.w.len() >= len && scratch.mag.len() >= len && scratch.bin.len() >= len);
    let set1 = _mm256_set1_ps;
    let sign = set1(-0.0);
    let zero = _mm256_setzero_ps();
    let bins = _mm256_set1_epi32(BINS as i32);
    let mut k = 0;
    while k + 8 <= len {
        // The weight: exp_cv.
        let e = _mm256_mul_ps(
            _mm256_max_ps(
                _mm256_min_ps(_mm256_loadu_ps(w.add(k)), set1(EXP_MAXV)),
                set1(-EXP_MAXV),
            ),
            set1(EXP_PRE),
        );
        let ei = _mm256_cvtps_epi32(e);
        let ef = _mm256_mul_ps(_mm256_sub_ps(e, _mm256_cvtepi32_ps(ei)), set1(1.0 / 64.0));
        let t = _mm256_add_epi32(_mm256_srai_epi32::<6>(ei), _mm256_set1_epi32(127));
        let t = _mm256_min_epi32(
            _mm256_max_epi32(t, _mm256_setzero_si256()),
            _mm256_set1_epi32(255),
        );
        let pow = _mm256_castsi256_ps(_mm256_slli_epi32::<23>(t));
        let idx = _mm256_and_si256(ei, _mm256_set1_epi32(63));
        let y = _mm256_mul_ps(_mm256_i32gather_ps::<4>(tab.as_ptr(), idx), pow);
        let mut z = _mm256_add_ps(ef, set1(EXP_A1));
        z = _mm256_fmadd_ps(z, ef, set1(EXP_A2));
        z = _mm256_fmadd_ps(z, ef, set1(EXP_A3));
        z = _mm256_fmadd_ps(z, ef, set1(EXP_A4));
        _mm256_storeu_ps(w.add(k), _mm256_mul_ps(z, y));
        // The magnitude.
        let (x, y) = (_mm256_loadu_ps(dx.add(k)), _mm256_loadu_ps(dy.add(k)));
        let m = _mm256_sqrt_ps(_mm256_fmadd_ps(x, x, _mm256_mul_ps(y, y)));
        _mm256_storeu_ps(mag.add(k), m);
        // The angle: atan_cv's vector path.
        let (ax, ay) = (_mm256_andnot_ps(sign, x), _mm256_andnot_ps(sign, y));
        let c = _mm256_div_ps(
            _mm256_min_ps(ax, ay),
            _mm256_add_ps(_mm256_max_ps(ax, ay), set1(f64::EPSILON as f32)),
        );
        let cc = _mm256_mul_ps(c, c);
        let p = _mm256_fmadd_ps(
            _mm256_fmadd_ps(_mm256_fmadd_ps(cc, set1(P7), set1(P5)), cc, set1(P3)),
            cc,
            set1(P1),
        );
        let pc = _mm256_mul_ps(p, c);
        let mut a = _mm256_blendv_ps(
            _mm256_sub_ps(set1(90.0), pc),
            pc,
            _mm256_cmp_ps::<_CMP_GE_OQ>(ax, ay),
        );
        a = _mm256_blendv_ps(
            a,
            _mm256_sub_ps(set1(180.0), a),
            _mm256_cmp_ps::<_CMP_LT_OQ>(x, zero),
        );
        a = _mm256_blendv_ps(
            a,
            _mm256_sub_ps(set1(360.0), a),
            _mm256_cmp_ps::<_CMP_LT_OQ>(y, zero),
        );
        // The bin (rounded to nearest even, as the default rounding mode does), wrapped.
        let mut b = _mm256_cvtps_epi32(_mm256_mul_ps(a, set1(BINS as f32 / 360.0)));
        b = _mm256_sub_epi32(
            b,
            _mm256_and_si256(
                _mm256_cmpgt_epi32(b, _mm256_set1_epi32(BINS as i32 - 1)),
                bins,
            ),
        );
        b = _mm256_add_epi32(
            b,
            _mm256_and_si256(_mm256_cmpgt_epi32(_mm256_setzero_si256(), b), bins),
        );
        _mm256_storeu_si256(bin.add(k) as *mut __m256i, b);
        k += 8;
    }
    samples(scratch, k)
}

/// Weight, magnitude and bin of the samples from `from` on (the vector path's arithmetic for
/// windows of at least 16 samples, the scalar tail's below).
#[inline(always)]
fn samples(scratch: &mut Scratch, from: usize) {
    let len = scratch.dx.len();
    let tab = exp_table();
    let (dx, dy) = (&scratch.dx[..len], &scratch.dy[..len]);
    let (w, mag, bin) = (
        &mut scratch.w[..len],
        &mut scratch.mag[..len],
        &mut scratch.bin[..len],
    );
    let tail = len < 16;
    for k in from..len {
        let (x, y) = (dx[k], dy[k]);
        w[k] = exp_cv(w[k], tab);
        mag[k] = x.mul_add(x, y * y).sqrt();
        let ori = atan_cv(y, x, tail);
        // SAFETY: the angle is in [0, 360], its bin in [0, 36].
        let mut b: i32 = unsafe {
            (ori * (BINS as f32 / 360.0))
                .round_ties_even()
                .to_int_unchecked()
        };
        b = if b >= BINS as i32 { b - BINS as i32 } else { b };
        b = if b < 0 { b + BINS as i32 } else { b };
        bin[k] = b as u32;
    }
}

/// The accumulation and smoothing of the histogram.
fn accumulate(scratch: &Scratch) -> [f32; BINS] {
    let len = scratch.dx.len();
    let (w, mag, bin) = (&scratch.w[..len], &scratch.mag[..len], &scratch.bin[..len]);
    let blocks = len / 16 * 16;
    let mut t = [0f32; BINS + 4];
    for k in 0..blocks {
        t[bin[k] as usize % BINS + 2] += w[k] * mag[k];
    }
    for k in blocks..len {
        let b = bin[k] as usize % BINS + 2;
        t[b] = w[k].mul_add(mag[k], t[b]);
    }
    t[1] = t[BINS + 1];
    t[0] = t[BINS];
    t[BINS + 2] = t[2];
    t[BINS + 3] = t[3];
    let mut hist = [0f32; BINS];
    for (i, hv) in hist.iter_mut().enumerate() {
        let (m2, m1, z, p1, p2) = (t[i], t[i + 1], t[i + 2], t[i + 3], t[i + 4]);
        *hv = if i < 32 {
            // The vector blocks: fma(tn2 + t2, 1/16, fma(tn1 + t1, 4/16, t0 * 6/16)).
            (m2 + p2).mul_add(1.0 / 16.0, (m1 + p1).mul_add(4.0 / 16.0, z * (6.0 / 16.0)))
        } else {
            // The contracted scalar tail.
            z.mul_add(
                6.0 / 16.0,
                (m2 + p2).mul_add(1.0 / 16.0, (m1 + p1) * (4.0 / 16.0)),
            )
        };
    }
    hist
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_atan_and_exp_follow_opencv() {
        // cv::fastAtan2 on the axes and diagonals (exact in its polynomial).
        assert_eq!(atan_cv(0.0, 1.0, false), 0.0);
        assert!((atan_cv(1.0, 0.0, false) - 90.0).abs() < 1e-4);
        assert!((atan_cv(0.0, -1.0, false) - 180.0).abs() < 1e-4);
        assert!((atan_cv(-1.0, 0.0, false) - 270.0).abs() < 1e-4);
        for k in 0..360 {
            let t = (k as f64 + 0.3).to_radians();
            let (y, x) = (t.sin() as f32 * 50.0, t.cos() as f32 * 50.0);
            for tail in [false, true] {
                let a = atan_cv(y, x, tail) as f64;
                assert!((a - (k as f64 + 0.3)).abs() < 0.01, "{k}: {a}");
            }
        }
        for k in 0..200 {
            let x = -(k as f32) * 0.05;
            let e = exp_cv(x, exp_table()) as f64;
            assert!((e / (x as f64).exp() - 1.0).abs() < 1e-6, "{x}: {e}");
        }
    }

    /// The eight-lane samples are the scalar ones bit for bit: gradients on the axes and the
    /// diagonals, signed zeros, equal magnitudes, the bin boundaries near 0 and 360 degrees,
    /// and random ones, in windows of every length from 16 (the shortest vector window) up.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn vector_samples_are_the_scalar_samples() {
        if !crate::filters::has_avx2() {
            return;
        }
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        let special = [
            0.0f32, -0.0, 1.0, -1.0, 3.5, -3.5, 1e-7, -1e-7, 255.0, -255.0,
        ];
        let mut checked = 0usize;
        for len in (16..80).chain([841, 1000]) {
            let mut s = Scratch::default();
            for k in 0..len {
                let (x, y) = if k < special.len() * special.len() && len > 200 {
                    (special[k % special.len()], special[k / special.len()])
                } else {
                    (rnd() * 400.0 - 200.0, rnd() * 400.0 - 200.0)
                };
                // Bin boundaries: angles within a rounding of k * 5 degrees.
                let (x, y) = if k % 7 == 3 {
                    let t = ((k % 72) as f64 * 5.0).to_radians();
                    ((t.cos() * 40.0) as f32, (t.sin() * 40.0) as f32)
                } else {
                    (x, y)
                };
                s.dx.push(x);
                s.dy.push(y);
                s.w.push(-rnd() * 30.0);
            }
            s.mag.resize(len, 0.0);
            s.bin.resize(len, 0);
            let mut v = s.clone();
            samples(&mut s, 0);
            // SAFETY: checked above that the CPU has AVX2 and FMA.
            unsafe { samples_fma(&mut v) };
            for k in 0..len {
                assert_eq!(s.w[k].to_bits(), v.w[k].to_bits(), "weight {len} {k}");
                assert_eq!(
                    s.mag[k].to_bits(),
                    v.mag[k].to_bits(),
                    "magnitude {len} {k}"
                );
                assert_eq!(s.bin[k], v.bin[k], "bin {len} {k}: {} {}", s.dx[k], s.dy[k]);
                checked += 1;
            }
        }
        assert!(checked > 4000);
    }

    /// A ramp `v = 128 + g (cos t x - sin t y)` rising towards angle `t` (image axes, y down):
    /// OpenCV's angle is `360 - t` in its convention (dy is row above minus row below).
    #[test]
    fn ramp_has_one_orientation_along_its_gradient() {
        let (w, h) = (64usize, 64usize);
        for deg in [0.0f64, 30.0, 45.0, 100.0, 200.0, 290.0] {
            let t = deg.to_radians();
            let img: Vec<f32> = (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f64, (i / w) as f64);
                    (128.0 + 1.5 * (t.cos() * x + t.sin() * y)) as f32
                })
                .collect();
            let mut out = Vec::new();
            let ok = orientations(
                |y| img.get(y * w..(y + 1) * w),
                0,
                w,
                h,
                32,
                32,
                3.0,
                &mut Scratch::default(),
                &mut out,
            );
            assert!(ok);
            assert_eq!(out.len(), 1, "{deg}: {out:?}");
            // The gradient (dx, dy) = (cos t, -sin t) in OpenCV's dy: fastAtan2 gives 360 - t,
            // and the keypoint angle is 360 - that = t (mod 360). Every sample of a ramp falls
            // in one 10-degree bin, so the peak is that bin's centre: within 5 degrees.
            let d = (out[0] as f64 - deg).rem_euclid(360.0);
            assert!(d.min(360.0 - d) <= 5.0 + 1e-3, "{deg}: {out:?}");
        }
    }
}
