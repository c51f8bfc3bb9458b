//! Structural similarity (SSIM) of Wang, Bovik, Sheikh & Simoncelli 2004, computed as
//! scikit-image's `structural_similarity(a, b, gaussian_weights=True, sigma=1.5,
//! use_sample_covariance=False, data_range=255)`:
//!
//! * local statistics with an 11x11 Gaussian window (sigma 1.5, truncated at 3.5 sigma, i.e. a
//!   radius of `int(3.5 * 1.5 + 0.5) = 5`), applied separably, rows (axis 0) then columns, as
//!   `scipy.ndimage.gaussian_filter` with mode `reflect` (the edge pixel repeated:
//!   `d c b a | a b c d | d c b a`);
//! * population (co)variances, `C1 = (0.01 L)^2`, `C2 = (0.03 L)^2`, `L = 255`;
//! * the map `S = (2 ux uy + C1)(2 vxy + C2) / ((ux^2 + uy^2 + C1)(vx + vy + C2))` at every
//!   pixel; the mean SSIM is the mean of the map with `(11 - 1) / 2 = 5` pixels cropped from
//!   each side (skimage's `crop(S, pad)`), so both images must be at least 11 x 11.
//!
//! Everything is computed in `f64`, as skimage does for 8-bit input.

use crate::error::{Error, Result};
use crate::image::GrayView;

/// Gaussian standard deviation of the window.
const SIGMA: f64 = 1.5;
/// Window radius: `int(3.5 * SIGMA + 0.5)`.
const RADIUS: usize = 5;
/// Window side, `2 * RADIUS + 1`.
const WIN_SIZE: usize = 2 * RADIUS + 1;
/// Luminance constant factor.
const K1: f64 = 0.01;
/// Contrast constant factor.
const K2: f64 = 0.03;
/// Dynamic range of 8-bit images.
const DATA_RANGE: f64 = 255.0;

/// The result of [`ssim`]: the mean SSIM and the full-size map (row-major, `width * height`).
#[derive(Debug, Clone, PartialEq)]
pub struct Ssim {
    /// Mean of the map over the pixels at least 5 pixels away from the border.
    pub mean: f64,
    /// SSIM at every pixel, row-major.
    pub map: Vec<f64>,
    /// Width of the map.
    pub width: usize,
    /// Height of the map.
    pub height: usize,
}

/// The normalised 1-D Gaussian weights, as `scipy.ndimage._gaussian_kernel1d`.
fn kernel() -> [f64; WIN_SIZE] {
    let mut w = [0.0; WIN_SIZE];
    let s2 = SIGMA * SIGMA;
    for (k, v) in w.iter_mut().enumerate() {
        let x = k as f64 - RADIUS as f64;
        *v = (-0.5 / s2 * x * x).exp();
    }
    let sum: f64 = w.iter().sum();
    for v in &mut w {
        *v /= sum;
    }
    w
}

/// Index of `i` (possibly outside `0..n`) under scipy's `reflect` mode.
#[inline]
fn reflect(i: isize, n: usize) -> usize {
    let n = n as isize;
    if n == 1 {
        return 0;
    }
    let period = 2 * n;
    let mut m = i.rem_euclid(period);
    if m >= n {
        m = period - 1 - m;
    }
    m as usize
}

/// Separable Gaussian filter of a `w x h` f64 image, axis 0 (along columns, over rows) first,
/// then axis 1, in reflect mode.
fn gaussian(src: &[f64], w: usize, h: usize, k: &[f64; WIN_SIZE]) -> Vec<f64> {
    let r = RADIUS as isize;
    let mut tmp = vec![0.0; w * h];
    // Axis 0: vertical.
    let rows: Vec<[usize; WIN_SIZE]> = (0..h as isize)
        .map(|y| {
            let mut idx = [0usize; WIN_SIZE];
            for (t, v) in idx.iter_mut().enumerate() {
                *v = reflect(y + t as isize - r, h);
            }
            idx
        })
        .collect();
    for (y, idx) in rows.iter().enumerate() {
        let out = &mut tmp[y * w..(y + 1) * w];
        for (t, &yy) in idx.iter().enumerate() {
            let kw = k[t];
            let row = &src[yy * w..(yy + 1) * w];
            for (o, &s) in out.iter_mut().zip(row) {
                *o += kw * s;
            }
        }
    }
    // Axis 1: horizontal.
    let mut out = vec![0.0; w * h];
    let cols: Vec<[usize; WIN_SIZE]> = (0..w as isize)
        .map(|x| {
            let mut idx = [0usize; WIN_SIZE];
            for (t, v) in idx.iter_mut().enumerate() {
                *v = reflect(x + t as isize - r, w);
            }
            idx
        })
        .collect();
    for y in 0..h {
        let row = &tmp[y * w..(y + 1) * w];
        let o = &mut out[y * w..(y + 1) * w];
        for (x, idx) in cols.iter().enumerate() {
            let mut s = 0.0;
            for (t, &xx) in idx.iter().enumerate() {
                s += k[t] * row[xx];
            }
            o[x] = s;
        }
    }
    out
}

