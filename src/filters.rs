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

    #[test]
    fn chunks_cover_rows() {
        assert_eq!(row_chunks(10, 3, 1), vec![(0, 4), (4, 8), (8, 10)]);
        assert_eq!(row_chunks(10, 4, 8), vec![(0, 5), (5, 10)]);
        assert_eq!(row_chunks(3, 2, 8), vec![(0, 3)]);
    }
}
