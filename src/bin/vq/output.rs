//! The per-image files of `vq study --out` (cells CSV, pictures) and its index.html.

use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::Path;
use voronoi_quality::image::GrayView;
use voronoi_quality::render::{self, Backdrop, HistogramSpec, OverlayStyle};
use voronoi_quality::study::{Generator, StudyRow, StudyTessellation, Sweep};

/// Size of the histogram pictures.
const HISTOGRAM_SIZE: (u32, u32) = (640, 480);

/// What was written for one tessellation (paths relative to the output directory).
pub struct Written {
    pub row: StudyRow,
    /// `<folder>/<generator>[_p<point>]_<plain|lloydK>`, without the suffixes, relative to DIR.
    pub base: String,
    /// Whether the pictures exist (a row without sites, without an image, or `--no-pictures`
    /// has only its CSV).
    pub pictures: bool,
}

/// The files of one image.
pub struct ImageFiles {
    pub name: String,
    pub folder: String,
    pub size: (usize, usize),
    pub scale: u32,
    pub rows: Vec<Written>,
    /// Every file written, relative to DIR.
    pub written: Vec<String>,
    /// Why the image has no pictures although they were asked for (too large to draw).
    pub picture_note: Option<String>,
}

/// `[A-Za-z0-9._-]` only, never empty or starting with a dot.
fn slug(s: &str) -> String {
    let mut slug: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    if slug.is_empty() || slug.starts_with('.') {
        slug.insert_str(0, "image");
    }
    slug
}

/// A folder for each image: its path relative to the deepest folder holding all the images,
/// without the extension, each component reduced to `[A-Za-z0-9._-]`, made unique (ignoring
/// case). Images with the same name in different folders keep their folders apart.
pub fn folders(names: &[String]) -> Vec<String> {
    let dirs: Vec<Vec<String>> = names
        .iter()
        .map(|n| {
            let p = Path::new(n);
            let abs = std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
            abs.parent()
                .map(|d| {
                    d.components()
                        .filter_map(|c| match c {
                            std::path::Component::Normal(s) => {
                                Some(s.to_string_lossy().into_owned())
                            }
                            _ => None,
                        })
                        .collect()
                })
                .unwrap_or_default()
        })
        .collect();
    let common = dirs.first().map_or(0, |first| {
        (0..first.len())
            .take_while(|&k| dirs.iter().all(|d| d.get(k) == first.get(k)))
            .count()
    });
    let mut seen = std::collections::HashSet::new();
    names
        .iter()
        .zip(&dirs)
        .map(|(n, d)| {
            let stem = Path::new(n)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let mut parts: Vec<String> = d[common.min(d.len())..].iter().map(|c| slug(c)).collect();
            parts.push(slug(&stem));
            let base = parts.join("/");
            let mut unique = base.clone();
            let mut k = 2;
            while !seen.insert(unique.to_ascii_lowercase()) {
                unique = format!("{base}-{k}");
                k += 1;
            }
            unique
        })
        .collect()
}

fn variant(r: &StudyRow) -> String {
    if r.centroidal_steps == 0 {
        "plain".into()
    } else {
        format!("lloyd{}", r.centroidal_steps)
    }
}

/// Checks, before any work, that `path` can be written as the output file of option `opt`
/// (e.g. `--cells`): its folder exists, it is not a folder, and a file can be created there or
/// the existing file opened for writing (nothing is left behind or truncated).
pub fn check_output_file(path: &Path, opt: &str) -> Result<(), String> {
    let shown = path.display();
    if path.is_dir() {
        return Err(format!(
            "{opt} {shown}: is a folder; {opt} names a file (e.g. {opt} {})",
            path.join("out.png").display()
        ));
    }
    let parent = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if let Some(f) = file_ancestor(parent) {
        return Err(format!(
            "{opt} {shown}: {} is a file, not a folder",
            f.display()
        ));
    }
    if !parent.is_dir() {
        return Err(format!(
            "{opt} {shown}: the folder {} does not exist (create it first)",
            parent.display()
        ));
    }
    let probe = if path.exists() {
        std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map(|_| ())
    } else {
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .and_then(|_| std::fs::remove_file(path))
    };
    probe.map_err(|e| format!("{opt} {shown}: cannot be written: {e}"))
}

/// The first existing ancestor of `dir` (itself included) that is not a folder.
fn file_ancestor(dir: &Path) -> Option<&Path> {
    dir.ancestors()
        .filter(|a| !a.as_os_str().is_empty())
        .find(|a| a.exists())
        .filter(|a| !a.is_dir())
}

