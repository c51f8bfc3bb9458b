//! C API of the clipped Voronoi tessellation.

use super::{
    borrow, borrow_slice, borrow_slice_mut, check_out, fill_buffer, guard, guard_new, vq_status,
    write_out,
};
use crate::error::{Error, Result};
use crate::geometry::{Point, Rect};
use crate::tessellation::{Tessellation, TessellationOptions};

/// A point (or vector) in the plane. Layout-compatible with `double[2]` and with OpenCV's
/// `cv::Point2d`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct vq_point {
    /// Horizontal coordinate (pixel column).
    pub x: f64,
    /// Vertical coordinate (pixel row).
    pub y: f64,
}

/// An axis-aligned rectangle `[x_min, x_max] x [y_min, y_max]`. For a `W x H` image under the
/// library's pixel convention: `{-0.5, -0.5, W - 0.5, H - 0.5}` (see `vq_rect_for_image`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct vq_rect {
    /// Left bound.
    pub x_min: f64,
    /// Top bound (smallest y).
    pub y_min: f64,
    /// Right bound.
    pub x_max: f64,
    /// Bottom bound (largest y).
    pub y_max: f64,
}

const _: () = assert!(std::mem::size_of::<vq_point>() == std::mem::size_of::<Point>());
const _: () = assert!(std::mem::align_of::<vq_point>() == std::mem::align_of::<Point>());

impl From<vq_point> for Point {
    fn from(p: vq_point) -> Point {
        Point::new(p.x, p.y)
    }
}

impl From<Point> for vq_point {
    fn from(p: Point) -> vq_point {
        vq_point { x: p.x, y: p.y }
    }
}

impl From<vq_rect> for Rect {
    fn from(r: vq_rect) -> Rect {
        Rect::new(r.x_min, r.y_min, r.x_max, r.y_max)
    }
}

impl From<Rect> for vq_rect {
    fn from(r: Rect) -> vq_rect {
        vq_rect {
            x_min: r.x_min,
            y_min: r.y_min,
            x_max: r.x_max,
            y_max: r.y_max,
        }
    }
}

/// Reinterprets C points as library points (identical `repr(C)` layout, checked above).
pub(crate) fn as_points(p: &[vq_point]) -> &[Point] {
    // SAFETY: vq_point and Point are both #[repr(C)] { f64 x; f64 y; }.
    unsafe { std::slice::from_raw_parts(p.as_ptr() as *const Point, p.len()) }
}

pub(crate) fn as_vq_points(p: &[Point]) -> &[vq_point] {
    // SAFETY: as in `as_points`.
    unsafe { std::slice::from_raw_parts(p.as_ptr() as *const vq_point, p.len()) }
}

/// Label of a cell edge lying on the domain side `y = y_min`.
pub const VQ_BORDER_Y_MIN: i32 = -1;
const _: () = assert!(VQ_BORDER_Y_MIN == crate::tessellation::BORDER_Y_MIN);
/// Label of a cell edge lying on the domain side `x = x_max`.
pub const VQ_BORDER_X_MAX: i32 = -2;
const _: () = assert!(VQ_BORDER_X_MAX == crate::tessellation::BORDER_X_MAX);
/// Label of a cell edge lying on the domain side `y = y_max`.
pub const VQ_BORDER_Y_MAX: i32 = -3;
const _: () = assert!(VQ_BORDER_Y_MAX == crate::tessellation::BORDER_Y_MAX);
/// Label of a cell edge lying on the domain side `x = x_min`.
pub const VQ_BORDER_X_MIN: i32 = -4;
const _: () = assert!(VQ_BORDER_X_MIN == crate::tessellation::BORDER_X_MIN);

