//! `GrayImage::load` / `GrayImage::decode` on every enabled format: small images written with the
//! `image` crate's encoders (TIFF, BMP, lossless WebP, PNG for the 16-bit reference) and a BMP
//! written by hand, decoded pixel for pixel to the expected gray values: gray as it is, colour
//! with OpenCV's BGR2GRAY weights (`gray_from_interleaved`), 16-bit samples reduced to their high
//! byte (libpng's `png_set_strip_16`, as OpenCV's imread).

use image::codecs::{bmp::BmpEncoder, png::PngEncoder, tiff::TiffEncoder, webp::WebPEncoder};
use image::{ExtendedColorType, ImageEncoder};
use std::io::Cursor;
use std::path::PathBuf;
use voronoi_quality::image::{gray_from_interleaved, gray_of, ChannelOrder, GrayImage};
use voronoi_quality::ErrorKind;

// Odd sizes: BMP rows are padded to 4 bytes, TIFF and WebP have no padding to hide behind.
const W: usize = 7;
const H: usize = 5;

fn gray8() -> Vec<u8> {
    (0..W * H)
        .map(|i| ((i % W) * 37 + (i / W) * 53 + 3) as u8)
        .collect()
}

/// Interleaved colour, `cn` channels (3 or 4): every channel varies on its own.
fn colour8(cn: usize) -> Vec<u8> {
    let mut v = Vec::with_capacity(W * H * cn);
    for i in 0..W * H {
        let (x, y) = (i % W, i / W);
        v.push((x * 41 + y * 7) as u8);
        v.push((x * 13 + y * 61 + 100) as u8);
        v.push((x * 29 + y * 17 + 200) as u8);
        if cn == 4 {
            v.push((x * 31 + y * 47) as u8); // alpha, 0 included: ignored
        }
    }
    v
}

fn gray16() -> Vec<u16> {
    (0..W * H)
        .map(|i| ((i % W) * 9001 + (i / W) * 1237 + 77) as u16)
        .collect()
}

fn colour16() -> Vec<u16> {
    (0..W * H * 3)
        .map(|k| (k * 1931 + (k % 3) * 20000 + 5) as u16)
        .collect()
}

fn ne_bytes(v: &[u16]) -> Vec<u8> {
    v.iter().flat_map(|s| s.to_ne_bytes()).collect()
}

/// The library's 16 to 8 bit reduction, OpenCV's: the high byte.
fn to8(v: u16) -> u8 {
    (v >> 8) as u8
}

#[derive(Clone, Copy, Debug)]
enum Format {
    Tiff,
    Bmp,
    WebP,
    Png,
}

fn encode(f: Format, data: &[u8], ct: ExtendedColorType) -> Vec<u8> {
    let mut out = Cursor::new(Vec::new());
    let (w, h) = (W as u32, H as u32);
    match f {
        Format::Tiff => TiffEncoder::new(&mut out).write_image(data, w, h, ct),
        Format::Bmp => BmpEncoder::new(&mut out).write_image(data, w, h, ct),
        Format::WebP => WebPEncoder::new_lossless(&mut out).write_image(data, w, h, ct),
        Format::Png => PngEncoder::new(&mut out).write_image(data, w, h, ct),
    }
    .unwrap_or_else(|e| panic!("{f:?} {ct:?}: {e}"));
    out.into_inner()
}

