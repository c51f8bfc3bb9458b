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
//! # Exact integration
//!
//! For a cell `V` (a convex polygon) the moments `m = ∫ rho`, `∫ rho x`, `∫ rho y`,
//! `∫ rho x²`, `∫ rho y²` are integrated exactly (up to floating-point rounding; no sampling)
//! by Green's theorem: `∫∫_V g = ∮_{∂V} G dy` with `G(x, y) = ∫_{x_min}^{x} g(s, y) ds`.
//! Every edge of the cell is cut at the pixel grid lines into pieces that each lie inside one
//! pixel `(i, j)`. On such a piece `G` is the sum over the whole pixels left of column `i` in row
//! `j`, which a per-row prefix table (cumulative sums of `rho`, `i rho` and `i² rho`, built once
//! per density) gives in O(1), plus the exact integral over the partial pixel from `i - 0.5` to the
//! edge, a polynomial in `y` of degree at most 3 integrated in closed form. The cost of a cell is
//! therefore O(its perimeter in pixels), independent of its area, and one Lloyd iteration never
//! passes over the image (the table is built once per [`Density`]).
//!
//! The energy of a cell about its site `z` is `E = ∫_V rho |x - z|²`; the total energy
//! `E(z, V) = Σ E_i` does not increase from one Lloyd iteration to the next (Theorems 3.1, 3.2).

use crate::error::{checked_mul, Error, Result};
use crate::geometry::{Point, Rect};
use crate::tessellation::{Tessellation, TessellationOptions};
use rayon::prelude::*;

/// Per-row prefix entry for column `i`: sums over the pixels `k < i` of the row of `rho`,
/// `k rho` and `k² rho`, and `rho` of pixel `i` itself (0 past the last column).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(32))]
struct Entry {
    c0: f64,
    c1: f64,
    c2: f64,
    rho: f64,
}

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
    // The table has (width + 1) * height entries of 32 bytes.
    checked_mul(
        checked_mul(width + 1, height, "density table size")?,
        32,
        "density table bytes",
    )?;
    Ok(n)
}