/// Options for `vq_tessellation_new`. Initialise with `vq_tessellation_options_default()`,
/// which sets `struct_size`; the library reads only the first `struct_size` bytes, so a program
/// built against an older header keeps working when fields are added.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct vq_tessellation_options {
    /// `sizeof(vq_tessellation_options)` as the caller knows it.
    pub struct_size: usize,
    /// Worker threads: 0 = all cores (or `RAYON_NUM_THREADS`), 1 = the calling thread only,
    /// k = a pool of k threads.
    pub threads: u32,
    /// Voronoi edges shorter than this fraction of the domain's diagonal are collapsed into one
    /// vertex, in both of their cells (so that lattices given in decimals, e.g. spacing 0.1,
    /// give squares instead of cells with edges of 1e-17); 0 keeps the exact diagram of the
    /// double inputs. In [0, 1e-3]; default 1e-14.
    pub edge_tolerance: f64,
}

/// The default options (`threads = 0`: all cores; `edge_tolerance = 1e-14`).
#[no_mangle]
pub extern "C" fn vq_tessellation_options_default() -> vq_tessellation_options {
    vq_tessellation_options {
        struct_size: std::mem::size_of::<vq_tessellation_options>(),
        threads: 0,
        edge_tolerance: crate::tessellation::DEFAULT_EDGE_TOLERANCE,
    }
}

/// The domain rectangle of a `width x height` image: `{-0.5, -0.5, width - 0.5, height - 0.5}`.
#[no_mangle]
pub extern "C" fn vq_rect_for_image(width: usize, height: usize) -> vq_rect {
    Rect::for_image(width, height).into()
}

/// A clipped Voronoi tessellation (opaque). Create with `vq_tessellation_new`, release with
/// `vq_tessellation_free`.
pub struct vq_tessellation {
    pub(crate) inner: Tessellation,
}

/// Everything about one cell, as returned by `vq_tessellation_cell`. The pointers borrow from the
/// tessellation and stay valid until it is freed.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct vq_cell {
    /// The cell's site.
    pub site: vq_point,
    /// `vertex_count` vertices, counter-clockwise (positive shoelace area).
    pub vertices: *const vq_point,
    /// For each vertex k, the label of the edge from vertex k to vertex k+1: the index of the
    /// neighbouring cell (>= 0), or one of the negative `VQ_BORDER_*` codes.
    pub edge_labels: *const i32,
    /// Number of vertices (and of edges).
    pub vertex_count: usize,
    /// Number of neighbouring cells (edges with a label >= 0).
    pub neighbor_count: usize,
    /// Area.
    pub area: f64,
    /// Perimeter.
    pub perimeter: f64,
    /// Quality `4 tan(pi/n) A / sum(l_i^2)` (1 for a regular n-gon).
    pub quality: f64,
    /// Whether an edge of the cell lies on the domain border (an "open border polygon").
    pub on_border: bool,
}

/// Builds the Voronoi tessellation of `n_sites` sites in `domain`, every cell clipped to the
/// domain. Equal sites (0.0 and -0.0 are equal) share one cell. Cells are numbered along a
/// Hilbert curve over the domain (deterministic, and neighbouring cells are close in memory),
/// not in input order: `vq_tessellation_site_cell` (or the `site_cells` array of
/// `vq_tessellation_arrays`) gives the cell of each input site, `vq_cell.site` the site of each
/// cell.
///
/// `options` may be NULL (defaults). On success `*out` receives a new handle; on failure it is
/// set to NULL (when `out` itself is not NULL).
///
/// Coordinates (of the sites and the domain) must be 0 or have a magnitude in
/// [2^-142, 2^201] (about 1.8e-43 to 3.2e60, the range of the exact predicates).
///
/// Every vertex is within 2 ulps of the exact vertex of the double inputs and has the same
/// value in every cell that uses it; areas, perimeters and qualities are computed from the
/// vertices relative to each cell's site (accurate where the vertices, far from the origin,
/// round to few doubles); a cell counts its distinct exact vertices, and where two of them
/// round to the same double it lists both, equal. Voronoi edges shorter than
/// `options->edge_tolerance` times the domain's diagonal are collapsed in both of their cells.
///
/// Errors: NULL `sites` or `out`, zero sites, more than INT32_MAX sites (overflow), NaN/inf
/// coordinates (the message names the site index), coordinates outside the range above, a
/// site outside the domain, an empty, inverted or non-finite domain, an `edge_tolerance`
/// outside [0, 1e-3], a `struct_size` this library does not know.
#[no_mangle]
pub unsafe extern "C" fn vq_tessellation_new(
    sites: *const vq_point,
    n_sites: usize,
    domain: vq_rect,
    options: *const vq_tessellation_options,
    out: *mut *mut vq_tessellation,
) -> vq_status {
    guard_new(out, || {
        if n_sites == 0 {
            return Err(Error::invalid(
                "n_sites is 0: a tessellation needs at least one site",
            ));
        }
        let sites = borrow_slice(sites, n_sites, "sites")?;
        let opts = if options.is_null() {
            vq_tessellation_options_default()
        } else {
            read_options(options)?
        };
        let t = Tessellation::with_options(
            as_points(sites),
            domain.into(),
            &TessellationOptions {
                threads: opts.threads as usize,
                edge_tolerance: opts.edge_tolerance,
            },
        )?;
        Ok(vq_tessellation { inner: t })
    })
}

