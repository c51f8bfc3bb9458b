//! Separable filters on 8-bit images, following OpenCV's conventions: Sobel kernels of size 3, 5
//! and 7 (`getDerivKernels`), `BORDER_REFLECT_101` and `BORDER_REPLICATE` border extrapolation,
//! and row-ring buffers so that the filters stream over an image one row at a time without
//! allocating per pixel.

use crate::error::{Error, Result};

/// How pixels outside the image are extrapolated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Border {
    /// `gfedcb|abcdefgh|gfedcba` (OpenCV's `BORDER_REFLECT_101`, its default).
    Reflect101,
    /// `aaaaaa|abcdefgh|hhhhhhh` (OpenCV's `BORDER_REPLICATE`).
    Replicate,
}

/// The in-image index that stands for index `i` of a line of `n` samples.
#[inline]
pub fn border_index(i: isize, n: usize, border: Border) -> usize {
    let n = n as isize;
    if (0..n).contains(&i) {
        return i as usize;
    }
    match border {
        Border::Replicate => i.clamp(0, n - 1) as usize,
        Border::Reflect101 => {
            if n == 1 {
                return 0;
            }
            let mut i = i;
            loop {
                if i < 0 {
                    i = -i;
                } else if i >= n {
                    i = 2 * (n - 1) - i;
                } else {
                    return i as usize;
                }
            }
        }
    }
}

const SMOOTH3: [i32; 3] = [1, 2, 1];
const DERIV3: [i32; 3] = [-1, 0, 1];
const SMOOTH5: [i32; 5] = [1, 4, 6, 4, 1];
const DERIV5: [i32; 5] = [-1, -2, 0, 2, 1];
const SMOOTH7: [i32; 7] = [1, 6, 15, 20, 15, 6, 1];
const DERIV7: [i32; 7] = [-1, -4, -5, 0, 5, 4, 1];

/// The Sobel kernels of aperture `ksize` (3, 5 or 7) as OpenCV builds them: the binomial
/// smoothing kernel and the first-derivative kernel (`[-1, 0, 1]` convolved with the binomial
/// kernel of size `ksize - 2`), applied as correlations (positive for intensity growing with
/// the index).
pub fn sobel_kernels(ksize: usize) -> Result<(&'static [i32], &'static [i32])> {
    match ksize {
        3 => Ok((&SMOOTH3, &DERIV3)),
        5 => Ok((&SMOOTH5, &DERIV5)),
        7 => Ok((&SMOOTH7, &DERIV7)),
        _ => Err(Error::invalid(format!(
            "Sobel aperture size {ksize} is not supported (use 3, 5 or 7)"
        ))),
    }
}

/// Copies `src` into `out[r .. r + src.len()]` and fills `r` extrapolated samples on each side.
#[inline(always)]
pub(crate) fn pad_row(src: &[u8], r: usize, border: Border, out: &mut [i32]) {
    let w = src.len();
    debug_assert_eq!(out.len(), w + 2 * r);
    for (o, &s) in out[r..r + w].iter_mut().zip(src) {
        *o = s as i32;
    }
    for i in 0..r {
        out[i] = src[border_index(i as isize - r as isize, w, border)] as i32;
        out[r + w + i] = src[border_index((w + i) as isize, w, border)] as i32;
    }
}

/// Horizontal pass of a separable integer filter: `out[x] = sum_k ker[k] * padded[x + k]`,
/// `padded.len() == out.len() + ker.len() - 1`.
#[inline(always)]
pub(crate) fn correlate_row(padded: &[i32], ker: &[i32], out: &mut [i32]) {
    let w = out.len();
    out.fill(0);
    for (k, &c) in ker.iter().enumerate() {
        if c == 0 {
            continue;
        }
        for (o, &v) in out.iter_mut().zip(&padded[k..k + w]) {
            *o += c * v;
        }
    }
}

/// A ring of row buffers keyed by row index: row `r` lives in slot `r % slots`. The streaming
/// filters keep the rows of their vertical window here, so each row is computed once.
pub(crate) struct RowRing<T> {
    len: usize,
    keys: Vec<usize>,
    data: Vec<T>,
}

