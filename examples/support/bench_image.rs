//! The image of the timing examples: `args[1]` (or `default`), resized bilinearly to
//! `args[2] x args[3]` when both are given and the width is not 0.
use voronoi_quality::image::GrayImage;

/// The image, and whether it was resized.
pub fn load(a: &[String], default: &str) -> (GrayImage, bool) {
    let path = a.get(1).map(String::as_str).unwrap_or(default);
    let img = GrayImage::load(path).unwrap();
    let size = (
        a.get(2)
            .and_then(|s| s.parse::<u32>().ok())
            .filter(|&w| w > 0),
        a.get(3).and_then(|s| s.parse::<u32>().ok()),
    );
    let (Some(w), Some(h)) = size else {
        return (img, false);
    };
    let v = img.view();
    let g =
        image::GrayImage::from_raw(v.width() as u32, v.height() as u32, img.as_bytes().to_vec())
            .unwrap();
    let r = image::imageops::resize(&g, w, h, image::imageops::FilterType::Triangle);
    (
        GrayImage::from_vec(r.into_raw(), w as usize, h as usize).unwrap(),
        true,
    )
}
