//! Pictures of a tessellation: the mesh over its image with the cells coloured by quality (PNG
//! through tiny-skia, anti-aliased; SVG as text), the quality histogram (plotters, PNG and SVG),
//! and both side by side as in the paper's figures.
//!
//! # Coordinates
//!
//! A picture of a `W x H` image is drawn at an integer scale factor `s >= 1` ([`auto_scale`]
//! enlarges small images to at least 512 pixels wide): image pixel `(i, j)` covers
//! the output pixels `[s i, s (i + 1)) x [s j, s (j + 1))` (nearest-neighbour upscaling), so a
//! point `(x, y)` of the library's pixel convention (pixel `(i, j)` is the unit square centred on
//! `(i, j)`) lands at `(s (x + 1/2), s (y + 1/2))` ([`map_point`]), inside output pixel
//! `(floor(s (x + 1/2)), floor(s (y + 1/2)))`; at `s = 1` a site at `(x, y)` is drawn on column
//! `round(x)`, row `round(y)`. The SVG uses the same output coordinates.
//!
//! # Colours
//!
//! Cells are filled with the viridis colour of their quality `q` ([`quality_colour`]: dark
//! purple at 0, green at 0.5, yellow at 1) over the gray image, edges are thin light lines and
//! sites opaque dots. The histogram's bars carry the same colours and a colour bar under them
//! is the legend. Pictures are opaque.

use crate::error::{Error, ErrorKind, Result};
use crate::geometry::Point;
use crate::image::GrayView;
use crate::tessellation::Tessellation;
use ab_glyph::{Font, FontRef, OutlineCurve};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::FontTransform;
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind,
};
use std::fmt::Write as _;
use std::sync::OnceLock;
use tiny_skia::{
    FillRule, FilterQuality, LineJoin, Paint, PathBuilder, Pixmap, PixmapPaint, Stroke, Transform,
};

/// Smallest width [`auto_scale`] aims at.
const MIN_WIDTH: usize = 512;
/// Quality levels of the overlay fills (q is rounded to a multiple of 1/255).
const COLOUR_LEVELS: usize = 255;
/// Largest automatic scale factor.
const MAX_AUTO_SCALE: u32 = 64;
/// Largest picture side accepted, in output pixels.
const MAX_SIDE: u64 = 1 << 15;
/// The font of the histograms (DejaVu Sans, assets/DejaVuSans-LICENSE.txt).
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
/// Pixels between the q_all line of a histogram and its label.
const LABEL_GAP: i32 = 6;
/// The font family name the histograms use (registered with plotters on first use).
const FAMILY: &str = "sans-serif";

/// Viridis (matplotlib's, as sampled by R's `viridis(11)`) at q = 0, 0.1, ..., 1.
const VIRIDIS: [[u8; 3]; 11] = [
    [0x44, 0x01, 0x54],
    [0x48, 0x24, 0x75],
    [0x41, 0x44, 0x87],
    [0x35, 0x5f, 0x8d],
    [0x2a, 0x78, 0x8e],
    [0x21, 0x91, 0x8c],
    [0x22, 0xa8, 0x84],
    [0x44, 0xbf, 0x70],
    [0x7a, 0xd1, 0x51],
    [0xbd, 0xdf, 0x26],
    [0xfd, 0xe7, 0x25],
];

/// The colour of quality `q` (clamped to `[0, 1]`; NaN gives the colour of 0): viridis,
/// interpolated linearly between its values at tenths.
pub fn quality_colour(q: f64) -> [u8; 3] {
    let t = if q.is_nan() { 0.0 } else { q.clamp(0.0, 1.0) } * 10.0;
    let k = (t.floor() as usize).min(9);
    let f = t - k as f64;
    let (a, b) = (VIRIDIS[k], VIRIDIS[k + 1]);
    std::array::from_fn(|c| (a[c] as f64 + f * (b[c] as f64 - a[c] as f64)).round() as u8)
}

/// The scale factor that makes a `width`-pixel-wide image at least 512 pixels wide (1 for wider
/// images, at most 64).
pub fn auto_scale(width: usize) -> u32 {
    if width == 0 {
        return 1;
    }
    (MIN_WIDTH.div_ceil(width) as u32).clamp(1, MAX_AUTO_SCALE)
}

/// Where the point `p` (pixel convention) lands in a picture drawn at scale `scale`:
/// `(scale (x + 1/2), scale (y + 1/2))`.
pub fn map_point(p: Point, scale: f64) -> (f64, f64) {
    (scale * (p.x + 0.5), scale * (p.y + 0.5))
}

/// An opaque RGB picture (an anti-aliased raster).
#[derive(Clone, Debug, PartialEq)]
pub struct Picture {
    pixmap: Pixmap,
}

impl Picture {
    fn blank(width: u32, height: u32, rgb: [u8; 3]) -> Result<Self> {
        if width == 0 || height == 0 || width as u64 > MAX_SIDE || height as u64 > MAX_SIDE {
            return Err(Error::invalid(format!(
                "picture size {width} x {height} is outside 1..={MAX_SIDE} per side"
            )));
        }
        let mut pixmap = Pixmap::new(width, height)
            .ok_or_else(|| Error::new(ErrorKind::OutOfMemory, "cannot allocate the picture"))?;
        pixmap.fill(tiny_skia::Color::from_rgba8(rgb[0], rgb[1], rgb[2], 255));
        Ok(Picture { pixmap })
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.pixmap.width()
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.pixmap.height()
    }

    /// The colour of pixel `(x, y)` (column, row), or `None` outside the picture.
    pub fn pixel(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        let c = self.pixmap.pixel(x, y)?.demultiply();
        Some([c.red(), c.green(), c.blue()])
    }

