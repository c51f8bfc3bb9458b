//! Separable filters on 8-bit images, following OpenCV's conventions: Sobel kernels of size 3, 5
//! and 7 (`getDerivKernels`), `BORDER_REFLECT_101` and `BORDER_REPLICATE` border extrapolation,
//! and row-ring buffers so that the filters stream over an image one row at a time without
//! allocating per pixel.

use crate::error::{Error, Result};
use crate::pool::{Pooled, Recycle};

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
/// over-allocated and the start found in it; no unsafe code). Its storage comes from and goes
/// back to the thread's pool of scratch buffers ([`crate::pool`]).
pub(crate) struct LineAligned<T: Recycle> {
    data: Pooled<T>,
    off: usize,
    len: usize,
}

impl<T: Recycle> LineAligned<T> {
    pub(crate) fn new(len: usize) -> Self {
        let size = std::mem::size_of::<T>().max(1);
        let spare = LINE / size;
        let data = Pooled::zeroed(len + spare);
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

/// A ring of row buffers keyed by row index: row `r` lives in slot `(r + off) % slots` (`off`
/// is 0 but for [`RowRing::batched`]). The streaming filters keep the rows of their vertical
/// window here, so each row is computed once. Every row starts a cache line (or, batched, a
/// chosen value of every row does).
pub(crate) struct RowRing<T: Recycle> {
    len: usize,
    stride: usize,
    off: usize,
    /// Row data starts `shift` values into its slot.
    shift: usize,
    keys: Vec<usize>,
    data: LineAligned<T>,
}

impl<T: Recycle> RowRing<T> {
    /// `slots` rows of `len` values each.
    pub(crate) fn new(slots: usize, len: usize) -> Self {
        Self::batched(slots, len, 1, 0, 0)
    }

    /// At least `slots` rows of `len` values, a multiple of `batch`, such that the rows
    /// `first + k * batch ..` take `batch` consecutive slots ([`RowRing::claim_batch`]), and
    /// that value `aligned` of every row starts a cache line.
    pub(crate) fn batched(
        slots: usize,
        len: usize,
        batch: usize,
        first: usize,
        aligned: usize,
    ) -> Self {
        let per_line = (LINE / std::mem::size_of::<T>().max(1)).max(1);
        let shift = (per_line - aligned % per_line) % per_line;
        let stride = (len + shift).next_multiple_of(per_line);
        let slots = slots.max(batch).next_multiple_of(batch);
        RowRing {
            len,
            stride,
            off: (batch - first % batch) % batch,
            shift,
            keys: vec![usize::MAX; slots],
            data: LineAligned::new(slots * stride),
        }
    }

    #[inline(always)]
    fn slot(&self, r: usize) -> usize {
        (r + self.off) % self.keys.len()
    }

    /// Values between the starts of consecutive slots.
    pub(crate) fn stride(&self) -> usize {
        self.stride
    }

    #[inline(always)]
    pub(crate) fn has(&self, r: usize) -> bool {
        self.keys[self.slot(r)] == r
    }

    #[inline(always)]
    pub(crate) fn row(&self, r: usize) -> &[T] {
        let s = self.slot(r);
        debug_assert_eq!(self.keys[s], r);
        let a = s * self.stride + self.shift;
        &self.data.as_slice()[a..a + self.len]
    }

    /// Row `r`, to change in place (it stays row `r`).
    #[inline(always)]
    pub(crate) fn row_mut(&mut self, r: usize) -> &mut [T] {
        let s = self.slot(r);
        debug_assert_eq!(self.keys[s], r);
        let a = s * self.stride + self.shift;
        &mut self.data.as_mut_slice()[a..a + self.len]
    }

    /// The buffer of row `r`, claimed for it (its previous content is stale).
    #[inline(always)]
    pub(crate) fn claim(&mut self, r: usize) -> &mut [T] {
        let s = self.slot(r);
        self.keys[s] = r;
        let a = s * self.stride + self.shift;
        &mut self.data.as_mut_slice()[a..a + self.len]
    }

    /// Claims rows `r .. r + count`, which must take consecutive slots (see
    /// [`RowRing::batched`]), and returns the ring from row `r` on: row `r + k` starts `k *
    /// stride()` values later.
    pub(crate) fn claim_batch(&mut self, r: usize, count: usize) -> &mut [T] {
        let s = self.slot(r);
        assert!(
            s + count <= self.keys.len(),
            "a batch wraps around the ring"
        );
        for k in 0..count {
            self.keys[s + k] = r + k;
        }
        let a = s * self.stride + self.shift;
        &mut self.data.as_mut_slice()[a..]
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
/// sigma, sigma)`: size `cvRound(sigma * 8 + 1) | 1` and OpenCV 4's bit-exact taps
/// (`getGaussianKernel(ksize, sigma, CV_32F)`): the outer taps `exp(-x^2 / (8 sigma^2))` at
/// `x = 1 - n, 3 - n, ..` (twice the offset) in double, their sum doubled plus the centre's 1,
/// each tap times `1 / sum` in double and only then rounded to float. `c_tests/
/// test_opencv_keypoints.cpp` compares the taps with OpenCV's for 100,000 sigmas.
pub fn gaussian_kernel_f32(sigma: f64) -> Result<Vec<f32>> {
    if !(sigma.is_finite() && sigma > 0.0) {
        return Err(Error::invalid(format!(
            "Gaussian sigma {sigma} must be positive and finite"
        )));
    }
    let n = ((sigma * 8.0 + 1.0).round_ties_even() as usize) | 1;
    let half = n / 2;
    let scale2x = -0.125 / (sigma * sigma);
    let outer: Vec<f64> = (0..half)
        .map(|i| {
            let x = (2 * i) as f64 + 1.0 - n as f64;
            (x * x * scale2x).exp()
        })
        .collect();
    let sum = outer.iter().sum::<f64>() * 2.0 + 1.0;
    let mul = 1.0 / sum;
    let mut k = vec![mul as f32; n];
    for (i, &t) in outer.iter().enumerate() {
        let v = (t * mul) as f32;
        k[i] = v;
        k[n - 1 - i] = v;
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

/// [`fill_pad`] where the input already sits in `pad` at its place (global columns `in0 ..`
/// from index `in0 - (x0 - r)`): only the reflected ends are written, from the row itself.
pub(crate) fn fill_pad_in_place(
    pad: &mut [f32],
    in0: usize,
    w: usize,
    x0: usize,
    n: usize,
    r: usize,
) {
    let len = n + 2 * r;
    let first = x0 as isize - r as isize;
    let lo = (-first).clamp(0, len as isize) as usize;
    let hi = ((w as isize - first).clamp(0, len as isize) as usize).max(lo);
    debug_assert_eq!(
        first + lo as isize,
        in0 as isize,
        "the input starts after the left end"
    );
    let at = |k: usize| {
        (border_index(first + k as isize, w, Border::Reflect101) as isize - first) as usize
    };
    for k in 0..lo {
        pad[k] = pad[at(k)];
    }
    for k in hi..len {
        pad[k] = pad[at(k)];
    }
}

/// Horizontal pass of a symmetric kernel over a padded row: `out[x] = sum_k kern[k] pad[x +
/// k]`, `k = 0 ..= 2 r` from the left, `kern[k] = half[|k - r|]`, `r = half.len() - 1`,
/// `pad.len() >= out.len() + 2 r`. Each tap is one fused multiply-add on FMA CPUs, in OpenCV's
/// order for float rows of more than 5 taps (`RowVec_32f`: every tap in turn, not the pairs of
/// the vertical pass), so the sums are OpenCV's bit for bit.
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
        let taps = &pad[x..x + 2 * r + 1];
        let mut v = half[r] * taps[0];
        for (k, &p) in taps.iter().enumerate().skip(1) {
            v = madd::<FMA>(half[k.abs_diff(r)], p, v);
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
/// accumulators per tap loop, the last vector (or block) of a row ending at the row's end,
/// overlapping the one before it; rows narrower than that one lane at a time with the same
/// fused operations.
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
                let tap = |k: usize| *half.get_unchecked(k.abs_diff(r));
                let mut x = 0;
                while x + BLOCK * $w <= n {
                    let mut acc: [$v; BLOCK] = [$set1(0.0); BLOCK];
                    let k0 = $set1(tap(0));
                    for (v, a) in acc.iter_mut().enumerate() {
                        *a = $mul(k0, $loadu(p.add(x + v * $w)));
                    }
                    // Taps 1 ..= r take `half[r - 1]` down to `half[0]`, taps r + 1 ..= 2 r
                    // `half[1]` up to `half[r]`: two plain loops, with no index arithmetic
                    // per tap (an inclusive range with `abs_diff` cost ten instructions a tap).
                    for j in 0..r {
                        let kk = $set1(*half.get_unchecked(r - 1 - j));
                        let q = p.add(x + 1 + j);
                        for (v, a) in acc.iter_mut().enumerate() {
                            *a = $fmadd(kk, $loadu(q.add(v * $w)), *a);
                        }
                    }
                    for j in 1..r + 1 {
                        let kk = $set1(*half.get_unchecked(j));
                        let q = p.add(x + r + j);
                        for (v, a) in acc.iter_mut().enumerate() {
                            *a = $fmadd(kk, $loadu(q.add(v * $w)), *a);
                        }
                    }
                    for (v, a) in acc.iter().enumerate() {
                        $storeu(o.add(x + v * $w), *a);
                    }
                    x += BLOCK * $w;
                }
                // Single vectors; the last one ends at `n`, overlapping the one before it
                // (the pixels it writes again get the same bits), so that only rows narrower
                // than a vector take the lane-at-a-time loop.
                while x < n && n >= $w {
                    x = x.min(n - $w);
                    let mut a = $mul($set1(tap(0)), $loadu(p.add(x)));
                    for j in 0..r {
                        let kk = $set1(*half.get_unchecked(r - 1 - j));
                        a = $fmadd(kk, $loadu(p.add(x + 1 + j)), a);
                    }
                    for j in 1..r + 1 {
                        let kk = $set1(*half.get_unchecked(j));
                        a = $fmadd(kk, $loadu(p.add(x + r + j)), a);
                    }
                    $storeu(o.add(x), a);
                    x += $w;
                }
                for xx in x..n {
                    let mut v = tap(0) * *p.add(xx);
                    for k in 1..=2 * r {
                        v = tap(k).mul_add(*p.add(xx + k), v);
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
                // As in `hblur`: the last vector ends at `n`.
                while x < n && n >= $w {
                    x = x.min(n - $w);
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
                // The window of rows, as named registers: at tap j, output row k (of K = 4)
                // needs rows r + k - j (the `l` window) and r + k + j (the `h` window). From one
                // tap to the next, each window drops one row and loads one; taken four taps at a
                // time, that is a fixed rotation of the names (no copies), written out below.
                debug_assert_eq!(K, 4);
                let ld = |row: usize, x: usize| -> [$v; VB] {
                    let q = p.get_unchecked(row).add(x);
                    std::array::from_fn(|v| $loadu(q.add(v * $w)))
                };
                macro_rules! fma {
                    ($kj:expr, $a:ident, $l:ident, $h:ident) => {
                        for v in 0..VB {
                            $a[v] = $fmadd($kj, $add($l[v], $h[v]), $a[v]);
                        }
                    };
                }
                // Blocks of VB vectors; the last one ends at `n`, overlapping the one before
                // it (as in `hblur`).
                while x < n && n >= VB * $w {
                    x = x.min(n - VB * $w);
                    let (mut l0, mut l1, mut l2, mut l3) =
                        (ld(r, x), ld(r + 1, x), ld(r + 2, x), ld(r + 3, x));
                    // h0 (row r) is never read: every tap loads its own.
                    let mut h0: [$v; VB];
                    let (mut h1, mut h2, mut h3) = (l1, l2, l3);
                    let start =
                        |c: [$v; VB]| -> [$v; VB] { std::array::from_fn(|v| $mul(k0, c[v])) };
                    let (mut a0, mut a1, mut a2, mut a3) =
                        (start(l0), start(l1), start(l2), start(l3));
                    let tap = |j: usize| $set1(*half.get_unchecked(j));
                    let mut j = 1;
                    // Tap j + d: the new rows r - j - d and r + 3 + j + d go to `$ln` and `$hn`,
                    // and output k takes the k-th of the `l` and `h` names listed.
                    macro_rules! step {
                        ($j:ident, $d:expr, $ln:ident, $hn:ident,
                         [$l0:ident $l1:ident $l2:ident $l3:ident],
                         [$h0:ident $h1:ident $h2:ident $h3:ident]) => {
                            let kj = tap($j + $d);
                            $ln = ld(r - $j - $d, x);
                            $hn = ld(r + 3 + $j + $d, x);
                            fma!(kj, a0, $l0, $h0);
                            fma!(kj, a1, $l1, $h1);
                            fma!(kj, a2, $l2, $h2);
                            fma!(kj, a3, $l3, $h3);
                        };
                    }
                    while j + 3 <= r {
                        step!(j, 0, l3, h0, [l3 l0 l1 l2], [h1 h2 h3 h0]);
                        step!(j, 1, l2, h1, [l2 l3 l0 l1], [h2 h3 h0 h1]);
                        step!(j, 2, l1, h2, [l1 l2 l3 l0], [h3 h0 h1 h2]);
                        // Back to the starting roles.
                        step!(j, 3, l0, h3, [l0 l1 l2 l3], [h0 h1 h2 h3]);
                        j += 4;
                    }
                    while j <= r {
                        // One tap, sliding by copies.
                        (l3, l2, l1) = (l2, l1, l0);
                        (h0, h1, h2) = (h1, h2, h3);
                        step!(j, 0, l0, h3, [l0 l1 l2 l3], [h0 h1 h2 h3]);
                        j += 1;
                    }
                    for (k, a) in [a0, a1, a2, a3].iter().enumerate() {
                        for (v, a) in a.iter().enumerate() {
                            $storeu(o.add(k * stride + x + v * $w), *a);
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

    /// The taps of OpenCV 4.6's `getGaussianKernel(cvRound(8 sigma + 1) | 1, sigma, CV_32F)`
    /// (printed by OpenCV on 2026-12-21) for the sigmas SIFT uses: the base blur with and without
    /// the upsampling, the level blurs of 3 layers at sigma 1.6 and of 4 layers at 2.0, and 0.7
    /// and 5.5. Entries are (sigma's bits, the left half up to the centre tap).
    #[test]
    fn gaussian_kernel_taps_are_opencvs() {
        #[rustfmt::skip]
        const GOLDEN: &[(u64, &[u32])] = &[
            (0x3ff3fbe720000000, &[0x38ddd952, 0x3af825b8, 0x3c9234fd, 0x3db581b9, 0x3e6d6298, 0x3ea389e6]),
            (0x3ff85161a0000000, &[0x38e3508a, 0x3a99a73b, 0x3c06bc1e, 0x3d1943ba, 0x3de22a81, 0x3e587979, 0x3e8664dd]),
            (0x3ff39ed0f5bdc455, &[0x38a76fd6, 0x3ad0a03d, 0x3c85aeef, 0x3db03687, 0x3e6ee6fe, 0x3ea691b2]),
            (0x3ff8b85a179c4fed, &[0x390fc865, 0x3ab40040, 0x3c14382a, 0x3d208e6a, 0x3de4cae5, 0x3e567243, 0x3e84353b]),
            (0x3fff25394ade1d65, &[0x3838c8a9, 0x39a72d49, 0x3ae8546e, 0x3bf7fb5c, 0x3ccb4ae0, 0x3d7fffdd, 0x3df79882, 0x3e37ec06, 0x3e51dd7e]),
            (0x40039ed0f5bdc455, &[0x3827705b, 0x394b1a53, 0x3a50a0e3, 0x3b357aea, 0x3c05af59, 0x3ca6c9a4, 0x3d303713, 0x3d9da8dc, 0x3deee7bc, 0x3e1948e0, 0x3e269236]),
            (0x4008b85a179c4fed, &[0x379b5026, 0x388fc81f, 0x396fbe10, 0x3a33ffe9, 0x3af369c2, 0x3b9437e2, 0x3c228e8c, 0x3ca08e1d, 0x3d0ecf5d, 0x3d64ca77, 0x3da50bb5, 0x3dd671db, 0x3dfaec87, 0x3e0434fb]),
            (0x3ff49852f983efdc, &[0x392bf05e, 0x3b227a4c, 0x3ca7ed9c, 0x3dbdd44f, 0x3e6ab336, 0x3e9eb00a]),
            (0x3ff87de2a6aea961, &[0x38fc00b7, 0x3aa4b31a, 0x3c0c7ee6, 0x3d1c6dc6, 0x3de35410, 0x3e5798f8, 0x3e8570bb]),
            (0x3ffd203138f6c825, &[0x376b438f, 0x390d6107, 0x3a7b5016, 0x3ba52dc9, 0x3ca091e7, 0x3d66db88, 0x3df57355, 0x3e40fc33, 0x3e606a81]),
            (0x4001517a7bdb3893, &[0x38086c48, 0x395131ea, 0x3a819278, 0x3b81aab0, 0x3c51a750, 0x3d08ebf8, 0x3d907a29, 0x3df64f77, 0x3e299d4c, 0x3e3cb646]),
            (0x40049852f983efdb, &[0x378d0c50, 0x38abf024, 0x39b43cfa, 0x3aa27a16, 0x3b7be7a1, 0x3c27ed63, 0x3cc08890, 0x3d3dd40f, 0x3da0f2ba, 0x3deab2e7, 0x3e1327c2, 0x3e1eafd4]),
            (0x40087de2a6aea961, &[0x387c025c, 0x3956e562, 0x3a24b42d, 0x3ae2eb72, 0x3b8c7fd1, 0x3c1c602e, 0x3c9c6ecb, 0x3d0ca738, 0x3d63558c, 0x3da52007, 0x3dd79a60, 0x3dfd05df, 0x3e05719a]),
            (0x3fe6666666666666, &[0x38757856, 0x3c1d98b8, 0x3e525449, 0x3f11e16a]),
            (0x4016000000000000, &[0x37cc206a, 0x384fc017, 0x38cc901f, 0x3942dfec, 0x39b39bcb, 0x3a2027cd, 0x3a8a2a60, 0x3ae6a350, 0x3b3a3da9, 0x3b917ff2, 0x3bdbf30f, 0x3c20d747, 0x3c6395bb, 0x3c9bc6eb, 0x3cce5158, 0x3d042f6b, 0x3d23df01, 0x3d448bde, 0x3d641246, 0x3d800605, 0x3d8b0db1, 0x3d921f5d, 0x3d948ece]),
        ];
        for &(bits, half) in GOLDEN {
            let sigma = f64::from_bits(bits);
            let k = gaussian_kernel_f32(sigma).unwrap();
            assert_eq!(k.len(), 2 * half.len() - 1, "sigma {sigma}");
            for (i, &want) in half.iter().enumerate() {
                assert_eq!(k[i].to_bits(), want, "sigma {sigma}, tap {i}");
                assert_eq!(
                    k[k.len() - 1 - i].to_bits(),
                    want,
                    "sigma {sigma}, tap -{i}"
                );
            }
        }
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

    /// The multi-row vertical pass gives each output row the bits of the one-row pass, for
    /// every radius (the taps in groups of `VROWS` and the remainder) and ragged widths.
    #[test]
    fn vblur_rows_is_vblur_row_by_row() {
        for r in 1..=13usize {
            let half: Vec<f32> = (0..=r).map(|j| 1.0 / (1.0 + j as f32 * 0.37)).collect();
            for n in [1usize, 7, 8, 16, 31, 33, 100] {
                let stride = n + 3;
                let rows: Vec<Vec<f32>> = (0..2 * r + VROWS)
                    .map(|i| {
                        (0..n)
                            .map(|x| ((i * 131 + x * 7919) % 997) as f32 * 0.013 - 3.0)
                            .collect()
                    })
                    .collect();
                let refs: Vec<&[f32]> = rows.iter().map(|v| v.as_slice()).collect();
                for isa in Isa::available() {
                    let mut out = vec![0f32; (VROWS - 1) * stride + n];
                    vblur_rows(isa, &refs, &half, &mut out, n, stride);
                    for k in 0..VROWS {
                        let mut one = vec![0f32; n];
                        vblur(isa, &refs[k..k + 2 * r + 1], &half, &mut one);
                        let got = &out[k * stride..k * stride + n];
                        assert!(
                            got.iter()
                                .zip(&one)
                                .all(|(a, b)| a.to_bits() == b.to_bits()),
                            "{isa:?} r {r} n {n} row {k}"
                        );
                    }
                }
            }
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
