//! C API of the study ([`crate::study`]): the paper's experiment in one call. Every chosen site
//! generator runs on an image, its sites and (optionally) its centroid sites are tessellated,
//! and each tessellation is summarised in one row.
//!
//! Generators cross the boundary as plain integers ([`vq_generator`]), never as a Rust enum:
//! whatever value a C caller passes is checked before it is used; so does the Lloyd density
//! ([`vq_density_kind`]).
//!
//! Every parameter of the study ([`StudyParams`]) is a field of [`vq_study_params`], which
//! starts with its `struct_size` so that fields can be appended without breaking the ABI:
//! `read_params` copies the caller's prefix over this version's defaults. The fields map to
//! the dotted names of [`PARAMS`] through one table (`c_fields!`), which `vq_study_params_set`,
//! `vq_study_params_get` and the defaults share.

use super::image::{gray_view, vq_gray_view};
use super::keypoints::{vq_sift_params, vq_sift_params_default};
use super::patterns::vq_site_cap;
use super::sites::{
    vq_canny_params, vq_canny_params_default, vq_gftt_params, vq_gftt_params_default,
    VQ_THINNING_NONE,
};
use super::{
    borrow, borrow_slice, check_out, fill_buffer, guard, guard_new, guard_value, null_error,
    vq_status, write_out,
};
use crate::error::{Error, Result};
use crate::study::params::DensityKind;
use crate::study::{self, Generator, ParamValue, StudyConfig, StudyParams, StudyRow, PARAMS};
use std::ffi::{c_char, CStr};

/// A site generator of the study: one of the `VQ_GENERATOR_*` values (0 to
/// `VQ_GENERATOR_COUNT - 1`). A plain integer rather than a C enum, so that every value a caller
/// passes can be checked: any other value is rejected with `VQ_STATUS_INVALID_ARGUMENT`. The
/// parameters given on each value are the defaults (`vq_study_params_default()`);
/// `vq_study_new_with_params` takes others.
pub type vq_generator = u32;

/// `goodFeaturesToTrack` corners with OpenCV's defaults and no corner limit (quality level
/// 0.01, minimum distance 1, block 3, gradient 3, minimum eigenvalue).
pub const VQ_GENERATOR_CORNER: vq_generator = 0;
/// 3x3 maxima of the Harris response (block 2, aperture 3, k 0.04) above 0.01 of its maximum.
pub const VQ_GENERATOR_HARRIS: vq_generator = 1;
/// Canny (50, 150) edge pixels, at most 4000 spread evenly over the image.
pub const VQ_GENERATOR_EDGE: vq_generator = 2;
/// DoG keypoints as OpenCV's SIFT detector with its defaults (duplicate locations merged).
pub const VQ_GENERATOR_KEYPOINT: vq_generator = 3;
/// Pixels at the displaced modal intensity `M - a`, or `M + a` when `a > M` (`a = 10`), at most
/// 2000 spread evenly over the image.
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

/// Most Lloyd counts a `vq_study_params` holds (`lloyd_steps`).
pub const VQ_STUDY_MAX_LLOYD_COUNTS: usize = 16;

/// The density of the study's Lloyd steps: one of the `VQ_DENSITY_*` values. A plain integer
/// rather than a C enum, so that every value a caller stores can be checked: any other value is
/// rejected with `VQ_STATUS_INVALID_ARGUMENT`.
pub type vq_density_kind = u32;

/// `rho = max(I, lloyd_floor)`: bright pixels weigh most (the paper's choice; the default).
pub const VQ_DENSITY_INTENSITY: vq_density_kind = 0;
/// `rho = max(255 - I, lloyd_floor)`: dark pixels weigh most.
pub const VQ_DENSITY_INVERTED: vq_density_kind = 1;
/// `rho = 1` (`lloyd_floor` unused).
pub const VQ_DENSITY_UNIFORM: vq_density_kind = 2;

const _: () = assert!(DensityKind::ALL.len() == 3);

/// The Rust density of a C value (exhaustive over `DensityKind` by the match of `c_density`).
fn density_kind_of(d: vq_density_kind) -> Option<DensityKind> {
    match d {
        VQ_DENSITY_INTENSITY => Some(DensityKind::Intensity),
        VQ_DENSITY_INVERTED => Some(DensityKind::Inverted),
        VQ_DENSITY_UNIFORM => Some(DensityKind::Uniform),
        _ => None,
    }
}

/// The C value of a density (exhaustive: a new kind fails to compile here).
fn c_density(d: DensityKind) -> vq_density_kind {
    match d {
        DensityKind::Intensity => VQ_DENSITY_INTENSITY,
        DensityKind::Inverted => VQ_DENSITY_INVERTED,
        DensityKind::Uniform => VQ_DENSITY_UNIFORM,
    }
}

/// Every parameter of the study (`vq_study_new_with_params`), one field per dotted parameter
/// name of the study file and of `vq study --set` (given with its default in each field's
/// documentation).
///
/// Initialise it with `vq_study_params_default()`, never with `{0}` or `memset`: the defaults
/// are not zeros, and `struct_size` must be set. Then change fields directly, or by name with
/// `vq_study_params_set(&p, "edge.low", "30")`, which checks the value at once (fields written
/// directly are checked by `vq_study_new_with_params`).
///
/// Versions: `struct_size` is the size of the struct the caller was compiled with
/// (`sizeof(vq_study_params)`, as `vq_study_params_default()` sets it). Later versions of the
/// library only append fields, so a program built against this header keeps working with them:
/// they read the fields it knows and use the defaults for the rest. A `struct_size` smaller than
/// this first version's size is rejected with `VQ_STATUS_INVALID_ARGUMENT` (there is no older
/// version), and so is one larger than the library's own `vq_study_params` (the program was
/// built against a newer header than the library it runs with).
///
/// Value rules (checked by `vq_study_new_with_params`, which names the first bad field): the
/// range of each parameter is that of `vq study --set`; a NaN or infinite value in a
/// floating-point field gives `VQ_STATUS_NON_FINITE`, any other bad value
/// `VQ_STATUS_INVALID_ARGUMENT`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct vq_study_params {
    /// `sizeof(vq_study_params)` of the caller's header (see above).
    pub struct_size: usize,
    /// The `corner` generator (`goodFeaturesToTrack`): `max_corners` (`corner.max_corners`,
    /// default 0: no limit), `quality_level` (`corner.quality_level`, default 0.01, in (0, 1]),
    /// `min_distance` (`corner.min_distance`, default 1), `block_size` (`corner.block_size`,
    /// default 3), `gradient_size` (`corner.gradient_size`, default 3), `use_harris`
    /// (`corner.use_harris`, default false), `harris_k` (`corner.k`, default 0.04). Equal to
    /// `vq_gftt_params_default()` by default.
    pub corner: vq_gftt_params,
    /// `harris`: size of the averaging block of `cornerHarris`, 1 to 255 (`harris.block_size`,
    /// default 2).
    pub harris_block_size: usize,
    /// `harris`: Sobel aperture of `cornerHarris`, 3, 5 or 7 (`harris.aperture_size`, default 3).
    pub harris_aperture_size: usize,
    /// `harris`: Harris free parameter (`harris.k`, default 0.04).
    pub harris_k: f64,
    /// `harris`: 3x3 maxima weaker than `harris_quality_level` times the largest response are
    /// dropped, in (0, 1] (`harris.quality_level`, default 0.01).
    pub harris_quality_level: f64,
    /// The `edge` generator's Canny detector: `low_threshold` (`edge.low`, default 50),
    /// `high_threshold` (`edge.high`, default 150), `aperture_size` (`edge.aperture_size`,
    /// default 3), `l2_gradient` (`edge.l2_gradient`, default false). Its `thinning` must stay
    /// `VQ_THINNING_NONE` and `thinning_value` 0 (the study caps edge sites with
    /// `edge_max_sites`). Equal to `vq_canny_params_default()` by default.
    pub edge_canny: vq_canny_params,
    /// `edge`: at most this many edge pixels, spread evenly over the image along a Hilbert
    /// curve; 0: all (`edge.max_sites`, default 4000).
    pub edge_max_sites: usize,
    /// The `keypoint` generator (DoG keypoints as OpenCV's SIFT): `n_features`
    /// (`keypoint.n_features`, default 0: all), `n_octave_layers` (`keypoint.n_octave_layers`,
    /// default 3), `contrast_threshold` (`keypoint.contrast_threshold`, default 0.04),
    /// `edge_threshold` (`keypoint.edge_threshold`, default 10), `sigma` (`keypoint.sigma`,
    /// default 1.6), `upsample` (`keypoint.upsample`, default true). Equal to
    /// `vq_sift_params_default()` by default.
    pub keypoint: vq_sift_params,
    /// `dominant`: the displacement `a`, 0 to 255: sites at intensity `M - a`, or `M + a` when
    /// `M - a < 0` (`dominant.a`, default 10).
    pub dominant_a: u32,
    /// `dominant`: the cap, `max_count` (`dominant.max_sites`, default 2000; 0: no limit) and
    /// `min_spacing` (`dominant.min_spacing`, default 0).
    pub dominant_cap: vq_site_cap,
    /// `modal`: the cap, `max_count` (`modal.max_sites`, default 2000) and `min_spacing`
    /// (`modal.min_spacing`, default 0).
    pub modal_cap: vq_site_cap,
    /// `extrema`: the cap of each group (minimum, maximum), `max_count` (`extrema.max_sites`,
    /// default 2000) and `min_spacing` (`extrema.min_spacing`, default 0).
    pub extrema_cap: vq_site_cap,
    /// `random`: number of uniform random sites (`random.count`, default 500).
    pub random_count: usize,
    /// `random`: seed, SplitMix64, the same sites on every platform, 0 to 2^63 - 1 (a TOML
    /// integer) (`random.seed`, default 1).
    pub random_seed: u64,
    /// `grid`: about this many sites, at least 1 (`grid.count`, default 500).
    pub grid_count: usize,
    /// `hex`: about this many sites, at least 1 (`hex.count`, default 500).
    pub hex_count: usize,
    /// `poisson`: roughly this many sites, at least 1 (`poisson.count`, default 500).
    pub poisson_count: usize,
    /// `poisson`: candidates tried around each site, 1 to 10000 (`poisson.attempts`, default 30).
    pub poisson_attempts: usize,
    /// `poisson`: seed, 0 to 2^63 - 1 (`poisson.seed`, default 1).
    pub poisson_seed: u64,
    /// Number of entries of `lloyd_steps` used, 0 to `VQ_STUDY_MAX_LLOYD_COUNTS`.
    pub n_lloyd_steps: usize,
    /// The Lloyd counts of the centroid-site rows, `lloyd_steps[0]` to
    /// `lloyd_steps[n_lloyd_steps - 1]`, each 0 to 10000: after each generator's own row, one
    /// row per count, increasing, 0s and repeats ignored; all computed in one run of the largest
    /// (`lloyd.steps`, default 1: one count, 1, so `n_lloyd_steps` is 1). As text: `"0,1,3"`.
    pub lloyd_steps: [usize; VQ_STUDY_MAX_LLOYD_COUNTS],
    /// The density of the Lloyd steps, a `VQ_DENSITY_*` value (`lloyd.density`, default
    /// intensity: `VQ_DENSITY_INTENSITY`; as text `intensity`, `inverted` or `uniform`).
    pub lloyd_density: vq_density_kind,
    /// The smallest density value, `rho = max(.., lloyd_floor)`, >= 0 (`lloyd.floor`, default 1).
    pub lloyd_floor: f64,
}

