//! The DoG scale space of one octave, streamed: every Gaussian level is computed one row at a
//! time from a ring of the previous level's rows, and no level or DoG layer is stored whole.
//!
//! An octave is a chain of stages. Stage `s` receives the rows of level `s - 1` in order,
//! keeps their horizontal blur (for the vertical pass) in a ring, and computes level `s` rows
//! `y .. y + 4` (one vertical pass makes four) once rows up to `y + 3 + r_s` have arrived, into
//! a ring of its own level's rows, each padded for stage `s + 1`'s horizontal pass; stage `s +
//! 1` reads them there as they are emitted, one at a time, and so does its difference later
//! (no level row is copied). Level `s` minus level `s - 1` is DoG layer `s - 1`, kept in a ring
//! of recent rows; level `nOctaveLayers` also
//! seeds the next octave (every second pixel of every second row). The first octave starts
//! with the base blur of the (upsampled) image, whose rows are generated on the fly.
//!
//! When the last DoG layer reaches row `y + 1`, row `y` is searched for extrema (the 26
//! neighbours exist); an extremum is refined once [`REFINE_MARGIN`] more rows exist, from the
//! rings. A refinement that moves beyond the rings is redone afterwards on patches: the same
//! chain run over a small block of rows and columns around each cube it visits.
//!
//! The arithmetic per pixel is the same as filtering each level as a whole image (OpenCV's
//! `GaussianBlur`: horizontal pass, then vertical, `BORDER_REFLECT_101`), so the result does not
//! depend on the row bands the work is split into.

use crate::filters::{
    border_index, fill_pad, fill_pad_in_place, hblur, sub, vblur, vblur_rows, Border, Isa, RowRing,
    VROWS,
};
use crate::image::GrayView;

use super::orientation::{self, orientations, Scratch};
use super::{adjust, cube_of, Adjusted, DogRows, Oriented, Refine, Refined};

/// Where the rows of an octave's first stage come from.
pub(super) enum Source<'a> {
    /// The 8-bit image as floats, upsampled 2x bilinearly (`INTER_LINEAR`) when `upsample`.
    Image {
        img: &'a GrayView<'a>,
        upsample: bool,
    },
    /// A stored float image (the base of an octave after the first).
    Base(&'a [f32]),
}

/// The rows of a [`Source`], with the horizontally upsampled input rows cached (each input
/// row serves up to four output rows). Only the columns `cols` of a row are computed (a patch
/// needs a narrow window of the image's rows); the others are left as they are.
struct SourceRows {
    out: Vec<f32>,
    cache: [(usize, Vec<f32>); 2],
    cols: (usize, usize),
}

impl SourceRows {
    fn new(w: usize, cols: (usize, usize)) -> Self {
        assert!(cols.0 < cols.1 && cols.1 <= w);
        SourceRows {
            out: vec![0f32; w],
            cache: [(usize::MAX, vec![0f32; w]), (usize::MAX, vec![0f32; w])],
            cols,
        }
    }

    /// Input row `y` upsampled horizontally (at least the columns `self.cols`), from the cache.
    fn upsampled(&mut self, isa: Isa, img: &GrayView<'_>, y: usize) -> usize {
        if let Some(i) = self.cache.iter().position(|(k, _)| *k == y) {
            return i;
        }
        // Rows come in increasing order: replace the empty or older entry.
        let i = match (self.cache[0].0, self.cache[1].0) {
            (usize::MAX, _) => 0,
            (_, usize::MAX) => 1,
            (a, b) => usize::from(a > b),
        };
        // Output columns 2k+1 and 2k+2 come from input columns k and k+1: input columns ka..kb
        // give every output column from 2 ka + 1 to 2 kb - 2 as the whole row does (and the
        // row's ends where the window reaches them).
        let (c0, c1) = self.cols;
        let src = img.row(y);
        let ka = c0.saturating_sub(1) / 2;
        let kb = (c1.div_ceil(2) + 1).min(src.len());
        upsample_row(isa, &src[ka..kb], &mut self.cache[i].1[2 * ka..2 * kb]);
        self.cache[i].0 = y;
        i
    }

