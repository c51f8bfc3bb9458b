//! The paper's experiment (section 6) as a controlled, recorded experiment: every chosen site
//! generator on an image, its Voronoi tessellation and quality summary, and the same for its
//! centroid sites after each chosen number of Lloyd steps, at every point of a parameter sweep.
//!
//! * [`generator`]: the generators ([`Generator`]) and how each makes its sites;
//! * [`params`]: every parameter of every generator and of the Lloyd steps, by dotted name
//!   ([`StudyParams`], [`PARAMS`]), with its default and range;
//! * [`sweep`]: grids of parameter points ([`Sweep`]);
//! * [`config`]: the whole configuration and its TOML study file ([`StudyConfig`]);
//! * [`run`]: the study of one image ([`study_config`], [`StudyRow`]);
//! * [`stats`]: the answer across images: means with confidence intervals, ranks, the paper's
//!   ordering ([`Aggregate`]).
//!
//! The defaults: `corner` is `goodFeaturesToTrack` with OpenCV's defaults; `harris` the 3x3
//! maxima of the Harris response (block 2, aperture 3, k 0.04) above 0.01 of the maximum;
//! `edge` Canny (50, 150), at most 4000 pixels spread evenly over the image; `keypoint` DoG
//! keypoints as OpenCV's SIFT; `dominant` the pixels at `M - a` with `a = 10` (`M + a` when
//! `M < a`: never silently the modal pixels), at most 2000 spread evenly; `modal` and `extrema`
//! likewise; `random`, `grid`, `hex`, `poisson` about 500 sites. Centroid sites: one Lloyd step
//! with the density `rho = max(I, 1)`. [`params_markdown`] gives the full table.

pub mod config;
pub mod generator;
pub mod params;
pub mod run;
pub mod stats;
pub mod sweep;

pub use config::{params_markdown, StudyConfig};
pub use generator::{parse_generators, Generator};
pub use params::{param, ParamKey, ParamKind, ParamValue, StudyParams, PARAMS};
pub use run::{
    study, study_config, study_of_sites, study_tessellations, StudyRow, StudyTessellation, BINS,
};
pub use stats::Aggregate;
pub use sweep::{Sweep, SweepAxis};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Rect;
    use crate::image::GrayImage;
    use crate::sites::{self, GfttParams};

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
