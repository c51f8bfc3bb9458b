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
//! Sides longer than 2^24 - 1 pixels are refused ([`MAX_DENSITY_SIDE`]: `Q` would drop below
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

use crate::error::{checked_mul, Error, Result};
use crate::geometry::{Point, Rect};
use crate::tessellation::{Tessellation, TessellationOptions};
use rayon::prelude::*;

#[cfg(target_arch = "x86_64")]
mod walk_x86;

/// Prefix entry of pixel `(i, j)`: `row = Σ_{k<i} q(k, j)`, `col = Σ_{l<j} q(i, l)` (the
/// quantised densities `q`). Entry `(W, j)` holds the row total and `col = 0`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[repr(C, align(8))]
struct Entry {
    row: u32,
    col: u32,
}

use crate::limits::MAX_DENSITY_SIDE;

/// Rows per band of the parallel table construction (the column prefixes are summed per band,
/// then offset by the totals of the bands above).
const BAND_ROWS: usize = 32;
/// The prefix table: zeroed memory from the allocator (no first pass over it; the pages are
/// touched by the parallel fill). Large tables are aligned to 2 MiB and, on Linux, advised to
/// use transparent huge pages: the integration jumps from row to row, and with 4 KiB pages
/// every row step would also be a TLB miss.
struct Table {
    ptr: std::ptr::NonNull<Entry>,
    len: usize,
    layout: std::alloc::Layout,
}

// SAFETY: `Table` owns its allocation exclusively, like a `Vec<Entry>`.
unsafe impl Send for Table {}
// SAFETY: shared access is read-only.
unsafe impl Sync for Table {}

const HUGE_PAGE: usize = 2 << 20;

impl Table {
    fn zeroed(len: usize) -> Result<Table> {
        let oom = || crate::limits::alloc_error::<Entry>(len, "the density table");
        let bytes = len
            .max(1)
            .checked_mul(std::mem::size_of::<Entry>())
            .ok_or_else(oom)?;
        let align = if bytes >= HUGE_PAGE {
            HUGE_PAGE
        } else {
            std::mem::align_of::<Entry>()
        };
        let layout = std::alloc::Layout::from_size_align(bytes, align).map_err(|_| oom())?;
        if align != HUGE_PAGE {
            // SAFETY: the layout has a non-zero size.
            let raw = unsafe { std::alloc::alloc_zeroed(layout) };
            let Some(ptr) = std::ptr::NonNull::new(raw as *mut Entry) else {
                return Err(oom());
            };
            return Ok(Table { ptr, len, layout });
        }
        // SAFETY: the layout has a non-zero size.
        let raw = unsafe { std::alloc::alloc(layout) };
        let Some(ptr) = std::ptr::NonNull::new(raw as *mut Entry) else {
            return Err(oom());
        };
        #[cfg(target_os = "linux")]
        // SAFETY: advisory only, on memory this table owns, before its pages are touched;
        // failure is harmless.
        unsafe {
            libc::madvise(raw as *mut libc::c_void, bytes, libc::MADV_HUGEPAGE);
        }
        // Zero in parallel, 2 MiB at a time (the first touch allocates the pages).
        let base = raw as usize;
        (0..bytes.div_ceil(HUGE_PAGE))
            .into_par_iter()
            .for_each(|k| {
                let start = k * HUGE_PAGE;
                let n = HUGE_PAGE.min(bytes - start);
                // SAFETY: `start..start + n` lies inside the allocation; chunks are disjoint.
                unsafe { std::ptr::write_bytes((base + start) as *mut u8, 0, n) };
            });
        Ok(Table { ptr, len, layout })
    }
}

impl std::ops::Deref for Table {
    type Target = [Entry];
    fn deref(&self) -> &[Entry] {
        // SAFETY: `ptr` points to `len` initialised (zeroed or written) entries.
        unsafe { std::slice::from_raw_parts(self.ptr.as_ptr(), self.len) }
    }
}

impl std::ops::DerefMut for Table {
    fn deref_mut(&mut self) -> &mut [Entry] {
        // SAFETY: as in `deref`, with exclusive access.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.as_ptr(), self.len) }
    }
}

impl Drop for Table {
    fn drop(&mut self) {
        // SAFETY: allocated in `zeroed` with this layout.
        unsafe { std::alloc::dealloc(self.ptr.as_ptr() as *mut u8, self.layout) }
    }
}

impl Clone for Table {
    fn clone(&self) -> Table {
        let mut t = Table::zeroed(self.len)
            .unwrap_or_else(|_| std::alloc::handle_alloc_error(std::alloc::Layout::new::<Entry>()));
        t.copy_from_slice(self);
        t
    }
}

impl std::fmt::Debug for Table {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Table({} entries)", self.len)
    }
}

#[derive(Debug, Clone)]
enum Kind {
    Uniform,
    Pixels {
        /// `height` rows of `width + 1` entries.
        table: Table,
    },
}

/// A density constant on each pixel of a `width x height` image. See the [module docs](self).
#[derive(Debug, Clone)]
pub struct Density {
    width: usize,
    height: usize,
    /// The fixed-point scale `s = 2^e` of the table (1 for the uniform density).
    scale: f64,
    total: f64,
    max: f64,
    kind: Kind,
}

/// How 8-bit intensities become densities.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum U8Map {
    Direct,
    Inverted,
}

fn check_dims(width: usize, height: usize) -> Result<usize> {
    if width == 0 || height == 0 {
        return Err(Error::invalid(format!(
            "empty image: {width} x {height} (width and height must be positive)"
        )));
    }
    let n = checked_mul(width, height, "image width * height")?;
    // The table has (width + 1) * height entries of 8 bytes.
    checked_mul(
        checked_mul(width + 1, height, "density table size")?,
        std::mem::size_of::<Entry>(),
        "density table bytes",
    )?;
    Ok(n)
}

/// Refuses image sides whose 32-bit line sums could not hold 256 levels per pixel.
fn check_side(width: usize, height: usize) -> Result<()> {
    let side = width.max(height);
    if side > MAX_DENSITY_SIDE {
        return Err(Error::new(
            crate::error::ErrorKind::LimitExceeded,
            format!(
                "the density table of a {width} x {height} image: a side of {side} pixels exceeds \
                 the maximum of {MAX_DENSITY_SIDE} (2^24 - 1; the table's 32-bit row and column \
                 sums would not hold 256 levels per pixel)"
            ),
        ));
    }
    Ok(())
}

/// Checks a borrowed raster view: `stride >= width`, and `data` holds
/// `stride * (height - 1) + width` elements.
pub(crate) fn check_view<T>(data: &[T], width: usize, height: usize, stride: usize) -> Result<()> {
    check_dims(width, height)?;
    check_side(width, height)?;
    crate::limits::check_image(
        width,
        height,
        crate::limits::DENSITY_BYTES_PER_PIXEL,
        "the density table",
    )?;
    if stride < width {
        return Err(Error::invalid(format!(
            "stride {stride} is smaller than the width {width}"
        )));
    }
    let need = checked_mul(stride, height - 1, "stride * (height - 1)")?
        .checked_add(width)
        .ok_or_else(|| Error::overflow("image size overflows"))?;
    if data.len() < need {
        return Err(Error::new(
            crate::error::ErrorKind::BufferTooSmall,
            format!(
                "image buffer holds {} elements, a {width} x {height} image with stride {stride} needs {need}",
                data.len()
            ),
        ));
    }
    Ok(())
}

fn check_floor(floor: f64) -> Result<()> {
    if !floor.is_finite() {
        return Err(Error::non_finite(format!(
            "density floor is {floor}, not finite"
        )));
    }
    if floor < 0.0 {
        return Err(Error::invalid(format!("density floor {floor} is negative")));
    }
    Ok(())
}

/// `2^e` for `-1022 <= e <= 1023`, exactly.
fn pow2(e: i32) -> f64 {
    f64::from_bits(((e + 1023) as u64) << 52)
}

/// The fixed-point scale `s = 2^e` of a density whose largest pixel is `max` on an image with
/// longest side `side`: the largest `e` with `max * 2^e <= q_max(side)` (1 when `max == 0`).
fn fixed_point_scale(max: f64, side: usize) -> f64 {
    let q = q_max(side) as f64;
    if max <= 0.0 {
        return 1.0;
    }
    // `max` is a finite positive double, `q` in [256, 2^32): the exponent is in about
    // [-1000, 1100] before clamping; start from the logarithm and correct its rounding.
    let mut e = ((q / max).log2().floor() as i32).clamp(-1022, 1023);
    while e > -1022 && max * pow2(e) > q {
        e -= 1;
    }
    while e < 1023 && max * pow2(e + 1) <= q {
        e += 1;
    }
    pow2(e)
}

/// The largest quantised pixel value of an image with longest side `side`:
/// `floor((2^32 - 1) / side)`, so that a row or column of `side` such values fits in a `u32`.
fn q_max(side: usize) -> u32 {
    (u32::MAX as usize / side.max(1)) as u32
}