/// Creates the output folder `dir` of `what` (e.g. `--out`) when missing and checks that a file
/// can be written in it, before any work.
pub fn check_output_dir(dir: &Path, what: &str) -> Result<(), String> {
    let shown = dir.display();
    if dir.exists() && !dir.is_dir() {
        return Err(format!(
            "{what} {shown}: is a file, not a folder: {what} names the folder the results are \
             written to (a new or empty one); choose another name or remove the file"
        ));
    }
    if let Some(f) = file_ancestor(dir) {
        return Err(format!(
            "{what} {shown}: {} is a file, not a folder",
            f.display()
        ));
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("{what} {shown}: cannot be created: {e}"))?;
    let probe = dir.join(format!(".vq-write-check-{}", std::process::id()));
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
        .and_then(|_| std::fs::remove_file(&probe))
        .map_err(|e| format!("{what} {shown}: the folder cannot be written: {e}"))
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), String> {
    std::fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()))
}

fn title(r: &StudyRow) -> String {
    let what = if r.centroidal_steps == 0 {
        format!("{} sites", r.generator)
    } else {
        let s = if r.centroidal_steps == 1 { "" } else { "s" };
        format!(
            "{} centroid sites ({} Lloyd step{s})",
            r.generator, r.centroidal_steps
        )
    };
    format!("{what}: {} cells", r.cells)
}

/// The key of the computation behind a row: rows of sweep points that share it (the sweep
/// touches neither the generator's section nor, for centroid rows, `lloyd`) share files.
fn computation(r: &StudyRow, sweep: &Sweep) -> (bool, String) {
    let mut axes = sweep.axes_of(r.generator.name());
    if r.centroidal_steps > 0 {
        axes.extend(sweep.axes_of("lloyd"));
    }
    let key: Vec<String> = axes.iter().map(|&k| r.swept[k].to_string()).collect();
    (
        !axes.is_empty(),
        format!("{}|{}|{}", r.generator, r.centroidal_steps, key.join("|")),
    )
}

/// Writes the cells CSV and the pictures of every tessellation of one image into `dir/folder`
/// (the tessellations in parallel), once per distinct computation.
#[allow(clippy::too_many_arguments)]
pub fn write_image(
    dir: &Path,
    folder: &str,
    name: &str,
    image: Option<&GrayView<'_>>,
    size: Option<(usize, usize)>,
    results: Vec<StudyTessellation>,
    pictures: bool,
    sweep: &Sweep,
) -> Result<ImageFiles, String> {
    let sub = dir.join(folder);
    std::fs::create_dir_all(&sub).map_err(|e| format!("{}: {e}", sub.display()))?;
    // No backdrop (and so no picture size limit) without pictures; an image too large to draw
    // keeps its CSVs and gets a note instead of pictures.
    let mut picture_note = None;
    let backdrop = match image {
        Some(im) if pictures => match Backdrop::new(im, 0) {
            Ok(b) => Some(b),
            Err(e) => {
                picture_note = Some(format!("no pictures: {e}"));
                None
            }
        },
        _ => None,
    };
    // The base of each row; the first row of each computation writes the files.
    let mut bases: std::collections::HashMap<String, String> = std::collections::HashMap::new();
    let mut jobs = Vec::new();
    let mut rows = Vec::new();
    for st in results {
        let (swept, key) = computation(&st.row, sweep);
        let is_new = !bases.contains_key(&key);
        let base = bases
            .entry(key)
            .or_insert_with(|| {
                let p = if swept {
                    format!("_p{}", st.row.point)
                } else {
                    String::new()
                };
                format!("{}{p}_{}", st.row.generator, variant(&st.row))
            })
            .clone();
        let has_pictures = pictures && backdrop.is_some() && st.tessellation.is_some();
        rows.push(Written {
            row: st.row.clone(),
            base: format!("{folder}/{base}"),
            pictures: has_pictures,
        });
        if is_new {
            jobs.push((base, st, has_pictures));
        }
    }
    let written = jobs
        .into_par_iter()
        .map(|(file, st, pictures)| -> Result<Vec<String>, String> {
            let r = st.row;
            let path = |suffix: &str| sub.join(format!("{file}_{suffix}"));
            let err = |e: voronoi_quality::Error| format!("{name}, {file}: {e}");
            let mut csv = Vec::new();
            super::tessellate::write_cells(st.tessellation.as_deref(), &mut csv)
                .map_err(|e| e.to_string())?;
            write(&path("cells.csv"), &csv)?;
            let mut out = vec![format!("{folder}/{file}_cells.csv")];
            if let (Some(t), Some(backdrop), true) = (&st.tessellation, &backdrop, pictures) {
                let style = OverlayStyle::fitted(backdrop, t.cell_count());
                let title = title(&r);
                let spec = HistogramSpec {
                    counts: &r.histogram,
                    q_all: r.q_all,
                    title: &title,
                    size: HISTOGRAM_SIZE,
                };
                let over = render::overlay(backdrop, t, &style).map_err(err)?;
                let hist = render::histogram(&spec).map_err(err)?;
                let fig = render::side_by_side(&over, &hist).map_err(err)?;
                write(&path("overlay.png"), &over.encode_png().map_err(err)?)?;
                write(&path("histogram.png"), &hist.encode_png().map_err(err)?)?;
                write(&path("figure.png"), &fig.encode_png().map_err(err)?)?;
                let over = render::overlay_svg(backdrop, t, &style).map_err(err)?;
                let hist = render::histogram_svg(&spec).map_err(err)?;
                let fig = render::side_by_side_svg(&over, &hist);
                write(&path("overlay.svg"), over.text.as_bytes())?;
                write(&path("histogram.svg"), hist.text.as_bytes())?;
                write(&path("figure.svg"), fig.text.as_bytes())?;
                for s in [
                    "overlay.png",
                    "histogram.png",
                    "figure.png",
                    "overlay.svg",
                    "histogram.svg",
                    "figure.svg",
                ] {
                    out.push(format!("{folder}/{file}_{s}"));
                }
            }
            Ok(out)
        })
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .flatten()
        .collect();
    Ok(ImageFiles {
        name: name.to_string(),
        folder: folder.to_string(),
        size: size.unwrap_or((0, 0)),
        scale: backdrop.as_ref().map_or(1, |b| b.scale()),
        rows,
        written,
        picture_note,
    })
}

fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// Escapes a relative path for an `href` (folder names are `[A-Za-z0-9._-]` already).
fn href(s: &str) -> String {
    esc(s)
}

fn f(v: f64) -> String {
    super::study::fmt_f(v)
}

/// The page that shows every picture: per image a row per generator, its plain and centroid
/// tessellations side by side, with their figures, q_all and links to the files.
pub fn index_html(
    images: &[ImageFiles],
    generators: &[Generator],
    sweep: &Sweep,
    across: &str,
) -> String {
    let mut h = String::new();
    h.push_str(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>vq study</title>\n<style>\n\
         body { font-family: sans-serif; margin: 1.5em; color: #222; }\n\
         table { border-collapse: collapse; margin-bottom: 2em; }\n\
         th, td { border: 1px solid #ccc; padding: 6px; vertical-align: top; }\n\
         td.fig { width: 50%; }\n\
         td.fig img { max-width: 100%; height: auto; display: block; }\n\
         .nums { font-family: monospace; }\n\
         pre { background: #f6f6f6; padding: 0.8em; }\n\
         .err { color: #a00; }\n\
         </style>\n</head>\n<body>\n<h1>Voronoi tessellation quality</h1>\n",
    );
    h.push_str(
        "<p>Each cell's quality is <i>q</i> = 4 tan(&pi;/<i>n</i>) <i>A</i> / (<i>l</i><sub>1</sub>&sup2; \
         + &hellip; + <i>l<sub>n</sub></i>&sup2;) (1 for a regular <i>n</i>-gon); <i>q</i><sub>all</sub> \
         is the mean over all cells, <i>interior</i> the mean over the cells off the image border. \
         Cells are coloured by <i>q</i> (viridis: purple 0, green 0.5, yellow 1), sites are red \
         dots. Summaries: <a href=\"summary.csv\">summary.csv</a>, \
         <a href=\"summary.json\">summary.json</a>.</p>\n",
    );
    if !across.is_empty() {
        writeln!(h, "<h2>Across the images</h2>\n<pre>{}</pre>", esc(across)).unwrap();
    }
    h.push_str(
        "<p>The configuration: <a href=\"config.toml\">config.toml</a> (<code>vq study --config \
         config.toml</code> on the same images reproduces summary.csv); the images, their \
         hashes and the files: <a href=\"run.json\">run.json</a>; failures: \
         <a href=\"errors.csv\">errors.csv</a>.</p>\n",
    );
    if images.len() > 1 {
        h.push_str("<p>Images: ");
        for (k, im) in images.iter().enumerate() {
            if k > 0 {
                h.push_str(", ");
            }
            write!(
                h,
                "<a href=\"#{}\">{}</a>",
                href(&im.folder),
                esc(&im.folder)
            )
            .unwrap();
        }
        h.push_str("</p>\n");
    }
    for im in images {
        writeln!(
            h,
            "<h2 id=\"{}\">{}</h2>\n<p>{} x {} pixels, drawn at scale {}: a point (x, y) of the \
             pixel convention is at ({s} (x + 0.5), {s} (y + 0.5)) in the pictures.</p>",
            href(&im.folder),
            esc(&im.name),
            im.size.0,
            im.size.1,
            im.scale,
            s = im.scale
        )
        .unwrap();
        if let Some(n) = &im.picture_note {
            writeln!(h, "<p class=\"err\">{}</p>", esc(n)).unwrap();
        }
        let steps: Vec<usize> = {
            let mut v: Vec<usize> = im.rows.iter().map(|w| w.row.centroidal_steps).collect();
            v.sort();
            v.dedup();
            v
        };
        h.push_str("<table>\n<tr><th>generator</th>");
        for &k in &steps {
            if k == 0 {
                h.push_str("<th>plain sites</th>");
            } else {
                write!(
                    h,
                    "<th>centroid sites ({k} Lloyd step{})</th>",
                    if k == 1 { "" } else { "s" }
                )
                .unwrap();
            }
        }
        h.push_str("</tr>\n");
        // A table row per generator and distinct computation (sweep point).
        let mut seen = std::collections::HashSet::new();
        for g in generators {
            for w0 in im
                .rows
                .iter()
                .filter(|w| w.row.generator == *g && w.row.centroidal_steps == 0)
            {
                let point = w0.row.point;
                let mine: Vec<&Written> = im
                    .rows
                    .iter()
                    .filter(|w| w.row.generator == *g && w.row.point == point)
                    .collect();
                let key: Vec<&str> = mine.iter().map(|w| w.base.as_str()).collect();
                if !seen.insert(key.join("|")) {
                    continue;
                }
                let label: Vec<String> = sweep
                    .axes
                    .iter()
                    .zip(&w0.row.swept)
                    .filter(|(a, _)| a.key.section() == g.name() || a.key.section() == "lloyd")
                    .map(|(a, v)| format!("{}={v}", a.key.name))
                    .collect();
                write!(h, "<tr><th>{g}").unwrap();
                if !label.is_empty() {
                    write!(h, "<br><small>{}</small>", esc(&label.join(", "))).unwrap();
                }
                h.push_str("</th>");
                for &k in &steps {
                    let Some(w) = mine.iter().find(|w| w.row.centroidal_steps == k) else {
                        h.push_str("<td></td>");
                        continue;
                    };
                    let r = &w.row;
                    let b = href(&w.base);
                    h.push_str("<td class=\"fig\">");
                    if w.pictures {
                        write!(
                            h,
                            "<a href=\"{b}_figure.svg\"><img src=\"{b}_figure.png\" loading=\"lazy\" \
                             alt=\"{g} mesh and quality histogram\"></a>"
                        )
                        .unwrap();
                    }
                    write!(
                        h,
                        "<div class=\"nums\">{} sites, {} cells: q_all {}, interior {}, min {}, max {}</div>",
                        r.sites,
                        r.cells,
                        f(r.q_all),
                        f(r.interior_q_all),
                        f(r.min),
                        f(r.max)
                    )
                    .unwrap();
                    if let Some(e) = &r.error {
                        write!(h, "<div class=\"err\">error: {}</div>", esc(&e.to_string()))
                            .unwrap();
                    } else if let Some(n) = &r.note {
                        write!(h, "<div>{}</div>", esc(n)).unwrap();
                    }
                    h.push_str("<div>");
                    if w.pictures {
                        write!(
                            h,
                            "overlay <a href=\"{b}_overlay.png\">png</a> <a href=\"{b}_overlay.svg\">svg</a> \
                             &middot; histogram <a href=\"{b}_histogram.png\">png</a> \
                             <a href=\"{b}_histogram.svg\">svg</a> &middot; figure \
                             <a href=\"{b}_figure.png\">png</a> <a href=\"{b}_figure.svg\">svg</a> &middot; "
                        )
                        .unwrap();
                    } else if r.cells == 0 {
                        h.push_str("no sites &middot; ");
                    }
                    write!(h, "<a href=\"{b}_cells.csv\">cells.csv</a></div></td>").unwrap();
                }
                h.push_str("</tr>\n");
            }
        }
        h.push_str("</table>\n");
    }
    h.push_str("</body>\n</html>\n");
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folders_are_unique_and_safe() {
        let names = [
            "a/face.png",
            "b/face.png",
            "b/Face.jpg",
            "x/we ird&.png",
            ".png",
        ]
        .map(String::from);
        assert_eq!(
            folders(&names),
            ["a/face", "b/face", "b/Face-2", "x/we_ird_", "image.png"]
        );
        // One folder in common: it is left out.
        let names = ["d/a/face.png", "d/b/face.png", "d/face.png"].map(String::from);
        assert_eq!(folders(&names), ["a/face", "b/face", "face"]);
    }

    #[test]
    fn html_escapes() {
        assert_eq!(
            esc("<a href=\"x\">&'"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
    }
}
