//! C API of the study ([`crate::study`]): the paper's experiment in one call. Every chosen site
//! generator runs on an image, its sites and (optionally) its centroid sites are tessellated,
//! and each tessellation is summarised in one row.
//!
//! Generators cross the boundary as plain integers ([`vq_generator`]), never as a Rust enum:
//! whatever value a C caller passes is checked before it is used.

use super::image::{gray_view, vq_gray_view};
use super::{
    borrow, borrow_slice, check_out, fill_buffer, guard, guard_new, guard_value, null_error,
    vq_status, write_out,
};
use crate::error::{Error, Result};
use crate::study::{self, Generator, StudyRow};
use std::ffi::{c_char, CStr};

/// A site generator of the study: one of the `VQ_GENERATOR_*` values (0 to
/// `VQ_GENERATOR_COUNT - 1`). A plain integer rather than a C enum, so that every value a caller
/// passes can be checked: any other value is rejected with `VQ_STATUS_INVALID_ARGUMENT`.
pub type vq_generator = u32;

/// `goodFeaturesToTrack` corners with OpenCV's defaults and no corner limit (quality level
/// 0.01, minimum distance 1, block 3, gradient 3, minimum eigenvalue).
pub const VQ_GENERATOR_CORNER: vq_generator = 0;
/// 3x3 maxima of the Harris response (block 2, aperture 3, k 0.04) above 0.01 of its maximum.
pub const VQ_GENERATOR_HARRIS: vq_generator = 1;
/// Canny (50, 150) edge pixels, thinned to at most 4000 spread evenly over the raster order.
pub const VQ_GENERATOR_EDGE: vq_generator = 2;
/// DoG keypoints as OpenCV's SIFT detector with its defaults (duplicate locations merged).
pub const VQ_GENERATOR_KEYPOINT: vq_generator = 3;
/// Pixels at the displaced modal intensity `M - a` (`a = 10` when `M >= 10`, else 0), at most
/// 2000.
pub const VQ_GENERATOR_DOMINANT: vq_generator = 4;
/// Pixels at the modal intensity `M`, at most 2000.
pub const VQ_GENERATOR_MODAL: vq_generator = 5;
/// Pixels at the minimum and at the maximum intensity, at most 2000 of each.
pub const VQ_GENERATOR_EXTREMA: vq_generator = 6;
/// 500 uniform random sites (seed 1).
pub const VQ_GENERATOR_RANDOM: vq_generator = 7;
/// A square grid with the spacing that gives about 500 sites.
pub const VQ_GENERATOR_GRID: vq_generator = 8;
/// A hexagonal lattice with the spacing that gives about 500 sites.
pub const VQ_GENERATOR_HEX: vq_generator = 9;
/// Poisson-disk sites (30 attempts, seed 1) with a radius that gives roughly 500.
pub const VQ_GENERATOR_POISSON: vq_generator = 10;
/// Rows of sites the caller gave (the `vq study --sites` rows): not a generator, so never
/// accepted where a generator is expected.
pub const VQ_GENERATOR_SITES: vq_generator = 11;
/// Number of generators: the valid `vq_generator` values are 0 to `VQ_GENERATOR_COUNT - 1`.
pub const VQ_GENERATOR_COUNT: vq_generator = 11;

/// Number of histogram bins of a study row (over [0, 1], bin `k` is `[k/10, (k+1)/10)`, the last
/// one closed).
pub const VQ_STUDY_BINS: usize = 10;

const _: () = assert!(VQ_GENERATOR_COUNT as usize == Generator::ALL.len());

/// The Rust generator of a C value, or an error naming `what`.
fn generator_of(g: vq_generator, what: &str) -> Result<Generator> {
    Ok(match g {
        VQ_GENERATOR_CORNER => Generator::Corner,
        VQ_GENERATOR_HARRIS => Generator::Harris,
        VQ_GENERATOR_EDGE => Generator::Edge,
        VQ_GENERATOR_KEYPOINT => Generator::Keypoint,
        VQ_GENERATOR_DOMINANT => Generator::Dominant,
        VQ_GENERATOR_MODAL => Generator::Modal,
        VQ_GENERATOR_EXTREMA => Generator::Extrema,
        VQ_GENERATOR_RANDOM => Generator::Random,
        VQ_GENERATOR_GRID => Generator::Grid,
        VQ_GENERATOR_HEX => Generator::Hex,
        VQ_GENERATOR_POISSON => Generator::Poisson,
        _ => {
            return Err(Error::invalid(format!(
                "`{what}` is {g}, not a vq_generator (expected 0 to {})",
                VQ_GENERATOR_COUNT - 1
            )))
        }
    })
}