impl Density {
    /// The uniform density `rho = 1` on the domain of a `width x height` image.
    pub fn uniform(width: usize, height: usize) -> Result<Self> {
        let n = check_dims(width, height)?;
        Ok(Density {
            width,
            height,
            scale: 1.0,
            total: n as f64,
            max: 1.0,
            kind: Kind::Uniform,
        })
    }

    /// `rho = max(I, floor)` for the 8-bit image `data` (`height` rows of `stride` bytes, the
    /// first `width` of each used). Exact with an integer `floor`; see the
    /// [quantisation](self#fixed-point-quantisation) otherwise.
    pub fn intensity(
        data: &[u8],
        width: usize,
        height: usize,
        stride: usize,
        floor: f64,
    ) -> Result<Self> {
        Self::from_u8(data, width, height, stride, floor, U8Map::Direct)
    }

    /// `rho = max(255 - I, floor)` for the 8-bit image `data`: dark pixels weigh most.
    pub fn inverted_intensity(
        data: &[u8],
        width: usize,
        height: usize,
        stride: usize,
        floor: f64,
    ) -> Result<Self> {
        Self::from_u8(data, width, height, stride, floor, U8Map::Inverted)
    }

    fn from_u8(
        data: &[u8],
        width: usize,
        height: usize,
        stride: usize,
        floor: f64,
        map: U8Map,
    ) -> Result<Self> {
        check_view(data, width, height, stride)?;
        check_floor(floor)?;
        let mut lut = [0.0f64; 256];
        for (v, l) in lut.iter_mut().enumerate() {
            let r = match map {
                U8Map::Direct => v as f64,
                U8Map::Inverted => (255 - v) as f64,
            };
            *l = r.max(floor);
        }
        // The largest density: that of the extreme intensity present.
        let (lo, hi) = (0..height)
            .into_par_iter()
            .map(|j| {
                let row = &data[j * stride..j * stride + width];
                row.iter()
                    .fold((255u8, 0u8), |(lo, hi), &v| (lo.min(v), hi.max(v)))
            })
            .reduce(|| (255, 0), |a, b| (a.0.min(b.0), a.1.max(b.1)));
        let max = lut[lo as usize].max(lut[hi as usize]);
        let s = fixed_point_scale(max, width.max(height));
        let mut qlut = [0u32; 256];
        for (q, &l) in qlut.iter_mut().zip(&lut) {
            *q = quantise(l, s, q_max(width.max(height)));
        }
        Self::build(width, height, s, |j, out| {
            let row = &data[j * stride..j * stride + width];
            for (o, &v) in out.iter_mut().zip(row) {
                *o = qlut[v as usize];
            }
        })
    }

    /// `rho = max(v, floor)` for the float map `data` (`height` rows of `stride` elements, the
    /// first `width` of each used). Values must be finite and non-negative. Stored in fixed
    /// point: each pixel is rounded to a multiple of [`Density::quantum`] (see the
    /// [quantisation](self#fixed-point-quantisation)).
    pub fn from_f32(
        data: &[f32],
        width: usize,
        height: usize,
        stride: usize,
        floor: f64,
    ) -> Result<Self> {
        check_view(data, width, height, stride)?;
        check_floor(floor)?;
        for j in 0..height {
            for (i, &v) in data[j * stride..j * stride + width].iter().enumerate() {
                if !v.is_finite() {
                    return Err(Error::non_finite(format!(
                        "density at pixel ({i}, {j}) is {v}, not finite"
                    )));
                }
                if v < 0.0 {
                    return Err(Error::invalid(format!(
                        "density at pixel ({i}, {j}) is negative: {v}"
                    )));
                }
            }
        }
        let vmax = (0..height)
            .into_par_iter()
            .map(|j| {
                data[j * stride..j * stride + width]
                    .iter()
                    .fold(0.0f32, |m, &v| m.max(v))
            })
            .reduce(|| 0.0, f32::max);
        let s = fixed_point_scale((vmax as f64).max(floor), width.max(height));
        let qm = q_max(width.max(height));
        Self::build(width, height, s, |j, out| {
            let row = &data[j * stride..j * stride + width];
            for (o, &v) in out.iter_mut().zip(row) {
                *o = quantise((v as f64).max(floor), s, qm);
            }
        })
    }

    /// Builds the prefix table; `fill(j, out)` writes the `width` quantised densities of row
    /// `j` (each at most `q_max(max(width, height))`, so no line sum overflows a `u32`).
    fn build(
        width: usize,
        height: usize,
        scale: f64,
        fill: impl Fn(usize, &mut [u32]) + Sync,
    ) -> Result<Self> {
        let w1 = width + 1;
        let mut table = Table::zeroed(w1 * height)?;
        // Pass 1, per band of rows: the row prefixes, the column prefixes within the band, and
        // the band's column totals, row totals and largest value.
        let bands: Vec<(Vec<u32>, u64, u32)> = table
            .par_chunks_mut(w1 * BAND_ROWS)
            .enumerate()
            .map(|(b, band)| {
                let mut q = vec![0u32; width];
                let mut col = vec![0u32; width];
                let (mut total, mut mx) = (0u64, 0u32);
                for (r, row) in band.chunks_exact_mut(w1).enumerate() {
                    fill(b * BAND_ROWS + r, &mut q);
                    let mut acc = 0u32;
                    for ((e, &v), c) in row.iter_mut().zip(&q).zip(col.iter_mut()) {
                        *e = Entry { row: acc, col: *c };
                        acc += v;
                        *c += v;
                        mx = mx.max(v);
                    }
                    row[width] = Entry { row: acc, col: 0 };
                    total += acc as u64;
                }
                (col, total, mx)
            })
            .collect();
        // Pass 2: offset the column prefixes of each band by the totals of the bands above.
        let mut offsets: Vec<Vec<u32>> = Vec::with_capacity(bands.len());
        let mut above = vec![0u32; width];
        for (col, _, _) in &bands {
            offsets.push(above.clone());
            for (a, &c) in above.iter_mut().zip(col) {
                *a += c;
            }
        }
        table
            .par_chunks_mut(w1 * BAND_ROWS)
            .zip(&offsets)
            .skip(1)
            .for_each(|(band, off)| {
                for row in band.chunks_exact_mut(w1) {
                    for (e, &o) in row.iter_mut().zip(off) {
                        e.col += o;
                    }
                }
            });
        let total: u64 = bands.iter().map(|b| b.1).sum();
        let mx = bands.iter().map(|b| b.2).max().unwrap_or(0);
        Ok(Density {
            width,
            height,
            scale,
            total: total as f64 / scale,
            max: mx as f64 / scale,
            kind: Kind::Pixels { table },
        })
    }

    /// Image width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The domain `[-0.5, W - 0.5] x [-0.5, H - 0.5]` the density is defined on.
    pub fn domain(&self) -> Rect {
        Rect::for_image(self.width, self.height)
    }

    /// The integral of the density over the whole domain (the sum of the pixel densities).
    pub fn total_mass(&self) -> f64 {
        self.total
    }

    /// The largest pixel density.
    pub fn max_density(&self) -> f64 {
        self.max
    }

    /// The step of the fixed-point densities, `1 / s` (a power of two; see the
    /// [quantisation](self#fixed-point-quantisation)): every pixel density is a multiple of
    /// it. 1 for the uniform density.
    pub fn quantum(&self) -> f64 {
        1.0 / self.scale
    }

    /// The bytes of the density's prefix table (0 for the uniform density, which has none).
    pub fn table_bytes(&self) -> usize {
        match &self.kind {
            Kind::Uniform => 0,
            Kind::Pixels { table } => std::mem::size_of_val::<[Entry]>(table),
        }
    }

    /// Whether this is the uniform density.
    pub fn is_uniform(&self) -> bool {
        matches!(self.kind, Kind::Uniform)
    }

    /// The density of pixel `(i, j)` (column, row), or `None` outside the image: the stored
    /// fixed-point value.
    pub fn pixel(&self, i: usize, j: usize) -> Option<f64> {
        if i >= self.width || j >= self.height {
            return None;
        }
        Some(match &self.kind {
            Kind::Uniform => 1.0,
            Kind::Pixels { table } => {
                let k = j * (self.width + 1) + i;
                table[k + 1].row.wrapping_sub(table[k].row) as f64 / self.scale
            }
        })
    }

    /// The moments of the convex polygon `poly` (counter-clockwise, inside the domain) about
    /// the point `z`.
    pub fn polygon_moments(&self, poly: &[Point], z: Point) -> CellMoments {
        match &self.kind {
            Kind::Uniform => uniform_moments(poly, z),
            Kind::Pixels { table } => pixel_moments(&self.view(table), poly, z),
        }
    }