impl<T: Copy + Default> RowRing<T> {
    /// `slots` rows of `len` values each.
    pub(crate) fn new(slots: usize, len: usize) -> Self {
        RowRing {
            len,
            keys: vec![usize::MAX; slots],
            data: vec![T::default(); slots * len],
        }
    }

    #[inline(always)]
    pub(crate) fn has(&self, r: usize) -> bool {
        self.keys[r % self.keys.len()] == r
    }

    /// The offset of row `r`'s slot in [`RowRing::data`] (the row must be present).
    #[inline(always)]
    pub(crate) fn offset(&self, r: usize) -> usize {
        let s = r % self.keys.len();
        debug_assert_eq!(self.keys[s], r);
        s * self.len
    }

    /// All slots, back to back (index them with [`RowRing::offset`]).
    #[inline(always)]
    pub(crate) fn data(&self) -> &[T] {
        &self.data
    }

    #[inline(always)]
    pub(crate) fn row(&self, r: usize) -> &[T] {
        let s = r % self.keys.len();
        debug_assert_eq!(self.keys[s], r);
        &self.data[s * self.len..(s + 1) * self.len]
    }

    /// The buffer of row `r`, claimed for it (its previous content is stale).
    #[inline(always)]
    pub(crate) fn claim(&mut self, r: usize) -> &mut [T] {
        let s = r % self.keys.len();
        self.keys[s] = r;
        &mut self.data[s * self.len..(s + 1) * self.len]
    }
}

/// Splits the rows `0..height` into at most `parts` contiguous chunks of at least `min_rows`
/// rows (the last may be shorter), returned as `(start, end)` pairs.
pub(crate) fn row_chunks(height: usize, parts: usize, min_rows: usize) -> Vec<(usize, usize)> {
    let parts = parts.max(1).min(height.div_ceil(min_rows.max(1))).max(1);
    let per = height.div_ceil(parts);
    (0..parts)
        .map(|i| (i * per, ((i + 1) * per).min(height)))
        .filter(|(a, b)| a < b)
        .collect()
}

/// OpenCV's Gaussian kernel for a float image blurred with `GaussianBlur(src, dst, Size(),
/// sigma, sigma)`: size `cvRound(sigma * 8 + 1) | 1`, taps `exp(-x^2 / (2 sigma^2))` in float32,
/// normalised to sum 1 (`getGaussianKernel(ksize, sigma, CV_32F)`).
pub fn gaussian_kernel_f32(sigma: f64) -> Result<Vec<f32>> {
    if !(sigma.is_finite() && sigma > 0.0) {
        return Err(Error::invalid(format!(
            "Gaussian sigma {sigma} must be positive and finite"
        )));
    }
    let n = ((sigma * 8.0 + 1.0).round_ties_even() as usize) | 1;
    let scale2x = -0.5 / (sigma * sigma);
    let mut k: Vec<f32> = (0..n)
        .map(|i| {
            let x = i as f64 - (n - 1) as f64 * 0.5;
            (scale2x * x * x).exp() as f32
        })
        .collect();
    let sum: f64 = k.iter().map(|&v| v as f64).sum();
    let inv = 1.0 / sum;
    for v in &mut k {
        *v = (*v as f64 * inv) as f32;
    }
    Ok(k)
}

/// What [`gaussian_stream`] writes, for a source image `S` and its blur `B = G * S`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum StreamMode {
    /// `S := B` (blur in place).
    Blur,
    /// `next := B` and `S := B - S` (the next Gaussian level and the difference of Gaussians).
    DogStep,
    /// `S := B - S` (the last difference of Gaussians of an octave; `B` is not kept).
    DogLast,
}