/// The C value of a generator (exhaustive: a new generator fails to compile here).
fn c_generator(g: Generator) -> vq_generator {
    match g {
        Generator::Corner => VQ_GENERATOR_CORNER,
        Generator::Harris => VQ_GENERATOR_HARRIS,
        Generator::Edge => VQ_GENERATOR_EDGE,
        Generator::Keypoint => VQ_GENERATOR_KEYPOINT,
        Generator::Dominant => VQ_GENERATOR_DOMINANT,
        Generator::Modal => VQ_GENERATOR_MODAL,
        Generator::Extrema => VQ_GENERATOR_EXTREMA,
        Generator::Random => VQ_GENERATOR_RANDOM,
        Generator::Grid => VQ_GENERATOR_GRID,
        Generator::Hex => VQ_GENERATOR_HEX,
        Generator::Poisson => VQ_GENERATOR_POISSON,
        Generator::Given => VQ_GENERATOR_SITES,
    }
}

/// The name of each generator as a static C string, indexed by `vq_generator`.
const NAMES: [&CStr; VQ_GENERATOR_COUNT as usize] = [
    c"corner",
    c"harris",
    c"edge",
    c"keypoint",
    c"dominant",
    c"modal",
    c"extrema",
    c"random",
    c"grid",
    c"hex",
    c"poisson",
];

/// The lower-case name of a generator (`"corner"`, `"harris"`, `"edge"`, `"keypoint"`,
/// `"dominant"`, `"modal"`, `"extrema"`, `"random"`, `"grid"`, `"hex"`, `"poisson"`; static,
/// never to be freed), or NULL when `generator` is not a `VQ_GENERATOR_*` value.
#[no_mangle]
pub extern "C" fn vq_generator_name(generator: vq_generator) -> *const c_char {
    guard_value(std::ptr::null(), || {
        NAMES
            .get(generator as usize)
            .map_or(std::ptr::null(), |s| s.as_ptr())
    })
}

/// Parses a generator name (as `vq_generator_name` gives; case and surrounding white space
/// ignored) into `*out`. Errors: NULL `name` or `out`, a name that is not UTF-8 or not a
/// generator (`VQ_STATUS_INVALID_ARGUMENT`, the message lists the names).
#[no_mangle]
pub unsafe extern "C" fn vq_generator_from_name(
    name: *const c_char,
    out: *mut vq_generator,
) -> vq_status {
    guard(|| {
        check_out(out, "out")?;
        if name.is_null() {
            return Err(null_error("name"));
        }
        let s = CStr::from_ptr(name)
            .to_str()
            .map_err(|_| Error::invalid("`name` is not valid UTF-8"))?;
        let g: Generator = s.parse()?;
        write_out(out, c_generator(g), "out")
    })
}

/// Writes the paper's four generators, `VQ_GENERATOR_CORNER`, `VQ_GENERATOR_EDGE`,
/// `VQ_GENERATOR_DOMINANT`, `VQ_GENERATOR_KEYPOINT`, to `buffer` and 4 to `*count`. With
/// `capacity < 4` only `*count` is written and `VQ_STATUS_BUFFER_TOO_SMALL` returned (so
/// `buffer = NULL, capacity = 0` queries the count).
#[no_mangle]
pub unsafe extern "C" fn vq_paper_generators(
    buffer: *mut vq_generator,
    capacity: usize,
    count: *mut usize,
) -> vq_status {
    guard(|| {
        check_out(count, "count")?;
        let p = Generator::PAPER;
        fill_buffer(
            buffer,
            capacity,
            count,
            p.len(),
            p.iter().map(|&g| c_generator(g)),
            || format!("{} paper generators", p.len()),
        )
    })
}

