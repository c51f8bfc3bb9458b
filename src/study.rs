//! The paper's experiment (section 6) as one call: every chosen site generator on an image, its
//! Voronoi tessellation and quality summary, and the same for its centroid sites.
//!
//! The generators and their parameters ([`Generator`]):
//! * `corner`: `goodFeaturesToTrack` with OpenCV's defaults ([`GfttParams::default`]);
//! * `harris`: 3x3 maxima of the Harris response (block 2, aperture 3, k 0.04) above 0.01 max;
//! * `edge`: Canny (50, 150), thinned to at most 4000 pixels spread evenly;
//! * `keypoint`: DoG keypoints as OpenCV's SIFT ([`SiftParams::default`]);
//! * `dominant`: pixels at `M - a`, `a = 10` when the modal intensity `M >= 10`, else 0, at most
//!   2000; `modal`: pixels at `M`, at most 2000; `extrema`: pixels at the minimum and maximum
//!   intensity, at most 2000 of each;
//! * `random`: 500 uniform sites, seed 1; `grid` and `hex`: square and hexagonal lattices with
//!   the spacing that gives about 500 sites; `poisson`: Poisson-disk sites (30 attempts, seed 1)
//!   with a radius that gives roughly 500.
//!
//! Centroid sites are `steps` Lloyd iterations ([`centroid_sites`]) with the density
//! `rho = max(I, 1)` (the image intensity).

use crate::centroidal::{centroid_sites, Density};
use crate::error::{Error, Result};
use crate::geometry::{Point, Rect};
use crate::image::GrayView;
use crate::sites::histogram::{self, SiteCap};
use crate::sites::{self, patterns, CannyParams, GfttParams, SiftParams, Thinning};
use crate::tessellation::Tessellation;
use rayon::prelude::*;
use std::time::Instant;

/// Number of histogram bins of the study's summaries.
const BINS: usize = 10;
/// Target site count of the baseline patterns.
const PATTERN_SITES: usize = 500;
/// Most edge sites kept.
const MAX_EDGE_SITES: usize = 4000;
/// Most histogram sites kept (per group for extrema).
const MAX_HISTOGRAM_SITES: usize = 2000;

/// A histogram site generator on a contiguous buffer `(data, width, height, stride)`.
type HistogramFn<'a> = dyn Fn(&[u8], usize, usize, usize) -> Result<Vec<Point>> + 'a;

/// A site generator of the study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Generator {
    /// `goodFeaturesToTrack` corners.
    Corner,
    /// Harris response maxima.
    Harris,
    /// Canny edge pixels.
    Edge,
    /// DoG (SIFT) keypoints.
    Keypoint,
    /// Displaced-modal intensity pixels.
    Dominant,
    /// Modal intensity pixels.
    Modal,
    /// Minimum and maximum intensity pixels.
    Extrema,
    /// Uniform random sites.
    Random,
    /// Square grid.
    Grid,
    /// Hexagonal lattice.
    Hex,
    /// Poisson-disk sites.
    Poisson,
}

impl Generator {
    /// Every generator, in the order of the documentation.
    pub const ALL: [Generator; 11] = [
        Generator::Corner,
        Generator::Harris,
        Generator::Edge,
        Generator::Keypoint,
        Generator::Dominant,
        Generator::Modal,
        Generator::Extrema,
        Generator::Random,
        Generator::Grid,
        Generator::Hex,
        Generator::Poisson,
    ];

    /// The paper's four generators: corner, edge, dominant, keypoint.
    pub const PAPER: [Generator; 4] = [
        Generator::Corner,
        Generator::Edge,
        Generator::Dominant,
        Generator::Keypoint,
    ];

