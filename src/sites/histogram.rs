//! Histogram sites (section 4.5 of the paper): the pixels at the modal intensity `M`, at the
//! extreme intensities `M_1 = min I` and `M_2 = max I`, and at the displaced modal intensity
//! `M_d` (the paper's "dominant" sites).
//!
//! Images are [`GrayView`]s, like every other generator's input. A site is a pixel centre
//! `(column, row)` (the library's pixel convention, see [`crate::geometry`]).
//!
//! **The displacement rule.** The paper defines `M_d = M - a`. When `M - a < 0` (a dark modal
//! intensity, `a > M`), the displacement goes up instead: `M_d = M + a`. So the dominant sites
//! are never silently the modal ones (as they would be with `a` clamped to `M`). When `M + a`
//! is above 255 too, there is no displaced intensity and the generator gives no site
//! ([`displaced_modal_intensity`] returns `None`). `a = 0` gives the modal sites.
//!
//! **Caps.** Such pixel sets can be huge (a flat background), so every generator takes a
//! [`SiteCap`]. The cap keeps sites spread over the whole image, never the first pixels in
//! raster order: see [`SiteCap`] and [`spread_evenly`].

use crate::error::{Error, Result};
use crate::geometry::{Point, Rect};
use crate::image::GrayView;

/// A deterministic limit on the number of sites taken from a pixel set.
///
/// First, when `min_spacing > 0`, a candidate (in raster order) is kept only if no kept site
/// lies closer than `min_spacing` pixels (greedy). Then, when `max_count > 0` and more than
/// `max_count` remain, `max_count` of them are chosen by [`spread_evenly`]: an even thinning at
/// the largest spacing that keeps enough, then an even cut along a Hilbert curve, so every
/// region keeps its share of the sites (a blob of candidates becomes a near-regular sub-lattice,
/// not a few rows). The kept sites are returned in raster order.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SiteCap {
    /// At most this many sites (0: no limit).
    pub max_count: usize,
    /// Minimum distance between kept sites in pixels (0: no spacing rule).
    pub min_spacing: f64,
}

impl SiteCap {
    /// No limit.
    pub const fn none() -> Self {
        SiteCap {
            max_count: 0,
            min_spacing: 0.0,
        }
    }

    /// At most `n` sites, spread evenly.
    pub fn count(n: usize) -> Self {
        SiteCap {
            max_count: n,
            min_spacing: 0.0,
        }
    }

    /// Sites at least `d` pixels apart.
    pub fn spacing(d: f64) -> Self {
        SiteCap {
            max_count: 0,
            min_spacing: d,
        }
    }

    /// Checks the spacing: finite and `>= 0`.
    pub fn validate(&self) -> Result<()> {
        if !self.min_spacing.is_finite() || self.min_spacing < 0.0 {
            return Err(Error::invalid(format!(
                "site cap: min_spacing must be finite and >= 0, got {}",
                self.min_spacing
            )));
        }
        Ok(())
    }

    /// Applies the cap to candidates given in raster order, inside `domain`.
    fn apply(&self, candidates: Vec<Point>, domain: &Rect) -> Vec<Point> {
        let spaced = if self.min_spacing > 0.0 {
            let all: Vec<u32> = (0..candidates.len() as u32).collect();
            greedy_spacing(&candidates, &all, self.min_spacing, domain)
                .into_iter()
                .map(|i| candidates[i as usize])
                .collect()
        } else {
            candidates
        };
        spread_evenly(spaced, self.max_count, domain)
    }
}