/// One tessellation of a study: the sites of one generator (`centroidal_steps == 0`) or its
/// centroid sites after `centroidal_steps` Lloyd iterations, and the quality of its cells.
/// When the generator gave no site, `sites` and `cells` are 0, the histogram is all zeros and
/// the quality figures are NaN.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct vq_study_row {
    /// The generator (a `VQ_GENERATOR_*` value).
    pub generator: vq_generator,
    /// 0 for the generator's own sites, else the number of Lloyd steps of its centroid sites.
    pub centroidal_steps: usize,
    /// Number of sites (duplicates merged for the centroid sites).
    pub sites: usize,
    /// Number of cells of the tessellation (distinct sites); the histogram counts them.
    pub cells: usize,
    /// The paper's `q_all`: the mean cell quality, in (0, 1] (NaN without sites).
    pub q_all: f64,
    /// Mean quality of the cells not touching the image border (NaN when every cell does).
    pub interior_q_all: f64,
    /// Smallest cell quality.
    pub min: f64,
    /// Largest cell quality.
    pub max: f64,
    /// Standard deviation of the cell qualities (population).
    pub std_dev: f64,
    /// Cell qualities counted in `VQ_STUDY_BINS` equal bins over [0, 1].
    pub histogram: [u64; VQ_STUDY_BINS],
    /// Seconds spent computing the sites (the generator, or the Lloyd steps).
    pub sites_seconds: f64,
    /// Seconds spent on the tessellation and its summary.
    pub tessellation_seconds: f64,
}

impl TryFrom<&StudyRow> for vq_study_row {
    type Error = Error;
    fn try_from(r: &StudyRow) -> Result<Self> {
        let histogram: [u64; VQ_STUDY_BINS] = r.histogram.as_slice().try_into().map_err(|_| {
            Error::internal(format!(
                "the study gave {} histogram bins, the C API has {VQ_STUDY_BINS}",
                r.histogram.len()
            ))
        })?;
        Ok(vq_study_row {
            generator: c_generator(r.generator),
            centroidal_steps: r.centroidal_steps,
            sites: r.sites,
            cells: r.cells,
            q_all: r.q_all,
            interior_q_all: r.interior_q_all,
            min: r.min,
            max: r.max,
            std_dev: r.std_dev,
            histogram,
            sites_seconds: r.sites_seconds,
            tessellation_seconds: r.tessellation_seconds,
        })
    }
}

/// The rows of a study (opaque), from `vq_study_new`: read them with `vq_study_row_count` and
/// `vq_study_row_at` (or `vq_study_rows`), release them with `vq_study_free`.
pub struct vq_study {
    rows: Vec<vq_study_row>,
}

/// Runs the study on `image`: each of the `n_generators` generators (`VQ_GENERATOR_*` values;
/// repeats allowed) computes its sites with the parameters documented on its value, the sites
/// are tessellated in the image rectangle and, when `centroidal_steps > 0`, so are their centroid
/// sites after `centroidal_steps` Lloyd iterations under the density `max(I, 1)`. The generators
/// run in parallel; the image is only read during the call. On success `*out` receives the rows:
/// for each generator in order, the row of its sites, then (when `centroidal_steps > 0`) the row
/// of its centroid sites, so `n_generators` or `2 * n_generators` rows. On failure `*out` is set
/// to NULL.
///
/// Errors: NULL `image`, `image->data`, `generators` or `out` (`VQ_STATUS_NULL_POINTER`); an
/// empty image, a stride below the width, `n_generators == 0` or a value that is not a
/// generator (`VQ_STATUS_INVALID_ARGUMENT`, the message names the index); an image too small
/// for a generator (the keypoints need 14 x 14) or any error of a generator.
#[no_mangle]
pub unsafe extern "C" fn vq_study_new(
    image: *const vq_gray_view,
    generators: *const vq_generator,
    n_generators: usize,
    centroidal_steps: usize,
    out: *mut *mut vq_study,
) -> vq_status {
    guard_new(out, || {
        let view = gray_view(image, "image")?;
        if n_generators == 0 {
            return Err(Error::invalid(
                "n_generators is 0: choose at least one generator",
            ));
        }
        let gens = borrow_slice(generators, n_generators, "generators")?
            .iter()
            .enumerate()
            .map(|(i, &g)| generator_of(g, &format!("generators[{i}]")))
            .collect::<Result<Vec<Generator>>>()?;
        let rows = study::study(&view, &gens, centroidal_steps)?
            .iter()
            .map(vq_study_row::try_from)
            .collect::<Result<Vec<_>>>()?;
        Ok(vq_study { rows })
    })
}