    /// The pixels, row after row, 3 bytes (R, G, B) each.
    pub fn to_rgb(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.pixmap.pixels().len() * 3);
        for p in self.pixmap.pixels() {
            let c = p.demultiply();
            out.extend_from_slice(&[c.red(), c.green(), c.blue()]);
        }
        out
    }

    /// The picture as PNG file bytes (8-bit RGB, fast compression).
    pub fn encode_png(&self) -> Result<Vec<u8>> {
        encode_png(
            &self.to_rgb(),
            self.width(),
            self.height(),
            image::ExtendedColorType::Rgb8,
        )
    }

    /// Writes the picture as a PNG file.
    pub fn save_png(&self, path: impl AsRef<std::path::Path>) -> Result<()> {
        let path = path.as_ref();
        std::fs::write(path, self.encode_png()?)
            .map_err(|e| Error::new(ErrorKind::Io, format!("{}: {e}", path.display())))
    }
}

fn encode_png(
    data: &[u8],
    width: u32,
    height: u32,
    ty: image::ExtendedColorType,
) -> Result<Vec<u8>> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::ImageEncoder;
    let mut out = Vec::new();
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive)
        .write_image(data, width, height, ty)
        .map_err(|e| Error::internal(format!("PNG encoding failed: {e}")))?;
    Ok(out)
}

/// An SVG document with its size in pixels.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Svg {
    /// Width (the `width` attribute and the view box).
    pub width: u32,
    /// Height.
    pub height: u32,
    /// The document, starting with `<svg`.
    pub text: String,
}

/// A gray image prepared for drawing at a scale: upscaled once, reused by every overlay.
#[derive(Clone, Debug)]
pub struct Backdrop {
    scale: u32,
    image_size: (usize, usize),
    upscaled: Pixmap,
    png_base64: String,
}

impl Backdrop {
    /// `image` at scale factor `scale` (0 chooses [`auto_scale`], lowered so that neither side
    /// of the picture exceeds 32768 pixels: a 14 x 4096 strip is drawn at scale 8, not 37).
    /// Fails when the picture would be wider or higher than 32768 pixels.
    pub fn new(image: &GrayView<'_>, scale: u32) -> Result<Self> {
        let (w, h) = (image.width(), image.height());
        let scale = if scale == 0 {
            let fits = (MAX_SIDE / (w.max(h).max(1) as u64)).max(1) as u32;
            auto_scale(w).min(fits)
        } else {
            scale
        };
        let (ow, oh) = (w as u64 * scale as u64, h as u64 * scale as u64);
        if ow > MAX_SIDE || oh > MAX_SIDE {
            return Err(Error::invalid(format!(
                "a {w} x {h} image at scale {scale} exceeds {MAX_SIDE} pixels per side"
            )));
        }
        // The image at its own size as an opaque pixmap (a format conversion, not drawing).
        let mut rgba = Vec::with_capacity(w * h * 4);
        let mut gray = Vec::with_capacity(w * h);
        for y in 0..h {
            let row = image.row(y);
            gray.extend_from_slice(row);
            for &v in row {
                rgba.extend_from_slice(&[v, v, v, 255]);
            }
        }
        let size = tiny_skia::IntSize::from_wh(w as u32, h as u32)
            .ok_or_else(|| Error::invalid("empty image"))?;
        let source = Pixmap::from_vec(rgba, size).ok_or_else(|| Error::internal("pixmap size"))?;
        let mut upscaled = Picture::blank(ow as u32, oh as u32, [0, 0, 0])?.pixmap;
        upscaled.draw_pixmap(
            0,
            0,
            source.as_ref(),
            &PixmapPaint {
                quality: FilterQuality::Nearest,
                ..PixmapPaint::default()
            },
            Transform::from_scale(scale as f32, scale as f32),
            None,
        );
        let png = encode_png(&gray, w as u32, h as u32, image::ExtendedColorType::L8)?;
        Ok(Backdrop {
            scale,
            image_size: (w, h),
            upscaled,
            png_base64: base64(&png),
        })
    }

    /// The scale factor.
    pub fn scale(&self) -> u32 {
        self.scale
    }

    /// Width of the pictures (image width times scale).
    pub fn width(&self) -> u32 {
        self.upscaled.width()
    }

    /// Height of the pictures.
    pub fn height(&self) -> u32 {
        self.upscaled.height()
    }

    /// The upscaled image alone.
    pub fn picture(&self) -> Picture {
        Picture {
            pixmap: self.upscaled.clone(),
        }
    }
}

/// How an overlay is drawn. Colours are RGBA; sizes are in output pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct OverlayStyle {
    /// Opacity of the quality colour over the image, 0 to 1.
    pub fill_opacity: f32,
    /// Colour of the cell edges.
    pub edge_colour: [u8; 4],
    /// Width of the cell edges.
    pub edge_width: f32,
    /// Colour of the site dots.
    pub site_colour: [u8; 4],
    /// Radius of the site dots (0 draws none).
    pub site_radius: f32,
}

impl Default for OverlayStyle {
    fn default() -> Self {
        OverlayStyle {
            fill_opacity: 0.45,
            edge_colour: [255, 255, 255, 220],
            edge_width: 1.0,
            site_colour: [230, 20, 20, 255],
            site_radius: 2.0,
        }
    }
}

impl OverlayStyle {
    /// The default style with the site dots sized to the mesh: radius 0.12 of the mean site
    /// spacing `sqrt(area / cells)` in output pixels, between 1.5 (a dot always covers the
    /// pixel its site lands on) and 3.5.
    pub fn fitted(backdrop: &Backdrop, cells: usize) -> OverlayStyle {
        let area = backdrop.width() as f64 * backdrop.height() as f64;
        let spacing = (area / cells.max(1) as f64).sqrt();
        OverlayStyle {
            site_radius: (0.12 * spacing).clamp(1.5, 3.5) as f32,
            ..OverlayStyle::default()
        }
    }

    fn validate(&self) -> Result<()> {
        let ok = |v: f32| v.is_finite() && v >= 0.0;
        if !(ok(self.fill_opacity) && self.fill_opacity <= 1.0) {
            return Err(Error::invalid("fill opacity must be in [0, 1]"));
        }
        if !ok(self.edge_width) || !ok(self.site_radius) {
            return Err(Error::invalid(
                "edge width and site radius must be finite and >= 0",
            ));
        }
        Ok(())
    }
}

