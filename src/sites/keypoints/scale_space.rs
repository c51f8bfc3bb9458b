//! The DoG scale space of one octave, streamed: every Gaussian level is computed one row at a
//! time from a ring of the previous level's rows, so only the DoG layers are stored whole.
//!
//! An octave is a chain of stages. Stage `s` receives the rows of level `s - 1` in order,
//! keeps them (for the difference) and their horizontal blur (for the vertical pass) in rings of
//! `2 r_s + 1` rows, and emits level `s` row `y` as soon as rows up to `y + r_s` have arrived;
//! the emitted row goes straight to stage `s + 1`. Level `s` minus level `s - 1` is DoG layer
//! `s - 1`, written to its full-size buffer; level `nOctaveLayers` also seeds the next octave
//! (every second pixel of every second row). The first octave starts with the base blur of the
//! (upsampled) image, whose rows are generated on the fly, so that neither the upsampled image
//! nor any Gaussian level is ever stored whole: an octave holds its `nOctaveLayers + 2` DoG
//! layers and the next octave's base, and the rings.
//!
//! The arithmetic per pixel is the same as filtering each level as a whole image (OpenCV's
//! `GaussianBlur`: horizontal pass, then vertical, `BORDER_REFLECT_101`), so the result does not
//! depend on the row bands the work is split into.

use crate::filters::{
    border_index, fill_pad, hblur, vblur, vblur_rows, Border, Isa, RowRing, VROWS,
};
use crate::image::GrayView;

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

impl Source<'_> {
    /// Row `y` of the source (`w` samples), computed into `scratch` when needed.
    fn row<'s>(
        &'s self,
        y: usize,
        w: usize,
        h: usize,
        scratch: &'s mut [Vec<f32>; 3],
    ) -> &'s [f32] {
        match self {
            Source::Base(data) => &data[y * w..(y + 1) * w],
            Source::Image {
                img,
                upsample: false,
            } => {
                let out = &mut scratch[0];
                for (d, &s) in out.iter_mut().zip(img.row(y)) {
                    *d = s as f32;
                }
                &scratch[0][..w]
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
                } else if y % 2 == 0 {
                    (y / 2 - 1, 0.75f32)
                } else if y / 2 + 1 < ih {
                    (y / 2, 0.25)
                } else {
                    (ih - 1, 0.0)
                };
                let [out, r1, _] = scratch;
                upsample_row(img.row(sy), out);
                if f != 0.0 {
                    upsample_row(img.row(sy + 1), r1);
                    for (d, &b) in out.iter_mut().zip(r1.iter()) {
                        *d = *d * (1.0 - f) + b * f;
                    }
                }
                &scratch[0][..w]
            }
        }
    }
}

/// Horizontal 2x bilinear upsampling: `out[2k + 1] = 3/4 s[k] + 1/4 s[k + 1]`, `out[2k + 2] =
/// 1/4 s[k] + 3/4 s[k + 1]`, the end samples replicated.
fn upsample_row(src: &[u8], out: &mut [f32]) {
    let w = src.len();
    out[0] = src[0] as f32;
    out[2 * w - 1] = src[w - 1] as f32;
    for (k, pair) in src.windows(2).enumerate() {
        let (a, b) = (pair[0] as f32, pair[1] as f32);
        out[2 * k + 1] = a * 0.75 + b * 0.25;
        out[2 * k + 2] = a * 0.25 + b * 0.75;
    }
}

/// What an octave computes: its size, the half kernels of its stages (the first is the base
/// blur when `base_blur`), and the level that seeds the next octave.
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
}

/// A DoG extremum: layer, row, column.
pub(super) type Extremum = (usize, usize, usize);