/// Checks a borrowed raster view: `stride >= width`, and `data` holds
/// `stride * (height - 1) + width` elements.
pub(crate) fn check_view<T>(data: &[T], width: usize, height: usize, stride: usize) -> Result<()> {
    check_dims(width, height)?;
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

impl Density {
    /// The uniform density `rho = 1` on the domain of a `width x height` image.
    pub fn uniform(width: usize, height: usize) -> Result<Self> {
        let n = check_dims(width, height)?;
        Ok(Density {
            width,
            height,
            total: n as f64,
            max: 1.0,
            kind: Kind::Uniform,
        })
    }

    /// `rho = max(I, floor)` for the 8-bit image `data` (`height` rows of `stride` bytes, the
    /// first `width` of each used).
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
        Self::build(width, height, |j, out| {
            let row = &data[j * stride..j * stride + width];
            for (o, &v) in out.iter_mut().zip(row) {
                *o = lut[v as usize];
            }
        })
    }

    /// `rho = max(v, floor)` for the float map `data` (`height` rows of `stride` elements, the
    /// first `width` of each used). Values must be finite and non-negative.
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
        Self::build(width, height, |j, out| {
            let row = &data[j * stride..j * stride + width];
            for (o, &v) in out.iter_mut().zip(row) {
                *o = (v as f64).max(floor);
            }
        })
    }

    /// Builds the prefix table; `fill(j, out)` writes the `width` densities of row `j`.
    fn build(width: usize, height: usize, fill: impl Fn(usize, &mut [f64]) + Sync) -> Result<Self> {
        let w1 = width + 1;
        let mut table = Table::zeroed(w1 * height)?;
        let (total, max) = table
            .par_chunks_mut(w1)
            .enumerate()
            .map_init(
                || vec![0.0f64; width],
                |rho, (j, row)| {
                    fill(j, rho);
                    let (mut c0, mut c1, mut c2, mut mx) = (0.0, 0.0, 0.0, 0.0f64);
                    for (i, (e, &r)) in row.iter_mut().zip(rho.iter()).enumerate() {
                        *e = Entry { c0, c1, c2, rho: r };
                        let fi = i as f64;
                        c0 += r;
                        c1 += r * fi;
                        c2 += r * fi * fi;
                        mx = mx.max(r);
                    }
                    row[width] = Entry {
                        c0,
                        c1,
                        c2,
                        rho: 0.0,
                    };
                    (c0, mx)
                },
            )
            .reduce(|| (0.0, 0.0), |a, b| (a.0 + b.0, a.1.max(b.1)));
        Ok(Density {
            width,
            height,
            total,
            max,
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

    /// The density of pixel `(i, j)` (column, row), or `None` outside the image.
    pub fn pixel(&self, i: usize, j: usize) -> Option<f64> {
        if i >= self.width || j >= self.height {
            return None;
        }
        Some(match &self.kind {
            Kind::Uniform => 1.0,
            Kind::Pixels { table } => table[j * (self.width + 1) + i].rho,
        })
    }

    /// The moments of the convex polygon `poly` (counter-clockwise, inside the domain) about
    /// the point `z`.
    pub fn polygon_moments(&self, poly: &[Point], z: Point) -> CellMoments {
        match &self.kind {
            Kind::Uniform => uniform_moments(poly, z),
            Kind::Pixels { table } => pixel_moments(table, self.width, self.height, poly, z),
        }
    }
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

/// Moment accumulator: `∫ rho (1, x, y, x², y²)`, the prefix part of the mass kept apart for the
/// `1/12` term of whole pixels, and the magnitude of the prefix terms (for the zero-mass test).
#[derive(Default, Clone, Copy)]
struct Acc {
    m_prefix: f64,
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
        self.m_prefix += sign * o.m_prefix;
        self.m += sign * o.m;
        self.mx += sign * o.mx;
        self.my += sign * o.my;
        self.mxx += sign * o.mxx;
        self.myy += sign * o.myy;
        self.scale += o.scale;
    }

    /// Adds `∫ G dy` along the piece `(xa, ya) -> (xb, yb)` lying inside pixel `(i, j)`.
    #[inline(always)]
    fn piece(&mut self, e: &Entry, i: usize, xa: f64, ya: f64, xb: f64, yb: f64) {
        let h = yb - ya;
        let ym = 0.5 * (ya + yb);
        let y2 = ym * ym + h * h * (1.0 / 12.0);
        // Whole pixels left of column i, over the height of the piece.
        let c0h = e.c0 * h;
        self.m_prefix += c0h;
        self.scale += c0h.abs();
        self.mx += e.c1 * h;
        self.my += c0h * ym;
        self.mxx += e.c2 * h;
        self.myy += c0h * y2;
        // The partial pixel from its left side xl to the edge.
        let r = e.rho;
        if r != 0.0 {
            let xl = i as f64 - 0.5;
            let ua = xa - xl;
            let ub = xb - xl;
            let um = 0.5 * (ua + ub);
            let du = ub - ua;
            let u2 = (ua * ua + ua * ub + ub * ub) * (1.0 / 3.0);
            let u3 = (ua + ub) * (ua * ua + ub * ub) * 0.25;
            let rh = r * h;
            self.m += rh * um;
            self.mx += rh * (xl * um + 0.5 * u2);
            self.mxx += rh * (xl * xl * um + xl * u2 + u3 * (1.0 / 3.0));
            self.my += rh * (ym * um + h * du * (1.0 / 12.0));
            self.myy += rh * (um * y2 + ym * h * du * (1.0 / 6.0));
        }
    }
}

/// Green's-theorem integration of the pixel density over the convex polygon `poly`.
fn pixel_moments(
    table: &[Entry],
    width: usize,
    height: usize,
    poly: &[Point],
    z: Point,
) -> CellMoments {
    let mut acc = Acc::default();
    let n = poly.len();
    for k in 0..n {
        let q = poly[if k + 1 == n { 0 } else { k + 1 }];
        edge_integral(table, width, height, poly[k], q, &mut acc);
    }
    finish(acc, poly, z)
}

/// Hints the CPU to load `e` into the cache (no effect on other architectures).
#[inline(always)]
fn prefetch(e: &Entry) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: prefetching is a hint that never faults; `e` is a valid reference anyway.
    #[allow(unused_unsafe)]
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>(e as *const Entry as *const i8);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = e;
}

/// Adds `∮ G dy` along the edge `p -> q` to `acc`, piece by piece of the pixel grid.
#[inline]
fn edge_integral(table: &[Entry], width: usize, height: usize, p: Point, q: Point, out: &mut Acc) {
    // Accumulate in a local (kept in registers), then add once.
    let mut acc = Acc::default();
    edge_walk(table, width, height, p, q, &mut acc);
    out.add(&acc, 1.0);
}

#[inline(always)]
fn edge_walk(table: &[Entry], width: usize, height: usize, p: Point, q: Point, acc: &mut Acc) {
    let w1 = width + 1;
    let imax = width - 1;
    let jmax = height - 1;
    {
        let (x1, y1, x2, y2) = (p.x, p.y, q.x, q.y);
        let dy = y2 - y1;
        if dy == 0.0 {
            return; // G dy vanishes on horizontal edges
        }
        let dx = x2 - x1;
        // The walk below is bound by cache misses on the table (one new row per step in y);
        // request the entry of every row the edge crosses up front so the misses overlap.
        {
            let (ya, yb) = if dy > 0.0 { (y1, y2) } else { (y2, y1) };
            let ja = ((ya + 0.5) as usize).min(jmax);
            let jb = ((yb + 0.5) as usize).min(jmax);
            let slope = dx / dy;
            for j in ja..=jb {
                let x = x1 + (j as f64 - y1) * slope;
                let i = ((x + 0.5) as usize).min(imax);
                prefetch(&table[j * w1 + i]);
            }
        }
        // Next vertical grid line x = k + 0.5 in the direction of travel, and its parameter.
        let (mut nbx, sx) = if dx > 0.0 {
            ((x1 + 0.5).floor() + 0.5, 1.0)
        } else {
            ((x1 + 0.5).ceil() - 1.5, -1.0)
        };
        let (mut nby, sy) = if dy > 0.0 {
            ((y1 + 0.5).floor() + 0.5, 1.0)
        } else {
            ((y1 + 0.5).ceil() - 1.5, -1.0)
        };
        let inv_dx = if dx != 0.0 { 1.0 / dx } else { 0.0 };
        let inv_dy = 1.0 / dy;
        let mut tx = if dx != 0.0 {
            (nbx - x1) * inv_dx
        } else {
            f64::INFINITY
        };
        let mut ty = (nby - y1) * inv_dy;
        let step_tx = inv_dx.abs();
        let step_ty = inv_dy.abs();
        let (mut xa, mut ya) = (x1, y1);
        loop {
            let (xb, yb, last);
            if tx >= 1.0 && ty >= 1.0 {
                xb = x2;
                yb = y2;
                last = true;
            } else if tx < ty {
                xb = nbx;
                yb = y1 + dy * tx;
                nbx += sx;
                tx += step_tx;
                last = false;
            } else if ty < tx {
                xb = x1 + dx * ty;
                yb = nby;
                nby += sy;
                ty += step_ty;
                last = false;
            } else {
                // Through a grid corner.
                xb = nbx;
                yb = nby;
                nbx += sx;
                tx += step_tx;
                nby += sy;
                ty += step_ty;
                last = false;
            }
            if yb != ya {
                let xm = 0.5 * (xa + xb);
                let ym = 0.5 * (ya + yb);
                // Coordinates are >= -0.5, so truncation is floor (a saturating cast maps any
                // rounding below -0.5 to 0); no libm call.
                let i = ((xm + 0.5) as usize).min(imax);
                let j = ((ym + 0.5) as usize).min(jmax);
                let e = &table[j * w1 + i];
                acc.piece(e, i, xa, ya, xb, yb);
            }
            if last {
                break;
            }
            xa = xb;
            ya = yb;
        }
    }
}

fn finish(acc: Acc, poly: &[Point], z: Point) -> CellMoments {
    let mass = acc.m_prefix + acc.m;
    // Rounding noise of the prefix differences is about n * eps * scale.
    if mass.is_nan() || mass <= 1e-11 * acc.scale || mass <= 0.0 {
        return CellMoments {
            mass: 0.0,
            centroid: z,
            energy: 0.0,
        };
    }
    let mxx = acc.mxx + acc.m_prefix * (1.0 / 12.0);
    let cx = acc.mx / mass;
    let cy = acc.my / mass;
    // ∫ rho |x - z|² = ∫ rho |x - c|² + m |c - z|², the first part from the central moments.
    let central = (mxx - acc.mx * cx) + (acc.myy - acc.my * cy);
    let d = Point::new(cx - z.x, cy - z.y);
    let energy = central.max(0.0) + mass * d.norm2();
    CellMoments {
        mass,
        centroid: clamp_to_bbox(Point::new(cx, cy), poly),
        energy,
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
        Kind::Pixels { table } => {
            shared_edge_moments(t, table, density.width, density.height, parallel)
        }
    }
}

/// Pixel moments of all cells, integrating every Voronoi edge once: the edge between cells
/// `c < d` is walked as an edge of `c`, and `d` takes its negation (the same segment traversed
/// the other way). Border edges belong to their one cell. This halves the work and the memory
/// traffic, and makes the cells tile the domain exactly in the integration.
fn shared_edge_moments(
    t: &Tessellation,
    table: &[Entry],
    width: usize,
    height: usize,
    parallel: bool,
) -> Vec<CellMoments> {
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
    let edge = |k: usize| -> Acc {
        let c = cell_of_slot[k] as usize;
        let mut acc = Acc::default();
        if owned(c, k) {
            edge_integral(table, width, height, verts[k], verts[next(c, k)], &mut acc);
        }
        acc
    };
    let slots: Vec<Acc> = if parallel {
        (0..verts.len())
            .into_par_iter()
            .with_min_len(256)
            .map(edge)
            .collect()
    } else {
        (0..verts.len()).map(edge).collect()
    };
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
                    edge_integral(table, width, height, verts[k], verts[next(c, k)], &mut acc)
                }
            }
        }
        finish(acc, &verts[slot_range(c)], t.sites()[c])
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
/// building it again, when `sites` has no repeated site. The result is the same.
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
    let topts = TessellationOptions {
        threads: options.threads,
        ..TessellationOptions::default()
    };
    // Merge equal sites (first appearance kept). The tessellation numbers its cells along a
    // Hilbert curve, so the moments visit neighbouring cells (and rows of the density table)
    // one after the other whatever the order of the sites.
    let mut cur = dedup_sites(sites, &domain, &topts)?;
    let mut steps = Vec::new();
    let mut converged = false;
    for it in 0..options.max_iterations {
        let built;
        let reuse = first.filter(|f| {
            it == 0
                && f.input_count() == cur.len()
                && cur.len() == sites.len()
                && f.domain() == domain
        });
        let t = match reuse {
            Some(f) => f,
            None => {
                built = Tessellation::with_options(&cur, domain, &topts)?;
                &built
            }
        };
        let moments = with_threads(options.threads, |par| moments_impl(t, density, par))?;
        let e: f64 = moments.iter().map(|m| m.energy).sum();
        let mut max_move = 0.0f64;
        // `cur[k]` moves to the centroid of its cell (cells are numbered by the tessellation,
        // not in the order of `cur`).
        let mut next = Vec::with_capacity(cur.len());
        for (&z, &cell) in cur.iter().zip(t.input_cells()) {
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

/// The distinct sites in order of first appearance; invalid input gets the tessellation's error
/// (which names the input index).
fn dedup_sites(sites: &[Point], domain: &Rect, topts: &TessellationOptions) -> Result<Vec<Point>> {
    if sites.is_empty() || !sites.iter().all(|&p| p.is_finite() && domain.contains(p)) {
        // Not reached on valid input; reports the first problem with its input index.
        Tessellation::with_options(sites, *domain, topts)?;
        return Err(Error::internal(
            "site validation disagrees with the tessellation",
        ));
    }
    let mut seen = std::collections::HashSet::with_capacity(sites.len());
    Ok(sites
        .iter()
        .copied()
        .filter(|p| seen.insert(((p.x + 0.0).to_bits(), (p.y + 0.0).to_bits())))
        .collect())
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
