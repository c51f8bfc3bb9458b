//! The tessellation quality q_all of each site generator's sites on the paper-sized face image,
//! printed beside the reference figures (measured with OpenCV + CGAL). The C++ test
//! `c_tests/test_opencv_corners_edges.cpp` checks that the sites themselves equal OpenCV 4.6's.

use voronoi_quality::image::GrayImage;
use voronoi_quality::sites::{self, CannyParams, GfttParams, Thinning};
use voronoi_quality::{Point, Rect, Tessellation};

fn q_all(sites: &[Point], w: usize, h: usize) -> f64 {
    Tessellation::new(sites, Rect::for_image(w, h))
        .unwrap()
        .summary(10)
        .unwrap()
        .mean
}

#[test]
fn face_sites_and_q_all() {
    let img = GrayImage::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/astronaut_face_181x241.png"
    ))
    .unwrap();
    let (w, h) = (img.width(), img.height());
    let v = img.view();

    let corners = sites::good_features_to_track(&v, &GfttParams::default()).unwrap();
    let q1 = q_all(&corners, w, h);
    println!(
        "goodFeaturesToTrack(0, 0.01, 1): {} corners, q_all {q1:.6} (reference: 727 corners, q_all 0.614152)",
        corners.len()
    );

    for (bs, ks) in [(2, 3), (3, 3)] {
        let map = sites::corner_harris(&v, bs, ks, 0.04).unwrap();
        let px = sites::response_maxima(&map, 0.01);
        let pts: Vec<Point> = px
            .iter()
            .map(|&(x, y)| Point::new(x as f64, y as f64))
            .collect();
        let q = q_all(&pts, w, h);
        println!(
            "Harris(block {bs}, ksize {ks}, k 0.04) 3x3 maxima > 0.01 max: {} sites, q_all {q:.6} (reference: 180 sites, q_all 0.534769)",
            pts.len()
        );
        assert!(!pts.is_empty() && q > 0.0 && q < 1.0);
    }

    let edges = sites::canny_sites(&v, &CannyParams::default(), Thinning::None).unwrap();
    let q3 = q_all(&edges, w, h);
    println!(
        "Canny(50, 150): {} edge pixels, q_all {q3:.6} (reference: 6606 edge pixels, q_all 0.607255)",
        edges.len()
    );
    let thin = sites::canny_sites(&v, &CannyParams::default(), Thinning::AtMost(700)).unwrap();
    println!(
        "Canny(50, 150) thinned to at most 700: {} sites, q_all {:.6}",
        thin.len(),
        q_all(&thin, w, h)
    );

    // Sanity: every generator gives many sites and a q_all strictly inside (0, 1).
    for (n, q) in [(corners.len(), q1), (edges.len(), q3)] {
        assert!(n > 100, "{n}");
        assert!(q > 0.3 && q < 1.0, "{q}");
    }
    assert_eq!(thin.len(), 700);
}