fn paint(rgba: [u8; 4]) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(rgba[0], rgba[1], rgba[2], rgba[3]);
    p.anti_alias = true;
    p
}

/// The mesh of `tess` over the image of `backdrop`: every cell filled with its quality colour,
/// its edges stroked, its site a dot, in the coordinates of the [module docs](self). Edges and
/// dots are anti-aliased; the fills are too when no edge is drawn (`edge_width == 0`), else
/// their boundaries lie under the anti-aliased edges and are filled without (much faster).
pub fn overlay(backdrop: &Backdrop, tess: &Tessellation, style: &OverlayStyle) -> Result<Picture> {
    style.validate()?;
    let mut pixmap = backdrop.upscaled.clone();
    let s = backdrop.scale as f64;
    let alpha = (style.fill_opacity * 255.0).round() as u8;
    // One fill per quality level (q quantized to 1/255, below what 8-bit colour shows): far
    // fewer fills than cells, and no anti-aliasing seam between neighbours of one level.
    let mut levels: Vec<Option<PathBuilder>> = (0..=COLOUR_LEVELS).map(|_| None).collect();
    let mut edges = PathBuilder::new();
    for cell in tess.cells() {
        let q = if cell.quality.is_nan() {
            0.0
        } else {
            cell.quality.clamp(0.0, 1.0)
        };
        let pb = levels[(q * COLOUR_LEVELS as f64).round() as usize]
            .get_or_insert_with(PathBuilder::new);
        for (k, &v) in cell.vertices.iter().enumerate() {
            let (x, y) = map_point(v, s);
            if k == 0 {
                pb.move_to(x as f32, y as f32);
                edges.move_to(x as f32, y as f32);
            } else {
                pb.line_to(x as f32, y as f32);
                edges.line_to(x as f32, y as f32);
            }
        }
        pb.close();
        edges.close();
    }
    if alpha > 0 {
        for (level, pb) in levels.into_iter().enumerate() {
            if let Some(path) = pb.and_then(PathBuilder::finish) {
                let [r, g, b] = quality_colour(level as f64 / COLOUR_LEVELS as f64);
                let mut fill = paint([r, g, b, alpha]);
                fill.anti_alias = style.edge_width == 0.0;
                pixmap.fill_path(&path, &fill, FillRule::Winding, Transform::identity(), None);
            }
        }
    }
    // One path for all edges: an edge shared by two cells is covered once, not blended twice.
    if style.edge_width > 0.0 {
        if let Some(path) = edges.finish() {
            let stroke = Stroke {
                width: style.edge_width,
                line_join: LineJoin::Round,
                ..Stroke::default()
            };
            pixmap.stroke_path(
                &path,
                &paint(style.edge_colour),
                &stroke,
                Transform::identity(),
                None,
            );
        }
    }
    if style.site_radius > 0.0 {
        let dot = PathBuilder::from_circle(0.0, 0.0, style.site_radius)
            .ok_or_else(|| Error::internal("site dot path"))?;
        let dot_paint = paint(style.site_colour);
        for &p in tess.sites() {
            let (x, y) = map_point(p, s);
            pixmap.fill_path(
                &dot,
                &dot_paint,
                FillRule::Winding,
                Transform::from_translate(x as f32, y as f32),
                None,
            );
        }
    }
    Ok(Picture { pixmap })
}

/// Appends `v` with `decimals` (at most 6) digits after the point: integer formatting, much
/// faster than `{:.2}` for the tens of thousands of SVG coordinates. NaN and infinities (not
/// produced by a valid tessellation) are written as 0.
fn fixed(t: &mut String, v: f64, decimals: u32) {
    let unit = 10i64.pow(decimals.min(6));
    let n = (v * unit as f64).round();
    let n = if n.is_finite() { n as i64 } else { 0 };
    if n < 0 {
        t.push('-');
    }
    let a = n.unsigned_abs();
    let unit = unit as u64;
    write!(t, "{}", a / unit).unwrap();
    if decimals > 0 {
        write!(t, ".{:0w$}", a % unit, w = decimals.min(6) as usize).unwrap();
    }
}

fn hex(rgb: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", rgb[0], rgb[1], rgb[2])
}

fn opacity(a: u8) -> String {
    format!("{:.3}", a as f64 / 255.0)
}

/// The overlay as SVG: the image embedded as a base64 PNG (drawn pixelated at the scale), the
/// cells as polygons, the edges as one path, the sites as circles; same coordinates as
/// [`overlay`].
pub fn overlay_svg(backdrop: &Backdrop, tess: &Tessellation, style: &OverlayStyle) -> Result<Svg> {
    style.validate()?;
    let (w, h) = (backdrop.width(), backdrop.height());
    let s = backdrop.scale as f64;
    let (iw, ih) = backdrop.image_size;
    let mut t = String::with_capacity(backdrop.png_base64.len() + tess.vertices().len() * 40);
    write!(
        t,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" xmlns:xlink=\"http://www.w3.org/1999/xlink\" \
         width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n\
         <title>Voronoi mesh of {} sites over a {iw} x {ih} image (scale {}), cells coloured by quality</title>\n\
         <image x=\"0\" y=\"0\" width=\"{w}\" height=\"{h}\" preserveAspectRatio=\"none\" \
         style=\"image-rendering:pixelated;image-rendering:crisp-edges\" \
         xlink:href=\"data:image/png;base64,{b}\"/>\n",
        tess.cell_count(),
        backdrop.scale,
        b = backdrop.png_base64
    )
    .unwrap();
    let pt = |t: &mut String, p: Point| {
        let (x, y) = map_point(p, s);
        fixed(t, x, 2);
        t.push(',');
        fixed(t, y, 2);
    };
    writeln!(
        t,
        "<g stroke=\"none\" fill-opacity=\"{:.3}\">",
        style.fill_opacity
    )
    .unwrap();
    for cell in tess.cells() {
        t.push_str("<polygon points=\"");
        for (k, &v) in cell.vertices.iter().enumerate() {
            if k > 0 {
                t.push(' ');
            }
            pt(&mut t, v);
        }
        write!(
            t,
            "\" fill=\"{}\"><title>q = ",
            hex(quality_colour(cell.quality))
        )
        .unwrap();
        fixed(&mut t, cell.quality, 4);
        t.push_str("</title></polygon>\n");
    }
    t.push_str("</g>\n");
    if style.edge_width > 0.0 {
        let e = style.edge_colour;
        write!(
            t,
            "<path fill=\"none\" stroke=\"{}\" stroke-opacity=\"{}\" stroke-width=\"{}\" \
             stroke-linejoin=\"round\" d=\"",
            hex([e[0], e[1], e[2]]),
            opacity(e[3]),
            style.edge_width
        )
        .unwrap();
        for cell in tess.cells() {
            for (k, &v) in cell.vertices.iter().enumerate() {
                t.push(if k == 0 { 'M' } else { 'L' });
                pt(&mut t, v);
            }
            t.push('Z');
        }
        t.push_str("\"/>\n");
    }
    if style.site_radius > 0.0 {
        let c = style.site_colour;
        writeln!(
            t,
            "<g fill=\"{}\" fill-opacity=\"{}\">",
            hex([c[0], c[1], c[2]]),
            opacity(c[3])
        )
        .unwrap();
        let r = format!("{}", style.site_radius);
        for &p in tess.sites() {
            let (x, y) = map_point(p, s);
            t.push_str("<circle cx=\"");
            fixed(&mut t, x, 2);
            t.push_str("\" cy=\"");
            fixed(&mut t, y, 2);
            writeln!(t, "\" r=\"{r}\"/>").unwrap();
        }
        t.push_str("</g>\n");
    }
    t.push_str("</svg>\n");
    Ok(Svg {
        width: w,
        height: h,
        text: t,
    })
}

