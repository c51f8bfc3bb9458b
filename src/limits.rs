//! The resource budget: how many pixels and how much memory one call may use.
//!
//! Every entry point that takes an image or a count estimates the memory it needs **before**
//! it allocates (bytes per pixel of each stage, bytes per site; the constants below) and fails
//! with [`ErrorKind::LimitExceeded`] when the estimate is above [`Limits::max_memory`], or when
//! the image has more than [`Limits::max_pixels`] pixels. The message names the limit and how
//! to raise it. The limits are library-wide (one pair for the whole process, read atomically by
//! every call, on any thread): [`set_limits`] in Rust, `vq_set_limits` in C, `--max-pixels` and
//! `--max-memory` in the `vq` tool.
//!
//! The defaults ([`Limits::default`]) keep a study of any accepted image under about 2 GiB:
//! `max_memory` is 2 GiB, the study's estimate is [`STUDY_BYTES_PER_PIXEL`] = 128 bytes per
//! pixel, and `max_pixels` is their quotient, 2^24 pixels (4096 x 4096): the decoders refuse a
//! larger image from its header, before inflating anything (a 65 KB PNG declaring 8192^2
//! pixels is refused in microseconds). Raising `max_pixels` alone admits larger images for the
//! cheaper calls (decoding, tessellation, SSIM), each still bounded by `max_memory`.
//!
//! The estimates are peaks measured with `getrusage` (`/usr/bin/time`) on a textured 2048^2
//! image and a black 4096^2 one, rounded up: the whole study 65 to 89 bytes per pixel (with a
//! Lloyd density table of 32 bytes per pixel then; it is 8 since issue 16, so the study's peak
//! is lower now and [`STUDY_BYTES_PER_PIXEL`] has more margin), the corner generator 33 with its
//! 228880 sites, the keypoint generator 13, the edge generator 15. tests/hostile.rs runs the
//! study on the largest image the defaults accept, in a child process, and checks its peak
//! against `max_memory`.
//!
//! Buffers whose size comes from the caller are allocated with [`try_vec`] (or
//! `try_reserve`), so that an allocation the system refuses is an [`ErrorKind::OutOfMemory`]
//! error, never an abort.

use crate::error::{Error, ErrorKind, Result};
use std::sync::atomic::{AtomicU64, Ordering};

/// Estimated peak bytes per pixel of a study (every generator in parallel, the Lloyd density
/// table, the copies of the image), measured with `getrusage` on textured images and rounded
/// up (tests/hostile.rs checks it).
pub const STUDY_BYTES_PER_PIXEL: u64 = 128;
/// Estimated peak bytes per pixel of SSIM (two float copies, five blurred maps, scratch).
pub const SSIM_BYTES_PER_PIXEL: u64 = 96;
/// Bytes per pixel of a Lloyd density table (`(width + 1) * height` entries of 8 bytes: a
/// 32-bit row prefix and a 32-bit column prefix of the fixed-point densities).
pub const DENSITY_BYTES_PER_PIXEL: u64 = 8;
/// Longest side, in pixels, of a Lloyd density (2^24 - 1): the table's 32-bit row and column
/// sums then hold at least 256 levels per pixel, so that 8-bit images are exact.
pub const MAX_DENSITY_SIDE: usize = 16_777_215;
/// Estimated peak bytes per pixel of the corner and Canny detectors (float maps, scratch).
pub const DETECTOR_BYTES_PER_PIXEL: u64 = 48;
// (The corner generator's measured peak is 33 bytes a pixel with its sites.)
/// Estimated peak bytes per pixel of the SIFT keypoint detector (its pyramids are built in row
/// bands; 13 bytes a pixel measured).
pub const KEYPOINT_BYTES_PER_PIXEL: u64 = 32;
/// Estimated bytes per site of a tessellation and its summaries (the Delaunay triangulation,
/// the cells' polygons, the per-cell measures).
pub const TESSELLATION_BYTES_PER_SITE: u64 = 1024;

/// Largest Lloyd iteration count (`vq_lloyd` `max_iterations`, `vq_centroid_sites` steps, the
/// study's Lloyd counts).
pub const MAX_LLOYD_ITERATIONS: usize = 100_000;
/// Largest thread count of a call (`threads` fields, `vq_sites_set_num_threads`): 256.
pub const MAX_THREADS: usize = 256;
/// Largest Poisson-disk attempt count (candidates tried around each site).
pub const MAX_POISSON_ATTEMPTS: usize = 10_000;