    /// The lower-case name (`corner`, `harris`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Generator::Corner => "corner",
            Generator::Harris => "harris",
            Generator::Edge => "edge",
            Generator::Keypoint => "keypoint",
            Generator::Dominant => "dominant",
            Generator::Modal => "modal",
            Generator::Extrema => "extrema",
            Generator::Random => "random",
            Generator::Grid => "grid",
            Generator::Hex => "hex",
            Generator::Poisson => "poisson",
        }
    }

    /// The sites of this generator on `image`, with the study's parameters.
    pub fn sites(self, image: &GrayView<'_>) -> Result<Vec<Point>> {
        let (w, h) = (image.width(), image.height());
        let domain = Rect::for_image(w, h);
        let area = (w * h) as f64;
        let hist = |f: &HistogramFn<'_>| {
            let img = image.to_image();
            f(img.as_bytes(), w, h, w)
        };
        let cap = SiteCap::count(MAX_HISTOGRAM_SITES);
        match self {
            Generator::Corner => sites::good_features_to_track(image, &GfttParams::default()),
            Generator::Harris => {
                let map = sites::corner_harris(image, 2, 3, 0.04)?;
                Ok(sites::response_maxima(&map, 0.01)
                    .into_iter()
                    .map(|(x, y)| Point::new(x as f64, y as f64))
                    .collect())
            }
            Generator::Edge => sites::canny_sites(
                image,
                &CannyParams {
                    low: 50.0,
                    high: 150.0,
                    ..CannyParams::default()
                },
                Thinning::AtMost(MAX_EDGE_SITES),
            ),
            Generator::Keypoint => sites::keypoint_sites(image, &SiftParams::default()),
            Generator::Dominant => hist(&|d, w, h, s| {
                let m = histogram::modal_intensity(d, w, h, s)?;
                let a = if m >= 10 { 10 } else { 0 };
                histogram::dominant_sites(d, w, h, s, a, cap)
            }),
            Generator::Modal => hist(&|d, w, h, s| histogram::modal_sites(d, w, h, s, cap)),
            Generator::Extrema => hist(&|d, w, h, s| histogram::extrema_sites(d, w, h, s, cap)),
            Generator::Random => patterns::uniform_random(domain, PATTERN_SITES, 1),
            Generator::Grid => patterns::square_grid(domain, (area / PATTERN_SITES as f64).sqrt()),
            Generator::Hex => patterns::hexagonal_lattice(
                domain,
                (2.0 * area / (3f64.sqrt() * PATTERN_SITES as f64)).sqrt(),
            ),
            Generator::Poisson => {
                patterns::poisson_disk(domain, (0.7 * area / PATTERN_SITES as f64).sqrt(), 30, 1)
            }
        }
    }
}

impl std::fmt::Display for Generator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Generator {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let t = s.trim().to_ascii_lowercase();
        Generator::ALL
            .into_iter()
            .find(|g| g.name() == t)
            .ok_or_else(|| {
                let names: Vec<&str> = Generator::ALL.iter().map(|g| g.name()).collect();
                Error::invalid(format!(
                    "unknown generator `{s}` (expected one of {})",
                    names.join(", ")
                ))
            })
    }
}

/// One tessellation of the study: a generator's sites (`centroidal_steps == 0`) or its centroid
/// sites after `centroidal_steps` Lloyd iterations.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyRow {
    /// Name of the image ([`study`] leaves it empty; callers fill it in).
    pub image: String,
    /// The generator.
    pub generator: Generator,
    /// 0 for the generator's own sites, else the number of Lloyd steps.
    pub centroidal_steps: usize,
    /// Number of sites the generator (or the Lloyd steps) gave.
    pub sites: usize,
    /// Number of cells of the tessellation (the histogram counts them).
    pub cells: usize,
    /// `q_all`: mean cell quality. NaN when the generator gave no site.
    pub q_all: f64,
    /// Mean quality of the cells not touching the image border (NaN when there is none).
    pub interior_q_all: f64,
    /// Smallest cell quality.
    pub min: f64,
    /// Largest cell quality.
    pub max: f64,
    /// Standard deviation of the cell qualities.
    pub std_dev: f64,
    /// Histogram of the cell qualities over [0, 1], 10 bins.
    pub histogram: Vec<u64>,
    /// Seconds spent computing the sites (the generator, or the Lloyd steps).
    pub sites_seconds: f64,
    /// Seconds spent on the tessellation and its summary.
    pub tessellation_seconds: f64,
}

/// A [`StudyRow`] with the tessellation it summarises, for callers that need the cells (per-cell
/// tables, pictures: [`crate::render`]).
#[derive(Debug, Clone)]
pub struct StudyTessellation {
    /// The summary row.
    pub row: StudyRow,
    /// The tessellation of the row's sites; `None` when the generator gave no site.
    pub tessellation: Option<Tessellation>,
}

fn row(
    generator: Generator,
    centroidal_steps: usize,
    sites: &[Point],
    domain: Rect,
    sites_seconds: f64,
) -> Result<StudyTessellation> {
    let t = Instant::now();
    let mut r = StudyRow {
        image: String::new(),
        generator,
        centroidal_steps,
        sites: sites.len(),
        cells: 0,
        q_all: f64::NAN,
        interior_q_all: f64::NAN,
        min: f64::NAN,
        max: f64::NAN,
        std_dev: f64::NAN,
        histogram: vec![0; BINS],
        sites_seconds,
        tessellation_seconds: 0.0,
    };
    let mut tessellation = None;
    if !sites.is_empty() {
        let tess = Tessellation::new(sites, domain)?;
        let s = tess.summary(BINS);
        r.cells = tess.cell_count();
        r.q_all = s.mean;
        r.interior_q_all = if s.interior_count > 0 {
            s.interior_mean
        } else {
            f64::NAN
        };
        r.min = s.min;
        r.max = s.max;
        r.std_dev = s.std_dev;
        r.histogram = s.histogram;
        tessellation = Some(tess);
    }
    r.tessellation_seconds = t.elapsed().as_secs_f64();
    Ok(StudyTessellation {
        row: r,
        tessellation,
    })
}

