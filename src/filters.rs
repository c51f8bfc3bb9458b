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

/// Bytes of a cache line: rows of the ring buffers start on one, so that full-width vector
/// loads of whole rows never straddle two lines.
const LINE: usize = 64;

/// A zeroed buffer of `len` values whose first value starts a cache line (the vector is
/// over-allocated and the start found in it; no unsafe code).
pub(crate) struct LineAligned<T> {
    data: Vec<T>,
    off: usize,
    len: usize,
}

impl<T: Copy + Default> LineAligned<T> {
    pub(crate) fn new(len: usize) -> Self {
        let size = std::mem::size_of::<T>().max(1);
        let spare = LINE / size;
        let data = vec![T::default(); len + spare];
        let misalign = data.as_ptr() as usize % LINE;
        let off = if misalign == 0 || !LINE.is_multiple_of(size) {
            0
        } else {
            ((LINE - misalign) / size).min(spare)
        };
        LineAligned { data, off, len }
    }

    #[inline(always)]
    pub(crate) fn as_slice(&self) -> &[T] {
        &self.data[self.off..self.off + self.len]
    }

    #[inline(always)]
    pub(crate) fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.data[self.off..self.off + self.len]
    }
}

/// A ring of row buffers keyed by row index: row `r` lives in slot `r % slots`. The streaming
/// filters keep the rows of their vertical window here, so each row is computed once. Every row
/// starts a cache line.
pub(crate) struct RowRing<T> {
    len: usize,
    stride: usize,
    keys: Vec<usize>,
    data: LineAligned<T>,
}

impl<T: Copy + Default> RowRing<T> {
    /// `slots` rows of `len` values each.
    pub(crate) fn new(slots: usize, len: usize) -> Self {
        let per_line = (LINE / std::mem::size_of::<T>().max(1)).max(1);
        let stride = len.next_multiple_of(per_line);
        RowRing {
            len,
            stride,
            keys: vec![usize::MAX; slots],
            data: LineAligned::new(slots * stride),
        }
    }

    #[inline(always)]
    pub(crate) fn has(&self, r: usize) -> bool {
        self.keys[r % self.keys.len()] == r
    }

    #[inline(always)]
    pub(crate) fn row(&self, r: usize) -> &[T] {
        let s = r % self.keys.len();
        debug_assert_eq!(self.keys[s], r);
        &self.data.as_slice()[s * self.stride..s * self.stride + self.len]
    }

    /// The buffer of row `r`, claimed for it (its previous content is stale).
    #[inline(always)]
    pub(crate) fn claim(&mut self, r: usize) -> &mut [T] {
        let s = r % self.keys.len();
        self.keys[s] = r;
        &mut self.data.as_mut_slice()[s * self.stride..s * self.stride + self.len]
    }
}

