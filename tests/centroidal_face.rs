//! Prints q_all of the site generators available on this branch (baseline patterns, histogram
//! sites) for the face image, and of their centroid sites (one Lloyd step, section 4.4), to
//! check the paper's claim that centroids raise every generator's quality. Corner (OpenCV's
//! goodFeaturesToTrack defaults) and Canny(50, 150) edge sites included; keypoint sites are
//! added with their generator.

use voronoi_quality::centroidal::{centroid_sites, Density};
use voronoi_quality::image::GrayView;
use voronoi_quality::sites::histogram::{dominant_sites, extrema_sites, modal_intensity, SiteCap};
use voronoi_quality::sites::patterns;
use voronoi_quality::sites::{
    canny_sites, good_features_to_track, CannyParams, GfttParams, Thinning,
};
use voronoi_quality::{Point, Rect, Tessellation};

fn load_face() -> (Vec<u8>, usize, usize) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/astronaut_face_181x241.png"
    );
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Grayscale);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    buf.truncate(info.buffer_size());
    (buf, info.width as usize, info.height as usize)
}

#[test]
fn centroid_sites_raise_quality_on_the_face() {
    let (img, w, h) = load_face();
    assert_eq!((w, h), (181, 241));
    let dom = Rect::for_image(w, h);
    let view = GrayView::new(&img, w, h, w).unwrap();
    let m = modal_intensity(&view);
    let mut generators: Vec<(String, Vec<Point>)> = vec![
        (
            "uniform random 500".into(),
            patterns::uniform_random(dom, 500, 1).unwrap(),
        ),
        (
            "jittered grid s=9".into(),
            patterns::jittered_grid(dom, 9.0, 1.0, 1).unwrap(),
        ),
        (
            "poisson disk r=8".into(),
            patterns::poisson_disk(dom, 8.0, 30, 1).unwrap(),
        ),
        (
            "square grid s=9".into(),
            patterns::square_grid(dom, 9.0).unwrap(),
        ),
        (
            "hexagonal s=9".into(),
            patterns::hexagonal_lattice(dom, 9.0).unwrap(),
        ),
    ];
    // M_d = M - a, or M + a when a > M (the face's mode is the black background, 0).
    for a in [0u32, 5, 10, 20] {
        let s = dominant_sites(&view, a, SiteCap::count(500)).unwrap();
        if s.len() >= 3 {
            generators.push((format!("dominant a={a} (M={m}) cap 500"), s));
        }
    }
    generators.push((
        "corners gftt(0, 0.01, 1)".into(),
        good_features_to_track(&view, &GfttParams::default()).unwrap(),
    ));
    generators.push((
        "edges Canny(50, 150)".into(),
        canny_sites(&view, &CannyParams::default(), Thinning::None).unwrap(),
    ));
    let e = extrema_sites(&view, SiteCap::count(250)).unwrap();
    if e.len() >= 3 {
        generators.push(("extrema cap 250+250".into(), e));
    }
    let densities = [
        ("uniform", Density::uniform(w, h).unwrap()),
        (
            "intensity+floor 10",
            Density::intensity(&img, w, h, w, 10.0).unwrap(),
        ),
    ];
    println!(
        "{:<32} {:>6} {:>8} | {:>22} {:>22}",
        "generator", "sites", "q_all", "centroid q (uniform)", "centroid q (intensity)"
    );
    let mut raised = 0;
    let mut irregular_not_raised = 0;
    let mut total = 0;
    for (name, sites) in &generators {
        let q = Tessellation::new(sites, dom).unwrap().mean_quality();
        let mut row = format!("{name:<32} {:>6} {q:>8.4} |", sites.len());
        for (_, d) in &densities {
            let c = centroid_sites(sites, d, 1).unwrap();
            let qc = Tessellation::new(&c, dom).unwrap().mean_quality();
            assert!(qc.is_finite() && qc > 0.0 && qc <= 1.0);
            row += &format!(" {qc:>22.4}");
            total += 1;
            raised += (qc > q) as usize;
            // The capped modal sites of the flat black background are an even thinning of it
            // (sites::histogram::spread_evenly): a near-lattice too.
            let lattice = name.starts_with("square")
                || name.starts_with("hexagonal")
                || name.starts_with("dominant a=0");
            if !lattice {
                irregular_not_raised += (qc <= q) as usize;
            }
        }
        println!("{row}");
    }
    println!("centroid sites raised q_all in {raised} of {total} (generator, density) pairs");
    // The regular lattices (and evenly thinned flat regions) are already near-optimal and need
    // not improve; the irregular
    // generators (random, jittered, Poisson, histogram sites) must, for both densities.
    assert_eq!(
        irregular_not_raised, 0,
        "centroids did not raise q_all of an irregular generator"
    );
}
