//! Running the study on one image: every generator at every point of the sweep, its plain
//! tessellation and those of its centroid sites, each summarised in a [`StudyRow`].
//!
//! Work is shared: a generator's sites are computed once per distinct value of *its own*
//! swept parameters (a sweep of `edge.low` does not recompute the corners), the Lloyd steps
//! once per distinct value of its own and the `lloyd.*` swept parameters, up to the largest
//! Lloyd count, with the sites of every smaller count taken on the way. Rows are then given for
//! every generator at every point, so the rows of one point are exactly those of a run with
//! that point's parameters.

use super::config::StudyConfig;
use super::generator::Generator;
use super::params::{DensityKind, ParamValue, StudyParams};
use crate::centroidal::{energy, lloyd_observed, Density, LloydOptions, LloydStep};
use crate::error::{Error, Result};
use crate::geometry::{Point, Rect};
use crate::image::GrayView;
use crate::sites::histogram;
use crate::tessellation::Tessellation;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Instant;

/// Number of histogram bins of the study's summaries.
pub const BINS: usize = 10;

/// One tessellation of the study: a generator's sites (`centroidal_steps == 0`) or its centroid
/// sites after `centroidal_steps` Lloyd iterations, at one point of the sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyRow {
    /// Name of the image (the study leaves it empty; callers fill it in).
    pub image: String,
    /// The generator.
    pub generator: Generator,
    /// Index of the sweep point (0 without a sweep).
    pub point: usize,
    /// The values of the swept parameters at this point, one per sweep axis.
    pub swept: Vec<ParamValue>,
    /// 0 for the generator's own sites, else the number of Lloyd steps.
    pub centroidal_steps: usize,
    /// Number of sites the generator (or the Lloyd steps) gave.
    pub sites: usize,
    /// Number of cells of the tessellation (the histogram counts them).
    pub cells: usize,
    /// `q_all`: mean cell quality. NaN when there is no site.
    pub q_all: f64,
    /// Mean quality of the cells not touching the image border (NaN when there is none).
    pub interior_q_all: f64,
    /// Smallest cell quality.
    pub min: f64,
    /// Largest cell quality.
    pub max: f64,
    /// Standard deviation of the cell qualities.
    pub std_dev: f64,
    /// Histogram of the cell qualities over [0, 1], [`BINS`] bins.
    pub histogram: Vec<u64>,
    /// The Lloyd energy `sum over cells of the integral of rho |x - z|^2` of these sites under
    /// the Lloyd density; NaN when the study has no Lloyd count (no density) or no site.
    pub energy: f64,
    /// Lloyd rows: the energy after each step `1..=centroidal_steps` (the last is `energy`).
    pub energy_steps: Vec<f64>,
    /// Why the row has no site, or other facts about it (the dominant rule applied), if any.
    pub note: Option<String>,
    /// The error that stopped this row (the generator or the Lloyd steps failed), if any.
    pub error: Option<Error>,
    /// Seconds spent computing the sites (the generator, or the Lloyd steps up to this count).
    pub sites_seconds: f64,
    /// Seconds spent on the tessellation and its summary.
    pub tessellation_seconds: f64,
}

/// A [`StudyRow`] with the tessellation it summarises, for callers that need the cells (per-cell
/// tables, pictures: [`crate::render`]).
#[derive(Debug, Clone)]
pub struct StudyTessellation {
    /// The summary row.
    pub row: StudyRow,
    /// The tessellation of the row's sites; `None` when there is no site or the row failed.
    /// Shared by the rows of the sweep points that computed it once.
    pub tessellation: Option<Arc<Tessellation>>,
}

impl StudyRow {
    /// A row with no site: 0 sites and cells, NaN figures, an all-zero histogram, no note and
    /// no error.
    pub fn empty(generator: Generator, centroidal_steps: usize) -> StudyRow {
        empty_row(generator, centroidal_steps)
    }
}