/// Checks a thread count: 0 (all cores) to [`MAX_THREADS`].
pub fn check_threads(threads: usize, what: &str) -> Result<()> {
    if threads > MAX_THREADS {
        return Err(Error::invalid(format!(
            "{what}: {threads} threads, above the maximum of {MAX_THREADS} (0 uses all cores)"
        )));
    }
    Ok(())
}

/// The library-wide resource limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Largest image, in pixels (`width * height`), any call accepts (the decoders check it
    /// from the header). Default 2^24 (4096^2).
    pub max_pixels: u64,
    /// Largest estimated peak memory of one call, in bytes. Default 2 GiB.
    pub max_memory: u64,
}

/// Default [`Limits::max_memory`]: 2 GiB.
pub const DEFAULT_MAX_MEMORY: u64 = 2 << 30;
/// Default [`Limits::max_pixels`]: `DEFAULT_MAX_MEMORY / STUDY_BYTES_PER_PIXEL` = 2^24, the
/// pixels of a 4096 x 4096 image: the study of any image the defaults accept fits in 2 GiB.
pub const DEFAULT_MAX_PIXELS: u64 = DEFAULT_MAX_MEMORY / STUDY_BYTES_PER_PIXEL;

impl Default for Limits {
    /// 2^24 pixels (4096^2), 2 GiB.
    fn default() -> Self {
        Limits {
            max_pixels: DEFAULT_MAX_PIXELS,
            max_memory: DEFAULT_MAX_MEMORY,
        }
    }
}

static MAX_PIXELS: AtomicU64 = AtomicU64::new(DEFAULT_MAX_PIXELS);
static MAX_MEMORY: AtomicU64 = AtomicU64::new(DEFAULT_MAX_MEMORY);

/// The limits in force.
pub fn limits() -> Limits {
    Limits {
        max_pixels: MAX_PIXELS.load(Ordering::Relaxed),
        max_memory: MAX_MEMORY.load(Ordering::Relaxed),
    }
}

/// Sets the library-wide limits (`u64::MAX` for no limit). Zero is refused
/// ([`ErrorKind::InvalidArgument`]): no work fits in it. Calls already running keep the limits
/// they started with.
pub fn set_limits(l: Limits) -> Result<()> {
    if l.max_pixels == 0 || l.max_memory == 0 {
        return Err(Error::invalid(format!(
            "limits max_pixels = {}, max_memory = {}: both must be positive (u64::MAX for none)",
            l.max_pixels, l.max_memory
        )));
    }
    MAX_PIXELS.store(l.max_pixels, Ordering::Relaxed);
    MAX_MEMORY.store(l.max_memory, Ordering::Relaxed);
    Ok(())
}

/// A byte count for messages: `"4.3 GB (4294967296 bytes)"`.
pub fn human_bytes(b: u128) -> String {
    const GIB: f64 = (1u64 << 30) as f64;
    const MIB: f64 = (1u64 << 20) as f64;
    let f = b as f64;
    if f >= GIB {
        format!("{:.2} GiB ({b} bytes)", f / GIB)
    } else if f >= MIB {
        format!("{:.1} MiB ({b} bytes)", f / MIB)
    } else {
        format!("{b} bytes")
    }
}

const HOW_TO_RAISE: &str = "raise it with voronoi_quality::limits::set_limits (C: vq_set_limits, \
                            vq: --max-pixels / --max-memory)";

/// Fails with [`ErrorKind::LimitExceeded`] when a `width x height` image exceeds `max_pixels`;
/// `what` names the call.
pub fn check_pixels(width: usize, height: usize, what: &str) -> Result<()> {
    let n = width as u128 * height as u128;
    let max = MAX_PIXELS.load(Ordering::Relaxed);
    if n > max as u128 {
        return Err(Error::new(
            ErrorKind::LimitExceeded,
            format!(
                "{what}: the {width} x {height} image has {n} pixels, above the limit \
                 max_pixels = {max}; {HOW_TO_RAISE}"
            ),
        ));
    }
    Ok(())
}

