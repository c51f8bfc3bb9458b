//! C ABI of [`crate::centroidal`]: densities, cell moments, Lloyd iterations, centroid sites.

#![allow(non_camel_case_types)]
#![allow(clippy::missing_safety_doc)]

use super::{
    borrow, borrow_slice, borrow_slice_mut, check_out, guard, guard_new, vq_status, write_out,
};
use crate::centroidal::{self, Density, LloydOptions};
use crate::error::{Error, Result};
use crate::geometry::Point;
use crate::tessellation::Tessellation;

pub use super::tessellation::{vq_point, vq_rect};

/// A density constant on each pixel of an image, with its prefix tables (opaque). Create with
/// `vq_density_new_*`, release with `vq_density_free`.
pub struct vq_density {
    inner: Density,
}

/// Mass, centroid and energy of one Voronoi cell under a density.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct vq_cell_moments {
    /// Integral of the density over the cell (0 for a cell without mass).
    pub mass: f64,
    /// Centre of mass; the cell's site when `mass` is 0.
    pub centroid: vq_point,
    /// Integral of `rho |x - z|^2` over the cell about its site `z`.
    pub energy: f64,
}

/// Options of `vq_lloyd`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct vq_lloyd_options {
    /// Largest number of iterations, 1 to 100000 (others: `VQ_STATUS_INVALID_ARGUMENT`).
    pub max_iterations: usize,
    /// Stop once the largest site move is below this many pixels (>= 0).
    pub tolerance: f64,
    /// Worker threads: 0 all cores, 1 the calling thread only, k (at most 256) a pool of k
    /// threads. Above 256: `VQ_STATUS_INVALID_ARGUMENT`.
    pub threads: usize,
}

/// What one Lloyd iteration measured on the tessellation of the sites it started from.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct vq_lloyd_step {
    /// Energy `E(z, V)` of the sites and their cells.
    pub energy: f64,
    /// Mean cell quality `q_all` of that tessellation.
    pub q_all: f64,
    /// Largest distance from a site to its cell's centroid.
    pub max_move: f64,
}

/// Borrows a raster of `height` rows of `stride` elements (the first `width` used); an empty
/// image borrows nothing so that the safe API reports it.
pub(crate) unsafe fn borrow_raster<'a, T>(
    data: *const T,
    width: usize,
    height: usize,
    stride: usize,
    name: &str,
) -> Result<&'a [T]> {
    if width == 0 || height == 0 || stride < width {
        return Ok(&[]);
    }
    let n = stride
        .checked_mul(height - 1)
        .and_then(|v| v.checked_add(width))
        .ok_or_else(|| {
            Error::overflow(format!("`{name}`: stride * (height - 1) + width overflows"))
        })?;
    borrow_slice(data, n, name)
}

pub(crate) unsafe fn borrow_points(p: *const vq_point, n: usize, name: &str) -> Result<Vec<Point>> {
    Ok(borrow_slice(p, n, name)?
        .iter()
        .map(|&q| q.into())
        .collect())
}

fn new_density(out: *mut *mut vq_density, make: impl FnOnce() -> Result<Density>) -> vq_status {
    // SAFETY: the caller passes a writable out-parameter or NULL (checked by guard_new).
    unsafe { guard_new(out, || Ok(vq_density { inner: make()? })) }
}

/// Creates the uniform density `rho = 1` on a `width x height` image domain.
#[no_mangle]
pub unsafe extern "C" fn vq_density_new_uniform(
    width: usize,
    height: usize,
    out: *mut *mut vq_density,
) -> vq_status {
    new_density(out, || Density::uniform(width, height))
}

/// Creates the density of an 8-bit image: `rho = max(I, floor)`, or `max(255 - I, floor)`
/// when `inverted`. `data` holds `height` rows of `stride` bytes (the first `width` used);
/// the image is copied into the density's tables and may be freed afterwards. `floor >= 0`
/// (0: no floor) keeps black regions pulling sites.
#[no_mangle]
pub unsafe extern "C" fn vq_density_new_u8(
    data: *const u8,
    width: usize,
    height: usize,
    stride: usize,
    inverted: bool,
    floor: f64,
    out: *mut *mut vq_density,
) -> vq_status {
    new_density(out, || {
        let d = borrow_raster(data, width, height, stride, "data")?;
        if inverted {
            Density::inverted_intensity(d, width, height, stride, floor)
        } else {
            Density::intensity(d, width, height, stride, floor)
        }
    })
}

/// Creates a density from a float map: `rho = max(v, floor)`. `data` holds `height` rows of
/// `stride` floats (the first `width` used), finite and non-negative.
#[no_mangle]
pub unsafe extern "C" fn vq_density_new_f32(
    data: *const f32,
    width: usize,
    height: usize,
    stride: usize,
    floor: f64,
    out: *mut *mut vq_density,
) -> vq_status {
    new_density(out, || {
        let d = borrow_raster(data, width, height, stride, "data")?;
        Density::from_f32(d, width, height, stride, floor)
    })
}