/// The rows of an image that could not be studied at all (it could not be read, say): for
/// every generator, sweep point and Lloyd count of `config` (plain rows, then the counts), a
/// row with 0 sites and `error` set: the shape [`study_config`] gives.
pub fn failed_rows(config: &StudyConfig, generators: &[Generator], error: &Error) -> Vec<StudyRow> {
    let mut steps = vec![0];
    steps.extend(config.params.lloyd.counts());
    let mut out = Vec::new();
    for &g in generators {
        for p in 0..config.sweep.len() {
            for &k in &steps {
                let mut r = empty_row(g, k);
                r.point = p;
                r.swept = config.sweep.point(p);
                r.error = Some(error.clone());
                out.push(r);
            }
        }
    }
    out
}

fn empty_row(generator: Generator, centroidal_steps: usize) -> StudyRow {
    StudyRow {
        image: String::new(),
        generator,
        point: 0,
        swept: Vec::new(),
        centroidal_steps,
        sites: 0,
        cells: 0,
        q_all: f64::NAN,
        interior_q_all: f64::NAN,
        min: f64::NAN,
        max: f64::NAN,
        std_dev: f64::NAN,
        histogram: vec![0; BINS],
        energy: f64::NAN,
        energy_steps: Vec::new(),
        note: None,
        error: None,
        sites_seconds: 0.0,
        tessellation_seconds: 0.0,
    }
}

fn failed(generator: Generator, centroidal_steps: usize, e: Error) -> StudyTessellation {
    let mut r = empty_row(generator, centroidal_steps);
    r.error = Some(e);
    StudyTessellation {
        row: r,
        tessellation: None,
    }
}

/// The row of `sites` (empty sites: a row with 0 sites).
fn summarise(
    generator: Generator,
    centroidal_steps: usize,
    sites: &[Point],
    domain: Rect,
    sites_seconds: f64,
) -> Result<StudyTessellation> {
    let t = Instant::now();
    let mut r = empty_row(generator, centroidal_steps);
    r.sites = sites.len();
    r.sites_seconds = sites_seconds;
    let mut tessellation = None;
    if !sites.is_empty() {
        crate::limits::check_count(
            sites.len(),
            crate::limits::TESSELLATION_BYTES_PER_SITE,
            "the tessellation of the sites",
        )?;
        let tess = Tessellation::new(sites, domain)?;
        let s = tess.summary(BINS)?;
        r.cells = tess.cell_count();
        r.q_all = s.mean;
        r.interior_q_all = if s.interior_count > 0 {
            s.interior_mean
        } else {
            f64::NAN
        };
        r.min = s.min;
        r.max = s.max;
        r.std_dev = s.std_dev;
        r.histogram = s.histogram;
        tessellation = Some(Arc::new(tess));
    }
    r.tessellation_seconds = t.elapsed().as_secs_f64();
    Ok(StudyTessellation {
        row: r,
        tessellation,
    })
}

/// Why a generator gave no site, or what the dominant rule did.
fn note_of(g: Generator, image: &GrayView<'_>, params: &StudyParams, n: usize) -> Option<String> {
    if g == Generator::Dominant {
        let m = histogram::modal_intensity(image);
        let a = params.dominant.a;
        let rule = match histogram::displaced_modal_intensity(m, a) {
            Some(md) if a <= m as u32 => format!("M = {m}, M_d = M - a = {md}"),
            Some(md) => format!("M = {m}, M - a < 0: M_d = M + a = {md}"),
            None => format!("M = {m}: M - a < 0 and M + a > 255, no displaced intensity"),
        };
        return Some(if n == 0 {
            format!("no site: no pixel at M_d ({rule})")
        } else {
            rule
        });
    }
    (n == 0).then(|| format!("no site: the {g} generator found none on this image"))
}