    /// Row `y` of the source (`w` samples, of which the columns `self.cols` are computed).
    fn row<'s>(
        &'s mut self,
        src: &'s Source<'_>,
        isa: Isa,
        y: usize,
        w: usize,
        h: usize,
    ) -> &'s [f32] {
        match src {
            Source::Base(data) => &data[y * w..(y + 1) * w],
            Source::Image {
                img,
                upsample: false,
            } => {
                let (c0, c1) = self.cols;
                for (d, &s) in self.out[c0..c1].iter_mut().zip(&img.row(y)[c0..c1]) {
                    *d = s as f32;
                }
                &self.out[..w]
            }
            Source::Image {
                img,
                upsample: true,
            } => {
                // Output row y blends input rows sy and sy + 1 with weight f (INTER_LINEAR, 2x,
                // replicated borders).
                let ih = h / 2;
                let (sy, f) = if y == 0 {
                    (0, 0.0)
                } else if y.is_multiple_of(2) {
                    (y / 2 - 1, 0.75f32)
                } else if y / 2 + 1 < ih {
                    (y / 2, 0.25)
                } else {
                    (ih - 1, 0.0)
                };
                let i = self.upsampled(isa, img, sy);
                let (x0, x1) = self.cols;
                if f == 0.0 {
                    self.out[x0..x1].copy_from_slice(&self.cache[i].1[x0..x1]);
                } else {
                    let j = self.upsampled(isa, img, sy + 1);
                    let [c0, c1] = &self.cache;
                    let (a, b) = if i == 0 {
                        (&c0.1, &c1.1)
                    } else {
                        (&c1.1, &c0.1)
                    };
                    debug_assert_ne!(i, j);
                    blend(isa, &a[x0..x1], &b[x0..x1], f, &mut self.out[x0..x1]);
                }
                &self.out[..w]
            }
        }
    }
}

/// `out = a (1 - f) + b f`.
fn blend(isa: Isa, a: &[f32], b: &[f32], f: f32, out: &mut [f32]) {
    #[inline(always)]
    fn imp(a: &[f32], b: &[f32], f: f32, out: &mut [f32]) {
        let n = out.len();
        let (a, b) = (&a[..n], &b[..n]);
        let g = 1.0 - f;
        for i in 0..n {
            out[i] = a[i] * g + b[i] * f;
        }
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn imp512(a: &[f32], b: &[f32], f: f32, out: &mut [f32]) {
        imp(a, b, f, out)
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn imp256(a: &[f32], b: &[f32], f: f32, out: &mut [f32]) {
        imp(a, b, f, out)
    }
    match isa {
        // SAFETY: the CPU has the instruction set.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { imp512(a, b, f, out) },
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { imp256(a, b, f, out) },
        Isa::Generic { .. } => imp(a, b, f, out),
    }
}

/// Horizontal 2x bilinear upsampling: `out[2k + 1] = 3/4 s[k] + 1/4 s[k + 1]`, `out[2k + 2] =
/// 1/4 s[k] + 3/4 s[k + 1]`, the end samples replicated.
fn upsample_row(isa: Isa, src: &[u8], out: &mut [f32]) {
    #[inline(always)]
    fn imp(src: &[u8], out: &mut [f32]) {
        let w = src.len();
        out[0] = src[0] as f32;
        out[2 * w - 1] = src[w - 1] as f32;
        let inner = &mut out[1..2 * w - 1];
        for (k, pair) in inner.chunks_exact_mut(2).enumerate() {
            let (a, b) = (src[k] as f32, src[k + 1] as f32);
            pair[0] = a * 0.75 + b * 0.25;
            pair[1] = a * 0.25 + b * 0.75;
        }
    }
    /// 16 input pairs at a time: both taps of each output pair, interleaved by a permute (the
    /// same products and sums as `imp`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn imp512(src: &[u8], out: &mut [f32]) {
        use std::arch::x86_64::*;
        let w = src.len();
        out[0] = src[0] as f32;
        out[2 * w - 1] = src[w - 1] as f32;
        let (c75, c25) = (_mm512_set1_ps(0.75), _mm512_set1_ps(0.25));
        let lo_idx = _mm512_setr_epi32(0, 16, 1, 17, 2, 18, 3, 19, 4, 20, 5, 21, 6, 22, 7, 23);
        let hi_idx =
            _mm512_setr_epi32(8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31);
        let load = |k: usize| {
            let v = _mm_loadu_si128(src.as_ptr().add(k) as *const __m128i);
            _mm512_cvtepi32_ps(_mm512_cvtepu8_epi32(v))
        };
        let mut k = 0;
        // Pairs (k, k + 1) for k + 1 < w; a block reads src[k .. k + 17].
        while k + 17 <= w {
            let (a, b) = (load(k), load(k + 1));
            let p = _mm512_add_ps(_mm512_mul_ps(a, c75), _mm512_mul_ps(b, c25));
            let q = _mm512_add_ps(_mm512_mul_ps(a, c25), _mm512_mul_ps(b, c75));
            let o = out.as_mut_ptr().add(2 * k + 1);
            _mm512_storeu_ps(o, _mm512_permutex2var_ps(p, lo_idx, q));
            _mm512_storeu_ps(o.add(16), _mm512_permutex2var_ps(p, hi_idx, q));
            k += 16;
        }
        for k in k..w - 1 {
            let (a, b) = (src[k] as f32, src[k + 1] as f32);
            out[2 * k + 1] = a * 0.75 + b * 0.25;
            out[2 * k + 2] = a * 0.25 + b * 0.75;
        }
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn imp256(src: &[u8], out: &mut [f32]) {
        imp(src, out)
    }
    match isa {
        // SAFETY: the CPU has the instruction set.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { imp512(src, out) },
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { imp256(src, out) },
        Isa::Generic { .. } => imp(src, out),
    }
}

/// What an octave computes: its size, the half kernels of its stages (the first is the base
/// blur when `base_blur`), and the level that seeds the next octave.
#[derive(Clone, Copy)]
pub(super) struct OctavePlan<'k> {
    pub w: usize,
    pub h: usize,
    /// Half kernels (centre tap first), one per stage.
    pub kernels: &'k [&'k [f32]],
    /// The first stage is the base blur (no DoG layer); the others emit levels `1, 2, ...`.
    pub base_blur: bool,
    /// The level whose decimation seeds the next octave (`nOctaveLayers`), when there is one.
    pub seed_level: Option<usize>,
    /// `nOctaveLayers`: extrema are searched in the DoG layers `1..=layers`.
    pub layers: usize,
    /// The extremum threshold on `|D|`.
    pub threshold: f32,
    /// Extrema closer than this to the border are ignored.
    pub border: usize,
    /// [`REFINE_MARGIN`] (smaller in tests, to exercise the patches).
    pub margin: usize,
}

