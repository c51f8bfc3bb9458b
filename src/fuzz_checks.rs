//! The checks of the fuzz targets (`fuzz/fuzz_targets/*.rs`), shared with the ordinary test
//! that replays every input that ever failed (`tests/fuzz_regressions.rs`, the files under
//! `tests/data/fuzz_regressions/<target>/`). Not part of the library's API.
//!
//! Each check takes arbitrary bytes, runs the library on them and returns `Err` with a
//! description when an invariant is broken; a panic is a failure too (the fuzzer reports it,
//! the test catches it).

use crate::geometry::{Point, Rect};
use crate::image::{GrayImage, LoadOptions};
use crate::tessellation::Tessellation;

/// A little-endian reader of fuzz bytes (zeros once they run out).
struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn u8(&mut self) -> u8 {
        match self.0.split_first() {
            Some((&b, rest)) => {
                self.0 = rest;
                b
            }
            None => 0,
        }
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.u8(), self.u8()])
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes([self.u8(), self.u8(), self.u8(), self.u8()])
    }
    fn left(&self) -> usize {
        self.0.len()
    }
}

/// Tessellation invariants on sites taken from the bytes: a domain of 1 to 256 pixels a side,
/// then sites as pairs of 16-bit fractions of it (a third of them snapped to a coarse lattice,
/// for duplicates, collinear and cocircular sites). Checks: the cells tile the domain (the
/// areas sum to its area within 1e-9 relative), every cell has positive area and contains its
/// site, neighbours are symmetric, every quality is in (0, 1], every input maps to a cell whose
/// site equals it.
pub fn check_tessellation(data: &[u8]) -> Result<(), String> {
    let mut b = Bytes(data);
    let w = 1 + b.u8() as usize;
    let h = 1 + b.u8() as usize;
    let mode = b.u8();
    let domain = Rect::for_image(w, h);
    let mut sites = Vec::new();
    while b.left() >= 4 && sites.len() < 4096 {
        let (fx, fy) = (b.u16() as f64 / 65535.0, b.u16() as f64 / 65535.0);
        let mut p = Point::new(
            domain.x_min + fx * domain.width(),
            domain.y_min + fy * domain.height(),
        );
        if mode % 3 == 0 {
            // A coarse lattice: many duplicates and degenerate configurations.
            p = Point::new((p.x * 0.25).round() / 0.25, (p.y * 0.25).round() / 0.25);
            p = Point::new(
                p.x.clamp(domain.x_min, domain.x_max),
                p.y.clamp(domain.y_min, domain.y_max),
            );
        }
        sites.push(p);
    }
    if sites.is_empty() {
        return Ok(());
    }
    let t = Tessellation::new(&sites, domain).map_err(|e| format!("tessellation failed: {e}"))?;
    let n = t.cell_count();
    let total: f64 = t.areas().iter().sum();
    let area = domain.area();
    if ((total - area) / area).abs() > 1e-9 {
        return Err(format!("cell areas sum to {total}, the domain's is {area}"));
    }
    if t.input_cells().len() != sites.len() {
        return Err("input_cells has the wrong length".into());
    }
    for (i, &c) in t.input_cells().iter().enumerate() {
        let c = c as usize;
        if c >= n || t.sites()[c] != sites[i] {
            return Err(format!("input {i} maps to cell {c}, whose site differs"));
        }
    }
    let mut neighbours: Vec<Vec<usize>> = Vec::with_capacity(n);
    for (c, cell) in t.cells().enumerate() {
        if cell.area.is_nan() || cell.area <= 0.0 {
            return Err(format!("cell {c} has area {}", cell.area));
        }
        if !(cell.quality > 0.0 && cell.quality <= 1.0 + 1e-12) || cell.quality.is_nan() {
            return Err(format!("cell {c} has quality {}", cell.quality));
        }
        if !contains(cell.vertices, cell.site) {
            return Err(format!(
                "cell {c} does not contain its site {:?}",
                cell.site
            ));
        }
        // Neighbours across edges of positive length: cocircular sites meet at a point, and a
        // zero-length edge there is no adjacency.
        let tiny = 1e-9 * domain.width().max(domain.height());
        let mut nb: Vec<usize> = cell
            .edge_labels
            .iter()
            .zip(cell.edge_lengths())
            .filter(|&(&l, len)| l >= 0 && len > tiny)
            .map(|(&l, _)| l as usize)
            .collect();
        if nb.iter().any(|&k| k >= n || k == c) {
            return Err(format!("cell {c} has a bad neighbour in {nb:?}"));
        }
        nb.sort_unstable();
        nb.dedup();
        neighbours.push(nb);
    }
    for (c, nb) in neighbours.iter().enumerate() {
        for &k in nb {
            if neighbours[k].binary_search(&c).is_err() {
                let cell = t.cell(c).expect("in range");
                let lens: Vec<(i32, f64)> = cell
                    .edge_labels
                    .iter()
                    .copied()
                    .zip(cell.edge_lengths())
                    .collect();
                return Err(format!(
                    "cell {c} neighbours {k}, not the converse (cell {c}'s edges: {lens:?})"
                ));
            }
        }
    }
    Ok(())
}