/// At most `max_count` of `points` (all of them when `max_count` is 0 or not below their
/// number), spread evenly over the plane, in their input order.
///
/// Two stages, both deterministic:
/// 1. **Even thinning.** The points are thinned greedily in input order (raster order for pixel
///    sites) at a spacing `d`: a point is kept when no kept point is closer than `d`. A few
///    passes search the largest `d` that still keeps at least `max_count` points (starting
///    from `sqrt(n / max_count)`, the spacing of a square lattice over `n` pixels), so a dense
///    blob becomes a near-regular lattice of its own extent, and a curve a chain of sites about
///    `d` apart.
/// 2. **Exact count.** The survivors are ordered along a Hilbert curve over `domain` (the order
///    the tessellation numbers its cells in) and those of rank `floor(k * c / max_count)`,
///    `k = 0..max_count`, are kept: a Hilbert curve visits every quadrant, and every quadrant of
///    a quadrant, in one piece, so each region keeps its share.
///
/// Never the first points of the input: every region of the image keeps sites.
pub fn spread_evenly(points: Vec<Point>, max_count: usize, domain: &Rect) -> Vec<Point> {
    let n = points.len();
    let m = max_count;
    if m == 0 || n <= m {
        return points;
    }
    let kept = even_thinning(&points, m, domain);
    let c = kept.len();
    let pts: Vec<Point> = kept.iter().map(|&i| points[i as usize]).collect();
    let order = crate::tessellation::hilbert_order(&pts, domain, false);
    let mut keep: Vec<u32> = (0..m)
        .map(|k| kept[order[((k as u128 * c as u128) / m as u128) as usize] as usize])
        .collect();
    keep.sort_unstable();
    keep.into_iter().map(|i| points[i as usize]).collect()
}

/// Indices (increasing) of a greedy thinning of `points` that keeps at least `m` of them, with
/// the largest spacing a few passes find.
fn even_thinning(points: &[Point], m: usize, domain: &Rect) -> Vec<u32> {
    let n = points.len();
    // Bracket: spacing `lo` keeps >= m (0 keeps all), `hi` keeps < m. Every pass thins `base`,
    // the points kept at spacing `lo` (all at first): a pass at a larger spacing only needs
    // them, and the result still has every pair at least `d` apart.
    let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
    let mut base: Vec<u32> = (0..n as u32).collect();
    let mut prev: Option<(f64, usize)> = None;
    let mut d = (n as f64 / m as f64).sqrt();
    for _ in 0..10 {
        if !(d.is_finite() && d > 0.0) {
            break;
        }
        let kept = greedy_spacing(points, &base, d, domain);
        let c = kept.len();
        if c >= m {
            lo = d;
            base = kept;
            if c <= m + m / 10 {
                break;
            }
        } else {
            hi = d;
        }
        // Pixel distances are discrete (sqrt of integers): the count jumps, so stop once the
        // bracket is narrow.
        if lo > 0.0 && hi < lo * 1.05 {
            break;
        }
        // The count falls like d^-alpha (alpha = 2 for areas, 1 for curves): alpha from the last
        // two passes (secant in log-log), 2 at first; aim 2% above m; stay inside the bracket.
        let alpha = match prev {
            Some((pd, pc)) if pc != c && pd != d && c > 0 && pc > 0 => {
                ((pc as f64 / c as f64).ln() / (d / pd).ln()).clamp(0.5, 3.0)
            }
            _ => 2.0,
        };
        prev = Some((d, c));
        let target = m as f64 * 1.04;
        let mut next = d * ((c.max(1) as f64) / target).powf(1.0 / alpha);
        if !(next > lo && next < hi) {
            next = if hi.is_finite() && lo > 0.0 {
                (lo * hi).sqrt()
            } else if hi.is_finite() {
                hi * 0.7
            } else {
                lo * 1.3
            };
        }
        d = next;
    }
    base
}

/// Greedy thinning of `points[subset]` (increasing indices) in that order at spacing `d`, on a
/// grid of cells of side at least `d` (at most about 2^22 cells), as increasing indices.
fn greedy_spacing(points: &[Point], subset: &[u32], d: f64, domain: &Rect) -> Vec<u32> {
    const NONE: u32 = u32::MAX;
    let ext = domain.width().max(domain.height()).max(f64::MIN_POSITIVE);
    let cs = d.max(ext / 2048.0);
    let cols = ((domain.width() / cs).floor() as usize + 1).max(1);
    let rows = ((domain.height() / cs).floor() as usize + 1).max(1);
    let cell = |p: Point| {
        let cx = (((p.x - domain.x_min) / cs).max(0.0) as usize).min(cols - 1);
        let cy = (((p.y - domain.y_min) / cs).max(0.0) as usize).min(rows - 1);
        (cx, cy)
    };
    let mut head = vec![NONE; cols * rows];
    // Per kept point: the next in its cell's list, and its coordinates.
    let mut next: Vec<(u32, Point)> = Vec::new();
    let mut kept: Vec<u32> = Vec::new();
    let d2 = d * d;
    for &i in subset {
        let p = points[i as usize];
        let (cx, cy) = cell(p);
        let mut near = false;
        'search: for y in cy.saturating_sub(1)..=(cy + 1).min(rows - 1) {
            for x in cx.saturating_sub(1)..=(cx + 1).min(cols - 1) {
                let mut k = head[y * cols + x];
                while k != NONE {
                    let (nk, q) = next[k as usize];
                    if (q - p).norm2() < d2 {
                        near = true;
                        break 'search;
                    }
                    k = nk;
                }
            }
        }
        if !near {
            let slot = cy * cols + cx;
            next.push((head[slot], p));
            head[slot] = kept.len() as u32;
            kept.push(i);
        }
    }
    kept
}

