//! Site generators: the points of an image that seed its Voronoi tessellation.
//!
//! * [`corners`]: Harris and minimum-eigenvalue corner responses and `goodFeaturesToTrack`
//!   corner sites, as OpenCV computes them;
//! * [`canny`](mod@canny): Canny edge maps and edge-pixel sites, as OpenCV computes them;
//! * [`keypoints`]: DoG scale-space keypoints (Lowe's detector) and their sites, as OpenCV's
//!   SIFT detects them;
//! * [`histogram`]: modal, extrema and displaced-modal ("dominant") sites;
//! * [`patterns`]: baseline patterns (random, grids, hexagonal, jittered, Poisson disk).
//!
//! Sites are pixel centres in the library's convention (pixel `(i, j)` is the point `(i, j)`).
//! The generators split their work into row bands over [`num_threads`] threads.

pub mod canny;
pub mod corners;
pub mod histogram;
pub mod keypoints;
pub mod patterns;

use std::sync::atomic::{AtomicUsize, Ordering};

pub use canny::{
    canny, canny_into, canny_pixels, canny_sites, thin_indices, CannyParams, Thinning,
};
pub use corners::{
    corner_harris, corner_min_eigen_val, corner_response, corner_response_into, gftt_pixels,
    good_features_to_track, response_maxima, select_corners, CornerMeasure, GfttParams,
};
pub use keypoints::{detect_keypoints, keypoint_sites, sites_of_keypoints, Keypoint, SiftParams};

static THREADS: AtomicUsize = AtomicUsize::new(0);

/// Sets how many threads the site generators use; 0 (the default) means rayon's pool size.
/// 1 runs everything on the calling thread. Values above [`crate::limits::MAX_THREADS`] (256)
/// are capped to it.
pub fn set_num_threads(n: usize) {
    THREADS.store(n.min(crate::limits::MAX_THREADS), Ordering::Relaxed);
}

/// The number of threads the site generators use.
pub fn num_threads() -> usize {
    match THREADS.load(Ordering::Relaxed) {
        0 => rayon::current_num_threads(),
        n => n,
    }
}