/// What a histogram shows: `counts[k]` cells with quality in bin `k` of `counts.len()` equal
/// bins over `[0, 1]`, the mean `q_all` as a line (skipped when NaN) and a title.
#[derive(Clone, Debug, PartialEq)]
pub struct HistogramSpec<'a> {
    /// Cell counts per bin.
    pub counts: &'a [u64],
    /// The mean quality, drawn as a dashed line.
    pub q_all: f64,
    /// Caption above the chart.
    pub title: &'a str,
    /// Size of the chart in pixels.
    pub size: (u32, u32),
}

fn register_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(Error::internal("the bundled font does not parse"))
    }
}

fn plot_error<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> Error {
    Error::internal(format!("drawing the histogram failed: {e}"))
}

/// Draws the histogram on `root`: the bars coloured like the cells, the q_all line, a colour
/// bar as the x axis.
fn draw_histogram<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    spec: &HistogramSpec<'_>,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let (_, h) = root.dim_in_pixel();
    let bins = spec.counts.len().max(1);
    let peak = spec.counts.iter().copied().max().unwrap_or(0).max(1) as f64;
    let y_max = peak * 1.12;
    let font = |px: u32| (FAMILY, px).into_font();
    let root = root.titled(spec.title, font(20).color(&BLACK))?;
    let bar_height = (h / 14).clamp(18, 40);
    let label_area = 44;
    let (upper, lower) = root.split_vertically(root.dim_in_pixel().1 - bar_height - label_area);
    let mut chart = ChartBuilder::on(&upper)
        .margin_left(10)
        .margin_right(24)
        .margin_top(8)
        .x_label_area_size(4)
        .y_label_area_size(64)
        .build_cartesian_2d(0f64..1f64, 0f64..y_max)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .disable_x_axis()
        .y_desc("cells")
        .y_labels(6)
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style(font(15))
        .axis_desc_style(font(16))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.12))
        .draw()?;
    chart.draw_series((0..spec.counts.len()).map(|k| {
        let (lo, hi) = (k as f64 / bins as f64, (k + 1) as f64 / bins as f64);
        let [r, g, b] = quality_colour((lo + hi) / 2.0);
        Rectangle::new(
            [(lo, 0.0), (hi, spec.counts[k] as f64)],
            RGBColor(r, g, b).filled(),
        )
    }))?;
    chart.draw_series(
        (0..spec.counts.len())
            .filter(|&k| spec.counts[k] > 0)
            .map(|k| {
                let (lo, hi) = (k as f64 / bins as f64, (k + 1) as f64 / bins as f64);
                Rectangle::new(
                    [(lo, 0.0), (hi, spec.counts[k] as f64)],
                    ShapeStyle::from(&BLACK.mix(0.6)).stroke_width(1),
                )
            }),
    )?;
    if spec.q_all.is_finite() {
        let q = spec.q_all.clamp(0.0, 1.0);
        let dashes = 24;
        chart.draw_series((0..dashes).step_by(2).map(|d| {
            let (a, b) = (
                y_max * d as f64 / dashes as f64,
                y_max * (d + 1) as f64 / dashes as f64,
            );
            PathElement::new(vec![(q, a), (q, b)], ShapeStyle::from(&RED).stroke_width(2))
        }))?;
        // The label beside the top of the line, on the side with more room, anchored at its
        // end nearest the line: whatever font draws it (an SVG viewer's may be wider than the
        // bundled one), it grows away from the line and never crosses it.
        let label = format!("q_all = {:.3}", spec.q_all);
        let (px, py) = chart.backend_coord(&(q, y_max));
        let (bx, by) = upper.get_base_pixel();
        let (x, h_pos) = if q > 0.5 {
            (px - bx - LABEL_GAP, HPos::Right)
        } else {
            (px - bx + LABEL_GAP, HPos::Left)
        };
        let style = font(16).color(&RED).pos(Pos::new(h_pos, VPos::Top));
        upper.draw(&Text::new(label, (x, py - by + 4), style))?;
    }
    // The colour bar: the x axis of the histogram, q from 0 to 1.
    let mut bar = ChartBuilder::on(&lower)
        .margin_left(10)
        .margin_right(24)
        .x_label_area_size(label_area)
        .y_label_area_size(64)
        .build_cartesian_2d(0f64..1f64, 0f64..1f64)?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_y_axis()
        .x_labels(11)
        .x_label_formatter(&|v| format!("{v:.1}"))
        .x_desc("cell quality q")
        .label_style(font(15))
        .axis_desc_style(font(16))
        .draw()?;
    let steps = 200;
    bar.draw_series((0..steps).map(|k| {
        let (lo, hi) = (k as f64 / steps as f64, (k + 1) as f64 / steps as f64);
        let [r, g, b] = quality_colour((lo + hi) / 2.0);
        Rectangle::new([(lo, 0.0), (hi, 1.0)], RGBColor(r, g, b).filled())
    }))?;
    root.present()?;
    Ok(())
}