/// Whether the counter-clockwise convex polygon `poly` contains `p` (boundary included, with a
/// tolerance relative to the polygon's size).
fn contains(poly: &[Point], p: Point) -> bool {
    let n = poly.len();
    if n < 3 {
        return false;
    }
    let scale = poly
        .iter()
        .map(|v| (v.x - p.x).abs().max((v.y - p.y).abs()))
        .fold(1.0f64, f64::max);
    (0..n).all(|k| {
        let (a, b) = (poly[k], poly[(k + 1) % n]);
        (b - a).cross(p - a) >= -1e-9 * scale * scale
    })
}

/// Image decoding of arbitrary bytes (strict and lenient) and, when an image decodes and is
/// small (at most 128 x 128), the study of its first four generators with one Lloyd step.
/// Checks: no panic; errors are decode, limit or out-of-memory errors for the decoder; a strict
/// success implies a lenient success with the same pixels; the study's rows have finite
/// qualities in [0, 1].
pub fn check_decode_and_study(data: &[u8]) -> Result<(), String> {
    use crate::error::ErrorKind;
    let strict = GrayImage::decode(data);
    let lenient = GrayImage::decode_with_options(
        data,
        &LoadOptions {
            lenient: true,
            ..LoadOptions::default()
        },
    );
    for r in [&strict, &lenient] {
        if let Err(e) = r {
            if !matches!(
                e.kind(),
                ErrorKind::Decode | ErrorKind::LimitExceeded | ErrorKind::OutOfMemory
            ) {
                return Err(format!("decoding failed with {:?}: {e}", e.kind()));
            }
        }
    }
    let img = match (&strict, &lenient) {
        (Ok(s), Ok(l)) => {
            if s != l {
                return Err("strict and lenient decoding give different pixels".into());
            }
            s
        }
        (Ok(_), Err(e)) => return Err(format!("strict decoding succeeds, lenient fails: {e}")),
        (Err(_), Ok(l)) => l,
        (Err(_), Err(_)) => return Ok(()),
    };
    if img.width() > 128 || img.height() > 128 {
        return Ok(());
    }
    let gens = &crate::study::Generator::ALL[..4];
    match crate::study::study_tessellations(&img.view(), gens, 1) {
        Ok(rows) => {
            for r in rows.iter().map(|st| &st.row) {
                for q in [r.q_all, r.min, r.max] {
                    if r.sites > 0 && !(q.is_finite() && (0.0..=1.0 + 1e-12).contains(&q)) {
                        return Err(format!("row {r:?} has a quality {q}"));
                    }
                }
            }
            Ok(())
        }
        Err(e) if e.kind() == ErrorKind::Internal => Err(format!("study: internal error: {e}")),
        Err(_) => Ok(()),
    }
}