/// The size of the first version of `vq_study_params`: the smallest `struct_size` accepted, for
/// ever. Written as the end of its last field (rounded up to the struct's alignment, as
/// `sizeof` is) so that it stays right when fields are appended.
const STUDY_PARAMS_V1_SIZE: usize = {
    let end = std::mem::offset_of!(vq_study_params, lloyd_floor) + std::mem::size_of::<f64>();
    let align = std::mem::align_of::<vq_study_params>();
    end.div_ceil(align) * align
};

const _: () = assert!(STUDY_PARAMS_V1_SIZE == std::mem::size_of::<vq_study_params>());

/// The C struct's field (after `params->`) and the Rust field of every parameter of `PARAMS`
/// but `lloyd.steps` and `lloyd.density`, whose C forms differ (an array and a checked integer).
macro_rules! c_fields {
    ($( $name:literal => $c0:ident $(. $c:ident)* = $($r:ident).+ ; )*) => {
        /// `(dotted name, C field)` of the plain parameters.
        const C_FIELDS: &[(&str, &str)] =
            &[$(($name, concat!(stringify!($c0) $(, ".", stringify!($c))*))),*];

        /// Copies every plain parameter from the C struct.
        fn load_plain(c: &vq_study_params, p: &mut StudyParams) {
            $( p $(.$r)+ = c.$c0 $(.$c)*; )*
        }

        /// Copies the plain parameter `name` to the C struct; false when it is not one.
        fn store_plain(c: &mut vq_study_params, p: &StudyParams, name: &str) -> bool {
            match name {
                $( $name => {
                    c.$c0 $(.$c)* = p $(.$r)+;
                    true
                } )*
                _ => false,
            }
        }
    };
}

c_fields! {
    "corner.max_corners" => corner.max_corners = corner.max_corners;
    "corner.quality_level" => corner.quality_level = corner.quality_level;
    "corner.min_distance" => corner.min_distance = corner.min_distance;
    "corner.block_size" => corner.block_size = corner.block_size;
    "corner.gradient_size" => corner.gradient_size = corner.gradient_size;
    "corner.use_harris" => corner.use_harris = corner.use_harris;
    "corner.k" => corner.harris_k = corner.k;
    "harris.block_size" => harris_block_size = harris.block_size;
    "harris.aperture_size" => harris_aperture_size = harris.aperture_size;
    "harris.k" => harris_k = harris.k;
    "harris.quality_level" => harris_quality_level = harris.quality_level;
    "edge.low" => edge_canny.low_threshold = edge.canny.low;
    "edge.high" => edge_canny.high_threshold = edge.canny.high;
    "edge.aperture_size" => edge_canny.aperture_size = edge.canny.aperture_size;
    "edge.l2_gradient" => edge_canny.l2_gradient = edge.canny.l2_gradient;
    "edge.max_sites" => edge_max_sites = edge.max_sites;
    "keypoint.n_features" => keypoint.n_features = keypoint.n_features;
    "keypoint.n_octave_layers" => keypoint.n_octave_layers = keypoint.n_octave_layers;
    "keypoint.contrast_threshold" => keypoint.contrast_threshold = keypoint.contrast_threshold;
    "keypoint.edge_threshold" => keypoint.edge_threshold = keypoint.edge_threshold;
    "keypoint.sigma" => keypoint.sigma = keypoint.sigma;
    "keypoint.upsample" => keypoint.upsample = keypoint.upsample;
    "dominant.a" => dominant_a = dominant.a;
    "dominant.max_sites" => dominant_cap.max_count = dominant.cap.max_count;
    "dominant.min_spacing" => dominant_cap.min_spacing = dominant.cap.min_spacing;
    "modal.max_sites" => modal_cap.max_count = modal.cap.max_count;
    "modal.min_spacing" => modal_cap.min_spacing = modal.cap.min_spacing;
    "extrema.max_sites" => extrema_cap.max_count = extrema.cap.max_count;
    "extrema.min_spacing" => extrema_cap.min_spacing = extrema.cap.min_spacing;
    "random.count" => random_count = random.count;
    "random.seed" => random_seed = random.seed;
    "grid.count" => grid_count = grid.count;
    "hex.count" => hex_count = hex.count;
    "poisson.count" => poisson_count = poisson.count;
    "poisson.attempts" => poisson_attempts = poisson.attempts;
    "poisson.seed" => poisson_seed = poisson.seed;
    "lloyd.floor" => lloyd_floor = lloyd.floor;
}

/// The C field of a parameter, for messages (`edge_canny.low_threshold`).
fn c_field(name: &str) -> &'static str {
    match name {
        "lloyd.steps" => "lloyd_steps",
        "lloyd.density" => "lloyd_density",
        _ => C_FIELDS
            .iter()
            .find(|(n, _)| *n == name)
            .map_or("?", |(_, f)| f),
    }
}