/// `out = a - b`, elementwise (vectorized for the widest instruction set).
pub(crate) fn sub(isa: Isa, a: &[f32], b: &[f32], out: &mut [f32]) {
    #[inline(always)]
    fn imp(a: &[f32], b: &[f32], out: &mut [f32]) {
        let n = out.len();
        let (a, b) = (&a[..n], &b[..n]);
        for i in 0..n {
            out[i] = a[i] - b[i];
        }
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn imp512(a: &[f32], b: &[f32], out: &mut [f32]) {
        imp(a, b, out)
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn imp256(a: &[f32], b: &[f32], out: &mut [f32]) {
        imp(a, b, out)
    }
    match isa {
        // SAFETY: the CPU has the instruction set.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { imp512(a, b, out) },
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { imp256(a, b, out) },
        Isa::Generic { .. } => imp(a, b, out),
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

/// The vector instruction set the float row kernels run on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Isa {
    /// Portable Rust (`FMA`: fused multiply-adds, as the vector paths).
    Generic { fma: bool },
    /// AVX2 + FMA, 8 lanes.
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// AVX-512F, 16 lanes.
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Isa {
    /// The widest instruction set of this CPU. Every vector path performs the same fused
    /// operations in the same order, so they give bitwise identical results; CPUs without FMA
    /// round twice.
    pub(crate) fn best() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if has_avx2() && std::is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if has_avx2() {
                return Isa::Avx2;
            }
        }
        Isa::Generic { fma: false }
    }

    /// Every instruction set this CPU can run (for tests).
    #[cfg(test)]
    pub(crate) fn available() -> Vec<Isa> {
        let mut v = vec![Isa::Generic { fma: true }];
        #[cfg(target_arch = "x86_64")]
        {
            if has_avx2() {
                v.push(Isa::Avx2);
            }
            if has_avx2() && std::is_x86_feature_detected!("avx512f") {
                v.push(Isa::Avx512);
            }
        }
        v
    }
}

/// Copies the samples of global columns `x0 - r .. x0 + n + r` of a row of width `w` into
/// `pad`, extrapolated with `BORDER_REFLECT_101` at the row's ends; `input` holds global columns
/// `in0 .. in0 + input.len()` (which must include every column needed).
pub(crate) fn fill_pad(
    input: &[f32],
    in0: usize,
    w: usize,
    x0: usize,
    n: usize,
    r: usize,
    pad: &mut [f32],
) {
    let len = n + 2 * r;
    let first = x0 as isize - r as isize;
    // The run of columns inside the row is copied at once; the reflected ends one by one.
    let lo = (-first).clamp(0, len as isize) as usize;
    let hi = ((w as isize - first).clamp(0, len as isize) as usize).max(lo);
    for (k, p) in pad[..lo].iter_mut().enumerate() {
        *p = input[border_index(first + k as isize, w, Border::Reflect101) - in0];
    }
    let start = (first + lo as isize) as usize - in0;
    pad[lo..hi].copy_from_slice(&input[start..start + (hi - lo)]);
    for (k, p) in pad[hi..len].iter_mut().enumerate() {
        *p = input[border_index(first + (hi + k) as isize, w, Border::Reflect101) - in0];
    }
}

/// Horizontal pass of a symmetric kernel over a padded row: `out[x] = half[0] pad[x + r] +
/// sum_j half[j] (pad[x + r - j] + pad[x + r + j])`, `r = half.len() - 1`, `pad.len() >=
/// out.len() + 2 r`. Each tap is one fused multiply-add on FMA CPUs (OpenCV's symmetric
/// kernel order: centre first, then the pairs outwards).
pub(crate) fn hblur(isa: Isa, pad: &[f32], half: &[f32], out: &mut [f32]) {
    assert!(!half.is_empty() && pad.len() >= out.len() + 2 * (half.len() - 1));
    match isa {
        Isa::Generic { fma } => {
            if fma {
                hblur_generic::<true>(pad, half, out)
            } else {
                hblur_generic::<false>(pad, half, out)
            }
        }
        // SAFETY: the CPU has the instruction set (Isa::best / Isa::available), and the slice
        // lengths were checked above.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { simd_avx2::hblur(pad, half, out) },
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { simd_avx512::hblur(pad, half, out) },
    }
}

/// Vertical pass of a symmetric kernel: `out = half[0] rows[r] + sum_j half[j] (rows[r - j] +
/// rows[r + j])` elementwise, `rows.len() == 2 r + 1`, every row at least `out.len()` long.
pub(crate) fn vblur(isa: Isa, rows: &[&[f32]], half: &[f32], out: &mut [f32]) {
    let r = half.len() - 1;
    assert!(rows.len() == 2 * r + 1 && rows.iter().all(|row| row.len() >= out.len()));
    match isa {
        Isa::Generic { fma } => {
            if fma {
                vblur_generic::<true>(rows, half, out)
            } else {
                vblur_generic::<false>(rows, half, out)
            }
        }
        // SAFETY: as in hblur.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { simd_avx2::vblur(rows, half, out) },
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { simd_avx512::vblur(rows, half, out) },
    }
}

/// Output rows of one [`vblur_rows`] call.
pub(crate) const VROWS: usize = 4;

/// [`vblur`] for [`VROWS`] consecutive output rows at once: `rows` holds the `2 r + VROWS`
/// input rows from `r` above the first output row to `r` below the last, and output row `k`
/// goes to `out[k * stride..k * stride + n]`. Each input row is loaded once for all the output rows
/// (a sliding window of registers), which quarters the memory traffic of the vertical pass;
/// the arithmetic of each output is that of [`vblur`], bit for bit.
pub(crate) fn vblur_rows(
    isa: Isa,
    rows: &[&[f32]],
    half: &[f32],
    out: &mut [f32],
    n: usize,
    stride: usize,
) {
    let r = half.len() - 1;
    assert!(rows.len() == 2 * r + VROWS && rows.iter().all(|row| row.len() >= n));
    assert!(stride >= n && out.len() >= (VROWS - 1) * stride + n);
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the CPU has the instruction set, and the lengths were checked above.
        Isa::Avx512 => unsafe { simd_avx512::vblur_rows(rows, half, out, n, stride) },
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { simd_avx2::vblur_rows(rows, half, out, n, stride) },
        Isa::Generic { .. } => {
            for k in 0..VROWS {
                let o = &mut out[k * stride..k * stride + n];
                vblur(isa, &rows[k..k + 2 * r + 1], half, o);
            }
        }
    }
}

/// `k * x + acc`: fused, or two roundings.
#[inline(always)]
fn madd<const FMA: bool>(k: f32, x: f32, acc: f32) -> f32 {
    if FMA {
        k.mul_add(x, acc)
    } else {
        acc + k * x
    }
}

fn hblur_generic<const FMA: bool>(pad: &[f32], half: &[f32], out: &mut [f32]) {
    let r = half.len() - 1;
    for (x, o) in out.iter_mut().enumerate() {
        let mut v = half[0] * pad[x + r];
        for (j, &kj) in half.iter().enumerate().skip(1) {
            v = madd::<FMA>(kj, pad[x + r - j] + pad[x + r + j], v);
        }
        *o = v;
    }
}

fn vblur_generic<const FMA: bool>(rows: &[&[f32]], half: &[f32], out: &mut [f32]) {
    let r = half.len() - 1;
    for (x, o) in out.iter_mut().enumerate() {
        let mut v = half[0] * rows[r][x];
        for (j, &kj) in half.iter().enumerate().skip(1) {
            v = madd::<FMA>(kj, rows[r - j][x] + rows[r + j][x], v);
        }
        *o = v;
    }
}

/// The float row kernels for one x86-64 vector width: `$w` lanes of `$v`, blocks of `BLOCK`
/// accumulators per tap loop, the remainder one lane at a time with the same fused operations.
#[cfg(target_arch = "x86_64")]
macro_rules! simd_row_kernels {
    ($module:ident, $feature:literal, $v:ty, $w:literal, $vb:literal, $set1:ident, $loadu:ident,
     $storeu:ident, $add:ident, $mul:ident, $fmadd:ident) => {
        mod $module {
            use std::arch::x86_64::*;

            /// Vectors per block: enough independent accumulators to hide the FMA latency.
            const BLOCK: usize = 8;

            /// See [`super::hblur`].
            ///
            /// # Safety
            /// The CPU supports the module's instruction set; `pad.len() >= out.len() + 2 r`.
            #[target_feature(enable = $feature)]
            pub(super) unsafe fn hblur(pad: &[f32], half: &[f32], out: &mut [f32]) {
                let n = out.len();
                let r = half.len() - 1;
                let p = pad.as_ptr();
                let o = out.as_mut_ptr();
                let mut x = 0;
                while x + BLOCK * $w <= n {
                    let mut acc: [$v; BLOCK] = [$set1(0.0); BLOCK];
                    let k0 = $set1(half[0]);
                    for (v, a) in acc.iter_mut().enumerate() {
                        *a = $mul(k0, $loadu(p.add(x + r + v * $w)));
                    }
                    for j in 1..=r {
                        let kj = $set1(*half.get_unchecked(j));
                        let lo = p.add(x + r - j);
                        let hi = p.add(x + r + j);
                        for (v, a) in acc.iter_mut().enumerate() {
                            let s = $add($loadu(lo.add(v * $w)), $loadu(hi.add(v * $w)));
                            *a = $fmadd(kj, s, *a);
                        }
                    }
                    for (v, a) in acc.iter().enumerate() {
                        $storeu(o.add(x + v * $w), *a);
                    }
                    x += BLOCK * $w;
                }
                while x + $w <= n {
                    let mut a = $mul($set1(half[0]), $loadu(p.add(x + r)));
                    for j in 1..=r {
                        let s = $add($loadu(p.add(x + r - j)), $loadu(p.add(x + r + j)));
                        a = $fmadd($set1(*half.get_unchecked(j)), s, a);
                    }
                    $storeu(o.add(x), a);
                    x += $w;
                }
                for xx in x..n {
                    let mut v = half[0] * *p.add(xx + r);
                    for j in 1..=r {
                        let s = *p.add(xx + r - j) + *p.add(xx + r + j);
                        v = half.get_unchecked(j).mul_add(s, v);
                    }
                    *o.add(xx) = v;
                }
            }

            /// See [`super::vblur`].
            ///
            /// # Safety
            /// The CPU supports the module's instruction set; `rows.len() == 2 r + 1`, every
            /// row at least `out.len()` long.
            #[target_feature(enable = $feature)]
            pub(super) unsafe fn vblur(rows: &[&[f32]], half: &[f32], out: &mut [f32]) {
                let n = out.len();
                let r = half.len() - 1;
                let o = out.as_mut_ptr();
                let mut x = 0;
                while x + BLOCK * $w <= n {
                    let mut acc: [$v; BLOCK] = [$set1(0.0); BLOCK];
                    let k0 = $set1(half[0]);
                    let c = rows.get_unchecked(r).as_ptr().add(x);
                    for (v, a) in acc.iter_mut().enumerate() {
                        *a = $mul(k0, $loadu(c.add(v * $w)));
                    }
                    for j in 1..=r {
                        let kj = $set1(*half.get_unchecked(j));
                        let lo = rows.get_unchecked(r - j).as_ptr().add(x);
                        let hi = rows.get_unchecked(r + j).as_ptr().add(x);
                        for (v, a) in acc.iter_mut().enumerate() {
                            let s = $add($loadu(lo.add(v * $w)), $loadu(hi.add(v * $w)));
                            *a = $fmadd(kj, s, *a);
                        }
                    }
                    for (v, a) in acc.iter().enumerate() {
                        $storeu(o.add(x + v * $w), *a);
                    }
                    x += BLOCK * $w;
                }
                while x + $w <= n {
                    let mut a = $mul(
                        $set1(half[0]),
                        $loadu(rows.get_unchecked(r).as_ptr().add(x)),
                    );
                    for j in 1..=r {
                        let lo = rows.get_unchecked(r - j).as_ptr().add(x);
                        let hi = rows.get_unchecked(r + j).as_ptr().add(x);
                        a = $fmadd(
                            $set1(*half.get_unchecked(j)),
                            $add($loadu(lo), $loadu(hi)),
                            a,
                        );
                    }
                    $storeu(o.add(x), a);
                    x += $w;
                }
                for xx in x..n {
                    let mut v = half[0] * *rows.get_unchecked(r).get_unchecked(xx);
                    for j in 1..=r {
                        let s = *rows.get_unchecked(r - j).get_unchecked(xx)
                            + *rows.get_unchecked(r + j).get_unchecked(xx);
                        v = half.get_unchecked(j).mul_add(s, v);
                    }
                    *o.add(xx) = v;
                }
            }
            /// See [`super::vblur_rows`]: `$vb` vectors of columns per block, for each a
            /// window of `VROWS` rows above and below that slides outwards one row per tap.
            ///
            /// # Safety
            /// The CPU supports the module's instruction set; the lengths checked by
            /// `super::vblur_rows`.
            #[target_feature(enable = $feature)]
            pub(super) unsafe fn vblur_rows(
                rows: &[&[f32]],
                half: &[f32],
                out: &mut [f32],
                n: usize,
                stride: usize,
            ) {
                const K: usize = super::VROWS;
                const VB: usize = $vb;
                let r = half.len() - 1;
                let o = out.as_mut_ptr();
                let p: Vec<*const f32> = rows.iter().map(|row| row.as_ptr()).collect();
                let p = p.as_slice();
                let k0 = $set1(half[0]);
                let mut x = 0;
                while x + VB * $w <= n {
                    let mut acc: [[$v; K]; VB] = [[$set1(0.0); K]; VB];
                    // lo[v][k] = row (r + k - j), hi[v][k] = row (r + k + j) at tap j.
                    let mut lo: [[$v; K]; VB] = [[$set1(0.0); K]; VB];
                    let mut hi: [[$v; K]; VB] = [[$set1(0.0); K]; VB];
                    for v in 0..VB {
                        for k in 0..K {
                            let c = $loadu(p.get_unchecked(r + k).add(x + v * $w));
                            acc[v][k] = $mul(k0, c);
                            lo[v][k] = c;
                            hi[v][k] = c;
                        }
                    }
                    for j in 1..=r {
                        let kj = $set1(*half.get_unchecked(j));
                        let plo = p.get_unchecked(r - j);
                        let phi = p.get_unchecked(r + K - 1 + j);
                        for v in 0..VB {
                            // Slide: lo gains row r - j at its front, hi row r + K - 1 + j at
                            // its back.
                            for k in (1..K).rev() {
                                lo[v][k] = lo[v][k - 1];
                            }
                            lo[v][0] = $loadu(plo.add(x + v * $w));
                            for k in 0..K - 1 {
                                hi[v][k] = hi[v][k + 1];
                            }
                            hi[v][K - 1] = $loadu(phi.add(x + v * $w));
                            for k in 0..K {
                                acc[v][k] = $fmadd(kj, $add(lo[v][k], hi[v][k]), acc[v][k]);
                            }
                        }
                    }
                    for v in 0..VB {
                        for k in 0..K {
                            $storeu(o.add(k * stride + x + v * $w), acc[v][k]);
                        }
                    }
                    x += VB * $w;
                }
                for xx in x..n {
                    for k in 0..K {
                        let mut s = half[0] * *p.get_unchecked(r + k).add(xx);
                        for j in 1..=r {
                            let a = *p.get_unchecked(r + k - j).add(xx)
                                + *p.get_unchecked(r + k + j).add(xx);
                            s = half.get_unchecked(j).mul_add(a, s);
                        }
                        *o.add(k * stride + xx) = s;
                    }
                }
            }
        }
    };
}

#[cfg(target_arch = "x86_64")]
simd_row_kernels!(
    simd_avx2,
    "avx2,fma",
    __m256,
    8,
    1,
    _mm256_set1_ps,
    _mm256_loadu_ps,
    _mm256_storeu_ps,
    _mm256_add_ps,
    _mm256_mul_ps,
    _mm256_fmadd_ps
);
#[cfg(target_arch = "x86_64")]
simd_row_kernels!(
    simd_avx512,
    "avx512f,avx2,fma",
    __m512,
    16,
    2,
    _mm512_set1_ps,
    _mm512_loadu_ps,
    _mm512_storeu_ps,
    _mm512_add_ps,
    _mm512_mul_ps,
    _mm512_fmadd_ps
);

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

    /// The separable blur of a whole image with the row kernels, as the keypoint pyramid runs
    /// them: padded horizontal pass, then the vertical pass over reflected rows.
    fn blur_with_kernels(isa: Isa, src: &[f32], w: usize, h: usize, k: &[f32]) -> Vec<f32> {
        let r = k.len() / 2;
        let half = &k[r..];
        let mut tmp = vec![0f32; w * h];
        let mut pad = vec![0f32; w + 2 * r];
        for y in 0..h {
            fill_pad(&src[y * w..(y + 1) * w], 0, w, 0, w, r, &mut pad);
            hblur(isa, &pad, half, &mut tmp[y * w..(y + 1) * w]);
        }
        let mut out = vec![0f32; w * h];
        for y in 0..h {
            let rows: Vec<&[f32]> = (0..2 * r + 1)
                .map(|j| {
                    let yy =
                        border_index(y as isize + j as isize - r as isize, h, Border::Reflect101);
                    &tmp[yy * w..(yy + 1) * w]
                })
                .collect();
            vblur(isa, &rows, half, &mut out[y * w..(y + 1) * w]);
        }
        out
    }

    #[test]
    fn row_kernels_match_the_reference_and_each_other() {
        for &(w, h, sigma) in &[
            (37usize, 29usize, 1.3f64),
            (50, 200, 2.5),
            (9, 7, 3.1),
            (300, 130, 1.0),
            (1, 5, 1.2),
        ] {
            let src: Vec<f32> = (0..w * h)
                .map(|i| ((i * 7919 % 251) as f32) * 0.5 + (i % w) as f32)
                .collect();
            let k = gaussian_kernel_f32(sigma).unwrap();
            let want = blur_reference(&src, w, h, &k);
            let fused = blur_with_kernels(Isa::Generic { fma: true }, &src, w, h, &k);
            for isa in Isa::available() {
                let got = blur_with_kernels(isa, &src, w, h, &k);
                assert!(
                    got.iter()
                        .zip(&want)
                        .all(|(x, y)| (x - y).abs() <= 1e-3 * (1.0 + y.abs())),
                    "{isa:?} {w}x{h}"
                );
                // Every vector path does the same fused operations in the same order.
                assert!(
                    got.iter()
                        .zip(&fused)
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{isa:?} {w}x{h} differs from the portable fused path"
                );
            }
            let plain = blur_with_kernels(Isa::Generic { fma: false }, &src, w, h, &k);
            assert!(plain
                .iter()
                .zip(&want)
                .all(|(x, y)| (x - y).abs() <= 1e-3 * (1.0 + y.abs())));
        }
    }

    #[test]
    fn padding_reflects_at_the_row_ends_only() {
        let row: Vec<f32> = (0..10).map(|v| v as f32).collect();
        let mut pad = vec![0f32; 10];
        // Columns -3..7 of the whole row: 3 2 1 | 0 1 2 3 4 5 6.
        fill_pad(&row, 0, 10, 0, 4, 3, &mut pad);
        assert_eq!(&pad[..10], &[3., 2., 1., 0., 1., 2., 3., 4., 5., 6.]);
        // A segment in the middle of the row, given columns 2..10: no reflection on the left.
        fill_pad(&row[2..], 2, 10, 5, 2, 3, &mut pad);
        assert_eq!(&pad[..8], &[2., 3., 4., 5., 6., 7., 8., 9.]);
        // The right end reflects: columns 6..14 -> 6 7 8 9 8 7 6 5.
        fill_pad(&row[4..], 4, 10, 9, 2, 3, &mut pad);
        assert_eq!(&pad[..8], &[6., 7., 8., 9., 8., 7., 6., 5.]);
    }

    #[test]
    fn chunks_cover_rows() {
        assert_eq!(row_chunks(10, 3, 1), vec![(0, 4), (4, 8), (8, 10)]);
        assert_eq!(row_chunks(10, 4, 8), vec![(0, 5), (5, 10)]);
        assert_eq!(row_chunks(3, 2, 8), vec![(0, 3)]);
    }
}
