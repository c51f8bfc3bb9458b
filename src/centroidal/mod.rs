//! Cell mass, centroid and energy under a pixel density, and Lloyd iterations toward a
//! centroidal Voronoi tessellation (sections 3 and 4.4 of the paper).
//!
//! # Densities
//!
//! A [`Density`] is defined on the domain of a `W x H` image ([`Rect::for_image`]) and is
//! constant on every pixel square (pixel `(i, j)` covers `[i - 0.5, i + 0.5] x [j - 0.5, j + 0.5]`,
//! see [`crate::geometry`]). It is one of
//! * [`Density::uniform`]: `rho = 1` (integrated with the closed-form polygon moments);
//! * [`Density::intensity`]: `rho = max(I, floor)` for an 8-bit image `I`;
//! * [`Density::inverted_intensity`]: `rho = max(255 - I, floor)`;
//! * [`Density::from_f32`]: `rho = max(v, floor)` for a caller-supplied non-negative float map.
//!
//! The **floor** is applied as `max(rho, floor)` (not added): pixels darker than the floor
//! weigh `floor`, brighter ones keep their value, so black regions still pull sites while the
//! contrast above the floor is preserved. `floor = 0` means no floor.
//!
//! # Fixed-point quantisation
//!
//! The pixel densities are stored as integers `q = round(rho * s)` in the fixed-point scale
//! `s = 2^e` ([`Density::quantum`] is `1 / s`), where `e` is the largest integer with
//! `max(rho) * s <= Q`, `Q = floor((2^32 - 1) / max(W, H))`: every row and column of `q` then
//! sums to less than 2^32. The integrals are those of the density `q / s`:
//! * 8-bit images with an integer floor (the study's default `floor = 1`) are **exact**: their
//!   values are integers and `s >= 1` (for a 4096-pixel side `s = 2^12`);
//! * any other density (a fractional floor, float maps) is rounded to the nearest multiple of
//!   `1 / s`: every pixel is off by at most `1 / (2 s) <= max(rho) / Q`, that is at most
//!   `max(rho) * max(W, H) / 2^32` (9.5e-7 = 2^-20 of the largest pixel for a 4096-pixel side).
//!   Pixels below `1 / (2 s)` become 0. On the test images (512 px, floor 0.3, where `s = 2^14`)
//!   this moves the centroid sites by at most 3e-4 pixel after one Lloyd step (6e-3 after ten;
//!   2e-6 on average) and changes `q_all` by at most 4e-7.
//!
//! Sides longer than 2^24 - 1 pixels are refused ([`MAX_DENSITY_SIDE`](crate::limits::MAX_DENSITY_SIDE): `Q` would drop below
//! 256, and 8-bit images would no longer be exact).
//!
//! # Exact integration
//!
//! For a cell `V` (a convex polygon) the moments `m = ∫ rho`, `∫ rho x`, `∫ rho y`,
//! `∫ rho x²`, `∫ rho y²` are integrated exactly (up to floating-point rounding; no sampling)
//! by Green's theorem, in two forms: `∫∫_V g = ∮_{∂V} G dy` with `G(x, y) = ∫_{x_min}^{x} g(s, y)
//! ds` for `g = rho (1, y, y²)`, and `∫∫_V g = -∮_{∂V} H dx` with `H(x, y) = ∫_{y_min}^{y} g(x, t)
//! dt` for `g = rho (x, x²)`: the weight of each form is a power of the coordinate along which
//! its antiderivative runs only, so each needs the sums of `rho` alone. Every edge of the cell is
//! cut at the pixel grid lines into pieces that each lie inside one pixel `(i, j)`. On such a
//! piece `G` is the sum of `q` over the pixels left of column `i` in row `j` and `H` the sum over
//! the pixels above row `j` in column `i`, which the prefix table gives in O(1), plus the exact
//! integral over the partial pixel, a polynomial of degree at most 3 along the piece integrated
//! in closed form. The cost of a cell is therefore O(its perimeter in pixels), independent of
//! its area, and one Lloyd iteration never passes over the image (the table is built once per
//! [`Density`]).
//!
//! The **table** holds, for every pixel, the row prefix `Σ_{k<i} q(k, j)` and the column prefix
//! `Σ_{l<j} q(i, l)` as two `u32` (the pixel's own `q` is the difference of two row prefixes):
//! 8 bytes per pixel, `(W + 1) x H` entries ([`crate::limits::DENSITY_BYTES_PER_PIXEL`]; it was
//! 32 with four `f64` prefix sums of `rho`, `i rho`, `i² rho` and `rho`). The prefix sums are
//! exact integers (no line sum exceeds `u32`), built in parallel in bands of rows, so the table
//! and every result are the same bits for every thread count.
//!
//! The energy of a cell about its site `z` is `E = ∫_V rho |x - z|²`; the total energy
//! `E(z, V) = Σ E_i` does not increase from one Lloyd iteration to the next (Theorems 3.1, 3.2).

