//! # voronoi-quality
//!
//! Measures the quality of Voronoi tessellations of images, after A-iyeh & Peters,
//! *Measure of Tessellation Quality of Voronoi Meshes*: sites from image features, the Voronoi
//! diagram of the sites clipped to the image rectangle, and per-cell quality
//! `q = 4 tan(pi/n) A / sum(l_i^2)` with the overall index `q_all` (the mean).
//!
//! The pipeline, one module per stage:
//! * [`geometry`]: points, rectangles, the pixel coordinate convention, exact predicates;
//! * [`tessellation`]: the clipped Voronoi tessellation;
//! * [`quality`]: cell quality measures and summaries;
//! * [`render`]: pictures of a tessellation over its image, quality histograms;
//! * [`ffi`]: the C ABI (header `include/voronoi_quality.h`).
//!
//! ```
//! use voronoi_quality::{Point, Rect, Tessellation};
//! let sites = [Point::new(1.0, 1.0), Point::new(3.0, 1.5), Point::new(2.0, 3.0)];
//! let t = Tessellation::new(&sites, Rect::for_image(5, 5)).unwrap();
//! assert_eq!(t.cell_count(), 3);
//! let total: f64 = t.areas().iter().sum();
//! assert!((total - 25.0).abs() < 1e-12);
//! println!("q_all = {}", t.summary(10).unwrap().mean);
//! ```

pub mod centroidal;
pub mod error;
pub mod ffi;
pub mod filters;
#[doc(hidden)]
pub mod fuzz_checks;
pub mod geometry;
pub mod image;
pub mod limits;
mod pool;
pub mod quality;
pub mod render;
pub mod sites;
pub mod ssim;
pub mod study;
pub mod tessellation;

pub use error::{Error, ErrorKind, Result};

/// The library version, e.g. `"0.1.0"`.
pub fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

pub use geometry::{Point, Rect};
pub use quality::{polygon_quality, tetrahedron_quality, QualitySummary};
pub use tessellation::{ConstructionStats, Tessellation, TessellationOptions};