/// A DoG extremum: layer, row, column.
pub(super) type Extremum = (usize, usize, usize);

/// Rows below an extremum that are computed before it is refined, and the rows above it the
/// rings keep: a refinement that moves farther is redone on patches ([`refine_on_patches`]).
/// 24 rows leave about one extremum in a thousand to the patches.
pub(super) const REFINE_MARGIN: usize = 24;

/// The extrema of DoG layer `l` in row `r`, the rows of layers `l - 1 ..= l + 1` given by
/// `row(layer, r)`.
fn extrema_in_row<'d>(
    isa: Isa,
    plan: &OctavePlan<'_>,
    row: impl Fn(usize, usize) -> &'d [f32],
    l: usize,
    r: usize,
    found: &mut impl Extend<Extremum>,
    cols: &mut Vec<usize>,
) {
    cols.clear();
    super::row_extrema(
        isa,
        [
            row(l - 1, r - 1),
            row(l - 1, r),
            row(l - 1, r + 1),
            row(l, r - 1),
            row(l, r),
            row(l, r + 1),
            row(l + 1, r - 1),
            row(l + 1, r),
            row(l + 1, r + 1),
        ],
        plan.border,
        plan.w - plan.border,
        plan.threshold,
        cols,
    );
    found.extend(cols.iter().map(|&c| (l, r, c)));
}

/// Whether row `r` of an octave is searched for extrema.
fn searched_row(plan: &OctavePlan<'_>, r: usize) -> bool {
    plan.w > 2 * plan.border && r >= plan.border && r + plan.border < plan.h
}

/// The DoG rows a searching band keeps: rings of recent whole rows per layer.
struct RingDogs<'a> {
    rings: &'a [RowRing<f32>],
    w: usize,
    h: usize,
}

impl DogRows for RingDogs<'_> {
    fn cube(&self, layer: usize, r: usize, c: usize) -> Option<Cube> {
        cube_of(
            |l, r| {
                let ring = self.rings.get(l)?;
                (r < self.h && ring.has(r)).then(|| ring.row(r))
            },
            layer,
            r,
            c,
        )
    }
    fn width(&self) -> usize {
        self.w
    }
    fn height(&self) -> usize {
        self.h
    }
}

/// The recent rows of the level a stage emits, each padded for the next stage's horizontal pass
/// (`lo` samples before the `n` the stage computes, `hi` after, filled by reflection when the
/// row is emitted), so that the next stage reads its input rows where they were computed: no
/// level row is copied. Rows are computed [`VROWS`] at a time into consecutive slots; the
/// computed samples of every row start a cache line.
struct LevelRing {
    lo: usize,
    n: usize,
    rows: RowRing<f32>,
}

impl LevelRing {
    /// At least `slots` rows of `lo + n + hi` samples; row `first` starts a batch.
    fn new(slots: usize, lo: usize, n: usize, hi: usize, first: usize) -> Self {
        LevelRing {
            lo,
            n,
            rows: RowRing::batched(slots, lo + n + hi, VROWS, first, lo),
        }
    }