/// SSIM of two 8-bit images of the same size (at least 11 x 11): the mean and the map.
pub fn ssim(a: &GrayView<'_>, b: &GrayView<'_>) -> Result<Ssim> {
    let (w, h) = (a.width(), a.height());
    if (b.width(), b.height()) != (w, h) {
        return Err(Error::invalid(format!(
            "SSIM needs images of the same size, got {w} x {h} and {} x {}",
            b.width(),
            b.height()
        )));
    }
    if w < WIN_SIZE || h < WIN_SIZE {
        return Err(Error::invalid(format!(
            "SSIM needs images of at least {WIN_SIZE} x {WIN_SIZE} pixels, got {w} x {h}"
        )));
    }
    crate::limits::check_image(w, h, crate::limits::SSIM_BYTES_PER_PIXEL, "SSIM")?;
    let n = w * h;
    let mut x = Vec::with_capacity(n);
    let mut y = Vec::with_capacity(n);
    for r in 0..h {
        x.extend(a.row(r).iter().map(|&v| v as f64));
        y.extend(b.row(r).iter().map(|&v| v as f64));
    }
    let xx: Vec<f64> = x.iter().map(|v| v * v).collect();
    let yy: Vec<f64> = y.iter().map(|v| v * v).collect();
    let xy: Vec<f64> = x.iter().zip(&y).map(|(p, q)| p * q).collect();
    let k = kernel();
    let (ux, uy, uxx, uyy, uxy) = {
        let f = |s: &Vec<f64>| gaussian(s, w, h, &k);
        let ((ux, uy), (uxx, (uyy, uxy))) = rayon::join(
            || rayon::join(|| f(&x), || f(&y)),
            || rayon::join(|| f(&xx), || rayon::join(|| f(&yy), || f(&xy))),
        );
        (ux, uy, uxx, uyy, uxy)
    };
    let c1 = (K1 * DATA_RANGE) * (K1 * DATA_RANGE);
    let c2 = (K2 * DATA_RANGE) * (K2 * DATA_RANGE);
    let map: Vec<f64> = (0..n)
        .map(|i| {
            let (mx, my) = (ux[i], uy[i]);
            let vx = uxx[i] - mx * mx;
            let vy = uyy[i] - my * my;
            let vxy = uxy[i] - mx * my;
            let a1 = 2.0 * mx * my + c1;
            let a2 = 2.0 * vxy + c2;
            let b1 = mx * mx + my * my + c1;
            let b2 = vx + vy + c2;
            (a1 * a2) / (b1 * b2)
        })
        .collect();
    let mut sum = 0.0;
    for r in RADIUS..h - RADIUS {
        sum += map[r * w + RADIUS..r * w + w - RADIUS].iter().sum::<f64>();
    }
    let count = (w - 2 * RADIUS) * (h - 2 * RADIUS);
    Ok(Ssim {
        mean: sum / count as f64,
        map,
        width: w,
        height: h,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::GrayImage;

    fn img(w: usize, h: usize, f: impl Fn(usize, usize) -> u8) -> GrayImage {
        let mut v = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                v.push(f(x, y));
            }
        }
        GrayImage::from_vec(v, w, h).unwrap()
    }

    #[test]
    fn reflect_matches_scipy() {
        // scipy 'reflect': d c b a | a b c d | d c b a
        let got: Vec<usize> = (-5..9).map(|i| reflect(i, 4)).collect();
        assert_eq!(got, [3, 3, 2, 1, 0, 0, 1, 2, 3, 3, 2, 1, 0, 0]);
        assert_eq!(reflect(-3, 1), 0);
    }

    #[test]
    fn kernel_is_normalised_and_symmetric() {
        let k = kernel();
        assert!((k.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        for i in 0..WIN_SIZE {
            assert_eq!(k[i], k[WIN_SIZE - 1 - i]);
        }
        assert!(k[RADIUS] > k[RADIUS - 1]);
    }

    #[test]
    fn identical_images_give_one() {
        let a = img(40, 30, |x, y| ((x * 7 + y * 13) % 256) as u8);
        let s = ssim(&a.view(), &a.view()).unwrap();
        assert!((s.mean - 1.0).abs() < 1e-12, "{}", s.mean);
        assert!(s.map.iter().all(|v| (v - 1.0).abs() < 1e-9));
        // Constant images: every term is the constant, SSIM 1.
        let c = GrayImage::filled(20, 20, 77).unwrap();
        assert!((ssim(&c.view(), &c.view()).unwrap().mean - 1.0).abs() < 1e-12);
    }

    #[test]
    fn symmetric_bounded_and_decreasing_with_noise() {
        let a = img(48, 40, |x, y| {
            (128.0 + 100.0 * ((x as f64 / 5.0).sin() * (y as f64 / 7.0).cos())) as u8
        });
        let mut rng = crate::sites::patterns::SplitMix64::new(3);
        let noisy = |amp: f64, rng: &mut crate::sites::patterns::SplitMix64| {
            let mut b = a.clone();
            for p in b.as_bytes_mut() {
                *p = (*p as f64 + amp * (rng.next_f64() - 0.5)).clamp(0.0, 255.0) as u8;
            }
            b
        };
        let b1 = noisy(20.0, &mut rng);
        let b2 = noisy(120.0, &mut rng);
        let s1 = ssim(&a.view(), &b1.view()).unwrap();
        let s1r = ssim(&b1.view(), &a.view()).unwrap();
        assert!((s1.mean - s1r.mean).abs() < 1e-12);
        let s2 = ssim(&a.view(), &b2.view()).unwrap();
        assert!(
            s1.mean < 1.0 && s2.mean < s1.mean,
            "{} {}",
            s1.mean,
            s2.mean
        );
        assert!(s2.map.iter().all(|v| (-1.0..=1.0).contains(v)));
        // The inverted image is anticorrelated: SSIM well below zero.
        let inv = img(48, 40, |x, y| 255 - a.view().get(x, y));
        assert!(ssim(&a.view(), &inv.view()).unwrap().mean < 0.0);
    }

    #[test]
    fn rejects_bad_sizes() {
        let a = GrayImage::filled(20, 20, 1).unwrap();
        let b = GrayImage::filled(20, 21, 1).unwrap();
        assert!(ssim(&a.view(), &b.view()).is_err());
        let c = GrayImage::filled(10, 20, 1).unwrap();
        assert!(ssim(&c.view(), &c.view()).is_err());
    }
}