/// Whether the CPU has AVX2 and FMA (checked once; the result is cached by the standard library).
#[inline(always)]
pub(crate) fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Horizontal pass of a symmetric float kernel with `BORDER_REFLECT_101`: `out = ker * src`
/// (`half` is the kernel from its centre tap on). The same arithmetic on every CPU; compiled
/// for AVX2 + FMA as well (wider vectors, fused multiply-adds) and dispatched at run time.
fn hblur_row(src: &[f32], half: &[f32], pad: &mut [f32], out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU supports AVX2.
        unsafe { hblur_row_avx2(src, half, pad, out) };
        return;
    }
    hblur_row_impl::<false>(src, half, pad, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn hblur_row_avx2(src: &[f32], half: &[f32], pad: &mut [f32], out: &mut [f32]) {
    hblur_row_impl::<true>(src, half, pad, out)
}

/// Vertical pass for one output row: `acc = sum_j half[|j|] * row_j`, the rows given by their
/// offsets in `data` (`offs[r + j]` for tap `j`).
fn vblur_row(data: &[f32], offs: &[usize], half: &[f32], acc: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU supports AVX2.
        unsafe { vblur_row_avx2(data, offs, half, acc) };
        return;
    }
    vblur_row_impl::<false>(data, offs, half, acc)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn vblur_row_avx2(data: &[f32], offs: &[usize], half: &[f32], acc: &mut [f32]) {
    vblur_row_impl::<true>(data, offs, half, acc)
}

/// Columns per register block of the blur loops (4 AVX2 vectors of accumulators).
const LANES: usize = 32;

#[inline(always)]
fn vblur_row_impl<const FMA: bool>(data: &[f32], offs: &[usize], half: &[f32], acc: &mut [f32]) {
    let w = acc.len();
    let r = half.len() - 1;
    let mut x = 0;
    while x + LANES <= w {
        let mut a = [0f32; LANES];
        let c = &data[offs[r] + x..offs[r] + x + LANES];
        for i in 0..LANES {
            a[i] = half[0] * c[i];
        }
        for (j, &kj) in half.iter().enumerate().skip(1) {
            let p = &data[offs[r - j] + x..offs[r - j] + x + LANES];
            let q = &data[offs[r + j] + x..offs[r + j] + x + LANES];
            for i in 0..LANES {
                a[i] = madd::<FMA>(kj, p[i] + q[i], a[i]);
            }
        }
        acc[x..x + LANES].copy_from_slice(&a);
        x += LANES;
    }
    for (xx, d) in acc.iter_mut().enumerate().skip(x) {
        let mut v = half[0] * data[offs[r] + xx];
        for (j, &kj) in half.iter().enumerate().skip(1) {
            v = madd::<FMA>(kj, data[offs[r - j] + xx] + data[offs[r + j] + xx], v);
        }
        *d = v;
    }
}

/// `k * x + acc`: fused on CPUs with FMA (the AVX2 paths), two roundings elsewhere.
#[inline(always)]
fn madd<const FMA: bool>(k: f32, x: f32, acc: f32) -> f32 {
    if FMA {
        k.mul_add(x, acc)
    } else {
        acc + k * x
    }
}

#[inline(always)]
fn hblur_row_impl<const FMA: bool>(src: &[f32], half: &[f32], pad: &mut [f32], out: &mut [f32]) {
    let w = src.len();
    let r = half.len() - 1;
    // The row with r reflected samples on each side, then register blocks over all of it.
    pad[r..r + w].copy_from_slice(src);
    for i in 0..r {
        pad[i] = src[border_index(i as isize - r as isize, w, Border::Reflect101)];
        pad[r + w + i] = src[border_index((w + i) as isize, w, Border::Reflect101)];
    }
    let pad = &pad[..w + 2 * r];
    let mut x = 0;
    while x + LANES <= w {
        let mut a = [0f32; LANES];
        let c = &pad[x + r..x + r + LANES];
        for i in 0..LANES {
            a[i] = half[0] * c[i];
        }
        for (j, &kj) in half.iter().enumerate().skip(1) {
            let p = &pad[x + r - j..x + r - j + LANES];
            let q = &pad[x + r + j..x + r + j + LANES];
            for i in 0..LANES {
                a[i] = madd::<FMA>(kj, p[i] + q[i], a[i]);
            }
        }
        out[x..x + LANES].copy_from_slice(&a);
        x += LANES;
    }
    for (xx, o) in out.iter_mut().enumerate().skip(x) {
        let mut v = half[0] * pad[xx + r];
        for (j, &kj) in half.iter().enumerate().skip(1) {
            v = madd::<FMA>(kj, pad[xx + r - j] + pad[xx + r + j], v);
        }
        *o = v;
    }
}

/// A float buffer of `n` zeros; large ones are advised onto transparent huge pages before
/// their first touch (fewer page faults for the scale-space images).
pub(crate) fn zeroed_f32(n: usize) -> Vec<f32> {
    const HUGE: usize = 2 << 20;
    let bytes = n * 4;
    if !(cfg!(target_os = "linux") && bytes >= 2 * HUGE) {
        return vec![0f32; n];
    }
    // One spare huge page of capacity, so that the 2 MiB-aligned pages covering all the
    // buffer but its first partial page lie inside the allocation.
    let mut v: Vec<f32> = Vec::with_capacity(n + HUGE / 4);
    #[cfg(target_os = "linux")]
    {
        let p = v.as_mut_ptr() as usize;
        let a = p.next_multiple_of(HUGE);
        let end = (p + v.capacity() * 4) / HUGE * HUGE;
        if end > a {
            // SAFETY: advisory only, on memory this vector owns, before it is touched.
            unsafe {
                libc::madvise(a as *mut libc::c_void, end - a, libc::MADV_HUGEPAGE);
            }
        }
    }
    v.resize(n, 0.0);
    v
}

/// One band of rows `[a, b)` of [`gaussian_stream`]: `own` holds those rows of the source,
/// `next` (mode `DogStep`) the same rows of the output, `halo` the horizontally filtered rows
/// of the source outside the band that the band needs (filtered before anyone wrote).
#[allow(clippy::too_many_arguments)]
fn stream_band(
    own: &mut [f32],
    mut next: Option<&mut [f32]>,
    a: usize,
    b: usize,
    w: usize,
    h: usize,
    half: &[f32],
    mode: StreamMode,
    halo: &[(usize, Vec<f32>)],
) {
    let r = half.len() - 1;
    let mut ring = RowRing::<f32>::new(2 * r + 1, w);
    let mut pad = vec![0f32; w + 2 * r];
    let mut acc = vec![0f32; w];
    let mut offs = vec![0usize; 2 * r + 1];
    for y in a..b {
        for (k, o) in offs.iter_mut().enumerate() {
            let j = border_index(y as isize + k as isize - r as isize, h, Border::Reflect101);
            if !ring.has(j) {
                if (a..b).contains(&j) {
                    let src = &own[(j - a) * w..(j - a + 1) * w];
                    hblur_row(src, half, &mut pad, ring.claim(j));
                } else {
                    let row = &halo
                        .iter()
                        .find(|(i, _)| *i == j)
                        .expect("halo row precomputed")
                        .1;
                    ring.claim(j).copy_from_slice(row);
                }
            }
            *o = j;
        }
        for o in offs.iter_mut() {
            *o = ring.offset(*o);
        }
        vblur_row(ring.data(), &offs, half, &mut acc);
        let srow = &mut own[(y - a) * w..(y - a + 1) * w];
        match mode {
            StreamMode::Blur => srow.copy_from_slice(&acc),
            StreamMode::DogStep => {
                let nrow = &mut next.as_deref_mut().expect("DogStep needs an output")
                    [(y - a) * w..(y - a + 1) * w];
                for ((s, n), &v) in srow.iter_mut().zip(nrow.iter_mut()).zip(&acc) {
                    *n = v;
                    *s = v - *s;
                }
            }
            StreamMode::DogLast => {
                for (s, &v) in srow.iter_mut().zip(&acc) {
                    *s = v - *s;
                }
            }
        }
    }
}

/// Separable Gaussian filtering of a `w x h` float image with the symmetric kernel `kernel`
/// (odd length, `BORDER_REFLECT_101`, horizontal pass first as in OpenCV's `sepFilter2D`),
/// streaming over rows with a ring of `kernel.len()` filtered rows, so that the result can
/// replace the source in place ([`StreamMode`]). The rows are split into up to `threads`
/// bands; the rows a band reads from its neighbours are filtered before any band writes.
pub(crate) fn gaussian_stream(
    src: &mut [f32],
    next: Option<&mut [f32]>,
    w: usize,
    h: usize,
    kernel: &[f32],
    mode: StreamMode,
    threads: usize,
) {
    use rayon::prelude::*;
    assert!(kernel.len() % 2 == 1 && src.len() == w * h);
    assert_eq!(next.is_some(), mode == StreamMode::DogStep);
    let r = kernel.len() / 2;
    let half = &kernel[r..];
    let bands = row_chunks(h, threads, (2 * r + 1).max(32));
    if bands.len() == 1 {
        stream_band(src, next, 0, h, w, h, half, mode, &[]);
        return;
    }
    // Phase 1: the rows outside each band that it needs, filtered while nothing is written.
    let shared: &[f32] = src;
    let halos: Vec<Vec<(usize, Vec<f32>)>> = bands
        .par_iter()
        .map(|&(a, b)| {
            let mut rows: Vec<usize> = (a as isize - r as isize..(b + r) as isize)
                .map(|v| border_index(v, h, Border::Reflect101))
                .filter(|j| !(a..b).contains(j))
                .collect();
            rows.sort_unstable();
            rows.dedup();
            let mut pad = vec![0f32; w + 2 * r];
            rows.into_iter()
                .map(|j| {
                    let mut out = vec![0f32; w];
                    hblur_row(&shared[j * w..(j + 1) * w], half, &mut pad, &mut out);
                    (j, out)
                })
                .collect()
        })
        .collect();
    // Phase 2: each band streams over its own rows.
    let mut own_parts = Vec::with_capacity(bands.len());
    let mut rest = src;
    for &(a, b) in &bands {
        let (head, tail) = rest.split_at_mut((b - a) * w);
        own_parts.push(head);
        rest = tail;
    }
    let mut next_parts: Vec<Option<&mut [f32]>> = Vec::with_capacity(bands.len());
    match next {
        Some(n) => {
            let mut rest = n;
            for &(a, b) in &bands {
                let (head, tail) = rest.split_at_mut((b - a) * w);
                next_parts.push(Some(head));
                rest = tail;
            }
        }
        None => next_parts.extend(bands.iter().map(|_| None)),
    }
    own_parts
        .into_par_iter()
        .zip(next_parts)
        .zip(bands.par_iter().zip(halos.par_iter()))
        .for_each(|((own, nx), (&(a, b), halo))| {
            stream_band(own, nx, a, b, w, h, half, mode, halo)
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn borders_follow_opencv() {
        // borderInterpolate examples: reflect101 of -1 is 1, of n is n-2.
        let n = 5;
        let r: Vec<usize> = (-3..8)
            .map(|i| border_index(i, n, Border::Reflect101))
            .collect();
        assert_eq!(r, vec![3, 2, 1, 0, 1, 2, 3, 4, 3, 2, 1]);
        let r: Vec<usize> = (-2..7)
            .map(|i| border_index(i, n, Border::Replicate))
            .collect();
        assert_eq!(r, vec![0, 0, 0, 1, 2, 3, 4, 4, 4]);
        assert_eq!(border_index(-3, 1, Border::Reflect101), 0);
        assert_eq!(border_index(-3, 2, Border::Reflect101), 1);
    }

    #[test]
    fn sobel_kernels_are_binomial_derivatives() {
        for k in [3, 5, 7] {
            let (s, d) = sobel_kernels(k).unwrap();
            assert_eq!(s.iter().sum::<i32>(), 1 << (k - 1));
            assert_eq!(d.iter().sum::<i32>(), 0);
            // Applied to a ramp, the derivative kernel gives 2^(k-2) * 2 / 2 ... = its moment.
            let moment: i32 = d.iter().enumerate().map(|(i, &c)| c * i as i32).sum();
            assert_eq!(moment, 1 << (k - 2));
        }
        assert!(sobel_kernels(4).is_err());
        assert!(sobel_kernels(1).is_err());
    }

    #[test]
    fn correlation_and_padding() {
        let src = [10u8, 20, 30, 40];
        let mut p = vec![0; 6];
        pad_row(&src, 1, Border::Reflect101, &mut p);
        assert_eq!(p, vec![20, 10, 20, 30, 40, 30]);
        let mut out = vec![0; 4];
        correlate_row(&p, &DERIV3, &mut out);
        assert_eq!(out, vec![0, 20, 20, 0]);
        pad_row(&src, 1, Border::Replicate, &mut p);
        correlate_row(&p, &DERIV3, &mut out);
        assert_eq!(out, vec![10, 20, 20, 10]);
    }

    /// Direct 2-D reference: horizontal then vertical correlation with reflect-101 borders.
    fn blur_reference(src: &[f32], w: usize, h: usize, k: &[f32]) -> Vec<f32> {
        let r = k.len() as isize / 2;
        let mut tmp = vec![0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut s = 0f32;
                for (i, &c) in k.iter().enumerate() {
                    let xx = border_index(x as isize + i as isize - r, w, Border::Reflect101);
                    s += c * src[y * w + xx];
                }
                tmp[y * w + x] = s;
            }
        }
        let mut out = vec![0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut s = 0f32;
                for (i, &c) in k.iter().enumerate() {
                    let yy = border_index(y as isize + i as isize - r, h, Border::Reflect101);
                    s += c * tmp[yy * w + x];
                }
                out[y * w + x] = s;
            }
        }
        out
    }

    #[test]
    fn gaussian_kernel_matches_opencv_sizes() {
        // ksize = cvRound(8 sigma + 1) | 1.
        assert_eq!(gaussian_kernel_f32(1.6).unwrap().len(), 15);
        assert_eq!(gaussian_kernel_f32(1.2262735).unwrap().len(), 11);
        assert_eq!(gaussian_kernel_f32(3.0887).unwrap().len(), 27);
        let k = gaussian_kernel_f32(2.0).unwrap();
        assert!((k.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert_eq!(k[0], k[k.len() - 1]);
        assert!(gaussian_kernel_f32(0.0).is_err());
        assert!(gaussian_kernel_f32(f64::NAN).is_err());
    }

    #[test]
    fn streamed_blur_matches_reference_in_every_mode() {
        for &(w, h, sigma, threads) in &[
            (37usize, 29usize, 1.3f64, 1usize),
            (50, 200, 2.5, 3),
            (9, 7, 3.1, 2),
            (64, 130, 1.0, 4),
        ] {
            let src: Vec<f32> = (0..w * h)
                .map(|i| ((i * 7919 % 251) as f32) * 0.5 + (i % w) as f32)
                .collect();
            let k = gaussian_kernel_f32(sigma).unwrap();
            let want = blur_reference(&src, w, h, &k);
            let close = |a: &[f32], b: &[f32]| {
                a.iter()
                    .zip(b)
                    .all(|(x, y)| (x - y).abs() <= 1e-3 * (1.0 + y.abs()))
            };
            let mut s = src.clone();
            gaussian_stream(&mut s, None, w, h, &k, StreamMode::Blur, threads);
            assert!(close(&s, &want), "blur {w}x{h} threads {threads}");
            let mut s = src.clone();
            let mut n = vec![0f32; w * h];
            gaussian_stream(&mut s, Some(&mut n), w, h, &k, StreamMode::DogStep, threads);
            assert!(close(&n, &want));
            let dog: Vec<f32> = want.iter().zip(&src).map(|(b, a)| b - a).collect();
            assert!(close(&s, &dog));
            let mut s = src.clone();
            gaussian_stream(&mut s, None, w, h, &k, StreamMode::DogLast, threads);
            assert!(close(&s, &dog));
        }
    }

    #[test]
    fn chunks_cover_rows() {
        assert_eq!(row_chunks(10, 3, 1), vec![(0, 4), (4, 8), (8, 10)]);
        assert_eq!(row_chunks(10, 4, 8), vec![(0, 5), (5, 10)]);
        assert_eq!(row_chunks(3, 2, 8), vec![(0, 3)]);
    }
}