/// C API entry points on parameters from the bytes: `vq_image_decode`, the histogram and
/// pattern generators, the corner response, SSIM, Lloyd and the quality functions, each with
/// sizes, counts and floats the bytes choose (NaN, huge, tiny and negative values included).
/// Checks: no panic, no `VQ_STATUS_INTERNAL`, outputs finite on success.
pub fn check_c_api(data: &[u8]) -> Result<(), String> {
    use crate::ffi::vq_status::{self, *};
    let internal = |st: vq_status, what: &str| -> Result<(), String> {
        if st == VQ_STATUS_INTERNAL {
            let msg = unsafe { std::ffi::CStr::from_ptr(crate::ffi::vq_last_error_message()) };
            return Err(format!(
                "{what}: VQ_STATUS_INTERNAL: {}",
                msg.to_string_lossy()
            ));
        }
        Ok(())
    };
    let mut b = Bytes(data);
    let f = |b: &mut Bytes<'_>| -> f64 {
        match b.u8() % 8 {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => 1e-300,
            3 => 1e300,
            4 => -(b.u16() as f64),
            5 => f64::from_bits(b.u32() as u64 | ((b.u32() as u64) << 32)),
            _ => b.u16() as f64 / 64.0,
        }
    };
    let which = b.u8() % 6;
    unsafe {
        match which {
            0 => {
                let rest = b.0;
                let mut img = std::ptr::null_mut();
                let st = crate::ffi::image::vq_image_decode(
                    rest.as_ptr(),
                    rest.len(),
                    std::ptr::null(),
                    &mut img,
                );
                internal(st, "vq_image_decode")?;
                crate::ffi::image::vq_image_free(img);
            }
            1 => {
                let (w, h) = (1 + b.u8() as usize, 1 + b.u8() as usize);
                let cap = crate::ffi::patterns::vq_site_cap {
                    max_count: b.u16() as usize,
                    min_spacing: f(&mut b),
                };
                let mut px = vec![0u8; w * h];
                for p in px.iter_mut() {
                    *p = b.u8();
                }
                let mut out = std::ptr::null_mut();
                let st = crate::ffi::patterns::vq_sites_modal(px.as_ptr(), w, h, w, &cap, &mut out);
                internal(st, "vq_sites_modal")?;
                crate::ffi::points::vq_points_free(out);
            }
            2 => {
                let d = crate::ffi::tessellation::vq_rect {
                    x_min: 0.0,
                    y_min: 0.0,
                    x_max: f(&mut b),
                    y_max: f(&mut b),
                };
                let mut out = std::ptr::null_mut();
                let st = match b.u8() % 4 {
                    0 => crate::ffi::patterns::vq_sites_uniform_random(
                        &d,
                        b.u16() as usize,
                        1,
                        &mut out,
                    ),
                    1 => crate::ffi::patterns::vq_sites_square_grid(&d, f(&mut b), &mut out),
                    2 => crate::ffi::patterns::vq_sites_hexagonal_lattice(&d, f(&mut b), &mut out),
                    // A radius of at least 2 and at least sqrt(area / 30000) (at most about
                    // 30,000 sites): a radius of 0.5 over 1024 x 380 is a second of
                    // legitimate work natively and over 30 s under the fuzzer's sanitizer,
                    // radius 2 over 1024 x 1024 3.3 s under the sanitizer and 39 s on a loaded
                    // machine (saved inputs), time the fuzzer should spend elsewhere.
                    _ => crate::ffi::patterns::vq_sites_poisson_disk(
                        &d,
                        f(&mut b)
                            .max(2.0)
                            .max((d.x_max.abs().min(1e6) * d.y_max.abs().min(1e6) / 3e4).sqrt()),
                        1 + b.u8() as usize % 40,
                        7,
                        &mut out,
                    ),
                };
                internal(st, "vq_sites pattern")?;
                crate::ffi::points::vq_points_free(out);
            }
            3 => {
                let (w, h) = (1 + b.u8() as usize % 64, 1 + b.u8() as usize % 64);
                let mut px = vec![0u8; w * h];
                for p in px.iter_mut() {
                    *p = b.u8();
                }
                let v = crate::ffi::image::vq_gray_view {
                    data: px.as_ptr(),
                    width: w,
                    height: h,
                    stride: w,
                };
                let mut out = vec![0f32; w * h];
                let params = crate::ffi::sites::vq_corner_params {
                    block_size: 1 + b.u8() as usize % 8,
                    ksize: [1usize, 3, 5, 7, 2][b.u8() as usize % 5],
                    harris_k: f(&mut b),
                };
                let st = crate::ffi::sites::vq_corner_harris(
                    &v,
                    &params,
                    out.as_mut_ptr(),
                    w,
                    out.len(),
                );
                internal(st, "vq_corner_harris")?;
                if st == VQ_STATUS_OK && out.iter().any(|v| !v.is_finite()) {
                    return Err("vq_corner_harris: OK with a non-finite response".into());
                }
                let mut m = 0.0;
                let st = crate::ffi::ssim::vq_ssim(&v, &v, &mut m, std::ptr::null_mut(), 0, 0);
                internal(st, "vq_ssim")?;
                if st == VQ_STATUS_OK && !(m - 1.0).abs().le(&1e-9) {
                    return Err(format!("vq_ssim of an image with itself is {m}"));
                }
            }
            4 => {
                let xy: Vec<f64> = (0..6).map(|_| f(&mut b)).collect();
                let pt = |i: usize| crate::ffi::tessellation::vq_point {
                    x: xy[2 * i],
                    y: xy[2 * i + 1],
                };
                let mut q = 0.0;
                let st = crate::ffi::quality::vq_triangle_quality(pt(0), pt(1), pt(2), &mut q);
                internal(st, "vq_triangle_quality")?;
                if st == VQ_STATUS_OK && !(q.is_finite() && (0.0..=1.0 + 1e-9).contains(&q)) {
                    return Err(format!("vq_triangle_quality of {xy:?} is {q}"));
                }
                let xyz: Vec<f64> = (0..12).map(|_| f(&mut b)).collect();
                let st = crate::ffi::quality::vq_tetrahedron_quality(xyz.as_ptr(), &mut q);
                internal(st, "vq_tetrahedron_quality")?;
                if st == VQ_STATUS_OK && !(q.is_finite() && q.abs() <= 1.0 + 1e-9) {
                    return Err(format!("vq_tetrahedron_quality of {xyz:?} is {q}"));
                }
            }
            _ => {
                let (w, h) = (1 + b.u8() as usize % 32, 1 + b.u8() as usize % 32);
                let mut density = std::ptr::null_mut();
                let st = crate::ffi::centroidal::vq_density_new_uniform(w, h, &mut density);
                internal(st, "vq_density_new_uniform")?;
                let n = b.u8() as usize % 16;
                let sites: Vec<crate::ffi::tessellation::vq_point> = (0..n)
                    .map(|_| crate::ffi::tessellation::vq_point {
                        x: f(&mut b) % w as f64,
                        y: f(&mut b) % h as f64,
                    })
                    .collect();
                let mut out = vec![crate::ffi::tessellation::vq_point { x: 0.0, y: 0.0 }; n.max(1)];
                let mut count = 0usize;
                let st = crate::ffi::centroidal::vq_centroid_sites(
                    density,
                    sites.as_ptr(),
                    n,
                    1 + b.u8() as usize % 4,
                    out.as_mut_ptr(),
                    &mut count,
                );
                internal(st, "vq_centroid_sites")?;
                crate::ffi::centroidal::vq_density_free(density);
            }
        }
    }
    Ok(())
}