/// The parameters of a C struct, with the fields that have no Rust value (a `lloyd_density`
/// that is no `VQ_DENSITY_*`, an `n_lloyd_steps` over the array) left at their defaults and
/// reported in `bad` (dotted name, error).
struct Loaded {
    params: StudyParams,
    bad: Vec<(&'static str, Error)>,
}

fn load(c: &vq_study_params) -> Loaded {
    let mut params = StudyParams::default();
    let mut bad = Vec::new();
    load_plain(c, &mut params);
    if c.n_lloyd_steps <= VQ_STUDY_MAX_LLOYD_COUNTS {
        params.lloyd.steps = c.lloyd_steps[..c.n_lloyd_steps].to_vec();
    } else {
        bad.push((
            "lloyd.steps",
            Error::invalid(format!(
                "`params->n_lloyd_steps` (lloyd.steps) is {}, more than \
                 VQ_STUDY_MAX_LLOYD_COUNTS ({VQ_STUDY_MAX_LLOYD_COUNTS})",
                c.n_lloyd_steps
            )),
        ));
    }
    match density_kind_of(c.lloyd_density) {
        Some(d) => params.lloyd.density = d,
        None => bad.push((
            "lloyd.density",
            Error::invalid(format!(
                "`params->lloyd_density` (lloyd.density) is {}, not a vq_density_kind (expected \
                 VQ_DENSITY_INTENSITY (0), VQ_DENSITY_INVERTED (1) or VQ_DENSITY_UNIFORM (2))",
                c.lloyd_density
            )),
        )),
    }
    Loaded { params, bad }
}

/// Copies parameter `name` (a canonical `PARAMS` name) of `p` to the C struct.
fn store(c: &mut vq_study_params, p: &StudyParams, name: &str) -> Result<()> {
    match name {
        "lloyd.steps" => {
            let steps = &p.lloyd.steps;
            if steps.len() > VQ_STUDY_MAX_LLOYD_COUNTS {
                return Err(Error::invalid(format!(
                    "lloyd.steps: {} counts do not fit vq_study_params (at most \
                     VQ_STUDY_MAX_LLOYD_COUNTS, {VQ_STUDY_MAX_LLOYD_COUNTS})",
                    steps.len()
                )));
            }
            c.lloyd_steps = [0; VQ_STUDY_MAX_LLOYD_COUNTS];
            c.lloyd_steps[..steps.len()].copy_from_slice(steps);
            c.n_lloyd_steps = steps.len();
        }
        "lloyd.density" => c.lloyd_density = c_density(p.lloyd.density),
        _ => {
            if !store_plain(c, p, name) {
                return Err(Error::internal(format!(
                    "{name}: no field of vq_study_params holds this parameter"
                )));
            }
        }
    }
    Ok(())
}

/// A struct of this version's size with zeros in every parameter: the base of `c_params`.
fn blank_params() -> vq_study_params {
    let cap = vq_site_cap {
        max_count: 0,
        min_spacing: 0.0,
    };
    vq_study_params {
        struct_size: std::mem::size_of::<vq_study_params>(),
        corner: vq_gftt_params_default(),
        harris_block_size: 0,
        harris_aperture_size: 0,
        harris_k: 0.0,
        harris_quality_level: 0.0,
        edge_canny: vq_canny_params_default(),
        edge_max_sites: 0,
        keypoint: vq_sift_params_default(),
        dominant_a: 0,
        dominant_cap: cap,
        modal_cap: cap,
        extrema_cap: cap,
        random_count: 0,
        random_seed: 0,
        grid_count: 0,
        hex_count: 0,
        poisson_count: 0,
        poisson_attempts: 0,
        poisson_seed: 0,
        n_lloyd_steps: 0,
        lloyd_steps: [0; VQ_STUDY_MAX_LLOYD_COUNTS],
        lloyd_density: VQ_DENSITY_INTENSITY,
        lloyd_floor: 0.0,
    }
}

/// The C struct of `p` (every parameter), of this version's size.
fn c_params(p: &StudyParams) -> Result<vq_study_params> {
    let mut c = blank_params();
    for k in PARAMS {
        store(&mut c, p, k.name)?;
    }
    Ok(c)
}

/// The checked parameters of a C struct: every field that has no Rust value, a thinning set in
/// `edge_canny`, then every parameter against its range (NaN and infinities: `NonFinite`),
/// each error naming the C field and the parameter.
fn params_of(c: &vq_study_params) -> Result<StudyParams> {
    let Loaded { params, bad } = load(c);
    if let Some((_, e)) = bad.into_iter().next() {
        return Err(e);
    }
    if c.edge_canny.thinning != VQ_THINNING_NONE || c.edge_canny.thinning_value != 0 {
        return Err(Error::invalid(format!(
            "`params->edge_canny.thinning` is {} and `thinning_value` {}: the study does not \
             thin with them (it caps the edge sites with `edge_max_sites`, edge.max_sites), so \
             they must stay VQ_THINNING_NONE and 0",
            c.edge_canny.thinning, c.edge_canny.thinning_value
        )));
    }
    for k in PARAMS {
        let v = k.get(&params);
        if let ParamValue::Float(x) = v {
            if !x.is_finite() {
                return Err(Error::non_finite(format!(
                    "`params->{}` ({}) is {x}, not finite",
                    c_field(k.name),
                    k.name
                )));
            }
        }
        k.kind.parse(&v.to_string()).map_err(|e| {
            Error::invalid(format!(
                "`params->{}` ({}): {e} (expected {})",
                c_field(k.name),
                k.name,
                k.kind
            ))
        })?;
    }
    params.validate()?;
    Ok(params)
}

/// Reads the caller's struct: checks `struct_size`, then copies the caller's `struct_size`
/// bytes over this version's defaults (so a smaller, older struct keeps the defaults of the
/// fields it lacks). Returns the struct and the caller's size.
unsafe fn read_params(p: *const vq_study_params, name: &str) -> Result<(vq_study_params, usize)> {
    if p.is_null() {
        return Err(null_error(name));
    }
    let size = std::ptr::read_unaligned(p.cast::<usize>());
    let own = std::mem::size_of::<vq_study_params>();
    if size < STUDY_PARAMS_V1_SIZE {
        return Err(Error::invalid(format!(
            "`{name}->struct_size` is {size}, smaller than the first vq_study_params \
             ({STUDY_PARAMS_V1_SIZE} bytes; there is no older version): set it to \
             sizeof(vq_study_params), as vq_study_params_default() does"
        )));
    }
    if size > own {
        return Err(Error::invalid(format!(
            "`{name}->struct_size` is {size}, larger than this library's vq_study_params \
             ({own} bytes): the header is newer than the library"
        )));
    }
    let mut c = vq_study_params_default();
    std::ptr::copy_nonoverlapping(
        p.cast::<u8>(),
        (&mut c as *mut vq_study_params).cast::<u8>(),
        size,
    );
    Ok((c, size))
}

/// A NUL-terminated UTF-8 argument.
unsafe fn c_str<'a>(s: *const c_char, name: &str) -> Result<&'a str> {
    if s.is_null() {
        return Err(null_error(name));
    }
    CStr::from_ptr(s)
        .to_str()
        .map_err(|_| Error::invalid(format!("`{name}` is not valid UTF-8")))
}

/// The default parameters of the study, those of `vq study` and of `vq_study_new`, with
/// `struct_size = sizeof(vq_study_params)`: each field's documentation gives its default.
#[no_mangle]
pub extern "C" fn vq_study_params_default() -> vq_study_params {
    // Every parameter has its field and the default fits (both tested), so this never falls
    // back to the blank struct.
    guard_value(blank_params(), || {
        c_params(&StudyParams::default()).unwrap_or_else(|_| blank_params())
    })
}

/// Sets one parameter of `*params` by its dotted name (`"edge.low"`, `"lloyd.steps"`, ... as
/// the documentation of each field gives them; surrounding white space ignored) from its text
/// form (`"30"`, `"true"`, `"0,1,3"`, `"uniform"`), as `vq study --set NAME=VALUE` does. The value
/// is checked at once; on any error `*params` is unchanged.
///
/// Errors: NULL `params`, `name` or `value` (`VQ_STATUS_NULL_POINTER`); a bad `struct_size`, a
/// name or value that is not UTF-8, an unknown name (the message lists the valid names), a
/// value of the wrong kind or out of range (the message says what is expected; `"nan"` too),
/// more than `VQ_STUDY_MAX_LLOYD_COUNTS` Lloyd counts (`VQ_STATUS_INVALID_ARGUMENT`).
#[no_mangle]
pub unsafe extern "C" fn vq_study_params_set(
    params: *mut vq_study_params,
    name: *const c_char,
    value: *const c_char,
) -> vq_status {
    guard(|| {
        let (mut c, size) = read_params(params, "params")?;
        let name = c_str(name, "name")?;
        let value = c_str(value, "value")?;
        let key = study::param(name)?;
        // The other fields keep their C values, even those without a Rust value.
        let mut p = load(&c).params;
        p.set(key.name, value)?;
        store(&mut c, &p, key.name)?;
        std::ptr::copy_nonoverlapping(
            (&c as *const vq_study_params).cast::<u8>(),
            params.cast::<u8>(),
            size,
        );
        Ok(())
    })
}

/// Writes the text form of parameter `name` of `*params` (as `vq_study_params_set` reads it:
/// `"30"`, `"0.04"`, `"true"`, `"0,1,3"`, `"uniform"`), NUL-terminated, to `buffer`, and its size
/// in bytes with the NUL to `*size`. With `capacity < *size` only `*size` is written and
/// `VQ_STATUS_BUFFER_TOO_SMALL` returned (so `buffer = NULL, capacity = 0` queries the size).
/// Values are written as they are, checked or not (a NaN field gives `"NaN"`).
///
/// Errors: NULL `params`, `name` or `size`; a bad `struct_size`, an unknown name, a
/// `lloyd_density` that is no `VQ_DENSITY_*` value or an `n_lloyd_steps` over
/// `VQ_STUDY_MAX_LLOYD_COUNTS` when that parameter is asked for (`VQ_STATUS_INVALID_ARGUMENT`).
#[no_mangle]
pub unsafe extern "C" fn vq_study_params_get(
    params: *const vq_study_params,
    name: *const c_char,
    buffer: *mut c_char,
    capacity: usize,
    size: *mut usize,
) -> vq_status {
    guard(|| {
        let (c, _) = read_params(params, "params")?;
        let name = c_str(name, "name")?;
        check_out(size, "size")?;
        let key = study::param(name)?;
        let Loaded { params, bad } = load(&c);
        if let Some((_, e)) = bad.into_iter().find(|(n, _)| *n == key.name) {
            return Err(e);
        }
        let text = key.get(&params).to_string();
        let n = text.len() + 1;
        fill_buffer(
            buffer,
            capacity,
            size,
            n,
            text.bytes().chain(std::iter::once(0)).map(|b| b as c_char),
            || format!("the value of {} takes {n} bytes", key.name),
        )
    })
}

/// The generators of a C array, checked.
unsafe fn generators_of(generators: *const vq_generator, n: usize) -> Result<Vec<Generator>> {
    if n == 0 {
        return Err(Error::invalid(
            "n_generators is 0: choose at least one generator",
        ));
    }
    borrow_slice(generators, n, "generators")?
        .iter()
        .enumerate()
        .map(|(i, &g)| generator_of(g, &format!("generators[{i}]")))
        .collect()
}

/// The study rows of `generators` with `params`, or the first row's error.
fn run_study(
    view: &crate::image::GrayView<'_>,
    generators: Vec<Generator>,
    params: StudyParams,
) -> Result<vq_study> {
    let config = StudyConfig {
        generators,
        params,
        ..StudyConfig::default()
    };
    let rows = study::study_config(view, &config)?;
    if let Some(e) = rows.iter().find_map(|st| st.row.error.clone()) {
        return Err(e);
    }
    let rows = rows
        .iter()
        .map(|st| vq_study_row::try_from(&st.row))
        .collect::<Result<Vec<_>>>()?;
    Ok(vq_study { rows })
}

/// Runs the study on `image` with the parameters `*params` (NULL: `vq_study_params_default()`):
/// each of the `n_generators` generators (`VQ_GENERATOR_*` values; repeats allowed) computes its
/// sites with its fields of `params`, the sites are tessellated in the image rectangle, and so
/// are their centroid sites after each Lloyd count of `lloyd_steps` (one run of the largest,
/// under the density `lloyd_density` with `lloyd_floor`). The generators run in parallel; the
/// image and `params` are only read during the call. On success `*out` receives the rows: for
/// each generator in order, the row of its own sites, then one row per Lloyd count of
/// `lloyd_steps`, increasing, 0s and repeats ignored (so `n_generators * (1 + distinct nonzero
/// counts)` rows). On failure `*out` is set to NULL.
///
/// `params->struct_size` must be `sizeof(vq_study_params)` of a released header: smaller than
/// the first version's (this header's `sizeof`; there is no older version) or larger than the
/// library's own struct (a header newer than the library) is `VQ_STATUS_INVALID_ARGUMENT`.
///
/// Errors: NULL `image`, `image->data`, `generators` or `out` (`VQ_STATUS_NULL_POINTER`); an
/// empty image, a stride below the width, `n_generators == 0` or a value that is not a
/// generator (`VQ_STATUS_INVALID_ARGUMENT`, the message names the index); a bad field of
/// `params` (the message names the field and its parameter: `VQ_STATUS_NON_FINITE` for NaN or
/// infinity, else `VQ_STATUS_INVALID_ARGUMENT`); an image too small for a generator (the
/// keypoints need 14 x 14 with upsampling) or any other error of a generator or of the Lloyd
/// steps (the call fails with its status and message).
#[no_mangle]
pub unsafe extern "C" fn vq_study_new_with_params(
    image: *const vq_gray_view,
    generators: *const vq_generator,
    n_generators: usize,
    params: *const vq_study_params,
    out: *mut *mut vq_study,
) -> vq_status {
    guard_new(out, || {
        let view = gray_view(image, "image")?;
        let gens = generators_of(generators, n_generators)?;
        let p = if params.is_null() {
            StudyParams::default()
        } else {
            params_of(&read_params(params, "params")?.0)?
        };
        run_study(&view, gens, p)
    })
}

/// The study with the default parameters and `centroidal_steps` Lloyd steps:
/// `vq_study_new_with_params` with `vq_study_params_default()` whose `lloyd_steps` is the one
/// count `centroidal_steps` (0: no centroid row). Each of the `n_generators` generators
/// (`VQ_GENERATOR_*` values; repeats allowed) computes its sites with the defaults documented on
/// its value, the sites are tessellated in the image rectangle and, when `centroidal_steps > 0`,
/// so are their centroid sites after `centroidal_steps` Lloyd iterations under the density
/// `max(I, 1)`. The generators run in parallel; the image is only read during the call. On
/// success `*out` receives the rows: for each generator in order, the row of its sites, then
/// (when `centroidal_steps > 0`) the row of its centroid sites, so `n_generators` or
/// `2 * n_generators` rows. On failure `*out` is set to NULL.
///
/// Errors: NULL `image`, `image->data`, `generators` or `out` (`VQ_STATUS_NULL_POINTER`); an
/// empty image, a stride below the width, `n_generators == 0`, a value that is not a
/// generator (`VQ_STATUS_INVALID_ARGUMENT`, the message names the index) or
/// `centroidal_steps > 10000`; an image too small for a generator (the keypoints need 14 x 14)
/// or any error of a generator.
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
        let gens = generators_of(generators, n_generators)?;
        let mut p = StudyParams::default();
        p.set("lloyd.steps", &centroidal_steps.to_string())
            .map_err(|e| {
                Error::new(
                    e.kind(),
                    format!("centroidal_steps is {centroidal_steps}: {}", e.message()),
                )
            })?;
        run_study(&view, gens, p)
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