/// The density of the Lloyd steps.
fn density_of(image: &GrayView<'_>, p: &StudyParams) -> Result<Density> {
    let (w, h) = (image.width(), image.height());
    if p.lloyd.density == DensityKind::Uniform {
        return Density::uniform(w, h);
    }
    let img = image.try_to_image()?;
    let data = img.as_bytes();
    let stride = w;
    match p.lloyd.density {
        DensityKind::Intensity => Density::intensity(data, w, h, stride, p.lloyd.floor),
        DensityKind::Inverted => Density::inverted_intensity(data, w, h, stride, p.lloyd.floor),
        DensityKind::Uniform => unreachable!("handled above"),
    }
}

/// The key of a sweep point restricted to some axes.
fn key_of(values: &[ParamValue], axes: &[usize]) -> String {
    axes.iter()
        .map(|&k| values[k].to_string())
        .collect::<Vec<_>>()
        .join("\u{1f}")
}

/// Runs the study of `config` on `image`. The rows: for each generator in order, for each
/// sweep point, the row of its sites then one per Lloyd count (increasing). A generator or a
/// Lloyd run that fails gives rows with their `error` set (the rest of the study goes on); a
/// generator with no site gives rows with 0 sites and a `note`.
///
/// Errors: no generator; an invalid sweep value; the Lloyd density cannot be built (a bad
/// floor, an image too large for the density table).
pub fn study_config(image: &GrayView<'_>, config: &StudyConfig) -> Result<Vec<StudyTessellation>> {
    if config.generators.is_empty() {
        return Err(Error::invalid("no generator chosen"));
    }
    crate::limits::check_image(
        image.width(),
        image.height(),
        crate::limits::STUDY_BYTES_PER_PIXEL,
        "the study",
    )?;
    let domain = Rect::for_image(image.width(), image.height());
    run_grid(config, &config.generators, domain, Some(image), None)
}

/// The study of sites the caller gives (rows of [`Generator::Given`], named `sites`): their
/// tessellation in the domain of a `size.0 x size.1` image, its summary, and the centroid sites
/// of every Lloyd count of `config` (its generators are ignored; its `lloyd.*` parameters and
/// sweep apply). The Lloyd density is that of `config` on `image` when given, else uniform (the
/// rows then carry a note saying so).
///
/// Errors: `image` and `size` disagree; an empty size; an invalid sweep value.
pub fn study_of_sites(
    sites: &[Point],
    image: Option<&GrayView<'_>>,
    size: (usize, usize),
    config: &StudyConfig,
) -> Result<Vec<StudyTessellation>> {
    if let Some(im) = image {
        if (im.width(), im.height()) != size {
            return Err(Error::invalid(format!(
                "the image is {} x {}, the sites' domain {} x {}",
                im.width(),
                im.height(),
                size.0,
                size.1
            )));
        }
    }
    if size.0 == 0 || size.1 == 0 {
        return Err(Error::invalid(format!(
            "empty image size {} x {}",
            size.0, size.1
        )));
    }
    crate::limits::check_image(
        size.0,
        size.1,
        crate::limits::STUDY_BYTES_PER_PIXEL,
        "the study",
    )?;
    let domain = Rect::for_image(size.0, size.1);
    run_grid(config, &[Generator::Given], domain, image, Some(sites))
}