/// Releases a density (NULL is allowed).
#[no_mangle]
pub unsafe extern "C" fn vq_density_free(density: *mut vq_density) {
    if !density.is_null() {
        drop(Box::from_raw(density));
    }
}

/// Writes the integral of the density over its whole domain.
#[no_mangle]
pub unsafe extern "C" fn vq_density_total_mass(
    density: *const vq_density,
    out: *mut f64,
) -> vq_status {
    guard(|| {
        check_out(out, "out")?;
        let d = borrow(density, "density")?;
        write_out(out, d.inner.total_mass(), "out")
    })
}

/// Computes, for each of the `n` sites, the mass, centroid and energy of its Voronoi cell in
/// the density's image domain (equal sites share a cell and get the same values) into
/// `out[0..n]`, on `threads` threads (0: all cores; at most 256, else
/// `VQ_STATUS_INVALID_ARGUMENT`).
#[no_mangle]
pub unsafe extern "C" fn vq_cell_moments_compute(
    density: *const vq_density,
    sites: *const vq_point,
    n: usize,
    threads: usize,
    out: *mut vq_cell_moments,
) -> vq_status {
    guard(|| {
        check_out(out, "out")?;
        let d = &borrow(density, "density")?.inner;
        let pts = borrow_points(sites, n, "sites")?;
        let out = borrow_slice_mut(out, n, "out")?;
        crate::limits::check_threads(threads, "vq_cell_moments_compute")?;
        let t = Tessellation::with_options(
            &pts,
            d.domain(),
            &crate::tessellation::TessellationOptions {
                threads,
                ..Default::default()
            },
        )?;
        let m = centroidal::cell_moments(&t, d, threads)?;
        for (o, &c) in out.iter_mut().zip(t.input_cells()) {
            let c = m[c as usize];
            *o = vq_cell_moments {
                mass: c.mass,
                centroid: c.centroid.into(),
                energy: c.energy,
            };
        }
        Ok(())
    })
}

/// The default Lloyd options: 100 iterations, tolerance 0.01 pixel, all cores.
#[no_mangle]
pub extern "C" fn vq_lloyd_options_default() -> vq_lloyd_options {
    let o = LloydOptions::default();
    vq_lloyd_options {
        max_iterations: o.max_iterations,
        tolerance: o.tolerance,
        threads: o.threads,
    }
}

/// Lloyd iterations from the `n` sites toward a centroidal tessellation under `density`
/// (`options` NULL: the defaults). Writes the final sites (one per distinct input site, in
/// order of first appearance; at most `n`) to `out_sites` and their count to
/// `out_site_count`; the per-iteration figures to `out_steps` (capacity `steps_capacity`,
/// which must be at least `max_iterations`; may be NULL when 0) and their count to
/// `out_step_count`; whether the tolerance was reached to `out_converged` (may be NULL).
/// `options->max_iterations` is 1 to 100000 and `options->threads` 0 to 256
/// (`VQ_STATUS_INVALID_ARGUMENT` otherwise); more sites than the memory limit admits (1024
/// bytes a site, `vq_set_limits`) is `VQ_STATUS_LIMIT_EXCEEDED`.
#[no_mangle]
pub unsafe extern "C" fn vq_lloyd(
    density: *const vq_density,
    sites: *const vq_point,
    n: usize,
    options: *const vq_lloyd_options,
    out_sites: *mut vq_point,
    out_site_count: *mut usize,
    out_steps: *mut vq_lloyd_step,
    steps_capacity: usize,
    out_step_count: *mut usize,
    out_converged: *mut bool,
) -> vq_status {
    guard(|| {
        check_out(out_sites, "out_sites")?;
        check_out(out_site_count, "out_site_count")?;
        check_out(out_step_count, "out_step_count")?;
        let d = &borrow(density, "density")?.inner;
        let o = if options.is_null() {
            LloydOptions::default()
        } else {
            let o = &*options;
            LloydOptions {
                max_iterations: o.max_iterations,
                tolerance: o.tolerance,
                threads: o.threads,
            }
        };
        if (steps_capacity > 0 || !out_steps.is_null()) && steps_capacity < o.max_iterations {
            return Err(Error::new(
                crate::error::ErrorKind::BufferTooSmall,
                format!(
                    "out_steps holds {steps_capacity} entries, max_iterations is {}",
                    o.max_iterations
                ),
            ));
        }
        let pts = borrow_points(sites, n, "sites")?;
        let site_buf = borrow_slice_mut(out_sites, n, "out_sites")?;
        let step_buf = if steps_capacity > 0 {
            borrow_slice_mut(out_steps, steps_capacity, "out_steps")?
        } else {
            &mut []
        };
        let r = centroidal::lloyd(&pts, d, &o)?;
        for (b, p) in site_buf.iter_mut().zip(&r.sites) {
            *b = (*p).into();
        }
        for (b, s) in step_buf.iter_mut().zip(&r.steps) {
            *b = vq_lloyd_step {
                energy: s.energy,
                q_all: s.q_all,
                max_move: s.max_move,
            };
        }
        write_out(out_site_count, r.sites.len(), "out_site_count")?;
        write_out(out_step_count, r.steps.len(), "out_step_count")?;
        if !out_converged.is_null() {
            out_converged.write(r.converged);
        }
        Ok(())
    })
}