    // ---- vq_study_params ---------------------------------------------------------------------

    use crate::ffi::sites::VQ_THINNING_AT_MOST;

    /// Every field of the struct, comparable (the struct has padding, so no byte comparison).
    #[allow(clippy::type_complexity)]
    fn fields(
        c: &vq_study_params,
    ) -> (
        StudyParams,
        usize,
        (u32, usize),
        (usize, [usize; VQ_STUDY_MAX_LLOYD_COUNTS], u32),
    ) {
        (
            load(c).params,
            c.struct_size,
            (c.edge_canny.thinning, c.edge_canny.thinning_value),
            (c.n_lloyd_steps, c.lloyd_steps, c.lloyd_density),
        )
    }

    fn set(p: &mut vq_study_params, name: &str, value: &str) -> vq_status {
        let (n, v) = (
            std::ffi::CString::new(name).unwrap(),
            std::ffi::CString::new(value).unwrap(),
        );
        unsafe { vq_study_params_set(p, n.as_ptr(), v.as_ptr()) }
    }

    fn get(p: &vq_study_params, name: &str) -> std::result::Result<String, vq_status> {
        let n = std::ffi::CString::new(name).unwrap();
        let mut size = 0;
        let st = unsafe { vq_study_params_get(p, n.as_ptr(), null_mut(), 0, &mut size) };
        if st != vq_status::VQ_STATUS_BUFFER_TOO_SMALL {
            return Err(st);
        }
        let mut buf = vec![b'#' as c_char; size + 2];
        let mut again = 0;
        let st = unsafe { vq_study_params_get(p, n.as_ptr(), buf.as_mut_ptr(), size, &mut again) };
        assert_eq!(st, vq_status::VQ_STATUS_OK, "{}", msg());
        assert_eq!(again, size);
        assert_eq!(buf[size - 1], 0, "NUL-terminated");
        assert_eq!(buf[size], b'#' as c_char, "nothing written past the size");
        let s = unsafe { CStr::from_ptr(buf.as_ptr()) };
        Ok(s.to_str().unwrap().to_string())
    }