/// The intensity histogram: `h[k]` = number of pixels of intensity `k`.
pub fn histogram(image: &GrayView<'_>) -> [u64; 256] {
    let mut h = [0u64; 256];
    for j in 0..image.height() {
        for &v in image.row(j) {
            h[v as usize] += 1;
        }
    }
    h
}

/// The modal intensity `M` (the most frequent one; ties go to the smallest intensity).
pub fn modal_intensity(image: &GrayView<'_>) -> u8 {
    mode_of(&histogram(image))
}

fn mode_of(h: &[u64; 256]) -> u8 {
    let mut best = 0;
    for k in 1..256 {
        if h[k] > h[best] {
            best = k;
        }
    }
    best as u8
}

/// The displaced modal intensity of the [module's rule](self): `M - a` when `a <= M`, else
/// `M + a` when that is at most 255, else `None`.
pub fn displaced_modal_intensity(m: u8, a: u32) -> Option<u8> {
    let m = m as u32;
    if a <= m {
        Some((m - a) as u8)
    } else {
        u8::try_from(m + a.min(256)).ok()
    }
}

/// Pixel centres whose intensity satisfies `pred`, in raster order.
fn pixels_where(image: &GrayView<'_>, pred: impl Fn(u8) -> bool) -> Vec<Point> {
    let mut out = Vec::new();
    for j in 0..image.height() {
        for (i, &v) in image.row(j).iter().enumerate() {
            if pred(v) {
                out.push(Point::new(i as f64, j as f64));
            }
        }
    }
    out
}

fn domain_of(image: &GrayView<'_>) -> Rect {
    Rect::for_image(image.width(), image.height())
}

/// Modal sites: the pixels at the modal intensity `M` ([`modal_intensity`]), capped.
///
/// Errors: a negative or non-finite spacing.
pub fn modal_sites(image: &GrayView<'_>, cap: SiteCap) -> Result<Vec<Point>> {
    dominant_sites(image, 0, cap)
}

/// Displaced-modal ("dominant") sites: the pixels at intensity `M_d` (`M - a`, or `M + a` when
/// `a > M`: the [module's rule](self)), capped. Empty when no pixel has intensity `M_d`, or when
/// `M + a > 255` too. `a = 0` gives the modal sites.
///
/// Errors: a bad cap.
pub fn dominant_sites(image: &GrayView<'_>, a: u32, cap: SiteCap) -> Result<Vec<Point>> {
    cap.validate()?;
    let m = modal_intensity(image);
    let Some(target) = displaced_modal_intensity(m, a) else {
        return Ok(Vec::new());
    };
    Ok(cap.apply(pixels_where(image, |v| v == target), &domain_of(image)))
}