fn run_grid(
    config: &StudyConfig,
    generators: &[Generator],
    domain: Rect,
    image: Option<&GrayView<'_>>,
    given: Option<&[Point]>,
) -> Result<Vec<StudyTessellation>> {
    let sweep = &config.sweep;
    let base = &config.params;
    let counts = base.lloyd.counts();
    let n_points = sweep.len();
    let points: Vec<Vec<ParamValue>> = (0..n_points).map(|i| sweep.point(i)).collect();
    let params: Vec<StudyParams> = (0..n_points)
        .map(|i| sweep.apply(base, i))
        .collect::<Result<_>>()?;
    let laxes = sweep.axes_of("lloyd");
    let size = (
        (domain.width().round() as usize).max(1),
        (domain.height().round() as usize).max(1),
    );

    // One density per distinct value of the lloyd.* axes.
    let mut densities: BTreeMap<String, Arc<Density>> = BTreeMap::new();
    if !counts.is_empty() {
        for (i, v) in points.iter().enumerate() {
            let k = key_of(v, &laxes);
            if let std::collections::btree_map::Entry::Vacant(slot) = densities.entry(k) {
                let d = match image {
                    Some(im) => density_of(im, &params[i])?,
                    None => Density::uniform(size.0, size.1)?,
                };
                slot.insert(Arc::new(d));
            }
        }
    }

    // The distinct computations: (generator, its own axes' key) -> the points using them.
    struct Task {
        g: usize,
        first: usize,
        lkeys: Vec<String>,
    }
    let mut tasks: Vec<Task> = Vec::new();
    let mut task_of: BTreeMap<(usize, String), usize> = BTreeMap::new();
    for (gi, g) in generators.iter().enumerate() {
        let gaxes = sweep.axes_of(g.name());
        for (i, v) in points.iter().enumerate() {
            let gk = key_of(v, &gaxes);
            let t = *task_of.entry((gi, gk)).or_insert_with(|| {
                tasks.push(Task {
                    g: gi,
                    first: i,
                    lkeys: Vec::new(),
                });
                tasks.len() - 1
            });
            let lk = key_of(v, &laxes);
            if !tasks[t].lkeys.contains(&lk) {
                tasks[t].lkeys.push(lk);
            }
        }
    }

    // Each task: its plain row and, per lloyd key, the plain row's energy and the Lloyd rows.
    type Computed = BTreeMap<String, Vec<StudyTessellation>>;
    let computed: Vec<Computed> = tasks
        .par_iter()
        .map(|task| {
            let g = generators[task.g];
            let p = &params[task.first];
            let t = Instant::now();
            let sites = match (given, image) {
                (Some(s), _) => Ok(s.to_vec()),
                (None, Some(im)) => g.sites_with(im, p),
                (None, None) => Err(Error::internal("the study has neither sites nor image")),
            };
            let secs = t.elapsed().as_secs_f64();
            let mut out = Computed::new();
            let sites = match sites {
                Ok(s) => s,
                Err(e) => {
                    for lk in &task.lkeys {
                        let mut rows = vec![failed(g, 0, e.clone())];
                        for &k in &counts {
                            rows.push(failed(
                                g,
                                k,
                                Error::new(e.kind(), format!("no sites: {}", e.message())),
                            ));
                        }
                        out.insert(lk.clone(), rows);
                    }
                    return out;
                }
            };
            let mut note = image.and_then(|im| note_of(g, im, p, sites.len()));
            if given.is_some() && image.is_none() && !counts.is_empty() {
                note = Some("no image: the Lloyd steps use the uniform density".into());
            }
            let plain = match summarise(g, 0, &sites, domain, secs) {
                Ok(mut st) => {
                    st.row.note = note.clone();
                    st
                }
                Err(e) => failed(g, 0, e),
            };
            for lk in &task.lkeys {
                let mut rows = vec![plain.clone()];
                if counts.is_empty() {
                    out.insert(lk.clone(), rows);
                    continue;
                }
                if sites.is_empty() || plain.row.error.is_some() {
                    for &k in &counts {
                        let mut r = empty_row(g, k);
                        r.note = Some("no site: the generator gave none".into());
                        if plain.row.error.is_some() {
                            r.note = None;
                        }
                        r.error = plain.row.error.clone();
                        rows.push(StudyTessellation {
                            row: r,
                            tessellation: None,
                        });
                    }
                    out.insert(lk.clone(), rows);
                    continue;
                }
                let density = &densities[lk];
                let max = *counts.last().expect("non-empty");
                let mut snaps: Vec<(usize, Vec<Point>, f64)> = Vec::new();
                let t = Instant::now();
                let run = lloyd_observed(
                    &sites,
                    density,
                    &LloydOptions {
                        max_iterations: max,
                        tolerance: 0.0,
                        threads: 0,
                    },
                    plain.tessellation.as_deref(),
                    &mut |k, s| {
                        if counts.binary_search(&k).is_ok() {
                            snaps.push((k, s.to_vec(), t.elapsed().as_secs_f64()));
                        }
                    },
                );
                match run {
                    Err(e) => {
                        for &k in &counts {
                            rows.push(failed(g, k, e.clone()));
                        }
                    }
                    Ok(res) => {
                        rows[0].row.energy = res.steps[0].energy;
                        for (k, s, secs) in snaps {
                            let mut st = lloyd_row(g, k, &s, domain, secs, &res.steps, density);
                            if given.is_some() {
                                st.row.note = note.clone();
                            }
                            rows.push(st);
                        }
                    }
                }
                out.insert(lk.clone(), rows);
            }
            out
        })
        .collect();

    // Rows for every generator at every point.
    let mut rows = Vec::new();
    for (gi, g) in generators.iter().enumerate() {
        let gaxes = sweep.axes_of(g.name());
        for (i, v) in points.iter().enumerate() {
            let t = task_of[&(gi, key_of(v, &gaxes))];
            for st in &computed[t][&key_of(v, &laxes)] {
                let mut st = st.clone();
                st.row.point = i;
                st.row.swept = v.clone();
                rows.push(st);
            }
        }
    }
    Ok(rows)
}