fn check_spec(spec: &HistogramSpec<'_>) -> Result<()> {
    let (w, h) = spec.size;
    if !(200..=4096).contains(&w) || !(160..=4096).contains(&h) {
        return Err(Error::invalid(format!(
            "histogram size {w} x {h} is outside 200..=4096 x 160..=4096"
        )));
    }
    register_font()
}

/// The histogram as a picture (anti-aliased: plotters draws through a tiny-skia backend).
pub fn histogram(spec: &HistogramSpec<'_>) -> Result<Picture> {
    check_spec(spec)?;
    let (w, h) = spec.size;
    let mut picture = Picture::blank(w, h, [255, 255, 255])?;
    {
        let root = SkiaBackend::new(&mut picture.pixmap)?.into_drawing_area();
        draw_histogram(&root, spec).map_err(plot_error)?;
    }
    Ok(picture)
}

/// The histogram as SVG (text as `<text>` in the viewer's sans-serif font).
pub fn histogram_svg(spec: &HistogramSpec<'_>) -> Result<Svg> {
    check_spec(spec)?;
    let (w, h) = spec.size;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, (w, h)).into_drawing_area();
        draw_histogram(&root, spec).map_err(plot_error)?;
    }
    Ok(Svg {
        width: w,
        height: h,
        text,
    })
}

/// The bundled font, parsed once.
fn font() -> Result<&'static FontRef<'static>> {
    static PARSED: OnceLock<Option<FontRef<'static>>> = OnceLock::new();
    PARSED
        .get_or_init(|| FontRef::try_from_slice(FONT).ok())
        .as_ref()
        .ok_or_else(|| Error::internal("the bundled font does not parse"))
}

/// A plotters backend drawing on a tiny-skia pixmap: anti-aliased lines, shapes and text (the
/// glyph outlines of the bundled font filled as paths). Plotters' integer coordinates are pixel
/// indices, so strokes run through pixel centres. Text sizes follow plotters' convention (the
/// em is `size / 1.24`, as its SVG backend writes).
struct SkiaBackend<'a> {
    pixmap: &'a mut Pixmap,
    font: &'static FontRef<'static>,
}

impl<'a> SkiaBackend<'a> {
    fn new(pixmap: &'a mut Pixmap) -> Result<Self> {
        Ok(SkiaBackend {
            pixmap,
            font: font()?,
        })
    }

    fn paint(c: BackendColor) -> Paint<'static> {
        let a = (c.alpha.clamp(0.0, 1.0) * 255.0).round() as u8;
        paint([c.rgb.0, c.rgb.1, c.rgb.2, a])
    }

    fn stroke<S: BackendStyle>(&mut self, pb: PathBuilder, style: &S) {
        if let Some(path) = pb.finish() {
            let stroke = Stroke {
                width: style.stroke_width().max(1) as f32,
                line_join: LineJoin::Round,
                ..Stroke::default()
            };
            self.pixmap.stroke_path(
                &path,
                &Self::paint(style.color()),
                &stroke,
                Transform::identity(),
                None,
            );
        }
    }

    fn fill(&mut self, pb: PathBuilder, c: BackendColor, t: Transform) {
        if let Some(path) = pb.finish() {
            self.pixmap
                .fill_path(&path, &Self::paint(c), FillRule::Winding, t, None);
        }
    }

    /// Pixels per font unit, ascent and descent (negative) in pixels, for a plotters size.
    fn metrics(&self, size: f64) -> (f32, f32, f32) {
        let em = size as f32 / 1.24;
        let k = em / self.font.units_per_em().unwrap_or(1000.0);
        (
            k,
            self.font.ascent_unscaled() * k,
            self.font.descent_unscaled() * k,
        )
    }

    fn text_width(&self, text: &str, k: f32) -> f32 {
        let mut w = 0.0;
        let mut prev = None;
        for c in text.chars() {
            let g = self.font.glyph_id(c);
            if let Some(p) = prev {
                w += self.font.kern_unscaled(p, g) * k;
            }
            w += self.font.h_advance_unscaled(g) * k;
            prev = Some(g);
        }
        w
    }
}