    #[test]
    fn defaults_match_study_params_default_field_by_field() {
        let c = vq_study_params_default();
        let d = StudyParams::default();
        assert_eq!(c.struct_size, std::mem::size_of::<vq_study_params>());
        assert_eq!(c.struct_size, STUDY_PARAMS_V1_SIZE);
        let g = &c.corner;
        assert_eq!(g.max_corners, d.corner.max_corners);
        assert_eq!(g.quality_level, d.corner.quality_level);
        assert_eq!(g.min_distance, d.corner.min_distance);
        assert_eq!(g.block_size, d.corner.block_size);
        assert_eq!(g.gradient_size, d.corner.gradient_size);
        assert_eq!(g.use_harris, d.corner.use_harris);
        assert_eq!(g.harris_k, d.corner.k);
        assert_eq!(c.harris_block_size, d.harris.block_size);
        assert_eq!(c.harris_aperture_size, d.harris.aperture_size);
        assert_eq!(c.harris_k, d.harris.k);
        assert_eq!(c.harris_quality_level, d.harris.quality_level);
        let e = &c.edge_canny;
        assert_eq!(e.low_threshold, d.edge.canny.low);
        assert_eq!(e.high_threshold, d.edge.canny.high);
        assert_eq!(e.aperture_size, d.edge.canny.aperture_size);
        assert_eq!(e.l2_gradient, d.edge.canny.l2_gradient);
        assert_eq!((e.thinning, e.thinning_value), (VQ_THINNING_NONE, 0));
        assert_eq!(c.edge_max_sites, d.edge.max_sites);
        let k = &c.keypoint;
        assert_eq!(k.n_features, d.keypoint.n_features);
        assert_eq!(k.n_octave_layers, d.keypoint.n_octave_layers);
        assert_eq!(k.contrast_threshold, d.keypoint.contrast_threshold);
        assert_eq!(k.edge_threshold, d.keypoint.edge_threshold);
        assert_eq!(k.sigma, d.keypoint.sigma);
        assert_eq!(k.upsample, d.keypoint.upsample);
        assert_eq!(c.dominant_a, d.dominant.a);
        assert_eq!(c.dominant_cap.max_count, d.dominant.cap.max_count);
        assert_eq!(c.dominant_cap.min_spacing, d.dominant.cap.min_spacing);
        assert_eq!(c.modal_cap.max_count, d.modal.cap.max_count);
        assert_eq!(c.modal_cap.min_spacing, d.modal.cap.min_spacing);
        assert_eq!(c.extrema_cap.max_count, d.extrema.cap.max_count);
        assert_eq!(c.extrema_cap.min_spacing, d.extrema.cap.min_spacing);
        assert_eq!(
            (c.random_count, c.random_seed),
            (d.random.count, d.random.seed)
        );
        assert_eq!((c.grid_count, c.hex_count), (d.grid.count, d.hex.count));
        assert_eq!(c.poisson_count, d.poisson.count);
        assert_eq!(c.poisson_attempts, d.poisson.attempts);
        assert_eq!(c.poisson_seed, d.poisson.seed);
        assert_eq!(&c.lloyd_steps[..c.n_lloyd_steps], d.lloyd.steps.as_slice());
        assert!(c.lloyd_steps[c.n_lloyd_steps..].iter().all(|&k| k == 0));
        assert_eq!(c.lloyd_density, VQ_DENSITY_INTENSITY);
        assert_eq!(density_kind_of(c.lloyd_density), Some(d.lloyd.density));
        assert_eq!(c.lloyd_floor, d.lloyd.floor);
        // The embedded structs are the defaults of their own functions.
        let (gd, cd, sd) = (
            vq_gftt_params_default(),
            vq_canny_params_default(),
            vq_sift_params_default(),
        );
        assert_eq!(
            (
                gd.max_corners,
                gd.quality_level,
                gd.min_distance,
                gd.harris_k
            ),
            (g.max_corners, g.quality_level, g.min_distance, g.harris_k)
        );
        assert_eq!(
            (cd.low_threshold, cd.high_threshold, cd.aperture_size),
            (e.low_threshold, e.high_threshold, e.aperture_size)
        );
        assert_eq!((sd.sigma, sd.upsample), (k.sigma, k.upsample));
        // The whole struct reads back as the defaults, and they are valid.
        assert_eq!(params_of(&c).unwrap(), d);
        assert_eq!(fields(&c).0, d);
        for k in PARAMS {
            assert_eq!(
                get(&c, k.name).unwrap(),
                k.default_value().to_string(),
                "{}",
                k.name
            );
        }
    }

    #[test]
    fn every_parameter_has_its_c_field_and_documented_default() {
        // C_FIELDS and the two special fields cover PARAMS exactly, once each.
        let mut names: Vec<&str> = C_FIELDS.iter().map(|(n, _)| *n).collect();
        names.extend(["lloyd.steps", "lloyd.density"]);
        names.sort_unstable();
        let mut all: Vec<&str> = PARAMS.iter().map(|k| k.name).collect();
        all.sort_unstable();
        assert_eq!(names, all);
        assert_eq!(c_field("edge.low"), "edge_canny.low_threshold");
        assert_eq!(c_field("corner.k"), "corner.harris_k");
        assert_eq!(c_field("lloyd.floor"), "lloyd_floor");
        // Each field's documentation gives its dotted name and default, as PARAMS has them.
        let source: String = include_str!("study.rs")
            .lines()
            .map(|l| l.trim().trim_start_matches("///").trim())
            .collect::<Vec<_>>()
            .join(" ");
        for k in PARAMS {
            let doc = format!("`{}`, default {}", k.name, k.default_value());
            assert!(
                source.contains(&doc),
                "the field of {} documents `{doc}`",
                k.name
            );
        }
        // The size of the first version is computed from its last field (see STUDY_PARAMS_V1_SIZE).
        assert_eq!(STUDY_PARAMS_V1_SIZE, std::mem::size_of::<vq_study_params>());
    }