/// Extrema sites: the pixels at the minimum intensity `M_1`, then those at the maximum `M_2`,
/// each group capped separately (so a unique extremum is never dropped by the cap of the other
/// group). A constant image has `M_1 = M_2` and gives one group.
///
/// Errors: a bad cap.
pub fn extrema_sites(image: &GrayView<'_>, cap: SiteCap) -> Result<Vec<Point>> {
    cap.validate()?;
    let h = histogram(image);
    let lo = (0..256).find(|&k| h[k] > 0).unwrap_or(0) as u8;
    let hi = (0..256).rev().find(|&k| h[k] > 0).unwrap_or(0) as u8;
    let domain = domain_of(image);
    let mut out = cap.apply(pixels_where(image, |v| v == lo), &domain);
    if hi != lo {
        out.extend(cap.apply(pixels_where(image, |v| v == hi), &domain));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 6 x 4 image with stride 8 (padding bytes 99 must be ignored).
    fn img() -> (Vec<u8>, usize, usize, usize) {
        let rows: [[u8; 6]; 4] = [
            [5, 5, 7, 9, 5, 1],
            [5, 3, 3, 5, 200, 5],
            [7, 7, 3, 5, 5, 1],
            [5, 9, 9, 3, 3, 200],
        ];
        let stride = 8;
        let mut d = vec![99u8; stride * 4];
        for (j, r) in rows.iter().enumerate() {
            d[j * stride..j * stride + 6].copy_from_slice(r);
        }
        (d, 6, 4, stride)
    }

    fn view(d: &[u8], w: usize, h: usize, s: usize) -> GrayView<'_> {
        GrayView::new(d, w, h, s).unwrap()
    }

    #[test]
    fn modal_extrema_and_dominant() {
        let (d, w, h, s) = img();
        let v = view(&d, w, h, s);
        let hist = histogram(&v);
        assert_eq!(hist.iter().sum::<u64>(), 24);
        assert_eq!(hist[99], 0);
        assert_eq!(modal_intensity(&v), 5);
        let m = modal_sites(&v, SiteCap::none()).unwrap();
        assert_eq!(m.len(), 9);
        assert_eq!(m[0], Point::new(0.0, 0.0));
        assert_eq!(m[3], Point::new(0.0, 1.0));
        assert_eq!(m[4], Point::new(3.0, 1.0));
        let e = extrema_sites(&v, SiteCap::none()).unwrap();
        assert_eq!(
            e,
            vec![
                Point::new(5.0, 0.0),
                Point::new(5.0, 2.0),
                Point::new(4.0, 1.0),
                Point::new(5.0, 3.0)
            ]
        );
        // M - 2 = 3: five pixels.
        let dm = dominant_sites(&v, 2, SiteCap::none()).unwrap();
        assert_eq!(dm.len(), 5);
        assert!(dm.iter().all(|p| d[p.y as usize * s + p.x as usize] == 3));
        // M - 1 = 4: no pixel.
        assert!(dominant_sites(&v, 1, SiteCap::none()).unwrap().is_empty());
        let dom = Rect::for_image(w, h);
        assert!(m.iter().chain(&e).chain(&dm).all(|&p| dom.contains(p)));
    }

    #[test]
    fn the_displacement_goes_up_when_m_minus_a_is_negative() {
        assert_eq!(displaced_modal_intensity(20, 10), Some(10));
        assert_eq!(displaced_modal_intensity(10, 10), Some(0));
        assert_eq!(displaced_modal_intensity(3, 10), Some(13));
        assert_eq!(displaced_modal_intensity(0, 255), Some(255));
        assert_eq!(displaced_modal_intensity(100, 200), None);
        assert_eq!(displaced_modal_intensity(1, u32::MAX), None);
        assert_eq!(displaced_modal_intensity(7, 0), Some(7));
        // M = 5; a = 6 > M gives M + a = 11: the pixels at 11, never the modal ones.
        let (mut d, w, h, s) = img();
        d[s + 1] = 11;
        d[3 * s + 4] = 11;
        let v = view(&d, w, h, s);
        assert_eq!(modal_intensity(&v), 5);
        let up = dominant_sites(&v, 6, SiteCap::none()).unwrap();
        assert_eq!(up, vec![Point::new(1.0, 1.0), Point::new(4.0, 3.0)]);
        assert!(dominant_sites(&v, 251, SiteCap::none()).unwrap().is_empty());
    }

    #[test]
    fn ties_go_to_the_smallest_intensity() {
        let d = [4u8, 4, 2, 2, 9];
        assert_eq!(modal_intensity(&view(&d, 5, 1, 5)), 2);
        // Constant image: one extrema group.
        let c = [7u8; 6];
        assert_eq!(
            extrema_sites(&view(&c, 3, 2, 3), SiteCap::none())
                .unwrap()
                .len(),
            6
        );
    }

    #[test]
    fn caps_are_deterministic_and_spread_over_the_image() {
        // 100 x 50 image, all pixels at the mode.
        let d = vec![0u8; 100 * 50];
        let v = view(&d, 100, 50, 100);
        let all = modal_sites(&v, SiteCap::none()).unwrap();
        assert_eq!(all.len(), 5000);
        let c = modal_sites(&v, SiteCap::count(500)).unwrap();
        assert_eq!(c.len(), 500);
        assert_eq!(c, modal_sites(&v, SiteCap::count(500)).unwrap());
        // Raster order is kept, and the sites are distinct.
        let idx: Vec<usize> = c
            .iter()
            .map(|p| p.y as usize * 100 + p.x as usize)
            .collect();
        assert!(idx.windows(2).all(|w| w[0] < w[1]));
        // Every 10 x 10 block keeps about its share (10 of 100 pixels): the cap covers the whole
        // image, not its top rows.
        for by in 0..5 {
            for bx in 0..10 {
                let n = c
                    .iter()
                    .filter(|p| (p.x as usize) / 10 == bx && (p.y as usize) / 10 == by)
                    .count();
                assert!((5..=16).contains(&n), "block ({bx}, {by}): {n}");
            }
        }
        // A blob is thinned to a near-regular set: no two sites closer than 3 pixels (a lattice
        // of 500 sites over 5000 pixels has spacing sqrt(10)), no rows of sites one pixel apart.
        let nn_min = c
            .iter()
            .map(|a| {
                c.iter()
                    .filter(|b| *b != a)
                    .map(|b| (*a - *b).norm2())
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(f64::INFINITY, f64::min);
        assert!(nn_min >= 9.0, "closest pair {}", nn_min.sqrt());
        let sp = modal_sites(&v, SiteCap::spacing(10.0)).unwrap();
        for (k, a) in sp.iter().enumerate() {
            for b in &sp[k + 1..] {
                assert!((*a - *b).norm2() >= 100.0);
            }
        }
        // Greedy thinning is maximal: every candidate pixel is within the spacing of a kept site.
        assert!(all
            .iter()
            .all(|p| sp.iter().any(|q| (*q - *p).norm2() < 100.0)));
        assert_eq!(sp[1], Point::new(10.0, 0.0));
        assert_eq!(sp, modal_sites(&v, SiteCap::spacing(10.0)).unwrap());
        let both = modal_sites(
            &v,
            SiteCap {
                max_count: 5,
                min_spacing: 10.0,
            },
        )
        .unwrap();
        assert_eq!(
            both,
            spread_evenly(sp.clone(), 5, &Rect::for_image(100, 50))
        );
        assert_eq!(both.len(), 5);
        // Each extrema group is capped separately: the unique maximum survives.
        let mut e = vec![0u8; 1000];
        e[999] = 255;
        let x = extrema_sites(&view(&e, 1000, 1, 1000), SiteCap::count(3)).unwrap();
        assert_eq!(x.len(), 4);
        assert_eq!(x[3], Point::new(999.0, 0.0));
    }

    #[test]
    fn spread_evenly_keeps_everything_under_the_cap() {
        let pts: Vec<Point> = (0..10).map(|k| Point::new(k as f64, 0.0)).collect();
        let dom = Rect::for_image(10, 1);
        assert_eq!(spread_evenly(pts.clone(), 0, &dom), pts);
        assert_eq!(spread_evenly(pts.clone(), 10, &dom), pts);
        assert_eq!(spread_evenly(pts.clone(), 5, &dom).len(), 5);
        assert!(spread_evenly(Vec::new(), 5, &dom).is_empty());
    }

    #[test]
    fn tiny_and_huge_spacings_stay_linear() {
        // A flat 600 x 600 image: a spacing far below a pixel keeps every pixel, and the grid
        // of the thinning stays small (it took a minute with a hash grid keyed by x / d).
        let d = vec![7u8; 600 * 600];
        let v = view(&d, 600, 600, 600);
        assert_eq!(
            modal_sites(&v, SiteCap::spacing(1e-300)).unwrap().len(),
            360_000
        );
        assert_eq!(modal_sites(&v, SiteCap::spacing(1e300)).unwrap().len(), 1);
        assert_eq!(
            modal_sites(&v, SiteCap::spacing(f64::MIN_POSITIVE))
                .unwrap()
                .len(),
            360_000
        );
    }

    #[test]
    fn bad_caps_give_clear_errors() {
        let (d, w, h, s) = img();
        let v = view(&d, w, h, s);
        assert!(modal_sites(&v, SiteCap::spacing(-1.0)).is_err());
        assert!(extrema_sites(&v, SiteCap::spacing(f64::NAN)).is_err());
        assert!(dominant_sites(&v, 1, SiteCap::spacing(f64::INFINITY)).is_err());
    }
}