use crate::error::{Error, Result};
use crate::geometry::{Point, Rect};
use crate::tessellation::{Tessellation, TessellationOptions};

mod density;
mod integrate;
#[cfg(test)]
mod tests;
#[cfg(target_arch = "x86_64")]
mod walk_x86;

pub use density::Density;
use integrate::moments_impl;
pub use integrate::{cell_moments, energy, CellMoments};
/// Options of the Lloyd driver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LloydOptions {
    /// Largest number of iterations (at least 1).
    pub max_iterations: usize,
    /// Stop once the largest site move of an iteration is below this many pixels (`>= 0`;
    /// 0 runs all `max_iterations`).
    pub tolerance: f64,
    /// Worker threads: 0 uses rayon's global pool, 1 the calling thread only, `k` a pool of `k`.
    pub threads: usize,
}

impl Default for LloydOptions {
    /// 100 iterations, tolerance 0.01 pixel, all cores.
    fn default() -> Self {
        LloydOptions {
            max_iterations: 100,
            tolerance: 0.01,
            threads: 0,
        }
    }
}

/// What one Lloyd iteration measured, on the tessellation of the sites it started from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LloydStep {
    /// The energy `E(z, V)` of the sites `z` and their Voronoi cells `V`.
    pub energy: f64,
    /// `q_all` (mean cell quality) of that tessellation.
    pub q_all: f64,
    /// The largest distance from a site to its cell's centroid: how far the iteration moved.
    pub max_move: f64,
}

/// The outcome of [`lloyd`].
#[derive(Debug, Clone, PartialEq)]
pub struct LloydResult {
    /// The sites after the last iteration (the centroids of the last tessellation), one per
    /// distinct input site, in order of first appearance in the input.
    pub sites: Vec<Point>,
    /// One entry per iteration run.
    pub steps: Vec<LloydStep>,
    /// Whether the last iteration moved every site by less than the tolerance.
    pub converged: bool,
}

/// Lloyd's algorithm: repeatedly replaces each site by the centroid (under `density`) of its
/// Voronoi cell in the image domain, until the largest move is below `options.tolerance` or
/// `options.max_iterations` iterations ran. A cell with zero mass keeps its site. Equal input
/// sites are merged (they share one cell).
///
/// Errors: the tessellation errors ([`Tessellation::new`]), `max_iterations == 0`, a negative or
/// non-finite tolerance.
pub fn lloyd(sites: &[Point], density: &Density, options: &LloydOptions) -> Result<LloydResult> {
    lloyd_observed(sites, density, options, None, &mut |_, _| {})
}