    #[test]
    fn every_parameter_is_set_and_read_by_name() {
        let mut c = vq_study_params_default();
        // One value of every parameter (every kind), and the field it lands in.
        let ok = |st: vq_status| assert_eq!(st, vq_status::VQ_STATUS_OK, "{}", msg());
        ok(set(&mut c, "corner.max_corners", "100"));
        ok(set(&mut c, "corner.quality_level", "0.05"));
        ok(set(&mut c, "corner.min_distance", "10"));
        ok(set(&mut c, "corner.block_size", "5"));
        ok(set(&mut c, "corner.gradient_size", "7"));
        ok(set(&mut c, "corner.use_harris", "yes"));
        ok(set(&mut c, "corner.k", "-0.5"));
        ok(set(&mut c, "harris.block_size", "4"));
        ok(set(&mut c, "harris.aperture_size", "5"));
        ok(set(&mut c, "harris.k", "0.06"));
        ok(set(&mut c, "harris.quality_level", "1"));
        ok(set(&mut c, "edge.low", "30"));
        ok(set(&mut c, "edge.high", "90.5"));
        ok(set(&mut c, "edge.aperture_size", "5"));
        ok(set(&mut c, "edge.l2_gradient", "true"));
        ok(set(&mut c, "edge.max_sites", "0"));
        ok(set(&mut c, "keypoint.n_features", "300"));
        ok(set(&mut c, "keypoint.n_octave_layers", "4"));
        ok(set(&mut c, "keypoint.contrast_threshold", "0.03"));
        ok(set(&mut c, "keypoint.edge_threshold", "12"));
        ok(set(&mut c, "keypoint.sigma", "2.5"));
        ok(set(&mut c, "keypoint.upsample", "off"));
        ok(set(&mut c, "dominant.a", "20"));
        ok(set(&mut c, "dominant.max_sites", "1500"));
        ok(set(&mut c, "dominant.min_spacing", "2.5"));
        ok(set(&mut c, "modal.max_sites", "1000"));
        ok(set(&mut c, "modal.min_spacing", "1.5"));
        ok(set(&mut c, "extrema.max_sites", "800"));
        ok(set(&mut c, "extrema.min_spacing", "3"));
        ok(set(&mut c, "random.count", "250"));
        ok(set(&mut c, "random.seed", "9223372036854775807"));
        ok(set(&mut c, "grid.count", "100"));
        ok(set(&mut c, "hex.count", "200"));
        ok(set(&mut c, "poisson.count", "300"));
        ok(set(&mut c, "poisson.attempts", "15"));
        ok(set(&mut c, "poisson.seed", "7"));
        ok(set(&mut c, " lloyd.steps ", "0, 1,3,3"));
        ok(set(&mut c, "lloyd.density", "Uniform"));
        ok(set(&mut c, "lloyd.floor", "0.5"));
        let g = &c.corner;
        assert_eq!(
            (g.max_corners, g.quality_level, g.min_distance),
            (100, 0.05, 10.0)
        );
        assert_eq!(
            (g.block_size, g.gradient_size, g.use_harris, g.harris_k),
            (5, 7, true, -0.5)
        );
        assert_eq!((c.harris_block_size, c.harris_aperture_size), (4, 5));
        assert_eq!((c.harris_k, c.harris_quality_level), (0.06, 1.0));
        let e = &c.edge_canny;
        assert_eq!(
            (e.low_threshold, e.high_threshold, e.aperture_size),
            (30.0, 90.5, 5)
        );
        assert!(e.l2_gradient);
        assert_eq!((e.thinning, e.thinning_value), (VQ_THINNING_NONE, 0));
        assert_eq!(c.edge_max_sites, 0);
        let k = &c.keypoint;
        assert_eq!((k.n_features, k.n_octave_layers), (300, 4));
        assert_eq!(
            (k.contrast_threshold, k.edge_threshold, k.sigma),
            (0.03, 12.0, 2.5)
        );
        assert!(!k.upsample);
        assert_eq!(c.dominant_a, 20);
        assert_eq!(
            (c.dominant_cap.max_count, c.dominant_cap.min_spacing),
            (1500, 2.5)
        );
        assert_eq!(
            (c.modal_cap.max_count, c.modal_cap.min_spacing),
            (1000, 1.5)
        );
        assert_eq!(
            (c.extrema_cap.max_count, c.extrema_cap.min_spacing),
            (800, 3.0)
        );
        assert_eq!((c.random_count, c.random_seed), (250, i64::MAX as u64));
        assert_eq!((c.grid_count, c.hex_count), (100, 200));
        assert_eq!(
            (c.poisson_count, c.poisson_attempts, c.poisson_seed),
            (300, 15, 7)
        );
        assert_eq!(c.n_lloyd_steps, 4);
        assert_eq!(c.lloyd_steps[..5], [0, 1, 3, 3, 0]);
        assert_eq!((c.lloyd_density, c.lloyd_floor), (VQ_DENSITY_UNIFORM, 0.5));
        assert_eq!(c.struct_size, std::mem::size_of::<vq_study_params>());
        // Every value differs from its default, and reads back in its text form.
        let p = params_of(&c).unwrap();
        let d = StudyParams::default();
        for key in PARAMS {
            assert_ne!(key.get(&p), key.get(&d), "{} was set", key.name);
            assert_eq!(get(&c, key.name).unwrap(), key.get(&p).to_string());
        }
        assert_eq!(get(&c, "lloyd.steps").unwrap(), "0,1,3,3");
        assert_eq!(get(&c, "lloyd.density").unwrap(), "uniform");
        assert_eq!(get(&c, "edge.high").unwrap(), "90.5");
        // 16 counts fit, and an empty list is no count.
        let sixteen: Vec<String> = (1..=16).map(|k| k.to_string()).collect();
        ok(set(&mut c, "lloyd.steps", &sixteen.join(",")));
        assert_eq!(c.n_lloyd_steps, 16);
        assert_eq!(c.lloyd_steps[15], 16);
        ok(set(&mut c, "lloyd.steps", "5"));
        assert_eq!(
            (c.n_lloyd_steps, c.lloyd_steps[..3].to_vec()),
            (1, vec![5, 0, 0])
        );
        ok(set(&mut c, "lloyd.steps", ""));
        assert_eq!(c.n_lloyd_steps, 0);
        assert_eq!(get(&c, "lloyd.steps").unwrap(), "");
    }

    #[test]
    fn bad_names_and_values_leave_the_struct_unchanged() {
        use vq_status::*;
        let mut c = vq_study_params_default();
        assert_eq!(set(&mut c, "edge.low", "30"), VQ_STATUS_OK);
        let before = fields(&c);
        let seventeen: Vec<String> = (1..=17).map(|k| k.to_string()).collect();
        let seventeen = seventeen.join(",");
        // One bad value of every kind, and what the message says.
        for (name, value, expect) in [
            ("edge.lowest", "3", "edge.low, edge.high"),
            ("nothing", "3", "lloyd.floor"),
            ("corner.use_harris", "maybe", "true or false"),
            ("corner.max_corners", "-1", "not a non-negative integer"),
            ("corner.max_corners", "1.5", "not a non-negative integer"),
            ("corner.max_corners", "100000001", "out of range"),
            ("corner.block_size", "0", "from 1 to 255"),
            ("corner.gradient_size", "4", "one of 3, 5, 7"),
            ("corner.quality_level", "0", "> 0 and <= 1"),
            ("edge.low", "nan", "not finite"),
            ("edge.low", "inf", "not finite"),
            ("edge.low", "-3", ">= 0"),
            ("edge.high", "abc", "not a number"),
            ("keypoint.sigma", "33", "<= 32"),
            (
                "lloyd.density",
                "bright",
                "one of intensity, inverted, uniform",
            ),
            ("lloyd.steps", "1,x", "not a non-negative integer"),
            ("lloyd.steps", "1,20000", "out of range"),
            ("lloyd.steps", &seventeen, "VQ_STUDY_MAX_LLOYD_COUNTS"),
            ("dominant.a", "256", "from 0 to 255"),
            ("random.seed", "9223372036854775808", "out of range"),
            (
                "poisson.seed",
                "18446744073709551616",
                "not a non-negative integer",
            ),
        ] {
            assert_eq!(
                set(&mut c, name, value),
                VQ_STATUS_INVALID_ARGUMENT,
                "{name}={value}"
            );
            assert!(msg().contains(expect), "{name}={value}: {}", msg());
            assert_eq!(fields(&c), before, "{name}={value} changed nothing");
        }
        let (n, v) = (c"edge.low".as_ptr(), c"40".as_ptr());
        unsafe {
            assert_eq!(
                vq_study_params_set(null_mut(), n, v),
                VQ_STATUS_NULL_POINTER
            );
            assert_eq!(
                vq_study_params_set(&mut c, null(), v),
                VQ_STATUS_NULL_POINTER
            );
            assert!(msg().contains("`name`"), "{}", msg());
            assert_eq!(
                vq_study_params_set(&mut c, n, null()),
                VQ_STATUS_NULL_POINTER
            );
            assert!(msg().contains("`value`"), "{}", msg());
            let bad = [0xffu8 as c_char, 0];
            assert_eq!(
                vq_study_params_set(&mut c, n, bad.as_ptr()),
                VQ_STATUS_INVALID_ARGUMENT
            );
            assert!(msg().contains("UTF-8"), "{}", msg());
            assert_eq!(fields(&c), before);
            // get: unknown names, NULL pointers, a short buffer (only the size is written).
            let mut size = 0;
            let mut buf = [b'#' as c_char; 8];
            assert_eq!(
                vq_study_params_get(&c, c"edge.nope".as_ptr(), buf.as_mut_ptr(), 8, &mut size),
                VQ_STATUS_INVALID_ARGUMENT
            );
            assert!(msg().contains("edge.max_sites"), "{}", msg());
            assert_eq!(
                vq_study_params_get(&c, n, buf.as_mut_ptr(), 8, null_mut()),
                VQ_STATUS_NULL_POINTER
            );
            assert_eq!(
                vq_study_params_get(null(), n, buf.as_mut_ptr(), 8, &mut size),
                VQ_STATUS_NULL_POINTER
            );
            assert_eq!(
                vq_study_params_get(&c, null(), buf.as_mut_ptr(), 8, &mut size),
                VQ_STATUS_NULL_POINTER
            );
            assert_eq!(
                vq_study_params_get(&c, n, buf.as_mut_ptr(), 2, &mut size),
                VQ_STATUS_BUFFER_TOO_SMALL
            );
            assert_eq!((size, buf[0]), (3, b'#' as c_char));
            assert_eq!(
                vq_study_params_get(&c, n, buf.as_mut_ptr(), 3, &mut size),
                VQ_STATUS_OK
            );
            assert_eq!(CStr::from_ptr(buf.as_ptr()).to_str().unwrap(), "30");
        }
        // A bad struct_size: nothing read, nothing written.
        for (size, expect) in [
            (0, "smaller"),
            (STUDY_PARAMS_V1_SIZE - 8, "smaller"),
            (
                std::mem::size_of::<vq_study_params>() + 8,
                "newer than the library",
            ),
            (usize::MAX, "newer than the library"),
        ] {
            let mut d = c;
            d.struct_size = size;
            let before = fields(&d);
            assert_eq!(set(&mut d, "edge.low", "40"), VQ_STATUS_INVALID_ARGUMENT);
            assert!(
                msg().contains("struct_size") && msg().contains(expect),
                "{}",
                msg()
            );
            assert_eq!(fields(&d), before);
            assert_eq!(get(&d, "edge.low"), Err(VQ_STATUS_INVALID_ARGUMENT));
        }
    }