impl DrawingBackend for SkiaBackend<'_> {
    type ErrorType = std::fmt::Error;

    fn get_size(&self) -> (u32, u32) {
        (self.pixmap.width(), self.pixmap.height())
    }

    fn ensure_prepared(&mut self) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        Ok(())
    }

    fn present(&mut self) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        Ok(())
    }

    fn draw_pixel(
        &mut self,
        (x, y): BackendCoord,
        color: BackendColor,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        if let Some(r) = tiny_skia::Rect::from_xywh(x as f32, y as f32, 1.0, 1.0) {
            self.pixmap
                .fill_rect(r, &Self::paint(color), Transform::identity(), None);
        }
        Ok(())
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.draw_path([from, to], style)
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        style: &S,
        fill: bool,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        let (x0, x1) = (a.0.min(b.0) as f32, a.0.max(b.0) as f32);
        let (y0, y1) = (a.1.min(b.1) as f32, a.1.max(b.1) as f32);
        if fill {
            // Plotters' filled rectangles cover both corner pixels.
            if let Some(r) = tiny_skia::Rect::from_ltrb(x0, y0, x1 + 1.0, y1 + 1.0) {
                self.pixmap
                    .fill_rect(r, &Self::paint(style.color()), Transform::identity(), None);
            }
        } else {
            let mut pb = PathBuilder::new();
            pb.move_to(x0 + 0.5, y0 + 0.5);
            pb.line_to(x1 + 0.5, y0 + 0.5);
            pb.line_to(x1 + 0.5, y1 + 0.5);
            pb.line_to(x0 + 0.5, y1 + 0.5);
            pb.close();
            self.stroke(pb, style);
        }
        Ok(())
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        let mut pb = PathBuilder::new();
        for (k, (x, y)) in path.into_iter().enumerate() {
            let (x, y) = (x as f32 + 0.5, y as f32 + 0.5);
            if k == 0 {
                pb.move_to(x, y);
            } else {
                pb.line_to(x, y);
            }
        }
        self.stroke(pb, style);
        Ok(())
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        (x, y): BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        let mut pb = PathBuilder::new();
        pb.push_circle(x as f32 + 0.5, y as f32 + 0.5, radius as f32);
        if fill {
            self.fill(pb, style.color(), Transform::identity());
        } else {
            self.stroke(pb, style);
        }
        Ok(())
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        let mut pb = PathBuilder::new();
        for (k, (x, y)) in vert.into_iter().enumerate() {
            let (x, y) = (x as f32 + 0.5, y as f32 + 0.5);
            if k == 0 {
                pb.move_to(x, y);
            } else {
                pb.line_to(x, y);
            }
        }
        pb.close();
        self.fill(pb, style.color(), Transform::identity());
        Ok(())
    }

    fn draw_text<T: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &T,
        pos: BackendCoord,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        let (k, ascent, descent) = self.metrics(style.size());
        let width = self.text_width(text, k);
        let anchor = style.anchor();
        let dx = match anchor.h_pos {
            HPos::Left => 0.0,
            HPos::Center => -width / 2.0,
            HPos::Right => -width,
        };
        let height = ascent - descent;
        let top = match anchor.v_pos {
            VPos::Top => 0.0,
            VPos::Center => -height / 2.0,
            VPos::Bottom => -height,
        };
        let baseline = top + ascent;
        // The glyph outlines (font units, y up) placed along the baseline, relative to the
        // anchor; the rotation turns them about the anchor.
        let mut pb = PathBuilder::new();
        let mut pen = dx;
        let mut prev = None;
        for c in text.chars() {
            let g = self.font.glyph_id(c);
            if let Some(p) = prev {
                pen += self.font.kern_unscaled(p, g) * k;
            }
            prev = Some(g);
            if let Some(outline) = self.font.outline(g) {
                let at = |p: ab_glyph::Point| (pen + p.x * k, baseline - p.y * k);
                let mut end: Option<(f32, f32)> = None;
                for curve in &outline.curves {
                    let start = match curve {
                        OutlineCurve::Line(a, _)
                        | OutlineCurve::Quad(a, _, _)
                        | OutlineCurve::Cubic(a, _, _, _) => at(*a),
                    };
                    if end != Some(start) {
                        if end.is_some() {
                            pb.close();
                        }
                        pb.move_to(start.0, start.1);
                    }
                    let last = match curve {
                        OutlineCurve::Line(_, b) => {
                            let b = at(*b);
                            pb.line_to(b.0, b.1);
                            b
                        }
                        OutlineCurve::Quad(_, c, b) => {
                            let (c, b) = (at(*c), at(*b));
                            pb.quad_to(c.0, c.1, b.0, b.1);
                            b
                        }
                        OutlineCurve::Cubic(_, c1, c2, b) => {
                            let (c1, c2, b) = (at(*c1), at(*c2), at(*b));
                            pb.cubic_to(c1.0, c1.1, c2.0, c2.1, b.0, b.1);
                            b
                        }
                    };
                    end = Some(last);
                }
                if end.is_some() {
                    pb.close();
                }
            }
            pen += self.font.h_advance_unscaled(g) * k;
        }
        let angle = match style.transform() {
            FontTransform::None => 0.0,
            FontTransform::Rotate90 => 90.0,
            FontTransform::Rotate180 => 180.0,
            FontTransform::Rotate270 => 270.0,
        };
        let t = Transform::from_translate(pos.0 as f32, pos.1 as f32).pre_rotate(angle);
        self.fill(pb, style.color(), t);
        Ok(())
    }

    fn estimate_text_size<T: BackendTextStyle>(
        &self,
        text: &str,
        style: &T,
    ) -> std::result::Result<(u32, u32), DrawingErrorKind<Self::ErrorType>> {
        let (k, ascent, descent) = self.metrics(style.size());
        Ok((
            self.text_width(text, k).ceil() as u32,
            (ascent - descent).ceil() as u32,
        ))
    }
}

/// `left` and `right` side by side on white, `right` centred vertically.
pub fn side_by_side(left: &Picture, right: &Picture) -> Result<Picture> {
    let (w, h) = (
        left.width() + right.width(),
        left.height().max(right.height()),
    );
    let mut out = Picture::blank(w, h, [255, 255, 255])?;
    let p = PixmapPaint::default();
    let id = Transform::identity();
    let ly = ((h - left.height()) / 2) as i32;
    out.pixmap
        .draw_pixmap(0, ly, left.pixmap.as_ref(), &p, id, None);
    let ry = ((h - right.height()) / 2) as i32;
    out.pixmap
        .draw_pixmap(left.width() as i32, ry, right.pixmap.as_ref(), &p, id, None);
    Ok(out)
}

/// `svg` as a nested `<svg>` element placed at `(x, y)`.
fn nested(svg: &Svg, x: u32, y: u32) -> String {
    let body = match svg.text.find("<svg") {
        Some(k) => &svg.text[k + 4..],
        None => svg.text.as_str(),
    };
    format!("<svg x=\"{x}\" y=\"{y}\"{body}")
}

/// `left` and `right` side by side in one SVG, as [`side_by_side`].
pub fn side_by_side_svg(left: &Svg, right: &Svg) -> Svg {
    let (w, h) = (left.width + right.width, left.height.max(right.height));
    let mut text = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" xmlns:xlink=\"http://www.w3.org/1999/xlink\" \
         width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n\
         <rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>\n"
    );
    text.push_str(&nested(left, 0, (h - left.height) / 2));
    text.push_str(&nested(right, left.width, (h - right.height) / 2));
    text.push_str("</svg>\n");
    Svg {
        width: w,
        height: h,
        text,
    }
}