    fn view<'a>(&self, table: &'a Table) -> TableView<'a> {
        TableView {
            table,
            width: self.width,
            height: self.height,
            inv_scale: 1.0 / self.scale,
        }
    }
}

/// `round(v * s)` for `0 <= v * s <= q_max` (ties up), clamped to `q_max` against rounding.
#[inline(always)]
fn quantise(v: f64, s: f64, q_max: u32) -> u32 {
    ((v * s + 0.5) as u32).min(q_max)
}

/// The table with the image size and `1 / s`, for the integration.
#[derive(Clone, Copy)]
struct TableView<'a> {
    table: &'a [Entry],
    width: usize,
    height: usize,
    inv_scale: f64,
}

/// Mass, centroid and energy of one cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellMoments {
    /// `m = ∫_V rho`. Exactly 0 when the cell carries no mass (up to rounding noise).
    pub mass: f64,
    /// `∫_V rho x / m`, inside the cell's bounding box; the cell's site when `mass == 0`.
    pub centroid: Point,
    /// `∫_V rho |x - z|²` about the cell's site `z` (never negative).
    pub energy: f64,
}

/// Closed-form polygon moments, taken relative to `z` (exact up to rounding).
fn uniform_moments(poly: &[Point], z: Point) -> CellMoments {
    let n = poly.len();
    let (mut a2, mut sx, mut sy, mut sxx, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for k in 0..n {
        let p = poly[k] - z;
        let q = poly[if k + 1 == n { 0 } else { k + 1 }] - z;
        let c = p.cross(q);
        a2 += c;
        sx += (p.x + q.x) * c;
        sy += (p.y + q.y) * c;
        sxx += (p.x * p.x + p.x * q.x + q.x * q.x) * c;
        syy += (p.y * p.y + p.y * q.y + q.y * q.y) * c;
    }
    let mass = 0.5 * a2;
    if mass <= 0.0 {
        return CellMoments {
            mass: 0.0,
            centroid: z,
            energy: 0.0,
        };
    }
    let centroid = Point::new(z.x + sx / (3.0 * a2), z.y + sy / (3.0 * a2));
    CellMoments {
        mass,
        centroid: clamp_to_bbox(centroid, poly),
        energy: ((sxx + syy) / 12.0).max(0.0),
    }
}

fn clamp_to_bbox(p: Point, poly: &[Point]) -> Point {
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for v in poly {
        x0 = x0.min(v.x);
        y0 = y0.min(v.y);
        x1 = x1.max(v.x);
        y1 = y1.max(v.y);
    }
    Point::new(p.x.clamp(x0, x1), p.y.clamp(y0, y1))
}

/// Moment accumulator, in the units of the quantised densities: `∫ q (1, y, y²)` from the row
/// prefixes (`∮ G dy`), `∫ q (x, x²)` from the column prefixes (`-∮ H dx`), and the magnitude of
/// the row prefix terms (for the zero-mass test).
#[derive(Default, Clone, Copy)]
struct Acc {
    m: f64,
    mx: f64,
    my: f64,
    mxx: f64,
    myy: f64,
    scale: f64,
}

impl Acc {
    /// Adds `sign * other` (the magnitude `scale` always adds).
    #[inline]
    fn add(&mut self, o: &Acc, sign: f64) {
        self.m += sign * o.m;
        self.mx += sign * o.mx;
        self.my += sign * o.my;
        self.mxx += sign * o.mxx;
        self.myy += sign * o.myy;
        self.scale += o.scale;
    }

    /// Adds the piece `(xa, ya) -> (xb, yb)` lying inside pixel `(i, j)`, whose row prefix is
    /// `r0`, column prefix `c0` and density `q`: `∫ G dy` for `(1, y, y²)` and `-∫ H dx` for
    /// `(x, x²)`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn piece(&mut self, r0: f64, c0: f64, q: f64, i: usize, j: usize, a: Point, b: Point) {
        let (h, d) = (b.y - a.y, b.x - a.x);
        let (xm, ym) = (0.5 * (a.x + b.x), 0.5 * (a.y + b.y));
        let x2 = xm * xm + d * d * (1.0 / 12.0);
        let y2 = ym * ym + h * h * (1.0 / 12.0);
        // The partial pixel: from its left side i - 0.5 to the edge along x (row form), from
        // its top side j - 0.5 along y (column form); `k` is the covariance term of the two
        // linear coordinates along the piece.
        let um = xm - (i as f64 - 0.5);
        let vm = ym - (j as f64 - 0.5);
        let k = h * d * (1.0 / 12.0);
        self.m += h * (r0 + q * um);
        self.my += h * (r0 * ym + q * (ym * um + k));
        self.myy += h * (r0 * y2 + q * (um * y2 + 2.0 * ym * k));
        self.mx -= d * (c0 * xm + q * (xm * vm + k));
        self.mxx -= d * (c0 * x2 + q * (vm * x2 + 2.0 * xm * k));
        self.scale += (h * r0).abs();
    }
}

/// Green's-theorem integration of the pixel density over the convex polygon `poly`.
fn pixel_moments(t: &TableView, poly: &[Point], z: Point) -> CellMoments {
    let mut acc = Acc::default();
    let n = poly.len();
    for k in 0..n {
        let q = poly[if k + 1 == n { 0 } else { k + 1 }];
        edge_integral(t, poly[k], q, &mut acc);
    }
    finish(acc, poly, z, t.inv_scale)
}

/// Hints the CPU to load the entry at `p` into the cache (no effect on other architectures).
#[inline(always)]
fn prefetch(p: *const Entry) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: prefetching is a hint that never faults, whatever the address.
    #[allow(unused_unsafe)]
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>(p as *const i8);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// `floor(v)` clamped to `[0, max]` (`max` a non-negative integer below 2^32) as an index: a
/// clamp and one truncating conversion, no libm call and no saturation fix-ups.
#[inline(always)]
fn index(v: f64, max: f64) -> usize {
    // `f64::max` returns 0 for NaN, so `c` is a number in [0, max].
    let c = v.max(0.0).min(max);
    // SAFETY: `c` is finite and in `[0, max] ⊂ [0, 2^32)`, representable as `u32`.
    unsafe { c.to_int_unchecked::<u32>() as usize }
}

/// Requests the table entry of every row the edge `p -> q` crosses (where the edge meets the
/// row's centre line), so that the cache misses of a later walk overlap: the walk jumps to a
/// new row of the table at every step in y, and the table is far larger than the caches.
#[inline(always)]
fn prefetch_edge(t: &TableView, p: Point, q: Point) {
    let dy = q.y - p.y;
    if dy == 0.0 || dy.is_nan() {
        return;
    }
    let w1 = t.width + 1;
    let imax = (t.width - 1) as f64;
    let jmax = (t.height - 1) as f64;
    let (ya, yb) = if dy > 0.0 { (p.y, q.y) } else { (q.y, p.y) };
    let ja = index(ya + 0.5, jmax);
    let jb = index(yb + 0.5, jmax);
    let slope = (q.x - p.x) / dy;
    for j in ja..=jb {
        let x = p.x + (j as f64 - p.y) * slope;
        let i = index(x + 0.5, imax);
        prefetch(t.table.as_ptr().wrapping_add(j * w1 + i));
    }
}

/// Adds `∮ G dy` and `-∮ H dx` along the edge `p -> q` to `acc`, piece by piece of the pixel
/// grid.
#[inline]
fn edge_integral(t: &TableView, p: Point, q: Point, out: &mut Acc) {
    prefetch_edge(t, p, q);
    edge_integral_walk(t, p, q, out);
}

/// [`edge_integral`] without the prefetch (for callers that requested the rows earlier).
#[inline(always)]
fn edge_integral_walk(t: &TableView, p: Point, q: Point, out: &mut Acc) {
    // Accumulate in a local (kept in registers), then add once.
    let mut acc = Acc::default();
    edge_walk(t, p, q, &mut acc);
    out.add(&acc, 1.0);
}

/// The first grid line `k + 0.5` after `x1` in the direction of `dx` (the line through `x1`
/// itself is behind when moving down), the direction `±1`, the edge parameter `t` at that line
/// (`t = 1` is the end of the edge; infinite when `dx = 0`) and the step of `t` from one line
/// to the next.
#[inline(always)]
fn grid_start(x1: f64, dx: f64) -> (f64, f64, f64, f64) {
    let (nb, s) = if dx > 0.0 {
        ((x1 + 0.5).floor() + 0.5, 1.0)
    } else {
        ((x1 + 0.5).ceil() - 1.5, -1.0)
    };
    let inv = if dx != 0.0 { 1.0 / dx } else { 0.0 };
    let t = if dx != 0.0 {
        (nb - x1) * inv
    } else {
        f64::INFINITY
    };
    (nb, s, t, inv.abs())
}