    /// The computed samples of row `r`.
    #[inline(always)]
    fn level(&self, r: usize) -> &[f32] {
        &self.rows.row(r)[self.lo..self.lo + self.n]
    }

    /// Claims rows `r .. r + count` and returns the buffer from row `r`'s computed samples on;
    /// row `r + k`'s start `k * rows.stride()` later.
    fn claim(&mut self, r: usize, count: usize) -> &mut [f32] {
        &mut self.rows.claim_batch(r, count)[self.lo..]
    }
}

/// One stage of the chain (see the module documentation), on the columns `cin` of its input
/// and `cout` of its output (the whole width, or a patch).
struct Stage<'k> {
    half: &'k [f32],
    r: usize,
    /// The DoG layer this stage emits (`None` for the base blur).
    dog: Option<usize>,
    /// The level this stage emits.
    level: usize,
    cin: (usize, usize),
    cout: (usize, usize),
    /// Output rows `..hi` are emitted, from `next_out` on.
    hi: usize,
    next_out: usize,
    received: usize,
    /// Horizontal blurs of the input rows (`cout` wide).
    hor: RowRing<f32>,
    /// The rows of the level this stage emits, padded for the next stage; rows `next_out ..
    /// computed` are computed ahead (the vertical pass makes [`VROWS`] at once).
    out: LevelRing,
    computed: usize,
}

impl Stage<'_> {
    fn width_out(&self) -> usize {
        self.cout.1 - self.cout.0
    }

    /// Whether the next output row can be emitted now: it was computed ahead, or the input
    /// rows of a whole batch have arrived (of a single row at the end of the range).
    fn ready(&self, h: usize) -> bool {
        let t = self.next_out;
        if t >= self.hi {
            return false;
        }
        if t < self.computed {
            return true;
        }
        if t + VROWS <= self.hi {
            self.received >= (t + VROWS + self.r).min(h)
        } else {
            self.received >= (t + 1 + self.r).min(h)
        }
    }

    /// Computes the next output row (and the rest of its batch) unless it is computed.
    fn compute(&mut self, isa: Isa, h: usize) {
        let t = self.next_out;
        let n = self.width_out();
        if t >= self.computed {
            let count = if t + VROWS <= self.hi { VROWS } else { 1 };
            let taps: Vec<&[f32]> = (0..2 * self.r + count)
                .map(|i| {
                    let y = border_index(
                        t as isize + i as isize - self.r as isize,
                        h,
                        Border::Reflect101,
                    );
                    assert!(self.hor.has(y), "row {y} left the ring");
                    self.hor.row(y)
                })
                .collect();
            let stride = self.out.rows.stride();
            let out = self.out.claim(t, count);
            if count == VROWS {
                vblur_rows(isa, &taps, self.half, out, n, stride);
            } else {
                vblur(isa, &taps, self.half, &mut out[..n]);
            }
            self.computed = t + count;
        }
    }
}

/// What a band does with its DoG rows.
pub(super) enum BandMode<'o> {
    /// Search rows `a..b` for extrema and refine them (octave `octave`), keeping only rings of
    /// DoG rows.
    Search { refine: &'o Refine, octave: usize },
    /// Write DoG rows `a..b`, columns `cols`, of the layers `dogs` has (`dogs[layer]`, row by
    /// row), and of the Gaussian level `level.0` into `level.1` when given.
    Store {
        cols: (usize, usize),
        dogs: Vec<&'o mut [f32]>,
        level: Option<(usize, &'o mut [f32])>,
    },
}

/// The rows of a band and what to do with them.
pub(super) struct BandOut<'o> {
    pub a: usize,
    pub b: usize,
    pub mode: BandMode<'o>,
    /// Rows `a.div_ceil(2)..` of the next octave's base (`w / 2` samples each), when seeded.
    pub next: Option<&'o mut [f32]>,
}

/// What a searching band found.
#[derive(Default)]
pub(super) struct BandFound {
    /// Refined keypoints (octave pixels), one per orientation.
    pub keypoints: Vec<Oriented>,
    /// Refined keypoints whose orientation window left the rings.
    pub unoriented: Vec<Refined>,
    /// Extrema whose refinement left the rings.
    pub missing: Vec<Extremum>,
    /// The cubes those refinements read from the rings before they left them (so that the
    /// patches need not compute them again).
    pub known: Vec<(Extremum, Cube)>,
}

/// The 3x3x3 DoG values of [`DogRows::cube`].
pub(super) type Cube = [[[f32; 3]; 3]; 3];

/// A [`DogRows`] that keeps every cube it hands out.
struct Recording<'d, D> {
    dogs: &'d D,
    seen: &'d std::cell::RefCell<Vec<(Extremum, Cube)>>,
}