/// Releases a study (NULL is allowed).
#[no_mangle]
pub unsafe extern "C" fn vq_study_free(study: *mut vq_study) {
    if !study.is_null() {
        drop(Box::from_raw(study));
    }
}

/// Writes the number of rows of the study to `*out`.
#[no_mangle]
pub unsafe extern "C" fn vq_study_row_count(study: *const vq_study, out: *mut usize) -> vq_status {
    guard(|| write_out(out, borrow(study, "study")?.rows.len(), "out"))
}

/// Copies row `index` of the study to `*out` (`VQ_STATUS_INDEX_OUT_OF_RANGE` when
/// `index >= vq_study_row_count`).
#[no_mangle]
pub unsafe extern "C" fn vq_study_row_at(
    study: *const vq_study,
    index: usize,
    out: *mut vq_study_row,
) -> vq_status {
    guard(|| {
        let s = borrow(study, "study")?;
        check_out(out, "out")?;
        let r = s.rows.get(index).ok_or_else(|| {
            Error::index(format!(
                "row {index} out of range (the study has {} rows)",
                s.rows.len()
            ))
        })?;
        write_out(out, *r, "out")
    })
}

/// Borrows all rows: `*rows` receives a pointer to `*count` consecutive rows (in the order of
/// `vq_study_row_at`), valid until the study is freed.
#[no_mangle]
pub unsafe extern "C" fn vq_study_rows(
    study: *const vq_study,
    rows: *mut *const vq_study_row,
    count: *mut usize,
) -> vq_status {
    guard(|| {
        let s = borrow(study, "study")?;
        check_out(rows, "rows")?;
        check_out(count, "count")?;
        write_out(rows, s.rows.as_ptr(), "rows")?;
        write_out(count, s.rows.len(), "count")
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ptr::{null, null_mut};

    fn msg() -> String {
        unsafe { CStr::from_ptr(super::super::vq_last_error_message()) }
            .to_string_lossy()
            .into_owned()
    }

    #[test]
    fn generator_values_names_and_round_trips() {
        for (k, g) in Generator::ALL.into_iter().enumerate() {
            let c = c_generator(g);
            assert_eq!(generator_of(c, "g").unwrap(), g);
            let name = unsafe { CStr::from_ptr(vq_generator_name(c)) };
            assert_eq!(name.to_str().unwrap(), g.name());
            assert_eq!(c as usize, k, "VQ_GENERATOR_* follow Generator::ALL");
            let mut back = 99;
            assert_eq!(
                unsafe { vq_generator_from_name(name.as_ptr(), &mut back) },
                vq_status::VQ_STATUS_OK
            );
            assert_eq!(back, c);
        }
        assert!(vq_generator_name(VQ_GENERATOR_COUNT).is_null());
        assert!(vq_generator_name(u32::MAX).is_null());
        let mut g = 99;
        unsafe {
            assert_eq!(
                vq_generator_from_name(c" Edge ".as_ptr(), &mut g),
                vq_status::VQ_STATUS_OK
            );
            assert_eq!(g, VQ_GENERATOR_EDGE);
            assert_eq!(
                vq_generator_from_name(c"nope".as_ptr(), &mut g),
                vq_status::VQ_STATUS_INVALID_ARGUMENT
            );
            assert!(msg().contains("poisson"), "{}", msg());
            assert_eq!(
                vq_generator_from_name(null(), &mut g),
                vq_status::VQ_STATUS_NULL_POINTER
            );
            let mut buf = [99u32; 4];
            let mut n = 0;
            assert_eq!(
                vq_paper_generators(null_mut(), 0, &mut n),
                vq_status::VQ_STATUS_BUFFER_TOO_SMALL
            );
            assert_eq!(n, 4);
            assert_eq!(
                vq_paper_generators(buf.as_mut_ptr(), 4, &mut n),
                vq_status::VQ_STATUS_OK
            );
            assert_eq!(
                buf,
                [
                    VQ_GENERATOR_CORNER,
                    VQ_GENERATOR_EDGE,
                    VQ_GENERATOR_DOMINANT,
                    VQ_GENERATOR_KEYPOINT
                ]
            );
        }
    }

    #[test]
    fn study_through_the_c_abi_matches_the_rust_study() {
        let (w, h, stride) = (64usize, 48usize, 70usize);
        let data: Vec<u8> = (0..stride * h)
            .map(|p| {
                let (x, y) = ((p % stride) as f64, (p / stride) as f64);
                (128.0 + 90.0 * (x / 6.0).sin() * (y / 9.0).cos()) as u8
            })
            .collect();
        let view = vq_gray_view {
            data: data.as_ptr(),
            width: w,
            height: h,
            stride,
        };
        let gens = [VQ_GENERATOR_GRID, VQ_GENERATOR_CORNER, VQ_GENERATOR_GRID];
        let mut s: *mut vq_study = null_mut();
        unsafe {
            assert_eq!(
                vq_study_new(&view, gens.as_ptr(), 3, 2, &mut s),
                vq_status::VQ_STATUS_OK,
                "{}",
                msg()
            );
            let mut n = 0;
            assert_eq!(vq_study_row_count(s, &mut n), vq_status::VQ_STATUS_OK);
            assert_eq!(n, 6);
            let gv = crate::image::GrayView::new(&data, w, h, stride).unwrap();
            let rust = study::study(
                &gv,
                &[Generator::Grid, Generator::Corner, Generator::Grid],
                2,
            )
            .unwrap();
            let mut rows: *const vq_study_row = null();
            let mut count = 0;
            assert_eq!(
                vq_study_rows(s, &mut rows, &mut count),
                vq_status::VQ_STATUS_OK
            );
            assert_eq!(count, 6);
            for (i, r) in rust.iter().enumerate() {
                let mut c = std::mem::zeroed::<vq_study_row>();
                assert_eq!(vq_study_row_at(s, i, &mut c), vq_status::VQ_STATUS_OK);
                assert_eq!(c, *rows.add(i));
                assert_eq!(c.generator, c_generator(r.generator));
                assert_eq!(c.centroidal_steps, r.centroidal_steps);
                assert_eq!((c.sites, c.cells), (r.sites, r.cells));
                assert_eq!(c.q_all, r.q_all);
                assert_eq!(c.interior_q_all.to_bits(), r.interior_q_all.to_bits());
                assert_eq!((c.min, c.max, c.std_dev), (r.min, r.max, r.std_dev));
                assert_eq!(c.histogram.as_slice(), r.histogram.as_slice());
                assert_eq!(c.histogram.iter().sum::<u64>() as usize, c.cells);
            }
            let mut c = std::mem::zeroed::<vq_study_row>();
            assert_eq!(
                vq_study_row_at(s, 6, &mut c),
                vq_status::VQ_STATUS_INDEX_OUT_OF_RANGE
            );
            assert!(msg().contains("row 6"), "{}", msg());
            assert_eq!(
                vq_study_row_at(s, 0, null_mut()),
                vq_status::VQ_STATUS_NULL_POINTER
            );
            vq_study_free(s);

            // Bad values are rejected before any work, with the index; out is reset to NULL.
            let mut s = std::ptr::dangling_mut::<vq_study>();
            let bad = [VQ_GENERATOR_EDGE, VQ_GENERATOR_COUNT];
            assert_eq!(
                vq_study_new(&view, bad.as_ptr(), 2, 0, &mut s),
                vq_status::VQ_STATUS_INVALID_ARGUMENT
            );
            assert!(s.is_null());
            assert!(msg().contains("generators[1]") && msg().contains("11"));
            assert_eq!(
                vq_study_new(&view, gens.as_ptr(), 0, 0, &mut s),
                vq_status::VQ_STATUS_INVALID_ARGUMENT
            );
            assert_eq!(
                vq_study_new(&view, null(), 1, 0, &mut s),
                vq_status::VQ_STATUS_NULL_POINTER
            );
            assert_eq!(
                vq_study_new(null(), gens.as_ptr(), 1, 0, &mut s),
                vq_status::VQ_STATUS_NULL_POINTER
            );
            assert_eq!(
                vq_study_new(&view, gens.as_ptr(), 1, 0, null_mut()),
                vq_status::VQ_STATUS_NULL_POINTER
            );
            assert_eq!(
                vq_study_row_count(null(), &mut n),
                vq_status::VQ_STATUS_NULL_POINTER
            );
            vq_study_free(null_mut());
        }
    }
}