/// The centroid sites of a generator: `steps` (1 to 100000, else `VQ_STATUS_INVALID_ARGUMENT`)
/// Lloyd iterations from the `n` sites.
/// Writes one site per distinct input site, in order of first appearance (at most `n`), to
/// `out` and their count to `out_count`.
#[no_mangle]
pub unsafe extern "C" fn vq_centroid_sites(
    density: *const vq_density,
    sites: *const vq_point,
    n: usize,
    steps: usize,
    out: *mut vq_point,
    out_count: *mut usize,
) -> vq_status {
    guard(|| {
        check_out(out, "out")?;
        check_out(out_count, "out_count")?;
        let d = &borrow(density, "density")?.inner;
        let pts = borrow_points(sites, n, "sites")?;
        let buf = borrow_slice_mut(out, n, "out")?;
        let c = centroidal::centroid_sites(&pts, d, steps)?;
        for (b, p) in buf.iter_mut().zip(&c) {
            *b = (*p).into();
        }
        write_out(out_count, c.len(), "out_count")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn density_lloyd_and_centroids_through_the_c_abi() {
        let (w, h) = (16usize, 12usize);
        let stride = 20;
        let img: Vec<u8> = (0..stride * h).map(|p| ((p * 37) % 251) as u8).collect();
        let mut d: *mut vq_density = std::ptr::null_mut();
        unsafe {
            assert_eq!(
                vq_density_new_u8(img.as_ptr(), w, h, stride, false, 2.0, &mut d),
                vq_status::VQ_STATUS_OK
            );
            let mut total = 0.0;
            assert_eq!(
                vq_density_total_mass(d, &mut total),
                vq_status::VQ_STATUS_OK
            );
            let sites = [
                vq_point { x: 2.0, y: 3.0 },
                vq_point { x: 10.0, y: 4.0 },
                vq_point { x: 7.0, y: 9.0 },
                vq_point { x: 2.0, y: 3.0 },
            ];
            let mut m = [vq_cell_moments {
                mass: 0.0,
                centroid: vq_point::default(),
                energy: 0.0,
            }; 4];
            assert_eq!(
                vq_cell_moments_compute(d, sites.as_ptr(), 4, 1, m.as_mut_ptr()),
                vq_status::VQ_STATUS_OK
            );
            assert_eq!(m[0], m[3]);
            let sum = m[0].mass + m[1].mass + m[2].mass;
            assert!((sum - total).abs() < 1e-12 * total);
            let mut out = [vq_point::default(); 4];
            let mut count = 0;
            let mut steps = [vq_lloyd_step {
                energy: 0.0,
                q_all: 0.0,
                max_move: 0.0,
            }; 50];
            let mut nsteps = 0;
            let mut conv = false;
            let opts = vq_lloyd_options {
                max_iterations: 50,
                tolerance: 1e-6,
                threads: 1,
            };
            assert_eq!(
                vq_lloyd(
                    d,
                    sites.as_ptr(),
                    4,
                    &opts,
                    out.as_mut_ptr(),
                    &mut count,
                    steps.as_mut_ptr(),
                    50,
                    &mut nsteps,
                    &mut conv
                ),
                vq_status::VQ_STATUS_OK
            );
            assert_eq!(count, 3);
            assert!((1..=50).contains(&nsteps));
            assert!(steps[..nsteps]
                .windows(2)
                .all(|s| s[1].energy <= s[0].energy * (1.0 + 1e-12)));
            let mut c = [vq_point::default(); 4];
            let mut nc = 0;
            assert_eq!(
                vq_centroid_sites(d, sites.as_ptr(), 4, 1, c.as_mut_ptr(), &mut nc),
                vq_status::VQ_STATUS_OK
            );
            assert_eq!(nc, 3);
            assert_eq!(c[0], m[0].centroid);
            // Too small a step buffer, a NULL density, an empty image.
            assert_eq!(
                vq_lloyd(
                    d,
                    sites.as_ptr(),
                    4,
                    &opts,
                    out.as_mut_ptr(),
                    &mut count,
                    steps.as_mut_ptr(),
                    10,
                    &mut nsteps,
                    std::ptr::null_mut()
                ),
                vq_status::VQ_STATUS_BUFFER_TOO_SMALL
            );
            assert_eq!(
                vq_centroid_sites(
                    std::ptr::null(),
                    sites.as_ptr(),
                    4,
                    1,
                    c.as_mut_ptr(),
                    &mut nc
                ),
                vq_status::VQ_STATUS_NULL_POINTER
            );
            vq_density_free(d);
            let mut e: *mut vq_density = std::ptr::null_mut();
            assert_eq!(
                vq_density_new_f32(std::ptr::null(), 0, 0, 0, 0.0, &mut e),
                vq_status::VQ_STATUS_INVALID_ARGUMENT
            );
            assert!(e.is_null());
            vq_density_free(std::ptr::null_mut());
        }
    }
}