impl<D: DogRows> DogRows for Recording<'_, D> {
    fn cube(&self, layer: usize, r: usize, c: usize) -> Option<Cube> {
        let q = self.dogs.cube(layer, r, c)?;
        self.seen.borrow_mut().push(((layer, r, c), q));
        Some(q)
    }
    fn width(&self) -> usize {
        self.dogs.width()
    }
    fn height(&self) -> usize {
        self.dogs.height()
    }
}

/// Runs the chain of `plan` over the rows `out.a..out.b` of the octave (reading whatever rows
/// and columns of the source those need), writes their next-octave base rows, and either
/// searches and refines their extrema or stores their DoG values ([`BandMode`]).
pub(super) fn run_band(
    plan: &OctavePlan<'_>,
    src: &Source<'_>,
    isa: Isa,
    mut out: BandOut<'_>,
) -> BandFound {
    let (w, h) = (plan.w, plan.h);
    let n = plan.kernels.len();
    let (search, (x0, x1)) = match &out.mode {
        BandMode::Search { .. } => (true, (0, w)),
        BandMode::Store { cols, .. } => (false, *cols),
    };
    assert!(x0 < x1 && x1 <= w && out.a < out.b && out.b <= h);
    assert!(
        search || out.next.is_none(),
        "a stored patch seeds no octave"
    );
    // Output rows and columns, from the last stage back: stage s needs rows (columns) lo - r_s
    // .. hi + r_s of its input (clamped to the image; reflection supplies the rest). A search
    // also needs the margin rows around the band.
    let margin = if search { plan.margin } else { 0 };
    let mut rows = vec![(0usize, 0usize); n];
    let mut cols = vec![(0usize, 0usize); n + 1];
    let (mut lo, mut hi) = (out.a.saturating_sub(margin), (out.b + margin).min(h));
    let (mut clo, mut chi) = (x0, x1);
    for s in (0..n).rev() {
        rows[s] = (lo, hi);
        cols[s + 1] = (clo, chi);
        let r = plan.kernels[s].len() - 1;
        lo = lo.saturating_sub(r);
        hi = (hi + r).min(h);
        clo = clo.saturating_sub(r);
        chi = (chi + r).min(w);
    }
    cols[0] = (clo, chi);
    let (src_lo, src_hi) = (lo, hi);
    let params: Option<(&Refine, usize)> = match &out.mode {
        BandMode::Search { refine, octave } => Some((*refine, *octave)),
        BandMode::Store { .. } => None,
    };
    // With orientations, the stages whose input is a level of the keypoints (1 ..=
    // nOctaveLayers) keep that level's rows from the orientation window above the oldest
    // extremum waiting for its refinement to as far as the stage runs ahead of the last one.
    let ori_radius = match params {
        Some((k, _)) if k.orientations => Some(orientation::max_radius(k.sigma, k.n_layers)),
        _ => None,
    };
    let level_ahead = |level: usize| -> usize {
        plan.kernels
            .iter()
            .enumerate()
            .filter(|&(s, _)| (if plan.base_blur { s } else { s + 1 }) > level)
            .map(|(_, k)| k.len() - 1 + VROWS + 1)
            .sum()
    };
    // The rows the level of stage s must keep for the next stage: its window for the
    // horizontal pass and the difference (the rows it has received and not yet emitted), with
    // the orientation window for the levels of the keypoints, and the batch computed ahead.
    let keep = |s: usize| -> usize {
        let Some(half) = plan.kernels.get(s + 1) else {
            return VROWS;
        };
        let r = half.len() - 1;
        let level = if plan.base_blur { s } else { s + 1 };
        let rows = match ori_radius {
            Some(rad) if (1..=plan.layers).contains(&level) => {
                (r + VROWS + 1).max(level_ahead(level) + 2 * plan.margin + 2 * rad + 8)
            }
            _ => r + VROWS + 1,
        };
        rows + VROWS
    };
    let mut stages: Vec<Stage<'_>> = plan
        .kernels
        .iter()
        .enumerate()
        .map(|(s, half)| {
            let r = half.len() - 1;
            let level = if plan.base_blur { s } else { s + 1 };
            let dog = (level > 0).then(|| level - 1);
            let (cin, cout) = (cols[s], cols[s + 1]);
            let nout = cout.1 - cout.0;
            // The padding of the next stage's input (see `fill_pad`): columns `x0 - r' ..
            // x1 + r'` of its output `x0..x1`, of which this stage computes `cout`.
            let (lo, hi) = match plan.kernels.get(s + 1) {
                Some(next) => {
                    let rn = next.len() - 1;
                    let (x0, x1) = cols[s + 2];
                    (rn.saturating_sub(x0), (x1 + rn).saturating_sub(w))
                }
                None => (0, 0),
            };
            Stage {
                half,
                r,
                dog,
                level,
                cin,
                cout,
                hi: rows[s].1,
                next_out: rows[s].0,
                received: 0,
                hor: RowRing::new(2 * r + VROWS, nout),
                out: LevelRing::new(keep(s), lo, nout, hi, rows[s].0),
                computed: rows[s].0,
            }
        })
        .collect();
    // DoG rings (search): layer d holds the rows from REFINE_MARGIN + 1 above the row the last
    // layer has reached to as far as its own stage runs ahead of the last stage.
    let last_layer = stages.iter().filter_map(|st| st.dog).max().unwrap_or(0);
    let mut rings: Vec<RowRing<f32>> = if search {
        (0..=last_layer)
            .map(|d| {
                let ahead: usize = stages
                    .iter()
                    .filter(|st| st.dog.is_some_and(|e| e > d))
                    .map(|st| st.r + VROWS + 1)
                    .sum();
                RowRing::new(ahead + 2 * plan.margin + 4, w)
            })
            .collect()
    } else {
        Vec::new()
    };
    let mut found = BandFound::default();
    let mut queue: std::collections::VecDeque<Extremum> = std::collections::VecDeque::new();
    let mut cols_found = Vec::new();
    let r0 = plan.kernels[0].len() - 1;
    let mut pad = vec![0f32; w + 2 * r0];
    let mut source_rows = SourceRows::new(w, stages[0].cin);
    // The first stage pads its source rows into a scratch row; the others read their input
    // rows padded where the stage before computed them.
    let push = |st: &mut Stage<'_>, y: usize, padded: &[f32]| {
        hblur(isa, padded, st.half, st.hor.claim(y));
        st.received = y + 1;
    };
    // Level rows before the first stage's (level 0 of a later octave: its stored base).
    let base_row = |t: usize| -> &[f32] {
        match src {
            Source::Base(data) => &data[t * w..(t + 1) * w],
            Source::Image { .. } => {
                unreachable!("the first level of the first octave is a stage's")
            }
        }
    };
    let mut scratch = Scratch::default();
    let mut angles = Vec::new();
    // The stage that emits level `l` (`l >= 1`).
    let stage_of_level = |l: usize| if plan.base_blur { l } else { l - 1 };
    let seen = std::cell::RefCell::new(Vec::new());
    let mut refine =
        |stages: &[Stage<'_>], rings: &[RowRing<f32>], e: Extremum, found: &mut BandFound| {
            let Some((refine, octave)) = params else {
                return;
            };
            let dogs = Recording {
                dogs: &RingDogs { rings, w, h },
                seen: &seen,
            };
            match adjust(&dogs, octave, e.0, e.1, e.2, refine) {
                Adjusted::Found(kp) if refine.orientations => {
                    let out = &stages[stage_of_level(kp.layer)].out;
                    let row = |y: usize| (y < h && out.rows.has(y)).then(|| out.level(y));
                    angles.clear();
                    let scl = kp.size * 0.5 / (1u64 << octave) as f32;
                    if orientations(row, 0, w, h, kp.r, kp.c, scl, &mut scratch, &mut angles) {
                        found.keypoints.extend(angles.iter().map(|&a| (kp, a)));
                    } else {
                        found.unoriented.push(kp);
                    }
                }
                Adjusted::Found(kp) => found.keypoints.push((kp, -1.0)),
                Adjusted::Rejected => {}
                Adjusted::Missing(..) => {
                    found.missing.push(e);
                    found.known.extend_from_slice(&seen.borrow());
                }
            }
            seen.borrow_mut().clear();
        };
    for y in src_lo..src_hi {
        {
            let row = source_rows.row(src, isa, y, w, h);
            let st = &mut stages[0];
            let (c0, c1) = st.cin;
            let n = st.width_out();
            let pad = &mut pad[..n + 2 * st.r];
            fill_pad(&row[c0..c1], c0, w, st.cout.0, n, st.r, pad);
            push(st, y, pad);
        }
        // Emit one row at a time from the deepest stage that can, so that a stage consumes
        // each row before the one above it sends the next (its rings hold just its window).
        while let Some(s) = (0..n).rev().find(|&s| stages[s].ready(h)) {
            let (head, tail) = stages.split_at_mut(s + 1);
            head[s].compute(isa, h);
            let t = head[s].next_out;
            if let Some(down) = tail.first() {
                // The next stage's padding, reflected from the row (see `fill_pad`).
                let (c0, n, r) = (down.cout.0, down.width_out(), down.r);
                fill_pad_in_place(head[s].out.rows.row_mut(t), head[s].cout.0, w, c0, n, r);
            }
            let st = &head[s];
            let own = (out.a..out.b).contains(&t);
            let emitted = st.out.level(t);
            if let Some(layer) = st.dog {
                // The DoG columns x0..x1 (all of the row when searching; a stage's output
                // is wider than the last stage's), minus the level before, from the stage
                // that emitted it (or the octave's stored base).
                let prev = match s.checked_sub(1) {
                    Some(u) => {
                        let up = &head[u];
                        assert!(up.out.rows.has(t), "level row {t} left the ring");
                        &up.out.level(t)[x0 - up.cout.0..]
                    }
                    None => &base_row(t)[x0..],
                };
                let emitted = &emitted[x0 - st.cout.0..];
                let d: Option<&mut [f32]> = match &mut out.mode {
                    BandMode::Search { .. } => Some(rings[layer].claim(t)),
                    BandMode::Store { dogs, .. } if own => {
                        let n = x1 - x0;
                        let k = t - out.a;
                        dogs.get_mut(layer).map(|d| &mut d[k * n..(k + 1) * n])
                    }
                    BandMode::Store { .. } => None,
                };
                if let Some(d) = d {
                    sub(isa, emitted, prev, d);
                }
            }
            if let BandMode::Store {
                level: Some((lv, buf)),
                ..
            } = &mut out.mode
            {
                if own && st.level == *lv {
                    let n = x1 - x0;
                    let k = t - out.a;
                    buf[k * n..(k + 1) * n]
                        .copy_from_slice(&emitted[x0 - st.cout.0..x1 - st.cout.0]);
                }
            }
            if own && Some(st.level) == plan.seed_level && t % 2 == 0 {
                if let Some(next) = out.next.as_deref_mut() {
                    let nw = w / 2;
                    let k = t / 2 - out.a.div_ceil(2);
                    if (k + 1) * nw <= next.len() {
                        let row = &mut next[k * nw..(k + 1) * nw];
                        // (pairs rather than `step_by(2)`, which does not vectorize)
                        for (d, s) in row.iter_mut().zip(emitted.chunks_exact(2)) {
                            *d = s[0];
                        }
                    }
                }
            }
            if let Some(down) = tail.first_mut() {
                push(down, t, st.out.rows.row(t));
            }
            let dog = st.dog;
            head[s].next_out = t + 1;
            if search && dog == Some(last_layer) {
                // Row t of the last layer completes the neighbourhoods of row t - 1, and the
                // margin below the extrema of row t - REFINE_MARGIN.
                if t >= 1 && (out.a..out.b).contains(&(t - 1)) && searched_row(plan, t - 1) {
                    let get = |layer: usize, r: usize| {
                        assert!(
                            rings[layer].has(r),
                            "DoG row {r} of layer {layer} left its ring"
                        );
                        rings[layer].row(r)
                    };
                    for l in 1..=plan.layers {
                        extrema_in_row(isa, plan, get, l, t - 1, &mut queue, &mut cols_found);
                    }
                }
                while queue.front().is_some_and(|e| e.1 + plan.margin <= t) {
                    let e = queue.pop_front().expect("a queued extremum");
                    refine(&stages, &rings, e, &mut found);
                }
            }
        }
    }
    for e in std::mem::take(&mut queue) {
        refine(&stages, &rings, e, &mut found);
    }
    debug_assert!(stages.iter().all(|st| st.next_out == st.hi));
    found
}