#[inline(always)]
fn edge_walk(t: &TableView, p: Point, q: Point, acc: &mut Acc) {
    let table = t.table;
    let w1 = t.width + 1;
    let imax = (t.width - 1) as f64;
    let jmax = (t.height - 1) as f64;
    let (x1, y1, x2, y2) = (p.x, p.y, q.x, q.y);
    let dx = x2 - x1;
    let dy = y2 - y1;
    if dx == 0.0 && dy == 0.0 {
        return;
    }
    let (mut nbx, sx, mut tx, step_tx) = grid_start(x1, dx);
    let (mut nby, sy, mut ty, step_ty) = grid_start(y1, dy);
    let mut a = p;
    loop {
        // The next crossing: a vertical grid line (tx < ty), a horizontal one (ty < tx), a
        // grid corner (both), or the end of the edge. The values are selected rather than
        // branched on (the order of crossings is data-dependent and mispredicts).
        let last = tx >= 1.0 && ty >= 1.0;
        let xstep = tx <= ty;
        let ystep = ty <= tx;
        let bx = if xstep { nbx } else { x1 + dx * ty };
        let by = if ystep { nby } else { y1 + dy * tx };
        let b = if last { q } else { Point::new(bx, by) };
        nbx += if xstep { sx } else { 0.0 };
        tx += if xstep { step_tx } else { 0.0 };
        nby += if ystep { sy } else { 0.0 };
        ty += if ystep { step_ty } else { 0.0 };
        // The piece's pixel, from its midpoint (coordinates are >= -0.5).
        let i = index(0.5 * (a.x + b.x) + 0.5, imax);
        let j = index(0.5 * (a.y + b.y) + 0.5, jmax);
        let k = j * w1 + i;
        let (e0, e1) = (table[k], table[k + 1]);
        let qv = e1.row.wrapping_sub(e0.row);
        acc.piece(e0.row as f64, e0.col as f64, qv as f64, i, j, a, b);
        if last {
            break;
        }
        a = b;
    }
}

fn finish(acc: Acc, poly: &[Point], z: Point, inv_scale: f64) -> CellMoments {
    let mass = acc.m;
    // Rounding noise of the prefix differences is about n * eps * scale.
    if mass.is_nan() || mass <= 1e-11 * acc.scale || mass <= 0.0 {
        return CellMoments {
            mass: 0.0,
            centroid: z,
            energy: 0.0,
        };
    }
    let cx = acc.mx / mass;
    let cy = acc.my / mass;
    // ∫ rho |x - z|² = ∫ rho |x - c|² + m |c - z|², the first part from the central moments.
    let central = (acc.mxx - acc.mx * cx) + (acc.myy - acc.my * cy);
    let d = Point::new(cx - z.x, cy - z.y);
    let energy = central.max(0.0) + mass * d.norm2();
    CellMoments {
        mass: mass * inv_scale,
        centroid: clamp_to_bbox(Point::new(cx, cy), poly),
        energy: energy * inv_scale,
    }
}

fn check_domain(t: &Tessellation, density: &Density) -> Result<()> {
    let (d, e) = (t.domain(), density.domain());
    if d != e {
        return Err(Error::invalid(format!(
            "the tessellation's domain [{}, {}] x [{}, {}] is not the density's image domain [{}, {}] x [{}, {}]",
            d.x_min, d.x_max, d.y_min, d.y_max, e.x_min, e.x_max, e.y_min, e.y_max
        )));
    }
    Ok(())
}

/// Runs `f` on `threads` worker threads: 0 uses rayon's global pool, 1 the calling thread only
/// (no parallelism), `k` a pool of `k` threads.
fn with_threads<T: Send>(threads: usize, f: impl FnOnce(bool) -> T + Send) -> Result<T> {
    match threads {
        0 => Ok(f(true)),
        1 => Ok(f(false)),
        k => {
            crate::limits::check_threads(k, "the cell moments")?;
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(k)
                .build()
                .map_err(|e| Error::internal(format!("cannot start {k} threads: {e}")))?;
            Ok(pool.install(|| f(true)))
        }
    }
}

fn moments_impl(t: &Tessellation, density: &Density, parallel: bool) -> Vec<CellMoments> {
    match &density.kind {
        Kind::Uniform => {
            let one = |c: usize| {
                let cell = t.cell(c).expect("in range");
                uniform_moments(cell.vertices, cell.site)
            };
            if parallel {
                (0..t.cell_count())
                    .into_par_iter()
                    .with_min_len(64)
                    .map(one)
                    .collect()
            } else {
                (0..t.cell_count()).map(one).collect()
            }
        }
        Kind::Pixels { table } => shared_edge_moments(t, &density.view(table), parallel),
    }
}

/// How many edge slots ahead of the walk [`shared_edge_moments`] prefetches the table rows.
const PREFETCH_AHEAD: usize = 2;

/// Edge slots per job of the parallel first pass of [`shared_edge_moments`].
const PASS_CHUNK: usize = 256;

/// The first pass of [`shared_edge_moments`]: the integral of every owned edge slot.
struct EdgePass<'a> {
    tv: &'a TableView<'a>,
    verts: &'a [Point],
    offs: &'a [u32],
    labels: &'a [i32],
    cell_of_slot: &'a [u32],
}

impl EdgePass<'_> {
    /// The integrals of the slots `first..first + out.len()` into `out` (zero for the slots
    /// the cell does not own).
    fn run(&self, first: usize, out: &mut [Acc]) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            return unsafe { self.run_avx2(first, out) };
        }
        self.run_portable(first, out)
    }

    /// [`EdgePass::run`] compiled for AVX2, with the two-lane edge walk of [`walk_x86`]: the
    /// same operations in the same order (Rust does not fuse multiply-adds on its own), so the
    /// same bits as the portable build.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2(&self, first: usize, out: &mut [Acc]) {
        // SAFETY: the CPU has AVX2 and the table view is a density's (`(W + 1) x H` entries).
        self.run_impl(first, out, |tv, p, q, o| {
            o.add(&unsafe { walk_x86::edge_walk(tv, p, q) }, 1.0)
        })
    }

    /// The portable pass.
    fn run_portable(&self, first: usize, out: &mut [Acc]) {
        self.run_impl(first, out, edge_integral_walk)
    }

    #[inline(always)]
    fn run_impl(
        &self,
        first: usize,
        out: &mut [Acc],
        walk: impl Fn(&TableView, Point, Point, &mut Acc),
    ) {
        let n = self.verts.len();
        let next = |c: usize, k: usize| {
            if k + 1 == self.offs[c + 1] as usize {
                self.offs[c] as usize
            } else {
                k + 1
            }
        };
        let owned = |c: usize, k: usize| self.labels[k] < 0 || self.labels[k] as usize > c;
        for (d, o) in out.iter_mut().enumerate() {
            let k = first + d;
            // The rows of the edge PREFETCH_AHEAD slots ahead are requested before this one
            // is walked, so that their misses overlap with the walk.
            let ahead = k + PREFETCH_AHEAD;
            if ahead < n {
                let c = self.cell_of_slot[ahead] as usize;
                if owned(c, ahead) {
                    prefetch_edge(self.tv, self.verts[ahead], self.verts[next(c, ahead)]);
                }
            }
            let c = self.cell_of_slot[k] as usize;
            if owned(c, k) {
                walk(self.tv, self.verts[k], self.verts[next(c, k)], o);
            }
        }
    }
}

/// Pixel moments of all cells, integrating every Voronoi edge once: the edge between cells
/// `c < d` is walked as an edge of `c`, and `d` takes its negation (the same segment traversed
/// the other way). Border edges belong to their one cell. This halves the work and the memory
/// traffic, and makes the cells tile the domain exactly in the integration.
fn shared_edge_moments(t: &Tessellation, tv: &TableView, parallel: bool) -> Vec<CellMoments> {
    let offs = t.offsets();
    let verts = t.vertices();
    let labels = t.edge_labels();
    let m = t.cell_count();
    let slot_range = |c: usize| offs[c] as usize..offs[c + 1] as usize;
    let next = |c: usize, k: usize| {
        if k + 1 == offs[c + 1] as usize {
            offs[c] as usize
        } else {
            k + 1
        }
    };
    let owned = |c: usize, k: usize| labels[k] < 0 || labels[k] as usize > c;
    // Pass 1: the integral of every owned edge slot (zero for the others).
    let mut cell_of_slot = Vec::with_capacity(verts.len());
    for c in 0..m {
        cell_of_slot.extend(slot_range(c).map(|_| c as u32));
    }
    let pass = EdgePass {
        tv,
        verts,
        offs,
        labels,
        cell_of_slot: &cell_of_slot,
    };
    let mut slots = vec![Acc::default(); verts.len()];
    if parallel {
        slots
            .par_chunks_mut(PASS_CHUNK)
            .enumerate()
            .for_each(|(i, out)| pass.run(i * PASS_CHUNK, out));
    } else {
        pass.run(0, &mut slots);
    }
    // Pass 2: each cell sums its own edges and the negated shared edges of its neighbours.
    let finish_cell = |c: usize| -> CellMoments {
        let mut acc = Acc::default();
        for k in slot_range(c) {
            if owned(c, k) {
                acc.add(&slots[k], 1.0);
                continue;
            }
            let d = labels[k] as usize;
            let mut theirs = slot_range(d).filter(|&k2| labels[k2] as usize == c);
            let (first, second) = (theirs.next(), theirs.next());
            let ours = slot_range(c).filter(|&k2| labels[k2] as usize == d).count();
            match (first, second, ours) {
                (Some(k2), None, 1) => acc.add(&slots[k2], -1.0),
                _ => {
                    // The neighbour does not list this cell exactly once, or the shared edge
                    // is split into several pieces (not expected): walk our own edge.
                    edge_integral(tv, verts[k], verts[next(c, k)], &mut acc)
                }
            }
        }
        finish(acc, &verts[slot_range(c)], t.sites()[c], tv.inv_scale)
    };
    if parallel {
        (0..m)
            .into_par_iter()
            .with_min_len(256)
            .map(finish_cell)
            .collect()
    } else {
        (0..m).map(finish_cell).collect()
    }
}

