//! The library's limits and defaults as C constants (`VQ_*`), each checked at compile time
//! against the Rust constant it publishes.

use crate::limits;

/// Estimated peak bytes per pixel of a study (every generator in parallel, the Lloyd density
/// table, the copies of the image); `vq_limits.max_memory` is checked against it.
pub const VQ_STUDY_BYTES_PER_PIXEL: u64 = 128;
/// Estimated peak bytes per pixel of `vq_ssim`.
pub const VQ_SSIM_BYTES_PER_PIXEL: u64 = 96;
/// Bytes per pixel of a Lloyd density table (`vq_density_new_*`).
pub const VQ_DENSITY_BYTES_PER_PIXEL: u64 = 8;
/// Longest side, in pixels, of a Lloyd density (2^24 - 1).
pub const VQ_MAX_DENSITY_SIDE: usize = 16_777_215;
/// Estimated peak bytes per pixel of the corner and Canny detectors.
pub const VQ_DETECTOR_BYTES_PER_PIXEL: u64 = 48;
/// Estimated peak bytes per pixel of the SIFT keypoint detector.
pub const VQ_KEYPOINT_BYTES_PER_PIXEL: u64 = 32;
/// Estimated bytes per site of a tessellation and its summaries.
pub const VQ_TESSELLATION_BYTES_PER_SITE: u64 = 1024;
/// Largest Lloyd iteration count (`vq_lloyd` `max_iterations`, `vq_centroid_sites` steps, the
/// study's Lloyd counts).
pub const VQ_MAX_LLOYD_ITERATIONS: usize = 100_000;
/// Largest thread count of a call (`threads` fields, `vq_sites_set_num_threads`).
pub const VQ_MAX_THREADS: usize = 256;
/// Largest Poisson-disk attempt count (candidates tried around each site).
pub const VQ_MAX_POISSON_ATTEMPTS: usize = 10_000;
/// Default `vq_limits.max_memory`: 2 GiB.
pub const VQ_DEFAULT_MAX_MEMORY: u64 = 2_147_483_648;
/// Default `vq_limits.max_pixels`: 2^24 (4096 x 4096), `VQ_DEFAULT_MAX_MEMORY /
/// VQ_STUDY_BYTES_PER_PIXEL`: the study of any image the defaults accept fits in 2 GiB.
pub const VQ_DEFAULT_MAX_PIXELS: u64 = 16_777_216;
/// Default `vq_tessellation_options.edge_tolerance`: 1e-14 of the domain's diagonal.
pub const VQ_DEFAULT_EDGE_TOLERANCE: f64 = 1e-14;

const _: () = {
    assert!(VQ_STUDY_BYTES_PER_PIXEL == limits::STUDY_BYTES_PER_PIXEL);
    assert!(VQ_SSIM_BYTES_PER_PIXEL == limits::SSIM_BYTES_PER_PIXEL);
    assert!(VQ_DENSITY_BYTES_PER_PIXEL == limits::DENSITY_BYTES_PER_PIXEL);
    assert!(VQ_MAX_DENSITY_SIDE == limits::MAX_DENSITY_SIDE);
    assert!(VQ_DETECTOR_BYTES_PER_PIXEL == limits::DETECTOR_BYTES_PER_PIXEL);
    assert!(VQ_KEYPOINT_BYTES_PER_PIXEL == limits::KEYPOINT_BYTES_PER_PIXEL);
    assert!(VQ_TESSELLATION_BYTES_PER_SITE == limits::TESSELLATION_BYTES_PER_SITE);
    assert!(VQ_MAX_LLOYD_ITERATIONS == limits::MAX_LLOYD_ITERATIONS);
    assert!(VQ_MAX_THREADS == limits::MAX_THREADS);
    assert!(VQ_MAX_POISSON_ATTEMPTS == limits::MAX_POISSON_ATTEMPTS);
    assert!(VQ_DEFAULT_MAX_MEMORY == limits::DEFAULT_MAX_MEMORY);
    assert!(VQ_DEFAULT_MAX_PIXELS == limits::DEFAULT_MAX_PIXELS);
    assert!(VQ_DEFAULT_EDGE_TOLERANCE == crate::tessellation::DEFAULT_EDGE_TOLERANCE);
};