/// The options at `p`, of the caller's `struct_size`: the fields it knows over the defaults.
unsafe fn read_options(p: *const vq_tessellation_options) -> Result<vq_tessellation_options> {
    // SAFETY: the caller passes a valid pointer to at least `struct_size` readable bytes, of
    // which the first field is `struct_size` itself.
    let size = unsafe { std::ptr::read_unaligned(p as *const usize) };
    let full = std::mem::size_of::<vq_tessellation_options>();
    let min = std::mem::offset_of!(vq_tessellation_options, threads) + 4;
    if size < min || size > full {
        return Err(Error::invalid(format!(
            "vq_tessellation_options.struct_size is {size}: initialise the options with \
             vq_tessellation_options_default() (this library knows sizes {min}..={full})"
        )));
    }
    let mut o = vq_tessellation_options_default();
    // SAFETY: `size` bytes are readable at `p` and fit in `o`.
    unsafe {
        std::ptr::copy_nonoverlapping(p as *const u8, &mut o as *mut _ as *mut u8, size);
    }
    o.struct_size = full;
    Ok(o)
}

/// How a tessellation's vertices and areas were computed: how often the floating-point error
/// bounds sent the work to the slower certified paths (a vertex is counted once per cell that
/// computes it). Filled by `vq_tessellation_construction_stats`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct vq_construction_stats {
    /// `sizeof(vq_construction_stats)` as the caller knows it; set it before the call.
    pub struct_size: usize,
    /// Circumcentres certified only by the double-double stage.
    pub double_double_vertices: u64,
    /// Vertices computed in exact rational arithmetic.
    pub exact_vertices: u64,
    /// Cell areas recomputed exactly (thin cells).
    pub exact_areas: u64,
    /// Voronoi edges collapsed by the edge tolerance (counted in both of their cells).
    pub collapsed_edges: u64,
}

/// Fills `*out` (whose `struct_size` the caller sets) with the construction statistics of `t`.
#[no_mangle]
pub unsafe extern "C" fn vq_tessellation_construction_stats(
    t: *const vq_tessellation,
    out: *mut vq_construction_stats,
) -> vq_status {
    guard(|| {
        let t = unsafe { tess(t) }?;
        if out.is_null() {
            return Err(Error::invalid("out is NULL"));
        }
        // SAFETY: `out` is non-null and points to at least `struct_size` writable bytes.
        let size = unsafe { std::ptr::read_unaligned(out as *const usize) };
        let full = std::mem::size_of::<vq_construction_stats>();
        if size < std::mem::size_of::<usize>() || size > full {
            return Err(Error::invalid(format!(
                "vq_construction_stats.struct_size is {size}: set it to \
                 sizeof(vq_construction_stats) (this library knows sizes up to {full})"
            )));
        }
        let s = t.construction_stats();
        let v = vq_construction_stats {
            struct_size: size,
            double_double_vertices: s.double_double_vertices as u64,
            exact_vertices: s.exact_vertices as u64,
            exact_areas: s.exact_areas as u64,
            collapsed_edges: s.collapsed_edges as u64,
        };
        // SAFETY: `size` bytes are writable at `out` and readable from `v`.
        unsafe {
            std::ptr::copy_nonoverlapping(&v as *const _ as *const u8, out as *mut u8, size);
        }
        Ok(())
    })
}