/// Mass, centroid and energy of every cell of `t` (indexed by cell), on `threads` threads
/// (0: rayon's global pool, 1: the calling thread).
///
/// Errors: the tessellation's domain is not the density's image domain.
pub fn cell_moments(
    t: &Tessellation,
    density: &Density,
    threads: usize,
) -> Result<Vec<CellMoments>> {
    check_domain(t, density)?;
    with_threads(threads, |par| moments_impl(t, density, par))
}

/// The energy `E(z, V) = Σ_i ∫_{V_i} rho |x - z_i|²` of the tessellation `t`.
pub fn energy(t: &Tessellation, density: &Density) -> Result<f64> {
    Ok(cell_moments(t, density, 0)?.iter().map(|m| m.energy).sum())
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lloyd_output_is_aligned_with_the_input_sites() {
        let (w, h) = (60usize, 40usize);
        let img: Vec<u8> = (0..w * h).map(|k| ((k * 37) % 251) as u8).collect();
        let d = Density::intensity(&img, w, h, w, 1.0).unwrap();
        let dom = d.domain();
        let mut st = 9u64;
        let mut r = || {
            st = st
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (st >> 11) as f64 / (1u64 << 53) as f64
        };
        let sites: Vec<Point> = (0..150)
            .map(|_| {
                Point::new(
                    dom.x_min + r() * dom.width(),
                    dom.y_min + r() * dom.height(),
                )
            })
            .collect();
        // Three Lloyd steps by hand: site k moves to the centroid of its own cell each time.
        let mut by_hand = sites.clone();
        for _ in 0..3 {
            let t = Tessellation::new(&by_hand, dom).unwrap();
            let m = cell_moments(&t, &d, 1).unwrap();
            by_hand = t
                .input_cells()
                .iter()
                .map(|&c| m[c as usize].centroid)
                .collect();
        }
        let three = centroid_sites(&sites, &d, 3).unwrap();
        for k in 0..sites.len() {
            let e = (three[k] - by_hand[k]).norm2().sqrt();
            assert!(e < 1e-9, "site {k}: {:?} vs {:?}", three[k], by_hand[k]);
        }
    }
    use crate::error::ErrorKind;
    use proptest::prelude::*;

    /// A small deterministic generator for test data (xorshift64*).
    struct Gen(u64);
    impl Gen {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
        }
        fn unit(&mut self) -> f64 {
            (self.next() >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    fn random_sites(g: &mut Gen, n: usize, w: usize, h: usize) -> Vec<Point> {
        (0..n)
            .map(|_| Point::new(g.unit() * w as f64 - 0.5, g.unit() * h as f64 - 0.5))
            .collect()
    }

    fn random_image(g: &mut Gen, w: usize, h: usize) -> Vec<u8> {
        (0..w * h).map(|_| (g.next() >> 56) as u8).collect()
    }

    /// Polygon area and centroid by the textbook shoelace formulas (independent of the code
    /// under test).
    fn shoelace(poly: &[Point]) -> (f64, Point) {
        let n = poly.len();
        let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
        for k in 0..n {
            let (p, q) = (poly[k], poly[(k + 1) % n]);
            let c = p.x * q.y - q.x * p.y;
            a += c;
            cx += (p.x + q.x) * c;
            cy += (p.y + q.y) * c;
        }
        (0.5 * a, Point::new(cx / (3.0 * a), cy / (3.0 * a)))
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / a.abs().max(b.abs()).max(1e-300)
    }

    /// The quantised density of pixel `(i, j)` and the table's prefix entries, independent of
    /// the integration.
    fn table_of(d: &Density) -> &[Entry] {
        match &d.kind {
            Kind::Pixels { table } => table,
            Kind::Uniform => panic!("uniform"),
        }
    }

    fn random_f32(g: &mut Gen, w: usize, h: usize) -> Vec<f32> {
        (0..w * h)
            .map(|_| match g.next() % 4 {
                0 => 0.0,
                1 => (g.unit() * 1e-3) as f32,
                _ => (g.unit() * 7.3).powi(3) as f32,
            })
            .collect()
    }

    #[test]
    fn density_prefixes_are_the_exact_integer_sums() {
        let mut g = Gen(31);
        let (w, h) = (83, 71); // not a multiple of BAND_ROWS
        let img = random_image(&mut g, w, h);
        let f = random_f32(&mut g, w, h);
        for d in [
            Density::intensity(&img, w, h, w, 3.0).unwrap(),
            Density::inverted_intensity(&img, w, h, w, 0.0).unwrap(),
            Density::from_f32(&f, w, h, w, 0.25).unwrap(),
        ] {
            let t = table_of(&d);
            let s = 1.0 / d.quantum();
            let q = |i: usize, j: usize| -> u128 {
                let v = d.pixel(i, j).unwrap() * s;
                assert_eq!(
                    v,
                    v.round(),
                    "pixel ({i}, {j}) is not a multiple of the quantum"
                );
                v as u128
            };
            let mut total = 0u128;
            for j in 0..h {
                for i in 0..=w {
                    let e = t[j * (w + 1) + i];
                    let row: u128 = (0..i).map(|k| q(k, j)).sum();
                    assert_eq!(e.row as u128, row, "row prefix ({i}, {j})");
                    if i < w {
                        let col: u128 = (0..j).map(|l| q(i, l)).sum();
                        assert_eq!(e.col as u128, col, "column prefix ({i}, {j})");
                        total += q(i, j);
                    }
                }
            }
            assert_eq!(d.total_mass(), total as f64 / s);
        }
    }

    #[test]
    fn density_quantisation_is_exact_for_bytes_and_bounded_for_floats() {
        let mut g = Gen(37);
        let (w, h) = (40, 300);
        let img = random_image(&mut g, w, h);
        // 8-bit images with an integer floor: exact.
        for floor in [0.0, 1.0, 40.0, 255.0, 300.0] {
            let d = Density::intensity(&img, w, h, w, floor).unwrap();
            assert!(d.quantum() <= 1.0);
            for j in 0..h {
                for i in 0..w {
                    assert_eq!(d.pixel(i, j), Some((img[j * w + i] as f64).max(floor)));
                }
            }
        }
        // Fractional floors and floats: within half a quantum, and the quantum is at most
        // max * side / 2^32.
        let f = random_f32(&mut g, w, h);
        type Exact<'a> = Box<dyn Fn(usize) -> f64 + 'a>;
        let cases: Vec<(Density, Exact)> = vec![
            (
                Density::intensity(&img, w, h, w, 0.3).unwrap(),
                Box::new(|k| (img[k] as f64).max(0.3)),
            ),
            (
                Density::from_f32(&f, w, h, w, 0.0).unwrap(),
                Box::new(|k| f[k] as f64),
            ),
            (
                Density::from_f32(&f, w, h, w, 1e-4).unwrap(),
                Box::new(|k| (f[k] as f64).max(1e-4)),
            ),
        ];
        for (d, exact) in cases {
            let max = (0..w * h).map(&exact).fold(0.0, f64::max);
            let side = w.max(h) as f64;
            assert!(d.quantum() <= max * side / 2f64.powi(32) * 2.0 * (1.0 + 1e-12));
            assert!(d.quantum() * (q_max(w.max(h)) as f64) >= max);
            for j in 0..h {
                for i in 0..w {
                    let err = (d.pixel(i, j).unwrap() - exact(j * w + i)).abs();
                    assert!(
                        err <= 0.5 * d.quantum() * (1.0 + 1e-12),
                        "({i}, {j}): {err}"
                    );
                }
            }
        }
        // Huge and tiny scales stay powers of two, and an all-zero density is zero.
        for v in [1e30f32, 3e-38, 1.5e-45] {
            let d = Density::from_f32(&[v; 6], 3, 2, 3, 0.0).unwrap();
            assert_eq!(d.pixel(1, 1), Some(v as f64), "{v}");
            assert_eq!(d.quantum().log2().fract(), 0.0);
        }
        let d = Density::from_f32(&[0.0; 6], 3, 2, 3, 0.0).unwrap();
        assert_eq!((d.total_mass(), d.max_density()), (0.0, 0.0));
    }

    #[test]
    fn density_line_sums_at_the_bound_do_not_overflow() {
        // Every pixel at the largest value: the rows sum to just below 2^32.
        let (w, h) = (4099, 3);
        let d = Density::from_f32(&vec![7.0f32; w * h], w, h, w, 0.0).unwrap();
        let t = table_of(&d);
        let s = 1.0 / d.quantum();
        let q = (7.0 * s) as u64;
        assert!(q <= q_max(w) as u64 && 2 * q > q_max(w) as u64);
        for j in 0..h {
            let total = t[j * (w + 1) + w].row as u64;
            assert_eq!(total, q * w as u64);
            assert!(total <= u32::MAX as u64 && total > u32::MAX as u64 / 2);
        }
        assert_eq!(d.total_mass(), 7.0 * (w * h) as f64);
        // The same along the columns.
        let (w, h) = (2, 5001);
        let d = Density::from_f32(&vec![1.0f32; w * h], w, h, w, 0.0).unwrap();
        let t = table_of(&d);
        let s = 1.0 / d.quantum();
        let last = t[(h - 1) * (w + 1) + 1].col as u64 + s as u64;
        assert_eq!(last, s as u64 * h as u64);
        assert!(last <= u32::MAX as u64);
        // Sides beyond the bound are refused before anything is allocated.
        assert!(check_side(MAX_DENSITY_SIDE, 1).is_ok());
        assert!(q_max(MAX_DENSITY_SIDE) >= 256);
        let e = check_side(1, MAX_DENSITY_SIDE + 1).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::LimitExceeded);
        assert!(e.message().contains("16777215"), "{e}");
    }

    #[test]
    fn density_table_does_not_depend_on_the_thread_count() {
        let mut g = Gen(41);
        let (w, h) = (57, 203);
        let img = random_image(&mut g, w, h);
        let f = random_f32(&mut g, w, h);
        let build = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                (
                    Density::intensity(&img, w, h, w, 2.0).unwrap(),
                    Density::from_f32(&f, w, h, w, 0.5).unwrap(),
                )
            })
        };
        let (a, b) = (build(1), build(3));
        assert_eq!(table_of(&a.0), table_of(&b.0));
        assert_eq!(table_of(&a.1), table_of(&b.1));
        assert_eq!(a.1.quantum(), b.1.quantum());
    }

    /// `∫ (1, x, y, x², y²)` over a polygon (shoelace-type closed forms, about the origin).
    fn poly_moments(poly: &[Point]) -> [f64; 5] {
        let n = poly.len();
        let mut r = [0.0; 5];
        for k in 0..n {
            let (p, q) = (poly[k], poly[(k + 1) % n]);
            let c = p.x * q.y - q.x * p.y;
            r[0] += c / 2.0;
            r[1] += (p.x + q.x) * c / 6.0;
            r[2] += (p.y + q.y) * c / 6.0;
            r[3] += (p.x * p.x + p.x * q.x + q.x * q.x) * c / 12.0;
            r[4] += (p.y * p.y + p.y * q.y + q.y * q.y) * c / 12.0;
        }
        r
    }

    /// Sutherland-Hodgman clipping of `poly` to the half-plane `s * (x[axis] - c) <= 0`.
    fn clip(poly: &[Point], axis: usize, c: f64, s: f64) -> Vec<Point> {
        let f = |p: &Point| s * (if axis == 0 { p.x } else { p.y } - c);
        let mut out = Vec::new();
        for k in 0..poly.len() {
            let (p, q) = (poly[k], poly[(k + 1) % poly.len()]);
            let (fp, fq) = (f(&p), f(&q));
            if fp <= 0.0 {
                out.push(p);
            }
            if (fp < 0.0 && fq > 0.0) || (fp > 0.0 && fq < 0.0) {
                let t = fp / (fp - fq);
                out.push(Point::new(p.x + t * (q.x - p.x), p.y + t * (q.y - p.y)));
            }
        }
        out
    }

    /// Moments of `poly` about `z` under `d` by clipping it to every pixel.
    fn brute_force(d: &Density, poly: &[Point], z: Point) -> (f64, Point, f64) {
        let rel: Vec<Point> = poly.iter().map(|&p| p - z).collect();
        let mut acc = [0.0; 5];
        for j in 0..d.height() {
            for i in 0..d.width() {
                let (cx, cy) = (i as f64 - z.x, j as f64 - z.y);
                let mut p = clip(&rel, 0, cx + 0.5, 1.0);
                p = clip(&p, 0, cx - 0.5, -1.0);
                p = clip(&p, 1, cy + 0.5, 1.0);
                p = clip(&p, 1, cy - 0.5, -1.0);
                if p.len() < 3 {
                    continue;
                }
                let r = d.pixel(i, j).unwrap();
                for (a, m) in acc.iter_mut().zip(poly_moments(&p)) {
                    *a += r * m;
                }
            }
        }
        let c = Point::new(z.x + acc[1] / acc[0], z.y + acc[2] / acc[0]);
        (acc[0], c, acc[3] + acc[4])
    }

    #[test]
    fn density_moments_match_brute_force_clipping() {
        let mut g = Gen(43);
        for case in 0..6 {
            let (w, h) = (13 + 7 * case, 29 - 3 * case);
            let img = random_image(&mut g, w, h);
            let f = random_f32(&mut g, w, h);
            let d = match case % 3 {
                0 => Density::intensity(&img, w, h, w, 1.0).unwrap(),
                1 => Density::inverted_intensity(&img, w, h, w, 0.0).unwrap(),
                _ => Density::from_f32(&f, w, h, w, 0.5).unwrap(),
            };
            let sites = random_sites(&mut g, 5 + 3 * case, w, h);
            let t = Tessellation::new(&sites, d.domain()).unwrap();
            let ms = cell_moments(&t, &d, 1).unwrap();
            for (c, cell) in t.cells().enumerate() {
                let (m, cen, e) = brute_force(&d, cell.vertices, cell.site);
                let got = &ms[c];
                assert!(
                    rel(got.mass, m) < 1e-11,
                    "case {case} cell {c}: {} vs {m}",
                    got.mass
                );
                assert!(
                    (got.centroid - cen).norm2().sqrt() < 1e-9,
                    "case {case} cell {c}: {:?} vs {cen:?}",
                    got.centroid
                );
                assert!(
                    rel(got.energy, e) < 1e-9,
                    "case {case} cell {c}: {} vs {e}",
                    got.energy
                );
                // The single-polygon path agrees with the shared-edge one.
                let one = d.polygon_moments(cell.vertices, cell.site);
                assert!(rel(one.mass, got.mass) < 1e-12);
                assert!(rel(one.energy, got.energy) < 1e-10);
            }
            // A polygon with horizontal and vertical edges on grid lines and through corners.
            let poly = [
                Point::new(0.5, 1.5),
                Point::new(4.5, 1.5),
                Point::new(4.5, 3.0),
                Point::new(2.5, 5.5),
                Point::new(0.5, 4.5),
            ];
            let z = Point::new(2.0, 3.0);
            let (m, cen, e) = brute_force(&d, &poly, z);
            let got = d.polygon_moments(&poly, z);
            assert!(rel(got.mass, m) < 1e-12, "{} vs {m}", got.mass);
            assert!((got.centroid - cen).norm2().sqrt() < 1e-10);
            assert!(rel(got.energy, e) < 1e-10, "{} vs {e}", got.energy);
        }
    }

    #[test]
    fn uniform_mass_and_centroid_are_the_polygon_area_and_centroid() {
        let mut g = Gen(7);
        let (w, h) = (53, 31);
        let sites = random_sites(&mut g, 40, w, h);
        let t = Tessellation::new(&sites, Rect::for_image(w, h)).unwrap();
        let ones = vec![1.0f32; w * h];
        let uni = Density::uniform(w, h).unwrap();
        let pix = Density::from_f32(&ones, w, h, w, 0.0).unwrap();
        let mu = cell_moments(&t, &uni, 1).unwrap();
        let mp = cell_moments(&t, &pix, 1).unwrap();
        for (c, cell) in t.cells().enumerate() {
            let (a, cen) = shoelace(cell.vertices);
            for m in [&mu[c], &mp[c]] {
                assert!(
                    rel(m.mass, cell.area) < 1e-12,
                    "cell {c}: {} vs {}",
                    m.mass,
                    cell.area
                );
                assert!(rel(m.mass, a) < 1e-12);
                assert!(
                    rel(m.centroid.x, cen.x) < 1e-12,
                    "{:?} vs {cen:?}",
                    m.centroid
                );
                assert!(
                    rel(m.centroid.y, cen.y) < 1e-12,
                    "{:?} vs {cen:?}",
                    m.centroid
                );
            }
            assert!(
                rel(mu[c].energy, mp[c].energy) < 1e-9,
                "{} vs {}",
                mu[c].energy,
                mp[c].energy
            );
        }
    }

    #[test]
    fn pixel_masses_sum_to_the_pixel_sum() {
        let mut g = Gen(11);
        let (w, h) = (61, 47);
        let img = random_image(&mut g, w, h);
        let sum: f64 = img.iter().map(|&v| v as f64).sum();
        let d = Density::intensity(&img, w, h, w, 0.0).unwrap();
        assert_eq!(d.total_mass(), sum);
        // Random sites, and a lattice whose vertices fall on pixel boundaries and corners.
        let mut lattice = Vec::new();
        for j in 0..6 {
            for i in 0..8 {
                lattice.push(Point::new(i as f64 * 7.5 + 0.5, j as f64 * 8.0));
            }
        }
        for sites in [random_sites(&mut g, 200, w, h), lattice] {
            let t = Tessellation::new(&sites, d.domain()).unwrap();
            let total: f64 = cell_moments(&t, &d, 0)
                .unwrap()
                .iter()
                .map(|m| m.mass)
                .sum();
            assert!(rel(total, sum) < 1e-12, "{total} vs {sum}");
        }
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let mut g = Gen(13);
        let (w, h) = (70, 50);
        let img = random_image(&mut g, w, h);
        let d = Density::intensity(&img, w, h, w, 1.0).unwrap();
        let sites = random_sites(&mut g, 300, w, h);
        let t = Tessellation::new(&sites, d.domain()).unwrap();
        let a = cell_moments(&t, &d, 1).unwrap();
        assert_eq!(a, cell_moments(&t, &d, 2).unwrap());
        assert_eq!(a, cell_moments(&t, &d, 0).unwrap());
        let o = |threads| LloydOptions {
            max_iterations: 3,
            tolerance: 0.0,
            threads,
        };
        assert_eq!(
            lloyd(&sites, &d, &o(1)).unwrap(),
            lloyd(&sites, &d, &o(2)).unwrap()
        );
    }

    /// The AVX2 build of the edge pass (the two-lane walk) gives the portable build's bits:
    /// random sites, and lattice sites whose edges run along the pixel grid lines and through
    /// grid corners (the crossing ties `tx == ty`), on square and elongated images.
    #[test]
    fn edge_pass_is_the_same_bits_with_and_without_avx2() {
        let mut g = Gen(29);
        for (w, h, kind) in [
            (90, 70, 0),
            (7, 300, 0),
            (40, 30, 1),
            (64, 48, 2),
            (33, 5, 2),
        ] {
            let img = random_image(&mut g, w, h);
            let d = Density::intensity(&img, w, h, w, 1.0).unwrap();
            let Kind::Pixels { table } = &d.kind else {
                panic!("a pixel density")
            };
            let tv = d.view(table);
            let grid = |step: usize, keep: &dyn Fn(usize, usize) -> bool, off: f64| {
                let mut v: Vec<Point> = (0..h)
                    .step_by(step)
                    .flat_map(|j| (0..w).step_by(step).map(move |i| (i, j)))
                    .filter(|&(i, j)| keep(i, j))
                    .map(|(i, j)| Point::new(i as f64 + off, j as f64 + off))
                    .collect();
                v.push(Point::new(w as f64 * 0.37, h as f64 * 0.61));
                v
            };
            let sites = match kind {
                // One site per pixel centre: the cells are the pixels, every edge lies on a
                // grid line and ends at grid corners.
                1 => grid(1, &|_, _| true, 0.0),
                // A checkerboard lattice of spacing 3 shifted to the grid corners: diamond
                // cells whose diagonal edges pass through grid corners (the crossing ties
                // `tx == ty`).
                2 => grid(3, &|i, j| (i / 3 + j / 3) % 2 == 0, 0.5),
                _ => random_sites(&mut g, 400, w, h),
            };
            let t = Tessellation::new(&sites, d.domain()).unwrap();
            let offs = t.offsets();
            let cell_of_slot: Vec<u32> = (0..t.cell_count())
                .flat_map(|c| (offs[c]..offs[c + 1]).map(move |_| c as u32))
                .collect();
            let pass = EdgePass {
                tv: &tv,
                verts: t.vertices(),
                offs,
                labels: t.edge_labels(),
                cell_of_slot: &cell_of_slot,
            };
            let n = t.vertices().len();
            let (mut a, mut b) = (vec![Acc::default(); n], vec![Acc::default(); n]);
            pass.run(0, &mut a);
            pass.run_portable(0, &mut b);
            let bits = |v: &[Acc]| -> Vec<[u64; 6]> {
                v.iter()
                    .map(|x| [x.m, x.mx, x.my, x.mxx, x.myy, x.scale].map(f64::to_bits))
                    .collect()
            };
            assert_eq!(bits(&a), bits(&b), "{w}x{h}");
            assert!(a.iter().any(|x| x.m != 0.0));
        }
    }

    #[test]
    fn whole_domain_cell_has_the_closed_form_moments() {
        let mut g = Gen(3);
        let (w, h) = (9, 6);
        let img = random_image(&mut g, w, h);
        let stride = 11;
        let mut buf = vec![0u8; stride * h];
        for j in 0..h {
            buf[j * stride..j * stride + w].copy_from_slice(&img[j * w..(j + 1) * w]);
        }
        let d = Density::inverted_intensity(&buf, w, h, stride, 40.0).unwrap();
        let z = Point::new(2.25, 3.5);
        let t = Tessellation::new(&[z], d.domain()).unwrap();
        let m = cell_moments(&t, &d, 1).unwrap()[0];
        let (mut m0, mut mx, mut my, mut e) = (0.0, 0.0, 0.0, 0.0);
        for j in 0..h {
            for i in 0..w {
                let r = (255.0 - img[j * w + i] as f64).max(40.0);
                assert_eq!(d.pixel(i, j), Some(r));
                let (x, y) = (i as f64, j as f64);
                m0 += r;
                mx += r * x;
                my += r * y;
                e += r * ((x - z.x).powi(2) + (y - z.y).powi(2) + 1.0 / 6.0);
            }
        }
        assert!(rel(m.mass, m0) < 1e-13);
        assert!(rel(m.centroid.x, mx / m0) < 1e-13);
        assert!(rel(m.centroid.y, my / m0) < 1e-13);
        assert!(rel(m.energy, e) < 1e-12, "{} vs {e}", m.energy);
    }

    #[test]
    fn triangle_inside_one_pixel() {
        let img = [0u8, 0, 0, 0, 200, 0, 0, 0, 0];
        let d = Density::intensity(&img, 3, 3, 3, 0.0).unwrap();
        let tri = [
            Point::new(0.6, 0.7),
            Point::new(1.4, 0.8),
            Point::new(1.0, 1.45),
        ];
        let m = d.polygon_moments(&tri, Point::new(1.0, 1.0));
        let (a, c) = shoelace(&tri);
        assert!(rel(m.mass, 200.0 * a) < 1e-13);
        assert!((m.centroid.x - c.x).abs() < 1e-13 && (m.centroid.y - c.y).abs() < 1e-13);
        // A triangle over zero-density pixels has zero mass and keeps its site.
        let tri0 = [
            Point::new(1.6, 1.7),
            Point::new(2.4, 1.8),
            Point::new(2.0, 2.45),
        ];
        let z = Point::new(2.0, 2.0);
        let m0 = d.polygon_moments(&tri0, z);
        assert_eq!((m0.mass, m0.centroid, m0.energy), (0.0, z, 0.0));
    }

    #[test]
    fn agrees_with_brute_force_supersampling() {
        let mut g = Gen(5);
        let (w, h) = (12, 9);
        let img = random_image(&mut g, w, h);
        let d = Density::intensity(&img, w, h, w, 0.0).unwrap();
        let sites = random_sites(&mut g, 7, w, h);
        let t = Tessellation::new(&sites, d.domain()).unwrap();
        let exact = cell_moments(&t, &d, 1).unwrap();
        let n = 64; // samples per pixel side
        let k = t.cell_count();
        let (mut m, mut mx, mut my) = (vec![0.0; k], vec![0.0; k], vec![0.0; k]);
        let da = 1.0 / (n * n) as f64;
        for j in 0..h {
            for i in 0..w {
                let r = img[j * w + i] as f64;
                for b in 0..n {
                    for a in 0..n {
                        let x = i as f64 - 0.5 + (a as f64 + 0.5) / n as f64;
                        let y = j as f64 - 0.5 + (b as f64 + 0.5) / n as f64;
                        let p = Point::new(x, y);
                        let c = (0..k)
                            .min_by(|&u, &v| {
                                let du = (t.sites()[u] - p).norm2();
                                let dv = (t.sites()[v] - p).norm2();
                                du.partial_cmp(&dv).unwrap()
                            })
                            .unwrap();
                        m[c] += r * da;
                        mx[c] += r * x * da;
                        my[c] += r * y * da;
                    }
                }
            }
        }
        for c in 0..k {
            let cell = t.cell(c).unwrap();
            // Misassigned samples lie within a sample diagonal of the cell boundary.
            let bound = 255.0 * cell.perimeter * std::f64::consts::SQRT_2 / n as f64;
            assert!(
                (exact[c].mass - m[c]).abs() < bound,
                "cell {c}: {} vs {}",
                exact[c].mass,
                m[c]
            );
            let span = (w + h) as f64;
            assert!((exact[c].mass * exact[c].centroid.x - mx[c]).abs() < bound * span);
            assert!((exact[c].mass * exact[c].centroid.y - my[c]).abs() < bound * span);
        }
        // The estimate is much tighter than the bound in practice: check the total error.
        let err: f64 = (0..k).map(|c| (exact[c].mass - m[c]).abs()).sum();
        assert!(err < 0.01 * d.total_mass(), "total mass error {err}");
    }

    #[test]
    fn zero_mass_cell_keeps_its_site() {
        // Left half black, right half white, no floor.
        let (w, h) = (20, 10);
        let img: Vec<u8> = (0..w * h)
            .map(|p| if p % w < 10 { 0 } else { 255 })
            .collect();
        let d = Density::intensity(&img, w, h, w, 0.0).unwrap();
        let sites = [
            Point::new(2.0, 2.0),
            Point::new(2.0, 7.0),
            Point::new(15.0, 5.0),
        ];
        let r = lloyd(
            &sites,
            &d,
            &LloydOptions {
                max_iterations: 1,
                tolerance: 0.0,
                threads: 1,
            },
        )
        .unwrap();
        assert_eq!(r.sites[0], sites[0]);
        assert_eq!(r.sites[1], sites[1]);
        assert_ne!(r.sites[2], sites[2]);
        // With a floor the black cells move.
        let d = Density::intensity(&img, w, h, w, 10.0).unwrap();
        let r = lloyd(
            &sites,
            &d,
            &LloydOptions {
                max_iterations: 1,
                tolerance: 0.0,
                threads: 1,
            },
        )
        .unwrap();
        assert_ne!(r.sites[0], sites[0]);
    }

    #[test]
    fn bad_input_is_rejected() {
        assert_eq!(
            Density::uniform(0, 5).unwrap_err().kind(),
            ErrorKind::InvalidArgument
        );
        assert_eq!(
            Density::intensity(&[], 0, 0, 0, 0.0).unwrap_err().kind(),
            ErrorKind::InvalidArgument
        );
        assert_eq!(
            Density::intensity(&[1, 2, 3], 2, 2, 2, 0.0)
                .unwrap_err()
                .kind(),
            ErrorKind::BufferTooSmall
        );
        assert_eq!(
            Density::intensity(&[1, 2, 3, 4], 2, 2, 1, 0.0)
                .unwrap_err()
                .kind(),
            ErrorKind::InvalidArgument
        );
        assert_eq!(
            Density::intensity(&[1; 4], 2, 2, 2, -1.0)
                .unwrap_err()
                .kind(),
            ErrorKind::InvalidArgument
        );
        assert_eq!(
            Density::intensity(&[1; 4], 2, 2, 2, f64::NAN)
                .unwrap_err()
                .kind(),
            ErrorKind::NonFinite
        );
        let e = Density::from_f32(&[1.0, -2.0, 0.0, 1.0], 2, 2, 2, 0.0).unwrap_err();
        assert!(e.message().contains("(1, 0)"), "{e}");
        assert_eq!(
            Density::from_f32(&[f32::NAN; 4], 2, 2, 2, 0.0)
                .unwrap_err()
                .kind(),
            ErrorKind::NonFinite
        );
        let d = Density::uniform(4, 4).unwrap();
        let t = Tessellation::new(&[Point::new(1.0, 1.0)], Rect::for_image(5, 4)).unwrap();
        assert!(cell_moments(&t, &d, 1)
            .unwrap_err()
            .message()
            .contains("domain"));
        let o = LloydOptions {
            max_iterations: 0,
            ..Default::default()
        };
        assert!(lloyd(&[Point::new(1.0, 1.0)], &d, &o).is_err());
        let o = LloydOptions {
            tolerance: -1.0,
            ..Default::default()
        };
        assert!(lloyd(&[Point::new(1.0, 1.0)], &d, &o).is_err());
        assert!(centroid_sites(&[Point::new(1.0, 1.0)], &d, 0).is_err());
        assert_eq!(
            lloyd(&[Point::new(9.0, 1.0)], &d, &LloydOptions::default())
                .unwrap_err()
                .kind(),
            ErrorKind::OutsideDomain
        );
    }

    #[test]
    fn converged_sites_are_within_tolerance_of_their_centroids() {
        let mut g = Gen(21);
        let (w, h) = (40, 30);
        let img = random_image(&mut g, w, h);
        let d = Density::intensity(&img, w, h, w, 5.0).unwrap();
        let sites = random_sites(&mut g, 25, w, h);
        let tol = 1e-3;
        let r = lloyd(
            &sites,
            &d,
            &LloydOptions {
                max_iterations: 5000,
                tolerance: tol,
                threads: 1,
            },
        )
        .unwrap();
        assert!(r.converged, "{} steps", r.steps.len());
        assert!(r.steps.last().unwrap().max_move < tol);
        let t = Tessellation::new(&r.sites, d.domain()).unwrap();
        for (m, s) in cell_moments(&t, &d, 1).unwrap().iter().zip(t.sites()) {
            assert!(
                (m.centroid - *s).norm2().sqrt() < tol,
                "{:?} vs {s:?}",
                m.centroid
            );
        }
        // Duplicates merge and the order of first appearance is kept.
        let dup = [sites[3], sites[1], sites[3]];
        let c = centroid_sites(&dup, &d, 1).unwrap();
        assert_eq!(c.len(), 2);
        let t = Tessellation::new(&dup[..2], d.domain()).unwrap();
        let m = cell_moments(&t, &d, 1).unwrap();
        assert_eq!(c, vec![m[0].centroid, m[1].centroid]);
    }

    #[test]
    fn uniform_lloyd_converges_to_hexagons() {
        let mut g = Gen(99);
        let (w, h) = (160, 160);
        let d = Density::uniform(w, h).unwrap();
        let sites = random_sites(&mut g, 200, w, h);
        let q0 = Tessellation::new(&sites, d.domain())
            .unwrap()
            .mean_quality();
        let r = lloyd(
            &sites,
            &d,
            &LloydOptions {
                max_iterations: 400,
                tolerance: 1e-3,
                threads: 0,
            },
        )
        .unwrap();
        let t = Tessellation::new(&r.sites, d.domain()).unwrap();
        let interior: Vec<_> = t.cells().filter(|c| !c.on_border).collect();
        let hex = interior.iter().filter(|c| c.vertices.len() == 6).count();
        let frac = hex as f64 / interior.len() as f64;
        let q = t.mean_quality();
        println!(
            "uniform Lloyd {w}x{h}, 200 random sites: q_all {q0:.4} -> {q:.4} after {} iterations (converged: {}), interior hexagons {hex}/{} = {frac:.3}",
            r.steps.len(),
            r.converged,
            interior.len()
        );
        assert!(q > 0.9, "q_all {q}");
        assert!(frac > 0.6, "hexagon fraction {frac}");
        assert!(r
            .steps
            .windows(2)
            .all(|s| s[1].energy <= s[0].energy * (1.0 + 1e-12)));
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
        #[test]
        fn energy_never_rises(seed in any::<u64>(), w in 2usize..28, h in 2usize..28,
                              n in 1usize..30, floor in prop_oneof![Just(0.0), 0.0f64..50.0],
                              kind in 0u8..3) {
            let mut g = Gen(seed | 1);
            let img = random_image(&mut g, w, h);
            let d = match kind {
                0 => Density::intensity(&img, w, h, w, floor).unwrap(),
                1 => Density::inverted_intensity(&img, w, h, w, floor).unwrap(),
                _ => {
                    let f: Vec<f32> = img.iter().map(|&v| (v as f32 / 17.0).powi(3)).collect();
                    Density::from_f32(&f, w, h, w, floor).unwrap()
                }
            };
            let sites = random_sites(&mut g, n, w, h);
            let r = lloyd(&sites, &d, &LloydOptions { max_iterations: 12, tolerance: 0.0, threads: 1 }).unwrap();
            for s in r.steps.windows(2) {
                prop_assert!(s[1].energy <= s[0].energy * (1.0 + 1e-10) + 1e-9,
                    "energy rose: {} -> {}", s[0].energy, s[1].energy);
            }
        }
    }
}