    #[test]
    fn fields_without_a_rust_value_are_kept_and_reported() {
        use vq_status::*;
        let mut c = vq_study_params_default();
        c.lloyd_density = 7;
        c.n_lloyd_steps = 17;
        c.edge_canny.thinning = 99;
        // Setting another parameter keeps them as they are.
        assert_eq!(set(&mut c, "edge.low", "25"), VQ_STATUS_OK, "{}", msg());
        assert_eq!((c.lloyd_density, c.n_lloyd_steps), (7, 17));
        assert_eq!(
            (c.edge_canny.thinning, c.edge_canny.low_threshold),
            (99, 25.0)
        );
        assert_eq!(get(&c, "edge.low").unwrap(), "25");
        assert_eq!(get(&c, "lloyd.density"), Err(VQ_STATUS_INVALID_ARGUMENT));
        assert!(
            msg().contains("lloyd_density") && msg().contains('7'),
            "{}",
            msg()
        );
        assert_eq!(get(&c, "lloyd.steps"), Err(VQ_STATUS_INVALID_ARGUMENT));
        assert!(msg().contains("n_lloyd_steps"), "{}", msg());
        // Setting them by name repairs them.
        assert_eq!(set(&mut c, "lloyd.density", "inverted"), VQ_STATUS_OK);
        assert_eq!(c.lloyd_density, VQ_DENSITY_INVERTED);
        assert_eq!(set(&mut c, "lloyd.steps", "2"), VQ_STATUS_OK);
        assert_eq!((c.n_lloyd_steps, c.lloyd_steps[0]), (1, 2));
        assert_eq!(c.edge_canny.thinning, 99);
    }

    /// A 64 x 48 test image with structure (rows 70 bytes apart).
    fn test_image() -> (Vec<u8>, usize, usize, usize) {
        let (w, h, stride) = (64usize, 48usize, 70usize);
        let data: Vec<u8> = (0..stride * h)
            .map(|p| {
                let (x, y) = ((p % stride) as f64, (p / stride) as f64);
                (128.0 + 90.0 * (x / 6.0).sin() * (y / 9.0).cos()) as u8
            })
            .collect();
        (data, w, h, stride)
    }

    fn rows_of(s: *const vq_study) -> Vec<vq_study_row> {
        let mut rows: *const vq_study_row = null();
        let mut n = 0;
        unsafe {
            assert_eq!(vq_study_rows(s, &mut rows, &mut n), vq_status::VQ_STATUS_OK);
            std::slice::from_raw_parts(rows, n).to_vec()
        }
    }

    /// The row without its timings.
    fn figures(r: &vq_study_row) -> (u32, usize, usize, usize, [u64; VQ_STUDY_BINS], [u64; 5]) {
        (
            r.generator,
            r.centroidal_steps,
            r.sites,
            r.cells,
            r.histogram,
            [r.q_all, r.interior_q_all, r.min, r.max, r.std_dev].map(f64::to_bits),
        )
    }