/// Releases a tessellation. NULL is allowed.
#[no_mangle]
pub unsafe extern "C" fn vq_tessellation_free(t: *mut vq_tessellation) {
    if !t.is_null() {
        drop(Box::from_raw(t));
    }
}

unsafe fn tess<'a>(t: *const vq_tessellation) -> Result<&'a Tessellation> {
    Ok(&borrow(t, "tessellation")?.inner)
}

fn cell_index(t: &Tessellation, cell: usize) -> Result<usize> {
    if cell < t.cell_count() {
        Ok(cell)
    } else {
        Err(Error::index(format!(
            "cell {cell} out of range (the tessellation has {} cells)",
            t.cell_count()
        )))
    }
}

/// Number of cells (distinct sites).
#[no_mangle]
pub unsafe extern "C" fn vq_tessellation_cell_count(
    t: *const vq_tessellation,
    out: *mut usize,
) -> vq_status {
    guard(|| write_out(out, tess(t)?.cell_count(), "out"))
}

/// Number of input sites the tessellation was built from (duplicates included).
#[no_mangle]
pub unsafe extern "C" fn vq_tessellation_site_count(
    t: *const vq_tessellation,
    out: *mut usize,
) -> vq_status {
    guard(|| write_out(out, tess(t)?.input_count(), "out"))
}

/// The domain rectangle.
#[no_mangle]
pub unsafe extern "C" fn vq_tessellation_domain(
    t: *const vq_tessellation,
    out: *mut vq_rect,
) -> vq_status {
    guard(|| write_out(out, tess(t)?.domain().into(), "out"))
}

/// Everything about cell `cell` (0 <= cell < cell count) in one call; see `vq_cell`.
#[no_mangle]
pub unsafe extern "C" fn vq_tessellation_cell(
    t: *const vq_tessellation,
    cell: usize,
    out: *mut vq_cell,
) -> vq_status {
    guard(|| {
        let t = tess(t)?;
        check_out(out, "out")?;
        let c = t.cell(cell_index(t, cell)?).expect("checked");
        let info = vq_cell {
            site: vq_point {
                x: c.site.x,
                y: c.site.y,
            },
            vertices: as_vq_points(c.vertices).as_ptr(),
            edge_labels: c.edge_labels.as_ptr(),
            vertex_count: c.vertices.len(),
            neighbor_count: c.neighbors().count(),
            area: c.area,
            perimeter: c.perimeter,
            quality: c.quality,
            on_border: c.on_border,
        };
        write_out(out, info, "out")
    })
}

/// The vertices of cell `cell`, counter-clockwise, borrowed from the tessellation.
#[no_mangle]
pub unsafe extern "C" fn vq_tessellation_cell_vertices(
    t: *const vq_tessellation,
    cell: usize,
    vertices: *mut *const vq_point,
    count: *mut usize,
) -> vq_status {
    guard(|| {
        let t = tess(t)?;
        check_out(vertices, "vertices")?;
        check_out(count, "count")?;
        let c = t.cell(cell_index(t, cell)?).expect("checked");
        *vertices = as_vq_points(c.vertices).as_ptr();
        *count = c.vertices.len();
        Ok(())
    })
}

/// Writes the indices of the cells sharing an edge with `cell` (counter-clockwise) into
/// `buffer` (capacity `capacity` elements) and their number into `*count`. With
/// `capacity < *count` nothing is written to `buffer` and `VQ_STATUS_BUFFER_TOO_SMALL` is
/// returned with `*count` set, so `buffer = NULL, capacity = 0` queries the size.
#[no_mangle]
pub unsafe extern "C" fn vq_tessellation_cell_neighbors(
    t: *const vq_tessellation,
    cell: usize,
    buffer: *mut u32,
    capacity: usize,
    count: *mut usize,
) -> vq_status {
    guard(|| {
        let t = tess(t)?;
        check_out(count, "count")?;
        let c = t.cell(cell_index(t, cell)?).expect("checked");
        let n = c.neighbors().count();
        fill_buffer(
            buffer,
            capacity,
            count,
            n,
            c.neighbors().map(|nb| nb as u32),
            || format!("cell {cell} has {n} neighbours"),
        )
    })
}

