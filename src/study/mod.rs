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
    failed_rows, study, study_config, study_of_sites, study_tessellations, StudyRow,
    StudyTessellation, BINS,
};
pub use stats::Aggregate;
pub use sweep::{Sweep, SweepAxis};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::centroidal::{centroid_sites, energy, Density};
    use crate::geometry::Point;
    use crate::geometry::Rect;
    use crate::image::GrayImage;
    use crate::sites::{self, GfttParams};
    use crate::tessellation::Tessellation;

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
            assert_eq!(t.summary(10).unwrap().histogram, st.row.histogram);
            assert!((t.mean_quality() - st.row.q_all).abs() < 1e-12);
            assert_eq!(t.domain(), Rect::for_image(181, 241));
        }
        // Deterministic: the same summaries as study().
        let strip = |r: &StudyRow| (r.sites, r.cells, r.q_all, r.histogram.clone());
        for (st, r) in full.iter().zip(&rows) {
            assert_eq!(strip(&st.row), strip(r));
        }
    }

    fn face() -> GrayImage {
        GrayImage::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/astronaut_face_181x241.png"
        ))
        .unwrap()
    }

    /// The summary of a row, without timings.
    fn key(r: &StudyRow) -> String {
        format!(
            "{} {} {} {} {} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?}",
            r.generator,
            r.centroidal_steps,
            r.sites,
            r.cells,
            r.q_all,
            r.interior_q_all,
            r.min,
            r.max,
            r.histogram,
            r.energy,
            r.energy_steps,
            r.note,
            r.error
        )
    }

    #[test]
    fn a_sweep_gives_the_rows_of_separate_runs() {
        let img = face();
        let mut c = StudyConfig {
            generators: vec![Generator::Corner, Generator::Edge, Generator::Dominant],
            ..StudyConfig::default()
        };
        c.sweep.add("corner.min_distance", "1,10").unwrap();
        c.sweep.add("lloyd.floor", "1,50").unwrap();
        let rows = study_config(&img.view(), &c).unwrap();
        // 3 generators x 4 points x (plain + 1 Lloyd count).
        assert_eq!(rows.len(), 3 * 4 * 2);
        for p in 0..4 {
            let mut single = c.clone();
            single.sweep = Sweep::default();
            single.params = c.sweep.apply(&c.params, p).unwrap();
            let alone = study_config(&img.view(), &single).unwrap();
            let mine: Vec<&StudyTessellation> =
                rows.iter().filter(|st| st.row.point == p).collect();
            assert_eq!(mine.len(), alone.len());
            for (a, b) in mine.iter().zip(&alone) {
                assert_eq!(key(&a.row), key(&b.row), "point {p}");
                assert_eq!(a.row.swept, c.sweep.point(p));
            }
        }
        // The corner sites change with min_distance; the edge rows do not.
        let q = |g: Generator, p: usize| {
            rows.iter()
                .find(|st| st.row.generator == g && st.row.point == p)
                .unwrap()
                .row
                .sites
        };
        assert!(q(Generator::Corner, 0) > q(Generator::Corner, 2));
        assert_eq!(q(Generator::Edge, 0), q(Generator::Edge, 2));
    }

    #[test]
    fn lloyd_counts_come_from_one_run_with_their_energies() {
        let img = face();
        let mut c = StudyConfig {
            generators: vec![Generator::Keypoint],
            ..StudyConfig::default()
        };
        c.params.lloyd.steps = vec![3, 0, 1, 3, 5];
        let rows = study_config(&img.view(), &c).unwrap();
        let steps: Vec<usize> = rows.iter().map(|st| st.row.centroidal_steps).collect();
        assert_eq!(steps, [0, 1, 3, 5]);
        let sites = Generator::Keypoint.sites(&img.view()).unwrap();
        let g = img.view().to_image();
        let d = Density::intensity(g.as_bytes(), 181, 241, 181, 1.0).unwrap();
        for st in &rows[1..] {
            let k = st.row.centroidal_steps;
            // The same sites as a separate run of k steps.
            let alone = centroid_sites(&sites, &d, k).unwrap();
            let t = Tessellation::new(&alone, Rect::for_image(181, 241)).unwrap();
            assert_eq!(t.mean_quality(), st.row.q_all, "k = {k}");
            assert_eq!(st.row.energy_steps.len(), k);
            assert_eq!(*st.row.energy_steps.last().unwrap(), st.row.energy);
            assert!((energy(&t, &d).unwrap() - st.row.energy).abs() <= 1e-9 * st.row.energy);
        }
        // Lloyd never raises the energy.
        let mut e = vec![rows[0].row.energy];
        e.extend(rows[3].row.energy_steps.iter().copied());
        assert!(e.windows(2).all(|w| w[1] <= w[0] * (1.0 + 1e-12)), "{e:?}");
        assert_eq!(rows[2].row.energy_steps[..], rows[3].row.energy_steps[..3]);
    }

    #[test]
    fn failing_and_empty_generators_give_rows_not_errors() {
        // 10 x 10: too small for the keypoints (14 x 14); flat: no corner, no edge.
        let img = GrayImage::filled(10, 10, 40).unwrap();
        let c = StudyConfig {
            generators: vec![Generator::Keypoint, Generator::Corner, Generator::Grid],
            ..StudyConfig::default()
        };
        let rows = study_config(&img.view(), &c).unwrap();
        assert_eq!(rows.len(), 6);
        let kp = &rows[0].row;
        assert!(
            kp.error.as_ref().unwrap().message().contains("too small"),
            "{kp:?}"
        );
        assert!(rows[1].row.error.is_some());
        let corner = &rows[2].row;
        assert!(corner.error.is_none());
        assert_eq!(corner.sites, 0);
        assert!(
            corner.note.as_ref().unwrap().contains("no site"),
            "{corner:?}"
        );
        assert!(rows[3].row.note.is_some() && rows[3].row.sites == 0);
        assert!(rows[4].row.q_all > 0.9 && rows[5].row.error.is_none());
        // The old entry point fails with the first error.
        assert!(study(&img.view(), &[Generator::Keypoint], 1).is_err());
    }

    #[test]
    fn dominant_is_never_silently_modal() {
        // A dark background (M = 0): M - 10 < 0, so the sites are at M + 10.
        let mut px = vec![0u8; 64 * 64];
        for (k, p) in px.iter_mut().enumerate() {
            if k % 7 == 0 {
                *p = 10;
            }
        }
        let img = GrayImage::from_vec(px.clone(), 64, 64).unwrap();
        let c = StudyConfig {
            generators: vec![Generator::Dominant, Generator::Modal],
            ..StudyConfig::default()
        };
        let rows = study_config(&img.view(), &c).unwrap();
        let (dom, modal) = (&rows[0].row, &rows[2].row);
        assert_ne!(dom.sites, modal.sites);
        assert_eq!(dom.sites, px.iter().filter(|&&v| v == 10).count().min(2000));
        assert!(dom.note.as_ref().unwrap().contains("M + a = 10"), "{dom:?}");
    }

    #[test]
    fn given_sites_are_studied_with_or_without_an_image() {
        let img = face();
        let sites: Vec<Point> = (0..50)
            .map(|k| Point::new((k * 37 % 181) as f64, (k * 53 % 241) as f64))
            .collect();
        let mut c = StudyConfig::default();
        c.params.lloyd.steps = vec![2];
        let rows = study_of_sites(&sites, Some(&img.view()), (181, 241), &c).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].row.generator, Generator::Given);
        assert_eq!(rows[0].row.sites, 50);
        let t = Tessellation::new(&sites, Rect::for_image(181, 241)).unwrap();
        assert_eq!(rows[0].row.q_all, t.mean_quality());
        let plain = study_of_sites(&sites, None, (181, 241), &c).unwrap();
        assert_eq!(plain[0].row.q_all, rows[0].row.q_all);
        assert!(plain[1].row.note.as_ref().unwrap().contains("uniform"));
        assert_ne!(plain[1].row.q_all, rows[1].row.q_all);
        assert!(study_of_sites(&sites, Some(&img.view()), (180, 241), &c).is_err());
    }
}