    #[test]
    fn with_params_matches_study_config() {
        let img = crate::image::GrayImage::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/astronaut_face_181x241.png"
        ))
        .unwrap();
        let gv = img.view();
        let view = vq_gray_view {
            data: img.as_bytes().as_ptr(),
            width: gv.width(),
            height: gv.height(),
            stride: gv.width(),
        };
        let mut c = vq_study_params_default();
        for (n, v) in [
            ("corner.min_distance", "10"),
            ("edge.low", "30"),
            ("edge.max_sites", "300"),
            ("grid.count", "150"),
            ("lloyd.steps", "0,3,1,3"),
            ("lloyd.density", "inverted"),
        ] {
            assert_eq!(set(&mut c, n, v), vq_status::VQ_STATUS_OK, "{}", msg());
        }
        let gens = [VQ_GENERATOR_CORNER, VQ_GENERATOR_EDGE, VQ_GENERATOR_GRID];
        let mut s: *mut vq_study = null_mut();
        unsafe {
            assert_eq!(
                vq_study_new_with_params(&view, gens.as_ptr(), 3, &c, &mut s),
                vq_status::VQ_STATUS_OK,
                "{}",
                msg()
            );
        }
        let rows = rows_of(s);
        unsafe { vq_study_free(s) };
        let mut config = StudyConfig {
            generators: vec![Generator::Corner, Generator::Edge, Generator::Grid],
            ..StudyConfig::default()
        };
        config.params.corner.min_distance = 10.0;
        config.params.edge.canny.low = 30.0;
        config.params.edge.max_sites = 300;
        config.params.grid.count = 150;
        config.params.lloyd.steps = vec![0, 3, 1, 3];
        config.params.lloyd.density = DensityKind::Inverted;
        let rust = study::study_config(&gv, &config).unwrap();
        assert_eq!(rows.len(), 9);
        assert_eq!(rust.len(), 9);
        for (i, (c, st)) in rows.iter().zip(&rust).enumerate() {
            let r = &st.row;
            assert!(r.error.is_none());
            assert_eq!(c.generator, gens[i / 3]);
            assert_eq!(c.centroidal_steps, [0, 1, 3][i % 3]);
            let want = vq_study_row::try_from(r).unwrap();
            assert_eq!(figures(c), figures(&want), "row {i}");
        }
        // The parameters matter: the defaults give other corner and edge rows.
        let mut d: *mut vq_study = null_mut();
        unsafe {
            assert_eq!(
                vq_study_new_with_params(&view, gens.as_ptr(), 3, null(), &mut d),
                vq_status::VQ_STATUS_OK
            );
        }
        let defaults = rows_of(d);
        unsafe { vq_study_free(d) };
        assert_eq!(defaults.len(), 6);
        assert_ne!(defaults[0].sites, rows[0].sites);
        assert_ne!(defaults[2].sites, rows[3].sites);
    }

    #[test]
    fn study_new_is_with_params_of_the_defaults_with_one_lloyd_count() {
        let (data, w, h, stride) = test_image();
        let view = vq_gray_view {
            data: data.as_ptr(),
            width: w,
            height: h,
            stride,
        };
        let gens = [VQ_GENERATOR_HEX, VQ_GENERATOR_CORNER, VQ_GENERATOR_DOMINANT];
        for k in [0usize, 2] {
            let mut c = vq_study_params_default();
            c.n_lloyd_steps = 1;
            c.lloyd_steps[0] = k;
            let (mut a, mut b): (*mut vq_study, *mut vq_study) = (null_mut(), null_mut());
            unsafe {
                assert_eq!(
                    vq_study_new(&view, gens.as_ptr(), 3, k, &mut a),
                    vq_status::VQ_STATUS_OK
                );
                assert_eq!(
                    vq_study_new_with_params(&view, gens.as_ptr(), 3, &c, &mut b),
                    vq_status::VQ_STATUS_OK
                );
            }
            let (ra, rb) = (rows_of(a), rows_of(b));
            assert_eq!(ra.len(), if k == 0 { 3 } else { 6 });
            assert_eq!(
                ra.iter().map(figures).collect::<Vec<_>>(),
                rb.iter().map(figures).collect::<Vec<_>>()
            );
            unsafe {
                vq_study_free(a);
                vq_study_free(b);
            }
        }
        // NULL params: the defaults, so one Lloyd step, as vq_study_new(.., 1, ..).
        let (mut a, mut b): (*mut vq_study, *mut vq_study) = (null_mut(), null_mut());
        unsafe {
            assert_eq!(
                vq_study_new(&view, gens.as_ptr(), 3, 1, &mut a),
                vq_status::VQ_STATUS_OK
            );
            assert_eq!(
                vq_study_new_with_params(&view, gens.as_ptr(), 3, null(), &mut b),
                vq_status::VQ_STATUS_OK
            );
        }
        assert_eq!(
            rows_of(a).iter().map(figures).collect::<Vec<_>>(),
            rows_of(b).iter().map(figures).collect::<Vec<_>>()
        );
        unsafe {
            vq_study_free(a);
            vq_study_free(b);
            let mut s = std::ptr::dangling_mut::<vq_study>();
            assert_eq!(
                vq_study_new(&view, gens.as_ptr(), 3, 10_001, &mut s),
                vq_status::VQ_STATUS_INVALID_ARGUMENT
            );
            assert!(s.is_null());
            assert!(msg().contains("centroidal_steps is 10001"), "{}", msg());
        }
    }

    #[test]
    fn with_params_rejects_bad_fields_naming_them() {
        use vq_status::*;
        let (data, w, h, stride) = test_image();
        let view = vq_gray_view {
            data: data.as_ptr(),
            width: w,
            height: h,
            stride,
        };
        let gens = [VQ_GENERATOR_GRID];
        let run = |c: &vq_study_params| -> vq_status {
            let mut s = std::ptr::dangling_mut::<vq_study>();
            let st = unsafe { vq_study_new_with_params(&view, gens.as_ptr(), 1, c, &mut s) };
            assert!(s.is_null() == (st != VQ_STATUS_OK));
            unsafe { vq_study_free(s) };
            st
        };
        assert_eq!(run(&vq_study_params_default()), VQ_STATUS_OK);
        let own = std::mem::size_of::<vq_study_params>();
        type Edit = fn(&mut vq_study_params);
        let cases: [(Edit, vq_status, &str); 17] = [
            (
                |c| c.struct_size = 0,
                VQ_STATUS_INVALID_ARGUMENT,
                "struct_size",
            ),
            (
                |c| c.struct_size = 8,
                VQ_STATUS_INVALID_ARGUMENT,
                "no older version",
            ),
            (
                |c| c.struct_size = std::mem::size_of::<vq_study_params>() + 8,
                VQ_STATUS_INVALID_ARGUMENT,
                "header is newer than the library",
            ),
            (
                |c| c.lloyd_density = 3,
                VQ_STATUS_INVALID_ARGUMENT,
                "`params->lloyd_density`",
            ),
            (
                |c| c.lloyd_density = u32::MAX,
                VQ_STATUS_INVALID_ARGUMENT,
                "4294967295",
            ),
            (
                |c| c.n_lloyd_steps = 17,
                VQ_STATUS_INVALID_ARGUMENT,
                "VQ_STUDY_MAX_LLOYD_COUNTS",
            ),
            (
                |c| c.lloyd_steps[0] = 10_001,
                VQ_STATUS_INVALID_ARGUMENT,
                "`params->lloyd_steps`",
            ),
            (
                |c| c.edge_canny.thinning = VQ_THINNING_AT_MOST,
                VQ_STATUS_INVALID_ARGUMENT,
                "edge_canny.thinning",
            ),
            (
                |c| c.edge_canny.thinning_value = 5,
                VQ_STATUS_INVALID_ARGUMENT,
                "thinning_value",
            ),
            (
                |c| c.edge_canny.aperture_size = 4,
                VQ_STATUS_INVALID_ARGUMENT,
                "`params->edge_canny.aperture_size` (edge.aperture_size)",
            ),
            (
                |c| c.edge_canny.low_threshold = f64::NAN,
                VQ_STATUS_NON_FINITE,
                "`params->edge_canny.low_threshold` (edge.low) is NaN",
            ),
            (
                |c| c.lloyd_floor = f64::INFINITY,
                VQ_STATUS_NON_FINITE,
                "lloyd_floor",
            ),
            (
                |c| c.corner.quality_level = 0.0,
                VQ_STATUS_INVALID_ARGUMENT,
                "corner.quality_level",
            ),
            (
                |c| c.grid_count = 0,
                VQ_STATUS_INVALID_ARGUMENT,
                "`params->grid_count` (grid.count)",
            ),
            (
                |c| c.dominant_a = 256,
                VQ_STATUS_INVALID_ARGUMENT,
                "dominant_a",
            ),
            (
                |c| c.random_seed = u64::MAX,
                VQ_STATUS_INVALID_ARGUMENT,
                "`params->random_seed` (random.seed)",
            ),
            (
                |c| c.keypoint.sigma = -1.0,
                VQ_STATUS_INVALID_ARGUMENT,
                "keypoint.sigma",
            ),
        ];
        for (i, (edit, status, expect)) in cases.into_iter().enumerate() {
            let mut c = vq_study_params_default();
            edit(&mut c);
            assert_eq!(run(&c), status, "case {i}: {}", msg());
            assert!(msg().contains(expect), "case {i}: {}", msg());
        }
        // A bad field that the chosen generators do not use is still an error.
        let mut c = vq_study_params_default();
        c.keypoint.n_octave_layers = 0;
        assert_eq!(run(&c), VQ_STATUS_INVALID_ARGUMENT);
        assert!(own >= STUDY_PARAMS_V1_SIZE);
        // NULL pointers and bad generators, as vq_study_new.
        let p = vq_study_params_default();
        let mut s = std::ptr::dangling_mut::<vq_study>();
        unsafe {
            assert_eq!(
                vq_study_new_with_params(null(), gens.as_ptr(), 1, &p, &mut s),
                VQ_STATUS_NULL_POINTER
            );
            assert!(s.is_null());
            assert_eq!(
                vq_study_new_with_params(&view, null(), 1, &p, &mut s),
                VQ_STATUS_NULL_POINTER
            );
            assert_eq!(
                vq_study_new_with_params(&view, gens.as_ptr(), 1, &p, null_mut()),
                VQ_STATUS_NULL_POINTER
            );
            assert_eq!(
                vq_study_new_with_params(&view, gens.as_ptr(), 0, &p, &mut s),
                VQ_STATUS_INVALID_ARGUMENT
            );
            let sites = [VQ_GENERATOR_SITES];
            assert_eq!(
                vq_study_new_with_params(&view, sites.as_ptr(), 1, &p, &mut s),
                VQ_STATUS_INVALID_ARGUMENT
            );
            assert!(msg().contains("generators[0]"), "{}", msg());
            // A failing generator fails the call with its status and message.
            let tiny = vq_gray_view {
                data: data.as_ptr(),
                width: 8,
                height: 8,
                stride,
            };
            let kp = [VQ_GENERATOR_GRID, VQ_GENERATOR_KEYPOINT];
            assert_eq!(
                vq_study_new_with_params(&tiny, kp.as_ptr(), 2, &p, &mut s),
                VQ_STATUS_INVALID_ARGUMENT
            );
            assert!(s.is_null());
            let mut h = std::ptr::dangling_mut::<vq_study>();
            assert_eq!(
                vq_study_new(&tiny, kp.as_ptr(), 2, 1, &mut h),
                VQ_STATUS_INVALID_ARGUMENT
            );
        }
    }
}