/// The extrema of DoG layer `l` in row `r`, the layers `l - 1 ..= l + 1` given whole
/// (`dogs[i]` holds rows `first..` of layer `i`).
pub(super) fn extrema_in_row(
    plan: &OctavePlan<'_>,
    dogs: &[&[f32]],
    first: usize,
    l: usize,
    r: usize,
    found: &mut Vec<Extremum>,
    cols: &mut Vec<usize>,
) {
    let w = plan.w;
    let row = |layer: usize, rr: usize| &dogs[layer][(rr - first) * w..(rr - first + 1) * w];
    cols.clear();
    super::row_extrema(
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
        w - plan.border,
        plan.threshold,
        cols,
    );
    found.extend(cols.iter().map(|&c| (l, r, c)));
}

/// Whether row `r` of an octave is searched for extrema.
pub(super) fn searched_row(plan: &OctavePlan<'_>, r: usize) -> bool {
    plan.w > 2 * plan.border && r >= plan.border && r + plan.border < plan.h
}

/// One stage of the chain (see the module documentation).
struct Stage<'k> {
    half: &'k [f32],
    r: usize,
    /// The DoG layer this stage emits (`None` for the base blur).
    dog: Option<usize>,
    /// The level this stage emits.
    level: usize,
    /// Output rows `lo..hi` are emitted.
    hi: usize,
    next_out: usize,
    received: usize,
    /// Horizontal blurs of the input rows.
    hor: RowRing<f32>,
    /// The input rows themselves (for the difference).
    raw: Option<RowRing<f32>>,
    /// Output rows computed ahead (the vertical pass makes [`VROWS`] at once): rows
    /// `pending_lo..pending_lo + pending_n`, row by row.
    pending: Vec<f32>,
    pending_lo: usize,
    pending_n: usize,
}

impl Stage<'_> {
    /// Whether the next output row can be emitted now: it was computed ahead, or the input
    /// rows of a whole batch have arrived (of a single row at the end of the range).
    fn ready(&self, h: usize) -> bool {
        let t = self.next_out;
        if t >= self.hi {
            return false;
        }
        if (self.pending_lo..self.pending_lo + self.pending_n).contains(&t) {
            return true;
        }
        if t + VROWS <= self.hi {
            self.received >= (t + VROWS + self.r).min(h)
        } else {
            self.received >= (t + 1 + self.r).min(h)
        }
    }

    /// Computes the next output row (and the rest of its batch) unless it is pending.
    fn compute(&mut self, isa: Isa, w: usize, h: usize) {
        let t = self.next_out;
        if !(self.pending_lo..self.pending_lo + self.pending_n).contains(&t) {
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
            if count == VROWS {
                vblur_rows(isa, &taps, self.half, &mut self.pending, w);
            } else {
                vblur(isa, &taps, self.half, &mut self.pending[..w]);
            }
            self.pending_lo = t;
            self.pending_n = count;
        }
    }

    /// The next output row, once computed.
    fn next_row(&self, w: usize) -> &[f32] {
        let k = self.next_out - self.pending_lo;
        &self.pending[k * w..(k + 1) * w]
    }
}

/// The DoG rows a band writes: for each layer, rows `a..b` of the layer.
pub(super) struct BandOut<'o> {
    pub a: usize,
    pub b: usize,
    pub dogs: Vec<&'o mut [f32]>,
    /// Rows `a.div_ceil(2)..` of the next octave's base (`w / 2` samples each), when seeded.
    pub next: Option<&'o mut [f32]>,
}