/// Runs each generator on `image`, tessellates its sites and, when `centroidal_steps > 0`, its
/// centroid sites (density `max(I, 1)`), and returns the summaries: for each generator in
/// order, the row of its sites, then the row of its centroid sites. The generators run in
/// parallel (rayon). A generator that gives no site yields a row with 0 sites and NaN figures.
pub fn study(
    image: &GrayView<'_>,
    generators: &[Generator],
    centroidal_steps: usize,
) -> Result<Vec<StudyRow>> {
    Ok(study_tessellations(image, generators, centroidal_steps)?
        .into_iter()
        .map(|t| t.row)
        .collect())
}

/// [`study`] keeping each row's tessellation: the same rows in the same order.
pub fn study_tessellations(
    image: &GrayView<'_>,
    generators: &[Generator],
    centroidal_steps: usize,
) -> Result<Vec<StudyTessellation>> {
    let (w, h) = (image.width(), image.height());
    let domain = Rect::for_image(w, h);
    let density = if centroidal_steps > 0 {
        let img = image.to_image();
        Some(Density::intensity(img.as_bytes(), w, h, w, 1.0)?)
    } else {
        None
    };
    let per: Vec<Result<Vec<StudyTessellation>>> = generators
        .par_iter()
        .map(|&g| {
            let t = Instant::now();
            let sites = g.sites(image)?;
            let mut rows = vec![row(g, 0, &sites, domain, t.elapsed().as_secs_f64())?];
            if let Some(d) = &density {
                if !sites.is_empty() {
                    let t = Instant::now();
                    let c = centroid_sites(&sites, d, centroidal_steps)?;
                    rows.push(row(
                        g,
                        centroidal_steps,
                        &c,
                        domain,
                        t.elapsed().as_secs_f64(),
                    )?);
                } else {
                    rows.push(row(g, centroidal_steps, &[], domain, 0.0)?);
                }
            }
            Ok(rows)
        })
        .collect();
    let mut out = Vec::new();
    for r in per {
        out.extend(r?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::GrayImage;

    #[test]
    fn names_round_trip() {
        for g in Generator::ALL {
            assert_eq!(g.name().parse::<Generator>().unwrap(), g);
        }
        assert!("Corner".parse::<Generator>().is_ok());
        assert!("nope".parse::<Generator>().is_err());
    }

    #[test]
    fn study_of_the_face_covers_every_generator() {
        let img = GrayImage::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/astronaut_face_181x241.png"
        ))
        .unwrap();
        let rows = study(&img.view(), &Generator::ALL, 1).unwrap();
        assert_eq!(rows.len(), 2 * Generator::ALL.len());
        for (k, r) in rows.iter().enumerate() {
            assert_eq!(r.generator, Generator::ALL[k / 2]);
            assert_eq!(r.centroidal_steps, k % 2);
            assert!(r.sites > 0, "{r:?}");
            assert!(r.q_all > 0.0 && r.q_all <= 1.0, "{r:?}");
            assert!(r.min <= r.q_all && r.q_all <= r.max, "{r:?}");
            assert_eq!(r.histogram.iter().sum::<u64>() as usize, r.cells, "{r:?}");
            assert!(r.cells <= r.sites, "{r:?}");
        }
        let hex = &rows[2 * 9];
        assert!((400..=600).contains(&hex.sites), "{hex:?}");
        let grid = &rows[2 * 8];
        assert!((400..=600).contains(&grid.sites), "{grid:?}");
        // The corner sites are goodFeaturesToTrack's with the default parameters.
        let corners = sites::good_features_to_track(&img.view(), &GfttParams::default()).unwrap();
        assert_eq!(rows[0].sites, corners.len());
    }

    #[test]
    fn tessellations_match_their_rows() {
        let img = GrayImage::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/astronaut_face_181x241.png"
        ))
        .unwrap();
        let gens = [Generator::Corner, Generator::Hex];
        let rows = study(&img.view(), &gens, 1).unwrap();
        let full = study_tessellations(&img.view(), &gens, 1).unwrap();
        assert_eq!(full.len(), rows.len());
        for (st, r) in full.iter().zip(&rows) {
            assert_eq!(
                (st.row.generator, st.row.centroidal_steps),
                (r.generator, r.centroidal_steps)
            );
            let t = st.tessellation.as_ref().unwrap();
            assert_eq!(t.cell_count(), st.row.cells);
            assert_eq!(t.input_count(), st.row.sites);
            assert_eq!(t.summary(10).histogram, st.row.histogram);
            assert!((t.mean_quality() - st.row.q_all).abs() < 1e-12);
            assert_eq!(t.domain(), Rect::for_image(181, 241));
        }
        // Deterministic: the same summaries as study().
        let strip = |r: &StudyRow| (r.sites, r.cells, r.q_all, r.histogram.clone());
        for (st, r) in full.iter().zip(&rows) {
            assert_eq!(strip(&st.row), strip(r));
        }
    }
}
