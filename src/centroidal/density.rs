//! The density: the fixed-point quantisation of the pixel values and the prefix table of
//! the exact integration ([module documentation](super)).

use super::integrate::{pixel_moments, uniform_moments, CellMoments, TableView};
use crate::error::{checked_mul, Error, Result};
use crate::geometry::{Point, Rect};
use rayon::prelude::*;

/// Prefix entry of pixel `(i, j)`: `row = Σ_{k<i} q(k, j)`, `col = Σ_{l<j} q(i, l)` (the
/// quantised densities `q`). Entry `(W, j)` holds the row total and `col = 0`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[repr(C, align(8))]
pub(super) struct Entry {
    pub(super) row: u32,
    pub(super) col: u32,
}

use crate::limits::MAX_DENSITY_SIDE;

/// Rows per band of the parallel table construction (the column prefixes are summed per band,
/// then offset by the totals of the bands above).
pub(super) const BAND_ROWS: usize = 32;
/// The prefix table: zeroed memory from the allocator (no first pass over it; the pages are
/// touched by the parallel fill). Large tables are aligned to 2 MiB and, on Linux, advised to
/// use transparent huge pages: the integration jumps from row to row, and with 4 KiB pages
/// every row step would also be a TLB miss.
pub(super) struct Table {
    ptr: std::ptr::NonNull<Entry>,
    len: usize,
    layout: std::alloc::Layout,
}

// SAFETY: `Table` owns its allocation exclusively, like a `Vec<Entry>`.
unsafe impl Send for Table {}
// SAFETY: shared access is read-only.
unsafe impl Sync for Table {}

pub(super) const HUGE_PAGE: usize = 2 << 20;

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
pub(super) enum Kind {
    Uniform,
    Pixels {
        /// `height` rows of `width + 1` entries.
        table: Table,
    },
}

/// A density constant on each pixel of a `width x height` image. See the [module docs](crate::centroidal).
#[derive(Debug, Clone)]
pub struct Density {
    width: usize,
    height: usize,
    /// The fixed-point scale `s = 2^e` of the table (1 for the uniform density).
    scale: f64,
    total: f64,
    max: f64,
    pub(super) kind: Kind,
}

/// How 8-bit intensities become densities.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum U8Map {
    Direct,
    Inverted,
}

pub(super) fn check_dims(width: usize, height: usize) -> Result<usize> {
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
pub(super) fn check_side(width: usize, height: usize) -> Result<()> {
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

pub(super) fn check_floor(floor: f64) -> Result<()> {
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
pub(super) fn pow2(e: i32) -> f64 {
    f64::from_bits(((e + 1023) as u64) << 52)
}

/// The fixed-point scale `s = 2^e` of a density whose largest pixel is `max` on an image with
/// longest side `side`: the largest `e` with `max * 2^e <= q_max(side)` (1 when `max == 0`).
pub(super) fn fixed_point_scale(max: f64, side: usize) -> f64 {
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
pub(super) fn q_max(side: usize) -> u32 {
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
    /// [quantisation](crate::centroidal#fixed-point-quantisation) otherwise.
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
    /// [quantisation](crate::centroidal#fixed-point-quantisation)).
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
    /// [quantisation](crate::centroidal#fixed-point-quantisation)): every pixel density is a multiple of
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

    pub(super) fn view<'a>(&self, table: &'a Table) -> TableView<'a> {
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
pub(super) fn quantise(v: f64, s: f64, q_max: u32) -> u32 {
    ((v * s + 0.5) as u32).min(q_max)
}