/// A stored block of every DoG layer: rows `a..b`, columns `x0..x1`.
struct Patch {
    a: usize,
    b: usize,
    x0: usize,
    x1: usize,
    dogs: Vec<Vec<f32>>,
}

/// DoG values from stored patches, and the cubes known from the rings.
struct Patches<'k> {
    patches: Vec<Patch>,
    known: &'k [(Extremum, Cube)],
    w: usize,
    h: usize,
}

impl DogRows for Patches<'_> {
    fn cube(&self, layer: usize, r: usize, c: usize) -> Option<Cube> {
        if let Some((_, q)) = self.known.iter().find(|(e, _)| *e == (layer, r, c)) {
            return Some(*q);
        }
        let p = self
            .patches
            .iter()
            .find(|p| p.a < r && r + 1 < p.b && p.x0 < c && c + 1 < p.x1)?;
        let n = p.x1 - p.x0;
        cube_of(
            |l, rr| {
                let k = rr - p.a;
                let row = p.dogs.get(l)?.get(k * n..(k + 1) * n)?;
                Some(row)
            },
            layer,
            r,
            c - p.x0,
        )
    }
    fn width(&self) -> usize {
        self.w
    }
    fn height(&self) -> usize {
        self.h
    }
}

/// Refines the extrema whose refinement left the rings of their band, on patches of the DoG
/// layers computed around every cube the refinement visits that is not among the cubes
/// `known` from the rings (the values are those of the streamed chain, bit for bit).
pub(super) fn refine_on_patches(
    plan: &OctavePlan<'_>,
    src: &Source<'_>,
    isa: Isa,
    octave: usize,
    refine: &Refine,
    missing: &[Extremum],
    known: &[(Extremum, Cube)],
) -> Vec<Refined> {
    /// Half size of a patch around a missing cube.
    const HALF: usize = 8;
    let (w, h) = (plan.w, plan.h);
    let layers = plan.kernels.len() - usize::from(plan.base_blur);
    let plan = OctavePlan {
        seed_level: None,
        ..*plan
    };
    let mut patches = Patches {
        patches: Vec::new(),
        known,
        w,
        h,
    };
    let mut out = Vec::new();
    for &(l, r, c) in missing {
        loop {
            match adjust(&patches, octave, l, r, c, refine) {
                Adjusted::Found(kp) => {
                    out.push(kp);
                    break;
                }
                Adjusted::Rejected => break,
                Adjusted::Missing(mr, mc) => {
                    let (a, b) = (mr.saturating_sub(HALF), (mr + HALF + 1).min(h));
                    let (x0, x1) = (mc.saturating_sub(HALF), (mc + HALF + 1).min(w));
                    let mut dogs: Vec<Vec<f32>> = (0..layers)
                        .map(|_| vec![0f32; (b - a) * (x1 - x0)])
                        .collect();
                    run_band(
                        &plan,
                        src,
                        isa,
                        BandOut {
                            a,
                            b,
                            mode: BandMode::Store {
                                cols: (x0, x1),
                                dogs: dogs.iter_mut().map(|d| d.as_mut_slice()).collect(),
                                level: None,
                            },
                            next: None,
                        },
                    );
                    patches.patches.push(Patch { a, b, x0, x1, dogs });
                }
            }
        }
    }
    out
}