/// [`lloyd`], calling `on_step(k, sites)` after iteration `k` (1-based) with the sites it
/// produced (aligned with [`LloydResult::sites`]): the centroid sites of every step count up
/// to the last, from one run.
///
/// `first`, when given, must be the tessellation of `sites` in the density's domain (built with
/// any options: the cells do not depend on them); the first iteration then uses it instead of
/// building it again. The result is the same.
pub fn lloyd_observed(
    sites: &[Point],
    density: &Density,
    options: &LloydOptions,
    first: Option<&Tessellation>,
    on_step: &mut dyn FnMut(usize, &[Point]),
) -> Result<LloydResult> {
    if options.max_iterations == 0 || options.max_iterations > crate::limits::MAX_LLOYD_ITERATIONS {
        return Err(Error::invalid(format!(
            "Lloyd: max_iterations is {}, expected 1 to {}",
            options.max_iterations,
            crate::limits::MAX_LLOYD_ITERATIONS
        )));
    }
    crate::limits::check_threads(options.threads, "Lloyd")?;
    crate::limits::check_count(
        sites.len(),
        crate::limits::TESSELLATION_BYTES_PER_SITE,
        "Lloyd on the sites",
    )?;
    if !options.tolerance.is_finite() {
        return Err(Error::non_finite(format!(
            "Lloyd: tolerance is {}, not finite",
            options.tolerance
        )));
    }
    if options.tolerance < 0.0 {
        return Err(Error::invalid(format!(
            "Lloyd: tolerance {} is negative",
            options.tolerance
        )));
    }
    let domain = density.domain();
    // One pool for the whole run (not one per tessellation and per moments call); inside it the
    // tessellation and the moments use the current pool.
    let pool = match options.threads {
        0 | 1 => None,
        k => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(k)
                .build()
                .map_err(|e| Error::internal(format!("cannot start {k} threads: {e}")))?,
        ),
    };
    let parallel = options.threads != 1;
    let topts = TessellationOptions {
        threads: if parallel { 0 } else { 1 },
        ..TessellationOptions::default()
    };
    // Tessellation and moments of `pts` (on the pool); `None` uses `first`.
    let step = |pts: Option<&[Point]>| -> Result<(Option<Tessellation>, Vec<CellMoments>)> {
        let run = || -> Result<(Option<Tessellation>, Vec<CellMoments>)> {
            let built = match pts {
                Some(p) => Some(Tessellation::with_options(p, domain, &topts)?),
                None => None,
            };
            let t = built.as_ref().or(first).expect("a tessellation");
            let m = moments_impl(t, density, parallel);
            Ok((built, m))
        };
        match &pool {
            Some(p) => p.install(run),
            None => run(),
        }
    };
    // The first iteration tessellates the input sites themselves: equal sites share a cell
    // (the tessellation groups them), and the distinct sites are kept in order of first
    // appearance. The tessellation numbers its cells along a Hilbert curve, so the moments
    // visit neighbouring cells (and rows of the density table) one after the other whatever
    // the order of the sites.
    let reuse = first.is_some_and(|f| {
        f.input_count() == sites.len()
            && f.domain() == domain
            && sites.iter().all(|&p| p.is_finite() && domain.contains(p))
    });
    let mut cur: Vec<Point> = Vec::new();
    let mut steps = Vec::new();
    let mut converged = false;
    for it in 0..options.max_iterations {
        let (built, moments) = if it == 0 {
            step(if reuse { None } else { Some(sites) })?
        } else {
            step(Some(&cur))?
        };
        let t = built.as_ref().or(first).expect("a tessellation");
        // The cell of each site of `cur` (after the first iteration, `cur` is the tessellation's
        // input).
        let first_cells;
        let (from, cells): (&[Point], &[u32]) = if it == 0 {
            let mut seen = vec![false; t.cell_count()];
            let mut keep = Vec::with_capacity(t.cell_count());
            cur = Vec::with_capacity(t.cell_count());
            for (&z, &c) in sites.iter().zip(t.input_cells()) {
                if !std::mem::replace(&mut seen[c as usize], true) {
                    cur.push(z);
                    keep.push(c);
                }
            }
            first_cells = keep;
            (&cur, &first_cells)
        } else {
            (&cur, t.input_cells())
        };
        let e: f64 = moments.iter().map(|m| m.energy).sum();
        let mut max_move = 0.0f64;
        let mut next = Vec::with_capacity(from.len());
        for (&z, &cell) in from.iter().zip(cells) {
            let m = &moments[cell as usize];
            // Clamp into the domain (centroids of convex cells are inside already).
            let c = Point::new(
                m.centroid.x.clamp(domain.x_min, domain.x_max),
                m.centroid.y.clamp(domain.y_min, domain.y_max),
            );
            max_move = max_move.max((c - z).norm2().sqrt());
            next.push(c);
        }
        steps.push(LloydStep {
            energy: e,
            q_all: t.mean_quality(),
            max_move,
        });
        cur = next;
        on_step(steps.len(), &cur);
        if max_move < options.tolerance {
            converged = true;
            break;
        }
    }
    Ok(LloydResult {
        sites: cur,
        steps,
        converged,
    })
}

/// `sites` reordered along a Hilbert curve over `domain` (the order in which a tessellation
/// numbers its cells), for callers that keep per-site data next to the cells.
pub fn hilbert_sorted(sites: &[Point], domain: &Rect) -> Vec<Point> {
    crate::tessellation::hilbert_order(sites, domain, false)
        .into_iter()
        .map(|k| sites[k as usize])
        .collect()
}

/// The paper's centroid sites of a generator (section 4.4): `steps` Lloyd iterations (at least
/// 1) from `sites`, one site per distinct input site, in order of first appearance.
pub fn centroid_sites(sites: &[Point], density: &Density, steps: usize) -> Result<Vec<Point>> {
    if steps == 0 || steps > crate::limits::MAX_LLOYD_ITERATIONS {
        return Err(Error::invalid(format!(
            "centroid sites: steps is {steps}, expected 1 to {}",
            crate::limits::MAX_LLOYD_ITERATIONS
        )));
    }
    Ok(lloyd(
        sites,
        density,
        &LloydOptions {
            max_iterations: steps,
            tolerance: 0.0,
            threads: 0,
        },
    )?
    .sites)
}