/// A fresh directory for one test's files.
fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vq-image-formats-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Decodes `bytes` from memory and from a file named `name` (extension included), and checks
/// both give `expected`.
fn check(bytes: &[u8], name: &str, expected: &GrayImage) {
    let g = GrayImage::decode(bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!((g.width(), g.height()), (W, H), "{name}");
    assert_eq!(g.as_bytes(), expected.as_bytes(), "{name} from memory");
    let dir = temp_dir(name);
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    let g = GrayImage::load(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(g.as_bytes(), expected.as_bytes(), "{name} from a file");
    std::fs::remove_dir_all(&dir).ok();
}

fn expected_gray() -> GrayImage {
    GrayImage::from_vec(gray8(), W, H).unwrap()
}

fn expected_colour(cn: usize) -> GrayImage {
    let order = if cn == 3 {
        ChannelOrder::Rgb
    } else {
        ChannelOrder::Rgba
    };
    gray_from_interleaved(&colour8(cn), W, H, W * cn, order).unwrap()
}

fn check_8bit(f: Format, ext: &str) {
    let g = expected_gray();
    check(
        &encode(f, &gray8(), ExtendedColorType::L8),
        &format!("gray.{ext}"),
        &g,
    );
    for (cn, ct) in [(3, ExtendedColorType::Rgb8), (4, ExtendedColorType::Rgba8)] {
        check(
            &encode(f, &colour8(cn), ct),
            &format!("colour{cn}.{ext}"),
            &expected_colour(cn),
        );
    }
}

#[test]
fn tiff_8bit_gray_and_colour() {
    check_8bit(Format::Tiff, "tif");
}

#[test]
fn bmp_8bit_gray_and_colour() {
    check_8bit(Format::Bmp, "bmp");
}

#[test]
fn webp_lossless_gray_and_colour() {
    check_8bit(Format::WebP, "webp");
}

#[test]
fn tiff_16bit_as_the_16bit_png_path() {
    // Gray: each sample rounded to 8 bits.
    let g16 = gray16();
    let expected = GrayImage::from_vec(g16.iter().map(|&v| to8(v)).collect(), W, H).unwrap();
    let tiff = encode(Format::Tiff, &ne_bytes(&g16), ExtendedColorType::L16);
    check(&tiff, "gray16.tif", &expected);
    let png = encode(Format::Png, &ne_bytes(&g16), ExtendedColorType::L16);
    check(&png, "gray16.png", &expected);

    // Colour: each channel rounded to 8 bits, then OpenCV's weights.
    let c16 = colour16();
    let expected = GrayImage::from_vec(
        c16.chunks_exact(3)
            .map(|p| gray_of(to8(p[0]), to8(p[1]), to8(p[2])))
            .collect(),
        W,
        H,
    )
    .unwrap();
    let tiff = encode(Format::Tiff, &ne_bytes(&c16), ExtendedColorType::Rgb16);
    check(&tiff, "colour16.tif", &expected);
    let png = encode(Format::Png, &ne_bytes(&c16), ExtendedColorType::Rgb16);
    check(&png, "colour16.png", &expected);
}

/// A 24-bit bottom-up BMP written byte by byte (not by the crate that decodes it), so a swap of
/// its B, G, R byte order would show.
#[test]
fn hand_written_bmp_channel_order() {
    // Top row: red, green; bottom row: blue, (10, 200, 90).
    let (w, h) = (2u32, 2u32);
    let rows_top_down: [[[u8; 3]; 2]; 2] =
        [[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [10, 200, 90]]];
    let row_bytes = (w as usize * 3).div_ceil(4) * 4;
    let pixels = row_bytes * h as usize;
    let mut b = Vec::new();
    b.extend_from_slice(b"BM");
    b.extend_from_slice(&(54 + pixels as u32).to_le_bytes()); // file size
    b.extend_from_slice(&[0; 4]); // reserved
    b.extend_from_slice(&54u32.to_le_bytes()); // pixel data offset
    b.extend_from_slice(&40u32.to_le_bytes()); // BITMAPINFOHEADER
    b.extend_from_slice(&(w as i32).to_le_bytes());
    b.extend_from_slice(&(h as i32).to_le_bytes()); // positive: bottom-up
    b.extend_from_slice(&1u16.to_le_bytes()); // planes
    b.extend_from_slice(&24u16.to_le_bytes()); // bits per pixel
    b.extend_from_slice(&0u32.to_le_bytes()); // BI_RGB
    b.extend_from_slice(&(pixels as u32).to_le_bytes());
    b.extend_from_slice(&2835i32.to_le_bytes()); // 72 dpi
    b.extend_from_slice(&2835i32.to_le_bytes());
    b.extend_from_slice(&[0; 8]); // palette sizes
    for row in rows_top_down.iter().rev() {
        let start = b.len();
        for &[r, g, bl] in row {
            b.extend_from_slice(&[bl, g, r]);
        }
        b.resize(start + row_bytes, 0);
    }
    let g = GrayImage::decode(&b).unwrap();
    assert_eq!((g.width(), g.height()), (2, 2));
    assert_eq!(g.as_bytes(), &[76, 150, 29, gray_of(10, 200, 90)]);
    assert_eq!(gray_of(10, 200, 90), 131);
}

/// The format is read from the bytes, not the file name.
#[test]
fn format_guessed_from_content_not_extension() {
    let dir = temp_dir("misnamed");
    let g = expected_gray();
    for (f, name) in [
        (Format::Tiff, "tiff_named.png"),
        (Format::Bmp, "bmp_named.jpg"),
        (Format::WebP, "webp_named.tif"),
        (Format::Png, "png_without_extension"),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, encode(f, &gray8(), ExtendedColorType::L8)).unwrap();
        let loaded = GrayImage::load(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(loaded, g, "{name}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A truncated file of each new format is a decode error, not a panic or a partial image.
#[test]
fn truncated_files_fail_to_decode() {
    let dir = temp_dir("truncated");
    for (f, ext) in [
        (Format::Tiff, "tif"),
        (Format::Bmp, "bmp"),
        (Format::WebP, "webp"),
    ] {
        let bytes = encode(f, &colour8(3), ExtendedColorType::Rgb8);
        // Not the last byte alone: a RIFF (WebP) chunk may end with a padding byte.
        for cut in [8, bytes.len() / 2, bytes.len() - 4] {
            let e = GrayImage::decode(&bytes[..cut]).unwrap_err();
            assert_eq!(e.kind(), ErrorKind::Decode, "{f:?} cut at {cut}: {e}");
            let path = dir.join(format!("cut{cut}.{ext}"));
            std::fs::write(&path, &bytes[..cut]).unwrap();
            let e = GrayImage::load(&path).unwrap_err();
            assert_eq!(e.kind(), ErrorKind::Decode, "{f:?} cut at {cut}: {e}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