/// The row of the centroid sites after `k` steps, with the energies after each step.
fn lloyd_row(
    g: Generator,
    k: usize,
    sites: &[Point],
    domain: Rect,
    secs: f64,
    steps: &[LloydStep],
    density: &Density,
) -> StudyTessellation {
    let mut st = match summarise(g, k, sites, domain, secs) {
        Ok(st) => st,
        Err(e) => return failed(g, k, e),
    };
    if let Some(t) = &st.tessellation {
        match energy(t, density) {
            Ok(e) => {
                // Iteration i + 1 measured the energy of the sites after i steps.
                st.row.energy_steps = (1..k).map(|i| steps[i].energy).collect();
                st.row.energy_steps.push(e);
                st.row.energy = e;
            }
            Err(e) => st.row.error = Some(e),
        }
    }
    st
}

/// [`study_config`] with the default parameters of every generator, and the centroid sites of
/// `centroidal_steps` Lloyd steps (0: none). Fails with the first row's error, if any.
pub fn study_tessellations(
    image: &GrayView<'_>,
    generators: &[Generator],
    centroidal_steps: usize,
) -> Result<Vec<StudyTessellation>> {
    let mut config = StudyConfig {
        generators: generators.to_vec(),
        ..StudyConfig::default()
    };
    config.params.lloyd.steps = vec![centroidal_steps];
    let rows = study_config(image, &config)?;
    if let Some(e) = rows.iter().find_map(|st| st.row.error.clone()) {
        return Err(e);
    }
    Ok(rows)
}

/// [`study_tessellations`] without the tessellations: for each generator in order, the row of
/// its sites, then (when `centroidal_steps > 0`) the row of its centroid sites (density
/// `max(I, 1)`). The generators run in parallel (rayon). A generator that gives no site yields
/// rows with 0 sites and NaN figures.
pub fn study(
    image: &GrayView<'_>,
    generators: &[Generator],
    centroidal_steps: usize,
) -> Result<Vec<StudyRow>> {
    Ok(study_tessellations(image, generators, centroidal_steps)?
        .into_iter()
        .map(|t| t.row)
        .collect())
}

#[cfg(test)]
pub(crate) mod tests_support {
    /// An empty row, for the tests of other modules.
    pub fn empty(g: super::Generator, k: usize) -> super::StudyRow {
        super::empty_row(g, k)
    }
}