/// Fails with [`ErrorKind::LimitExceeded`] when an estimated `bytes` exceed `max_memory`;
/// `what` says what needs them (e.g. "the study of a 8192 x 8192 image (160 bytes per
/// pixel)").
pub fn check_memory(bytes: u128, what: impl FnOnce() -> String) -> Result<()> {
    let max = MAX_MEMORY.load(Ordering::Relaxed);
    if bytes > max as u128 {
        return Err(Error::new(
            ErrorKind::LimitExceeded,
            format!(
                "{} needs about {}, above the memory limit max_memory = {}; {HOW_TO_RAISE}",
                what(),
                human_bytes(bytes),
                human_bytes(max as u128)
            ),
        ));
    }
    Ok(())
}

/// Checks an image of `width x height` for a stage that needs `bytes_per_pixel` per pixel:
/// both [`check_pixels`] and [`check_memory`].
pub fn check_image(width: usize, height: usize, bytes_per_pixel: u64, stage: &str) -> Result<()> {
    check_pixels(width, height, stage)?;
    let bytes = width as u128 * height as u128 * bytes_per_pixel as u128;
    check_memory(bytes, || {
        format!("{stage} of a {width} x {height} image ({bytes_per_pixel} bytes per pixel)")
    })
}

/// Checks `count` items of `bytes_each` (sites, bins, ...) against `max_memory`.
pub fn check_count(count: usize, bytes_each: u64, what: &str) -> Result<()> {
    let bytes = count as u128 * bytes_each as u128;
    check_memory(bytes, || format!("{what} ({count} x {bytes_each} bytes)"))
}

/// The error of an allocation of `n` elements of `T` the system refused.
pub fn alloc_error<T>(n: usize, what: &str) -> Error {
    let bytes = n as u128 * std::mem::size_of::<T>() as u128;
    Error::new(
        ErrorKind::OutOfMemory,
        format!("{what}: cannot allocate {}", human_bytes(bytes)),
    )
}

/// An empty vector with room for `n` elements, or [`ErrorKind::OutOfMemory`] (no abort).
pub fn try_with_capacity<T>(n: usize, what: &str) -> Result<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(n)
        .map_err(|_| alloc_error::<T>(n, what))?;
    Ok(v)
}

/// `vec![value; n]`, or [`ErrorKind::OutOfMemory`] when the allocation fails (no abort).
pub fn try_vec<T: Clone>(n: usize, value: T, what: &str) -> Result<Vec<T>> {
    let mut v = try_with_capacity(n, what)?;
    v.resize(n, value);
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_allocations_are_errors() {
        let e = try_vec(usize::MAX / 8, 0u64, "bins").unwrap_err();
        assert_eq!(e.kind(), ErrorKind::OutOfMemory);
        assert!(e.message().contains("bins"), "{e}");
        let e = try_with_capacity::<u8>(isize::MAX as usize, "x").unwrap_err();
        assert_eq!(e.kind(), ErrorKind::OutOfMemory);
        assert_eq!(try_vec(3, 7u8, "x").unwrap(), vec![7, 7, 7]);
    }

    #[test]
    fn checks_name_the_limit() {
        // The defaults are in force in the unit tests (no test changes them).
        let e = check_image(8192, 8192, STUDY_BYTES_PER_PIXEL, "the study").unwrap_err();
        assert_eq!(e.kind(), ErrorKind::LimitExceeded);
        assert!(e.message().contains("max_pixels"), "{e}");
        assert!(e.message().contains("8192 x 8192"), "{e}");
        let e = check_memory(3 << 30, || "the work".into()).unwrap_err();
        assert!(
            e.message().contains("max_memory") && e.message().contains("3.00 GiB"),
            "{e}"
        );
        let e = check_pixels(20000, 20000, "x").unwrap_err();
        assert!(e.message().contains("max_pixels = 16777216"), "{e}");
        assert_eq!(DEFAULT_MAX_PIXELS, 4096 * 4096);
        assert!(check_image(4096, 4096, STUDY_BYTES_PER_PIXEL, "the study").is_ok());
        assert!(check_image(1000, 1000, STUDY_BYTES_PER_PIXEL, "the study").is_ok());
        assert!(check_count(usize::MAX, 8, "bins").is_err());
        assert!(set_limits(Limits {
            max_pixels: 0,
            max_memory: 1
        })
        .is_err());
        assert_eq!(limits(), Limits::default());
    }
}
