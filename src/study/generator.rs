//! The study's site generators and how each computes its sites from its parameters.

use super::params::StudyParams;
use crate::error::{Error, Result};
use crate::geometry::{Point, Rect};
use crate::image::GrayView;
use crate::sites::histogram::{self, spread_evenly};
use crate::sites::{self, patterns};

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
    /// Sites the caller gave (`vq study --sites`, [`crate::study::study_of_sites`]): not a
    /// generator of the image, so not in [`Generator::ALL`] and not parsed by name.
    Given,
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

    /// The lower-case name (`corner`, `harris`, ...), also the section of its parameters.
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
            Generator::Given => "sites",
        }
    }

    /// The sites of this generator on `image` with the default parameters.
    pub fn sites(self, image: &GrayView<'_>) -> Result<Vec<Point>> {
        self.sites_with(image, &StudyParams::default())
    }

    /// The sites of this generator on `image` with its section of `params`.
    pub fn sites_with(self, image: &GrayView<'_>, params: &StudyParams) -> Result<Vec<Point>> {
        let (w, h) = (image.width(), image.height());
        let domain = Rect::for_image(w, h);
        let area = (w as f64) * (h as f64);
        let p = params;
        match self {
            Generator::Corner => sites::good_features_to_track(image, &p.corner),
            Generator::Harris => {
                let q = p.harris.quality_level;
                if !(q > 0.0 && q <= 1.0) {
                    return Err(Error::invalid(format!(
                        "harris.quality_level is {q}, must be in (0, 1]"
                    )));
                }
                let map = sites::corner_harris(
                    image,
                    p.harris.block_size,
                    p.harris.aperture_size,
                    p.harris.k,
                )?;
                Ok(sites::response_maxima(&map, q)
                    .into_iter()
                    .map(|(x, y)| Point::new(x as f64, y as f64))
                    .collect())
            }
            Generator::Edge => {
                let all = sites::canny_sites(image, &p.edge.canny, sites::Thinning::None)?;
                Ok(spread_evenly(all, p.edge.max_sites, &domain))
            }
            Generator::Keypoint => sites::keypoint_sites(image, &p.keypoint),
            Generator::Dominant => histogram::dominant_sites(image, p.dominant.a, p.dominant.cap),
            Generator::Modal => histogram::modal_sites(image, p.modal.cap),
            Generator::Extrema => histogram::extrema_sites(image, p.extrema.cap),
            Generator::Random => patterns::uniform_random(domain, p.random.count, p.random.seed),
            Generator::Grid => {
                patterns::square_grid(domain, (area / p.grid.count.max(1) as f64).sqrt())
            }
            Generator::Hex => patterns::hexagonal_lattice(
                domain,
                (2.0 * area / (3f64.sqrt() * p.hex.count.max(1) as f64)).sqrt(),
            ),
            Generator::Given => Err(Error::invalid(
                "the `sites` rows tessellate the caller's sites: there is nothing to generate",
            )),
            Generator::Poisson => patterns::poisson_disk(
                domain,
                (0.7 * area / p.poisson.count.max(1) as f64).sqrt(),
                p.poisson.attempts,
                p.poisson.seed,
            ),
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

/// Parses a list of generator names (`all` expands to every generator); repeats are dropped,
/// the first occurrence kept. Errors: an unknown name (listing the valid ones), an empty list.
pub fn parse_generators<S: AsRef<str>>(names: &[S]) -> Result<Vec<Generator>> {
    let mut out: Vec<Generator> = Vec::new();
    for n in names {
        let n = n.as_ref();
        if n.trim().eq_ignore_ascii_case("all") {
            out.extend(Generator::ALL);
            continue;
        }
        out.push(n.parse()?);
    }
    let mut seen = std::collections::HashSet::new();
    out.retain(|g| seen.insert(*g));
    if out.is_empty() {
        return Err(Error::invalid("no generator chosen"));
    }
    Ok(out)
}