/// The orientations of keypoints whose orientation window left the rings of their band, from
/// a block of their Gaussian level computed around each (the values are those of the streamed
/// chain, bit for bit).
pub(super) fn orient_on_patches(
    plan: &OctavePlan<'_>,
    src: &Source<'_>,
    isa: Isa,
    octave: usize,
    keypoints: &[Refined],
) -> Vec<Oriented> {
    let (w, h) = (plan.w, plan.h);
    let mut scratch = Scratch::default();
    let mut angles = Vec::new();
    let mut out = Vec::new();
    for kp in keypoints {
        let scl = kp.size * 0.5 / (1u64 << octave) as f32;
        let rad = orientation::radius(scl) + 1;
        let (a, b) = (kp.r.saturating_sub(rad), (kp.r + rad + 1).min(h));
        let (x0, x1) = (kp.c.saturating_sub(rad), (kp.c + rad + 1).min(w));
        // The chain up to the stage that emits level `layer`.
        let stages = kp.layer + usize::from(plan.base_blur);
        let sub = OctavePlan {
            kernels: &plan.kernels[..stages],
            seed_level: None,
            ..*plan
        };
        let n = x1 - x0;
        let mut level = vec![0f32; (b - a) * n];
        run_band(
            &sub,
            src,
            isa,
            BandOut {
                a,
                b,
                mode: BandMode::Store {
                    cols: (x0, x1),
                    dogs: Vec::new(),
                    level: Some((kp.layer, &mut level)),
                },
                next: None,
            },
        );
        let row = |y: usize| {
            (a..b)
                .contains(&y)
                .then(|| &level[(y - a) * n..(y - a + 1) * n])
        };
        angles.clear();
        let done = orientations(row, x0, w, h, kp.r, kp.c, scl, &mut scratch, &mut angles);
        assert!(done, "the patch holds the orientation window");
        out.extend(angles.iter().map(|&an| (*kp, an)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upsampled_rows_are_the_same_on_every_instruction_set() {
        for w in [1usize, 2, 15, 16, 17, 18, 33, 100] {
            let src: Vec<u8> = (0..w).map(|i| (i * 37 % 256) as u8).collect();
            let mut want = vec![0f32; 2 * w];
            upsample_row(Isa::Generic { fma: false }, &src, &mut want);
            for (k, pair) in src.windows(2).enumerate() {
                let (a, b) = (pair[0] as f32, pair[1] as f32);
                assert_eq!(want[2 * k + 1], a * 0.75 + b * 0.25);
                assert_eq!(want[2 * k + 2], a * 0.25 + b * 0.75);
            }
            for isa in Isa::available() {
                let mut got = vec![0f32; 2 * w];
                upsample_row(isa, &src, &mut got);
                assert_eq!(got, want, "{isa:?} width {w}");
            }
        }
    }
}