/// Standard base64 (RFC 4648, with padding).
fn base64(data: &[u8]) -> String {
    use base64::Engine;
    base64::engine::general_purpose::STANDARD.encode(data)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Rect;
    use crate::image::GrayImage;

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        let cases = [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ];
        for (i, o) in cases {
            assert_eq!(base64(i.as_bytes()), o);
        }
        assert_eq!(base64(&[0xff, 0xfe, 0xfd]), "//79");
    }

    #[test]
    fn fixed_point_formatting() {
        let f = |v: f64, d: u32| {
            let mut t = String::new();
            fixed(&mut t, v, d);
            t
        };
        assert_eq!(f(10.0, 2), "10.00");
        assert_eq!(f(1.23456, 2), "1.23");
        assert_eq!(f(0.005, 2), "0.01");
        assert_eq!(f(-0.25, 2), "-0.25");
        assert_eq!(f(-0.001, 2), "0.00");
        assert_eq!(f(0.61234, 4), "0.6123");
        assert_eq!(f(1.0, 4), "1.0000");
        assert_eq!(f(2.5, 0), "3");
        assert_eq!(f(f64::NAN, 2), "0.00");
        for k in 0..1000 {
            let v = k as f64 * 0.731 - 300.0;
            assert_eq!(f(v, 2).parse::<f64>().unwrap(), (v * 100.0).round() / 100.0);
        }
    }

    #[test]
    fn colour_map_ends_and_interpolates() {
        assert_eq!(quality_colour(0.0), VIRIDIS[0]);
        assert_eq!(quality_colour(1.0), VIRIDIS[10]);
        assert_eq!(quality_colour(0.5), VIRIDIS[5]);
        assert_eq!(quality_colour(-3.0), VIRIDIS[0]);
        assert_eq!(quality_colour(7.0), VIRIDIS[10]);
        assert_eq!(quality_colour(f64::NAN), VIRIDIS[0]);
        let mid = quality_colour(0.95);
        for c in 0..3 {
            let (a, b) = (VIRIDIS[9][c], VIRIDIS[10][c]);
            assert!(mid[c] >= a.min(b) && mid[c] <= a.max(b));
        }
    }

    #[test]
    fn auto_scale_reaches_512_pixels() {
        assert_eq!(auto_scale(181), 3);
        assert_eq!(auto_scale(512), 1);
        assert_eq!(auto_scale(2000), 1);
        assert_eq!(auto_scale(100), 6);
        assert_eq!(auto_scale(1), 64);
        for w in 1..600 {
            let s = auto_scale(w) as usize;
            assert!(w * s >= 512 || s == 64, "{w}");
            assert!(s == 1 || w * (s - 1) < 512, "{w}");
        }
    }

    /// A 12 x 9 image whose pixel (i, j) has value 10 i + j.
    fn ramp() -> GrayImage {
        let (w, h) = (12, 9);
        let data = (0..w * h).map(|k| (10 * (k % w) + k / w) as u8).collect();
        GrayImage::from_vec(data, w, h).unwrap()
    }

    #[test]
    fn backdrop_upscales_by_nearest_neighbour() {
        let img = ramp();
        for s in [1, 3, 4] {
            let b = Backdrop::new(&img.view(), s).unwrap();
            assert_eq!((b.width(), b.height()), (12 * s, 9 * s));
            let p = b.picture();
            for y in 0..p.height() {
                for x in 0..p.width() {
                    let v = img.view().get((x / s) as usize, (y / s) as usize);
                    assert_eq!(p.pixel(x, y), Some([v, v, v]), "s {s} at ({x}, {y})");
                }
            }
        }
        assert_eq!(
            Backdrop::new(&img.view(), 0).unwrap().scale(),
            auto_scale(12)
        );
        assert!(Backdrop::new(&img.view(), 4000).is_err());
    }

    #[test]
    fn sites_land_on_their_pixels() {
        let img = GrayImage::filled(40, 30, 128).unwrap();
        let sites = [
            Point::new(5.0, 4.0),
            Point::new(30.2, 7.4),
            Point::new(20.0, 22.6),
            Point::new(0.0, 29.0),
        ];
        let tess = Tessellation::new(&sites, Rect::for_image(40, 30)).unwrap();
        let style = OverlayStyle::default();
        for s in [1u32, 2, 5] {
            let b = Backdrop::new(&img.view(), s).unwrap();
            let pic = overlay(&b, &tess, &style).unwrap();
            let site = [
                style.site_colour[0],
                style.site_colour[1],
                style.site_colour[2],
            ];
            for p in sites {
                let (x, y) = map_point(p, s as f64);
                let px = pic.pixel(x.floor() as u32, y.floor() as u32);
                assert_eq!(px, Some(site), "site {p:?} at scale {s}");
                if s == 1 {
                    // Column round(x), row round(y).
                    assert_eq!(
                        pic.pixel(p.x.round() as u32, p.y.round() as u32),
                        Some(site)
                    );
                }
            }
            // A pixel away from every site and edge: the quality colour over the gray.
            let far = Point::new(9.0, 3.0);
            let c = tess.input_cells()[0] as usize;
            assert_eq!(tess.cell(c).unwrap().site, sites[0]);
            let (x, y) = map_point(far, s as f64);
            let got = pic.pixel(x as u32, y as u32).unwrap();
            assert_ne!(got, site);
            let q = quality_colour(tess.cell(c).unwrap().quality);
            let a = style.fill_opacity as f64;
            for k in 0..3 {
                let want = a * q[k] as f64 + (1.0 - a) * 128.0;
                assert!(
                    (got[k] as f64 - want).abs() <= 2.0,
                    "{got:?} vs {want} at scale {s}"
                );
            }
        }
    }

    #[test]
    fn fitted_dots_follow_the_site_spacing() {
        let b = Backdrop::new(&ramp().view(), 50).unwrap(); // 600 x 450
        assert_eq!(OverlayStyle::fitted(&b, 1).site_radius, 3.5);
        assert_eq!(OverlayStyle::fitted(&b, 100_000).site_radius, 1.5);
        let r = OverlayStyle::fitted(&b, 2700).site_radius; // spacing 10
        assert!((r - 1.2f32.max(1.5)).abs() < 1e-6, "{r}");
        let r = OverlayStyle::fitted(&b, 300).site_radius; // spacing 30
        assert!((r - 3.6f32.min(3.5)).abs() < 1e-6, "{r}");
        let r = OverlayStyle::fitted(&b, 675).site_radius; // spacing 20
        assert!((r - 2.4).abs() < 1e-6, "{r}");
    }

    #[test]
    fn overlay_svg_uses_the_same_coordinates() {
        let img = ramp();
        let sites = [Point::new(2.0, 3.0), Point::new(9.0, 5.0)];
        let tess = Tessellation::new(&sites, Rect::for_image(12, 9)).unwrap();
        let b = Backdrop::new(&img.view(), 4).unwrap();
        let svg = overlay_svg(&b, &tess, &OverlayStyle::default()).unwrap();
        assert_eq!((svg.width, svg.height), (48, 36));
        assert!(svg.text.starts_with("<svg ") && svg.text.trim_end().ends_with("</svg>"));
        assert!(svg.text.contains("<circle cx=\"10.00\" cy=\"14.00\""));
        assert!(svg.text.contains("<circle cx=\"38.00\" cy=\"22.00\""));
        assert_eq!(svg.text.matches("<polygon").count(), 2);
        // The embedded image decodes to the original.
        let b64 = svg.text.split("base64,").nth(1).unwrap();
        let b64 = &b64[..b64.find('"').unwrap()];
        assert_eq!(
            b64,
            base64(&encode_png(img.as_bytes(), 12, 9, image::ExtendedColorType::L8).unwrap())
        );
    }

    #[test]
    fn histogram_label_never_touches_the_q_all_line() {
        // q_all on both sides of 0.5, near the ends, and on a bin edge.
        for q_all in [0.02, 0.3, 0.5, 0.501, 0.55, 0.62, 0.7, 0.9, 0.99] {
            let counts = [0, 1, 3, 8, 20, 30, 25, 9, 3, 1];
            let spec = HistogramSpec {
                counts: &counts,
                q_all,
                title: "label",
                size: (640, 480),
            };
            let p = histogram(&spec).unwrap();
            let red = |x: u32, y: u32| {
                let [r, g, b] = p.pixel(x, y).unwrap();
                r > 150 && g < 110 && b < 110
            };
            // The label is the red text in the top rows of the chart; the line the red column
            // that reaches below them (the bars do not reach up there: y_max is 1.12 x peak).
            let (band, below) = (40..64, 100..380);
            let line: Vec<u32> = (0..640)
                .filter(|&x| below.clone().filter(|&y| red(x, y)).count() > 20)
                .collect();
            assert!(
                !line.is_empty() && line.len() <= 4,
                "q_all {q_all}: line {line:?}"
            );
            let (l0, l1) = (line[0], *line.last().unwrap());
            let label: Vec<u32> = (0..640)
                .filter(|x| !line.contains(x))
                .filter(|&x| band.clone().any(|y| red(x, y)))
                .collect();
            assert!(
                label.len() > 40,
                "q_all {q_all}: no label ({} columns)",
                label.len()
            );
            let (a, b) = (label[0], *label.last().unwrap());
            if q_all > 0.5 {
                assert!(
                    b + 3 < l0,
                    "q_all {q_all}: label {a}..={b} touches the line {l0}"
                );
            } else {
                assert!(
                    a > l1 + 3,
                    "q_all {q_all}: label {a}..={b} touches the line {l1}"
                );
            }
            // In the SVG the label is anchored at its end nearest the line, so a wider viewer
            // font makes it grow away from the line.
            let svg = histogram_svg(&spec).unwrap().text;
            let text = svg
                .split("<text")
                .find(|t| t.contains("q_all ="))
                .expect("the label");
            let anchor = if q_all > 0.5 { "end" } else { "start" };
            assert!(
                text.contains(&format!("text-anchor=\"{anchor}\"")),
                "{text}"
            );
        }
    }

    #[test]
    fn histogram_pictures() {
        let counts = [0, 1, 3, 8, 20, 30, 25, 9, 3, 1];
        let spec = HistogramSpec {
            counts: &counts,
            q_all: 0.55,
            title: "test",
            size: (640, 480),
        };
        let p = histogram(&spec).unwrap();
        assert_eq!((p.width(), p.height()), (640, 480));
        // Some pixels carry the colour of the fullest bar (bin 5, q in [0.5, 0.6)).
        let want = quality_colour(0.55);
        let rgb = p.to_rgb();
        assert!(rgb.chunks_exact(3).any(|c| c == want));
        // The title (black text) is drawn in the top rows, the rotated "cells" along the left.
        let dark = |x0: u32, x1: u32, y0: u32, y1: u32| {
            (y0..y1)
                .flat_map(|y| (x0..x1).map(move |x| (x, y)))
                .filter(|&(x, y)| p.pixel(x, y).unwrap().iter().all(|&v| v < 90))
                .count()
        };
        assert!(dark(0, 640, 0, 30) > 30, "title");
        assert!(dark(0, 30, 100, 380) > 20, "y axis label");
        assert_eq!(dark(80, 180, 60, 300), 0, "empty chart area");
        let svg = histogram_svg(&spec).unwrap();
        assert!(svg.text.contains("<svg") && svg.text.contains("q_all = 0.550"));
        assert!(histogram(&HistogramSpec {
            size: (10, 10),
            ..spec.clone()
        })
        .is_err());
        let fig = side_by_side(&p, &Backdrop::new(&ramp().view(), 2).unwrap().picture()).unwrap();
        assert_eq!((fig.width(), fig.height()), (640 + 24, 480));
        let png = fig.encode_png().unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let both = side_by_side_svg(&svg, &svg);
        assert_eq!(both.text.matches("<svg").count(), 3);
        assert_eq!((both.width, both.height), (1280, 480));
    }
}