/// Writes the edge lengths of `cell` (edge k from vertex k to vertex k+1) into `buffer`; same
/// size protocol as `vq_tessellation_cell_neighbors`.
#[no_mangle]
pub unsafe extern "C" fn vq_tessellation_cell_edge_lengths(
    t: *const vq_tessellation,
    cell: usize,
    buffer: *mut f64,
    capacity: usize,
    count: *mut usize,
) -> vq_status {
    guard(|| {
        let t = tess(t)?;
        check_out(count, "count")?;
        let c = t.cell(cell_index(t, cell)?).expect("checked");
        let n = c.vertices.len();
        fill_buffer(buffer, capacity, count, n, c.edge_lengths(), || {
            format!("cell {cell} has {n} edges")
        })
    })
}

/// The cell of input site `site` (0 <= site < site count).
#[no_mangle]
pub unsafe extern "C" fn vq_tessellation_site_cell(
    t: *const vq_tessellation,
    site: usize,
    cell: *mut usize,
) -> vq_status {
    guard(|| {
        let t = tess(t)?;
        let map = t.input_cells();
        let c = *map.get(site).ok_or_else(|| {
            Error::index(format!(
                "site {site} out of range (the tessellation has {} input sites)",
                map.len()
            ))
        })?;
        write_out(cell, c as usize, "cell")
    })
}

/// The whole tessellation as flat arrays, borrowed from the handle: cell c owns vertices
/// `offsets[c] .. offsets[c+1]` of `vertices` (and of `edge_labels`); `offsets` has
/// `cell count + 1` entries; `site_cells` maps each input site to its cell (`site count`
/// entries). Any output pointer may be NULL when not wanted.
#[no_mangle]
pub unsafe extern "C" fn vq_tessellation_arrays(
    t: *const vq_tessellation,
    offsets: *mut *const u32,
    vertices: *mut *const vq_point,
    edge_labels: *mut *const i32,
    site_cells: *mut *const u32,
) -> vq_status {
    guard(|| {
        let t = tess(t)?;
        if !offsets.is_null() {
            *offsets = t.offsets().as_ptr();
        }
        if !vertices.is_null() {
            *vertices = as_vq_points(t.vertices()).as_ptr();
        }
        if !edge_labels.is_null() {
            *edge_labels = t.edge_labels().as_ptr();
        }
        if !site_cells.is_null() {
            *site_cells = t.input_cells().as_ptr();
        }
        Ok(())
    })
}

/// Per-cell values as arrays of `cell count` doubles, borrowed from the handle: areas,
/// perimeters and qualities. Any output pointer may be NULL when not wanted.
#[no_mangle]
pub unsafe extern "C" fn vq_tessellation_cell_values(
    t: *const vq_tessellation,
    areas: *mut *const f64,
    perimeters: *mut *const f64,
    qualities: *mut *const f64,
) -> vq_status {
    guard(|| {
        let t = tess(t)?;
        if !areas.is_null() {
            *areas = t.areas().as_ptr();
        }
        if !perimeters.is_null() {
            *perimeters = t.perimeters().as_ptr();
        }
        if !qualities.is_null() {
            *qualities = t.qualities().as_ptr();
        }
        Ok(())
    })
}

/// Quality statistics of a tessellation (see `vq_tessellation_summary`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct vq_quality_summary {
    /// Number of cells.
    pub count: usize,
    /// The paper's q_all: mean cell quality over all cells.
    pub mean: f64,
    /// Number of interior cells (no edge on the domain border).
    pub interior_count: usize,
    /// Mean quality over the interior cells (0 when there are none).
    pub interior_mean: f64,
    /// Smallest cell quality.
    pub min: f64,
    /// Largest cell quality.
    pub max: f64,
    /// Population standard deviation of the cell qualities.
    pub std_dev: f64,
}