/// Runs the chain of `plan` over the rows `out.a..out.b` of the octave (reading whatever rows
/// of the source those need), writes their DoG rows and next-octave base rows, and returns the
/// extrema of the rows `a + 1 .. b - 1` (found while their DoG rows are still in cache; the
/// first and last row of the band need a neighbour's rows).
pub(super) fn run_band(
    plan: &OctavePlan<'_>,
    src: &Source<'_>,
    isa: Isa,
    mut out: BandOut<'_>,
) -> Vec<Extremum> {
    let mut found = Vec::new();
    let mut cols = Vec::new();
    let (w, h) = (plan.w, plan.h);
    let n = plan.kernels.len();
    // Output ranges, from the last stage back: stage s needs rows lo - r_s .. hi + r_s of its
    // input (clamped to the image; reflection supplies the rest).
    let mut ranges = vec![(0usize, 0usize); n];
    let (mut lo, mut hi) = (out.a, out.b);
    for s in (0..n).rev() {
        ranges[s] = (lo, hi);
        let r = plan.kernels[s].len() - 1;
        lo = lo.saturating_sub(r);
        hi = (hi + r).min(h);
    }
    let (src_lo, src_hi) = (lo, hi);
    let mut stages: Vec<Stage<'_>> = plan
        .kernels
        .iter()
        .enumerate()
        .map(|(s, half)| {
            let r = half.len() - 1;
            let level = if plan.base_blur { s } else { s + 1 };
            let dog = (level > 0).then(|| level - 1);
            Stage {
                half,
                r,
                dog,
                level,
                hi: ranges[s].1,
                next_out: ranges[s].0,
                received: 0,
                hor: RowRing::new(2 * r + VROWS, w),
                raw: dog.map(|_| RowRing::new(r + VROWS + 1, w)),
                pending: vec![0f32; VROWS * w],
                pending_lo: 0,
                pending_n: 0,
            }
        })
        .collect();
    let mut pad = vec![0f32; w + 2 * plan.kernels.iter().map(|k| k.len() - 1).max().unwrap_or(0)];
    let mut scratch = [vec![0f32; w], vec![0f32; w], vec![0f32; w]];
    let push = |st: &mut Stage<'_>, y: usize, row: &[f32], pad: &mut [f32]| {
        if let Some(raw) = st.raw.as_mut() {
            raw.claim(y).copy_from_slice(row);
        }
        let pad = &mut pad[..w + 2 * st.r];
        fill_pad(row, 0, w, 0, w, st.r, pad);
        hblur(isa, pad, st.half, st.hor.claim(y));
        st.received = y + 1;
    };
    for y in src_lo..src_hi {
        {
            let row = src.row(y, w, h, &mut scratch);
            push(&mut stages[0], y, row, &mut pad);
        }
        // Emit one row at a time from the deepest stage that can, so that a stage consumes
        // each row before the one above it sends the next (its rings hold just its window).
        while let Some(s) = (0..n).rev().find(|&s| stages[s].ready(h)) {
            let (head, tail) = stages.split_at_mut(s + 1);
            let st = &mut head[s];
            let t = st.next_out;
            let (dog, level) = (st.dog, st.level);
            let own = (out.a..out.b).contains(&t);
            st.compute(isa, w, h);
            let st = &*st;
            let emitted = st.next_row(w);
            if let (Some(layer), true) = (dog, own) {
                let prev = st.raw.as_ref().expect("a DoG stage keeps its input").row(t);
                let d = &mut out.dogs[layer][(t - out.a) * w..(t - out.a + 1) * w];
                for ((d, &g), &p) in d.iter_mut().zip(emitted).zip(prev) {
                    *d = g - p;
                }
            }
            if own && Some(level) == plan.seed_level && t % 2 == 0 {
                if let Some(next) = out.next.as_deref_mut() {
                    let nw = w / 2;
                    let k = t / 2 - out.a.div_ceil(2);
                    if (k + 1) * nw <= next.len() {
                        let row = &mut next[k * nw..(k + 1) * nw];
                        for (d, s) in row.iter_mut().zip(emitted.iter().step_by(2)) {
                            *d = *s;
                        }
                    }
                }
            }
            if let Some(down) = tail.first_mut() {
                push(down, t, emitted, &mut pad);
            }
            head[s].next_out = t + 1;
            // D layer `dog` row t completes the neighbourhood of layer dog - 1, row t - 1.
            if let (Some(d), true) = (dog, own) {
                if d >= 2 && d - 1 <= plan.layers && t >= out.a + 2 && searched_row(plan, t - 1) {
                    let dogs: Vec<&[f32]> = out.dogs.iter().map(|d| &**d).collect();
                    extrema_in_row(plan, &dogs, out.a, d - 1, t - 1, &mut found, &mut cols);
                }
            }
        }
    }
    debug_assert!(stages.iter().all(|st| st.next_out == st.hi));
    found
}