impl From<&crate::quality::QualitySummary> for vq_quality_summary {
    fn from(s: &crate::quality::QualitySummary) -> Self {
        vq_quality_summary {
            count: s.count,
            mean: s.mean,
            interior_count: s.interior_count,
            interior_mean: s.interior_mean,
            min: s.min,
            max: s.max,
            std_dev: s.std_dev,
        }
    }
}

/// Summarises the cell qualities into `*out`, and when `bins > 0` writes a histogram of `bins`
/// counts over [0, 1] into `histogram` (bin k holds k/bins <= q < (k+1)/bins; the last bin also
/// holds q = 1). `histogram` may be NULL only when `bins` is 0.
#[no_mangle]
pub unsafe extern "C" fn vq_tessellation_summary(
    t: *const vq_tessellation,
    bins: usize,
    histogram: *mut u64,
    out: *mut vq_quality_summary,
) -> vq_status {
    guard(|| {
        let t = tess(t)?;
        check_out(out, "out")?;
        let hist = borrow_slice_mut(histogram, bins, "histogram")?;
        let s = t.summary(bins)?;
        hist.copy_from_slice(&s.histogram);
        write_out(out, (&s).into(), "out")
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ffi::vq_last_error_message;
    use std::ffi::CStr;

    fn msg() -> String {
        unsafe { CStr::from_ptr(vq_last_error_message()) }
            .to_string_lossy()
            .into_owned()
    }

    #[test]
    fn round_trip_and_errors() {
        let sites = [vq_point { x: 1.0, y: 1.0 }, vq_point { x: 3.0, y: 2.0 }];
        let d = vq_rect_for_image(5, 4);
        let mut t = std::ptr::null_mut();
        unsafe {
            assert_eq!(
                vq_tessellation_new(sites.as_ptr(), 2, d, std::ptr::null(), &mut t),
                vq_status::VQ_STATUS_OK
            );
            let mut n = 0usize;
            assert_eq!(
                vq_tessellation_cell_count(t, &mut n),
                vq_status::VQ_STATUS_OK
            );
            assert_eq!(n, 2);
            let mut c = std::mem::zeroed::<vq_cell>();
            assert_eq!(
                vq_tessellation_cell(t, 5, &mut c),
                vq_status::VQ_STATUS_INDEX_OUT_OF_RANGE
            );
            assert!(msg().contains("cell 5"));
            assert_eq!(vq_tessellation_cell(t, 0, &mut c), vq_status::VQ_STATUS_OK);
            assert_eq!(c.neighbor_count, 1);
            let mut cnt = 0;
            assert_eq!(
                vq_tessellation_cell_neighbors(t, 0, std::ptr::null_mut(), 0, &mut cnt),
                vq_status::VQ_STATUS_BUFFER_TOO_SMALL
            );
            assert_eq!(cnt, 1);
            let mut h = [0u64; 4];
            let mut s = vq_quality_summary::default();
            assert_eq!(
                vq_tessellation_summary(t, 4, h.as_mut_ptr(), &mut s),
                vq_status::VQ_STATUS_OK
            );
            assert_eq!(h.iter().sum::<u64>(), 2);
            vq_tessellation_free(t);

            let bad = [vq_point {
                x: f64::NAN,
                y: 0.0,
            }];
            let mut t2 = std::ptr::dangling_mut::<vq_tessellation>();
            assert_eq!(
                vq_tessellation_new(bad.as_ptr(), 1, d, std::ptr::null(), &mut t2),
                vq_status::VQ_STATUS_NON_FINITE
            );
            assert!(t2.is_null());
            assert!(msg().contains("site 0"), "{}", msg());
            assert_eq!(
                vq_tessellation_new(std::ptr::null(), 3, d, std::ptr::null(), &mut t2),
                vq_status::VQ_STATUS_NULL_POINTER
            );
            assert_eq!(
                vq_tessellation_new(sites.as_ptr(), usize::MAX, d, std::ptr::null(), &mut t2),
                vq_status::VQ_STATUS_OVERFLOW
            );
        }
    }
}
