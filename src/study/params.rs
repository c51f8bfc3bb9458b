//! The study's parameters: one set per generator and one for the Lloyd steps, each parameter
//! with a dotted name (`edge.low`), a documented default and a checked range.
//!
//! [`PARAMS`] lists them all; [`StudyParams::set`] parses a value given as text (the CLI's
//! `--set edge.low=30`, a study file, C's `vq_study_params_set`), rejecting unknown names with
//! the list of valid ones and bad values with the expected kind. The same table writes the
//! documented default study file ([`crate::study::StudyConfig::default_toml`]) and the
//! parameter table of the README, so names, defaults and docs are never copied by hand.

use crate::error::{Error, Result};
use crate::sites::histogram::SiteCap;
use crate::sites::{CannyParams, GfttParams, SiftParams};

/// Parameters of the `harris` generator: 3x3 maxima of `cornerHarris(block_size, aperture_size,
/// k)` above `quality_level` times the largest response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HarrisParams {
    /// Size of the averaging block.
    pub block_size: usize,
    /// Sobel aperture (3, 5 or 7).
    pub aperture_size: usize,
    /// Harris free parameter.
    pub k: f64,
    /// Maxima weaker than `quality_level * max response` are dropped.
    pub quality_level: f64,
}

impl Default for HarrisParams {
    fn default() -> Self {
        HarrisParams {
            block_size: 2,
            aperture_size: 3,
            k: 0.04,
            quality_level: 0.01,
        }
    }
}

/// Parameters of the `edge` generator: the Canny edge pixels, at most `max_sites` of them
/// spread evenly over the image ([`crate::sites::histogram::spread_evenly`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeParams {
    /// The edge detector (OpenCV's `Canny` parameters).
    pub canny: CannyParams,
    /// At most this many sites (0: every edge pixel).
    pub max_sites: usize,
}

impl Default for EdgeParams {
    fn default() -> Self {
        EdgeParams {
            canny: CannyParams::default(),
            max_sites: 4000,
        }
    }
}

/// Parameters of the `dominant` generator: the pixels at the displaced modal intensity `M - a`
/// (`M + a` when `a > M`: see [`crate::sites::histogram`]), capped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DominantParams {
    /// The displacement `a`.
    pub a: u32,
    /// The cap on the number of sites.
    pub cap: SiteCap,
}

impl Default for DominantParams {
    fn default() -> Self {
        DominantParams {
            a: 10,
            cap: SiteCap::count(2000),
        }
    }
}

/// Parameters of the `modal` and `extrema` generators: the cap (per group for `extrema`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HistogramParams {
    /// The cap on the number of sites.
    pub cap: SiteCap,
}

impl Default for HistogramParams {
    fn default() -> Self {
        HistogramParams {
            cap: SiteCap::count(2000),
        }
    }
}

/// Parameters of the `random` generator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RandomParams {
    /// Number of uniform random sites.
    pub count: usize,
    /// Seed (SplitMix64: the same sites on every platform).
    pub seed: u64,
}

impl Default for RandomParams {
    fn default() -> Self {
        RandomParams {
            count: 500,
            seed: 1,
        }
    }
}

/// Parameters of the `grid` and `hex` generators: the lattice spacing is chosen to give about
/// `count` sites in the image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LatticeParams {
    /// Target number of sites.
    pub count: usize,
}

impl Default for LatticeParams {
    fn default() -> Self {
        LatticeParams { count: 500 }
    }
}

/// Parameters of the `poisson` generator: Poisson-disk sites with the radius that gives
/// roughly `count` sites (`sqrt(0.7 * area / count)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PoissonParams {
    /// Target number of sites.
    pub count: usize,
    /// Candidates tried around each site (Bridson's `k`).
    pub attempts: usize,
    /// Seed.
    pub seed: u64,
}

impl Default for PoissonParams {
    fn default() -> Self {
        PoissonParams {
            count: 500,
            attempts: 30,
            seed: 1,
        }
    }
}

/// The density of the Lloyd steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DensityKind {
    /// `rho = max(I, floor)`: bright pixels weigh most (the paper's choice).
    #[default]
    Intensity,
    /// `rho = max(255 - I, floor)`: dark pixels weigh most.
    Inverted,
    /// `rho = 1`.
    Uniform,
}

impl DensityKind {
    /// Every kind, in the order of [`DensityKind::name`]'s names.
    pub const ALL: [DensityKind; 3] = [
        DensityKind::Intensity,
        DensityKind::Inverted,
        DensityKind::Uniform,
    ];
    const NAMES: [&'static str; 3] = ["intensity", "inverted", "uniform"];

    /// `intensity`, `inverted` or `uniform`.
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
}

/// Parameters of the centroid sites (Lloyd steps).
#[derive(Debug, Clone, PartialEq)]
pub struct LloydParams {
    /// The Lloyd counts: besides the generator's own sites (0 steps), one row per count here
    /// (0 entries are ignored). Computed in one run of the largest count.
    pub steps: Vec<usize>,
    /// The density.
    pub density: DensityKind,
    /// The smallest density value (`rho = max(.., floor)`).
    pub floor: f64,
}

impl Default for LloydParams {
    fn default() -> Self {
        LloydParams {
            steps: vec![1],
            density: DensityKind::Intensity,
            floor: 1.0,
        }
    }
}

impl LloydParams {
    /// The Lloyd counts of the rows, increasing, without 0 and repeats.
    pub fn counts(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self.steps.iter().copied().filter(|&k| k > 0).collect();
        v.sort_unstable();
        v.dedup();
        v
    }
}

/// Every parameter of the study. `Default` is the documented default of each (OpenCV's for the
/// detectors), as [`PARAMS`] lists them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StudyParams {
    /// `corner`: `goodFeaturesToTrack`.
    pub corner: GfttParams,
    /// `harris`: Harris response maxima.
    pub harris: HarrisParams,
    /// `edge`: Canny edge pixels.
    pub edge: EdgeParams,
    /// `keypoint`: DoG keypoints as OpenCV's SIFT.
    pub keypoint: SiftParams,
    /// `dominant`: displaced-modal pixels.
    pub dominant: DominantParams,
    /// `modal`: modal pixels.
    pub modal: HistogramParams,
    /// `extrema`: minimum and maximum pixels.
    pub extrema: HistogramParams,
    /// `random`: uniform random sites.
    pub random: RandomParams,
    /// `grid`: square lattice.
    pub grid: LatticeParams,
    /// `hex`: hexagonal lattice.
    pub hex: LatticeParams,
    /// `poisson`: Poisson-disk sites.
    pub poisson: PoissonParams,
    /// The Lloyd steps of the centroid sites.
    pub lloyd: LloydParams,
}

/// A parameter value.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    /// `true` or `false`.
    Bool(bool),
    /// A non-negative integer.
    Uint(u64),
    /// A finite number.
    Float(f64),
    /// One of a set of names.
    Choice(&'static str),
    /// A list of non-negative integers.
    UintList(Vec<u64>),
}

impl std::fmt::Display for ParamValue {
    /// The text form `--set` reads back: `true`, `5`, `0.04` (shortest round trip), `intensity`,
    /// `0,1,3`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ParamValue::Bool(b) => write!(f, "{b}"),
            ParamValue::Uint(u) => write!(f, "{u}"),
            ParamValue::Float(x) => write!(f, "{x}"),
            ParamValue::Choice(s) => f.write_str(s),
            ParamValue::UintList(v) => {
                let s: Vec<String> = v.iter().map(|x| x.to_string()).collect();
                f.write_str(&s.join(","))
            }
        }
    }
}

impl ParamValue {
    /// The value as a TOML value: floats always with a decimal point or an exponent, choices
    /// quoted, lists in brackets.
    pub fn to_toml(&self) -> String {
        match self {
            ParamValue::Float(x) => format!("{x:?}"),
            ParamValue::Choice(s) => format!("\"{s}\""),
            ParamValue::UintList(v) => {
                let s: Vec<String> = v.iter().map(|x| x.to_string()).collect();
                format!("[{}]", s.join(", "))
            }
            v => v.to_string(),
        }
    }

    /// The value as JSON.
    pub fn to_json(&self) -> serde_json::Value {
        match self {
            ParamValue::Bool(b) => (*b).into(),
            ParamValue::Uint(u) => (*u).into(),
            ParamValue::Float(x) => (*x).into(),
            ParamValue::Choice(s) => (*s).into(),
            ParamValue::UintList(v) => v.clone().into(),
        }
    }
}

/// What values a parameter takes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamKind {
    /// `true` or `false` (also `1`/`0`, `yes`/`no`, `on`/`off`).
    Bool,
    /// An integer in `min..=max`.
    Uint {
        /// Smallest value.
        min: u64,
        /// Largest value.
        max: u64,
    },
    /// One of these integers.
    UintOneOf(&'static [u64]),
    /// A finite number `>= min` (`> min` when `open_min`) and `<= max`.
    Float {
        /// Lower bound.
        min: f64,
        /// Whether `min` itself is excluded.
        open_min: bool,
        /// Upper bound.
        max: f64,
    },
    /// One of these names.
    Choice(&'static [&'static str]),
    /// A comma-separated list of integers in `0..=max`.
    UintList {
        /// Largest element.
        max: u64,
    },
}

impl std::fmt::Display for ParamKind {
    /// What the kind accepts, in words ("an integer from 1 to 255", ...).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            ParamKind::Bool => f.write_str("true or false"),
            ParamKind::Uint { min, max } if max == u64::MAX => write!(f, "an integer >= {min}"),
            ParamKind::Uint { min, max } => write!(f, "an integer from {min} to {max}"),
            ParamKind::UintOneOf(v) => {
                let s: Vec<String> = v.iter().map(|x| x.to_string()).collect();
                write!(f, "one of {}", s.join(", "))
            }
            ParamKind::Float { min, open_min, max } => {
                let op = if open_min { ">" } else { ">=" };
                match (min.is_finite(), max.is_finite()) {
                    (true, true) => write!(f, "a number {op} {min} and <= {max}"),
                    (true, false) => write!(f, "a number {op} {min}"),
                    _ => f.write_str("a finite number"),
                }
            }
            ParamKind::Choice(v) => write!(f, "one of {}", v.join(", ")),
            ParamKind::UintList { max } => {
                write!(f, "a comma-separated list of integers from 0 to {max}")
            }
        }
    }
}

impl ParamKind {
    /// Parses and checks `text` (surrounding white space ignored).
    pub fn parse(&self, text: &str) -> std::result::Result<ParamValue, String> {
        let t = text.trim();
        let uint = |s: &str| -> std::result::Result<u64, String> {
            s.trim()
                .parse::<u64>()
                .map_err(|_| format!("`{}` is not a non-negative integer", s.trim()))
        };
        match *self {
            ParamKind::Bool => match t.to_ascii_lowercase().as_str() {
                "true" | "1" | "yes" | "on" => Ok(ParamValue::Bool(true)),
                "false" | "0" | "no" | "off" => Ok(ParamValue::Bool(false)),
                _ => Err(format!("`{t}` is not true or false")),
            },
            ParamKind::Uint { min, max } => {
                let v = uint(t)?;
                if v < min || v > max {
                    return Err(format!("{v} is out of range"));
                }
                Ok(ParamValue::Uint(v))
            }
            ParamKind::UintOneOf(allowed) => {
                let v = uint(t)?;
                if !allowed.contains(&v) {
                    return Err(format!("{v} is not allowed"));
                }
                Ok(ParamValue::Uint(v))
            }
            ParamKind::Float { min, open_min, max } => {
                let v: f64 = t.parse().map_err(|_| format!("`{t}` is not a number"))?;
                if !v.is_finite() {
                    return Err(format!("{t} is not finite"));
                }
                let low = if open_min { v <= min } else { v < min };
                if low || v > max {
                    return Err(format!("{v} is out of range"));
                }
                Ok(ParamValue::Float(v + 0.0))
            }
            ParamKind::Choice(names) => {
                let l = t.to_ascii_lowercase();
                names
                    .iter()
                    .find(|n| **n == l)
                    .map(|n| ParamValue::Choice(n))
                    .ok_or_else(|| format!("`{t}` is not a valid choice"))
            }
            ParamKind::UintList { max } => {
                let t = t.trim_start_matches('[').trim_end_matches(']');
                if t.trim().is_empty() {
                    return Ok(ParamValue::UintList(Vec::new()));
                }
                let v = t
                    .split(',')
                    .map(|s| {
                        let v = uint(s)?;
                        if v > max {
                            return Err(format!("{v} is out of range"));
                        }
                        Ok(v)
                    })
                    .collect::<std::result::Result<Vec<u64>, String>>()?;
                Ok(ParamValue::UintList(v))
            }
        }
    }
}

/// One parameter of [`PARAMS`].
#[derive(Clone, Copy)]
pub struct ParamKey {
    /// Dotted name: `<generator or lloyd>.<parameter>`.
    pub name: &'static str,
    /// What values it takes.
    pub kind: ParamKind,
    /// One-line documentation.
    pub doc: &'static str,
    get: fn(&StudyParams) -> ParamValue,
    set: fn(&mut StudyParams, &ParamValue) -> bool,
}

impl std::fmt::Debug for ParamKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ParamKey")
            .field("name", &self.name)
            .field("kind", &self.kind)
            .finish()
    }
}

impl PartialEq for ParamKey {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
    }
}

impl ParamKey {
    /// The section: the generator name (`edge`) or `lloyd`.
    pub fn section(&self) -> &'static str {
        self.name.split_once('.').map_or(self.name, |(s, _)| s)
    }

    /// The name within the section (`low`).
    pub fn field(&self) -> &'static str {
        self.name.split_once('.').map_or(self.name, |(_, f)| f)
    }

    /// The value in `params`.
    pub fn get(&self, params: &StudyParams) -> ParamValue {
        (self.get)(params)
    }

    /// The default value.
    pub fn default_value(&self) -> ParamValue {
        self.get(&StudyParams::default())
    }

    /// Parses `text` for this parameter; the error names the parameter, the value and what
    /// is expected.
    pub fn parse(&self, text: &str) -> Result<ParamValue> {
        self.kind.parse(text).map_err(|e| {
            Error::invalid(format!(
                "{}: {e} (expected {}: {})",
                self.name, self.kind, self.doc
            ))
        })
    }

    /// Sets the value in `params` (checked against the kind first).
    pub fn set(&self, params: &mut StudyParams, value: &ParamValue) -> Result<()> {
        // Values that did not come from `parse` are checked by their text form.
        let checked = self.parse(&value.to_string())?;
        if (self.set)(params, &checked) {
            Ok(())
        } else {
            Err(Error::internal(format!(
                "{}: the value {value} does not fit its field",
                self.name
            )))
        }
    }
}

/// Conversion of a parameter field to and from [`ParamValue`].
trait Field: Sized {
    fn value(&self) -> ParamValue;
    fn from(v: &ParamValue) -> Option<Self>;
}

impl Field for usize {
    fn value(&self) -> ParamValue {
        ParamValue::Uint(*self as u64)
    }
    fn from(v: &ParamValue) -> Option<Self> {
        match v {
            ParamValue::Uint(u) => usize::try_from(*u).ok(),
            _ => None,
        }
    }
}

impl Field for u32 {
    fn value(&self) -> ParamValue {
        ParamValue::Uint(*self as u64)
    }
    fn from(v: &ParamValue) -> Option<Self> {
        match v {
            ParamValue::Uint(u) => u32::try_from(*u).ok(),
            _ => None,
        }
    }
}

impl Field for u64 {
    fn value(&self) -> ParamValue {
        ParamValue::Uint(*self)
    }
    fn from(v: &ParamValue) -> Option<Self> {
        match v {
            ParamValue::Uint(u) => Some(*u),
            _ => None,
        }
    }
}

impl Field for f64 {
    fn value(&self) -> ParamValue {
        ParamValue::Float(*self)
    }
    fn from(v: &ParamValue) -> Option<Self> {
        match v {
            ParamValue::Float(x) => Some(*x),
            _ => None,
        }
    }
}

impl Field for bool {
    fn value(&self) -> ParamValue {
        ParamValue::Bool(*self)
    }
    fn from(v: &ParamValue) -> Option<Self> {
        match v {
            ParamValue::Bool(b) => Some(*b),
            _ => None,
        }
    }
}

impl Field for DensityKind {
    fn value(&self) -> ParamValue {
        ParamValue::Choice(self.name())
    }
    fn from(v: &ParamValue) -> Option<Self> {
        match v {
            ParamValue::Choice(s) => DensityKind::ALL.into_iter().find(|d| d.name() == *s),
            _ => None,
        }
    }
}

impl Field for Vec<usize> {
    fn value(&self) -> ParamValue {
        ParamValue::UintList(self.iter().map(|&k| k as u64).collect())
    }
    fn from(v: &ParamValue) -> Option<Self> {
        match v {
            ParamValue::UintList(l) => l.iter().map(|&k| usize::try_from(k).ok()).collect(),
            _ => None,
        }
    }
}

macro_rules! param_keys {
    ($( $name:literal => $($field:ident).+ : $kind:expr, $doc:literal; )*) => {
        /// Every parameter of the study, grouped by section in the order of the study file.
        pub static PARAMS: &[ParamKey] = &[$(
            ParamKey {
                name: $name,
                kind: $kind,
                doc: $doc,
                get: |p| Field::value(&p $(.$field)+),
                set: |p, v| match Field::from(v) {
                    Some(x) => {
                        p $(.$field)+ = x;
                        true
                    }
                    None => false,
                },
            },
        )*];
    };
}

const ANY: ParamKind = ParamKind::Float {
    min: f64::NEG_INFINITY,
    open_min: false,
    max: f64::INFINITY,
};
const NON_NEGATIVE: ParamKind = ParamKind::Float {
    min: 0.0,
    open_min: false,
    max: f64::INFINITY,
};
const POSITIVE: ParamKind = ParamKind::Float {
    min: 0.0,
    open_min: true,
    max: f64::INFINITY,
};
/// Counts of sites: at most 10^8 (a study row's tessellation must fit in memory).
const COUNT: ParamKind = ParamKind::Uint {
    min: 0,
    max: 100_000_000,
};
const POSITIVE_COUNT: ParamKind = ParamKind::Uint {
    min: 1,
    max: 100_000_000,
};
/// Seeds: TOML integers are 64-bit signed, so at most `i64::MAX`.
const SEED: ParamKind = ParamKind::Uint {
    min: 0,
    max: i64::MAX as u64,
};
const APERTURE: ParamKind = ParamKind::UintOneOf(&[3, 5, 7]);
const BLOCK: ParamKind = ParamKind::Uint { min: 1, max: 255 };
const QUALITY_LEVEL: ParamKind = ParamKind::Float {
    min: 0.0,
    open_min: true,
    max: 1.0,
};

param_keys! {
    "corner.max_corners" => corner.max_corners: COUNT,
        "at most this many corners, the strongest (0: no limit)";
    "corner.quality_level" => corner.quality_level: QUALITY_LEVEL,
        "corners weaker than quality_level x the strongest response are dropped";
    "corner.min_distance" => corner.min_distance: NON_NEGATIVE,
        "minimum distance between corners, in pixels";
    "corner.block_size" => corner.block_size: BLOCK,
        "size of the averaging block of the corner response";
    "corner.gradient_size" => corner.gradient_size: APERTURE,
        "Sobel aperture of the derivatives";
    "corner.use_harris" => corner.use_harris: ParamKind::Bool,
        "rank by the Harris response instead of the minimum eigenvalue";
    "corner.k" => corner.k: ANY,
        "Harris free parameter (with use_harris)";
    "harris.block_size" => harris.block_size: BLOCK,
        "size of the averaging block of cornerHarris";
    "harris.aperture_size" => harris.aperture_size: APERTURE,
        "Sobel aperture of cornerHarris";
    "harris.k" => harris.k: ANY,
        "Harris free parameter";
    "harris.quality_level" => harris.quality_level: QUALITY_LEVEL,
        "3x3 maxima weaker than quality_level x the largest response are dropped";
    "edge.low" => edge.canny.low: NON_NEGATIVE,
        "first Canny hysteresis threshold (the smaller of the two links edges)";
    "edge.high" => edge.canny.high: NON_NEGATIVE,
        "second Canny hysteresis threshold (the larger starts edges)";
    "edge.aperture_size" => edge.canny.aperture_size: APERTURE,
        "Sobel aperture of Canny";
    "edge.l2_gradient" => edge.canny.l2_gradient: ParamKind::Bool,
        "L2 gradient magnitude instead of L1";
    "edge.max_sites" => edge.max_sites: COUNT,
        "at most this many edge pixels, spread evenly over the image along a Hilbert curve (0: all)";
    "keypoint.n_features" => keypoint.n_features: COUNT,
        "keep the n_features strongest keypoints (0: all)";
    "keypoint.n_octave_layers" => keypoint.n_octave_layers: ParamKind::Uint { min: 1, max: 32 },
        "DoG layers per octave";
    "keypoint.contrast_threshold" => keypoint.contrast_threshold: NON_NEGATIVE,
        "contrast threshold (divided by n_octave_layers, as OpenCV)";
    "keypoint.edge_threshold" => keypoint.edge_threshold: POSITIVE,
        "edge threshold r of the principal-curvature ratio test";
    "keypoint.sigma" => keypoint.sigma: ParamKind::Float { min: 0.0, open_min: true, max: 32.0 },
        "blur of the octave base";
    "keypoint.upsample" => keypoint.upsample: ParamKind::Bool,
        "upsample the image 2x first (OpenCV's first octave -1)";
    "dominant.a" => dominant.a: ParamKind::Uint { min: 0, max: 255 },
        "displacement a: sites at intensity M - a, or M + a when M - a < 0 (M: modal intensity)";
    "dominant.max_sites" => dominant.cap.max_count: COUNT,
        "at most this many sites, spread evenly over the image along a Hilbert curve (0: all)";
    "dominant.min_spacing" => dominant.cap.min_spacing: NON_NEGATIVE,
        "minimum distance between sites in pixels, greedy in raster order, before max_sites (0: none)";
    "modal.max_sites" => modal.cap.max_count: COUNT,
        "at most this many sites, spread evenly over the image along a Hilbert curve (0: all)";
    "modal.min_spacing" => modal.cap.min_spacing: NON_NEGATIVE,
        "minimum distance between sites in pixels, greedy in raster order, before max_sites (0: none)";
    "extrema.max_sites" => extrema.cap.max_count: COUNT,
        "at most this many sites at the minimum, and as many at the maximum, spread evenly (0: all)";
    "extrema.min_spacing" => extrema.cap.min_spacing: NON_NEGATIVE,
        "minimum distance between sites of a group in pixels, before max_sites (0: none)";
    "random.count" => random.count: COUNT,
        "number of uniform random sites";
    "random.seed" => random.seed: SEED,
        "seed of the random sites (SplitMix64, the same on every platform)";
    "grid.count" => grid.count: POSITIVE_COUNT,
        "about this many sites: square lattice of spacing sqrt(area / count)";
    "hex.count" => hex.count: POSITIVE_COUNT,
        "about this many sites: hexagonal lattice of spacing sqrt(2 area / (sqrt(3) count))";
    "poisson.count" => poisson.count: POSITIVE_COUNT,
        "roughly this many sites: Poisson-disk radius sqrt(0.7 area / count)";
    "poisson.attempts" => poisson.attempts: ParamKind::Uint { min: 1, max: 10_000 },
        "candidates tried around each site";
    "poisson.seed" => poisson.seed: SEED,
        "seed of the Poisson-disk sampling";
    "lloyd.steps" => lloyd.steps: ParamKind::UintList { max: 10_000 },
        "Lloyd step counts of the centroid-site rows, computed in one run of the largest (0 or empty: none)";
    "lloyd.density" => lloyd.density: ParamKind::Choice(&["intensity", "inverted", "uniform"]),
        "density of the Lloyd steps: intensity max(I, floor), inverted max(255 - I, floor), or uniform";
    "lloyd.floor" => lloyd.floor: NON_NEGATIVE,
        "smallest density value";
}

/// The parameter called `name` (exact, lower case), or an error listing the valid names (those
/// of the same section when the section exists, else all).
pub fn param(name: &str) -> Result<&'static ParamKey> {
    let n = name.trim();
    if let Some(k) = PARAMS.iter().find(|k| k.name == n) {
        return Ok(k);
    }
    let section = n.split_once('.').map_or(n, |(s, _)| s);
    let same: Vec<&str> = PARAMS
        .iter()
        .filter(|k| k.section() == section)
        .map(|k| k.name)
        .collect();
    let list: Vec<&str> = if same.is_empty() {
        PARAMS.iter().map(|k| k.name).collect()
    } else {
        same
    };
    Err(Error::invalid(format!(
        "unknown parameter `{n}` (valid: {})",
        list.join(", ")
    )))
}

/// The sections of [`PARAMS`] in order (`corner`, ..., `lloyd`).
pub fn sections() -> Vec<&'static str> {
    let mut v: Vec<&'static str> = Vec::new();
    for k in PARAMS {
        if v.last() != Some(&k.section()) {
            v.push(k.section());
        }
    }
    v
}

impl StudyParams {
    /// Sets `name` (a dotted name of [`PARAMS`]) from its text form.
    ///
    /// Errors (`InvalidArgument`): an unknown name (the message lists the valid ones), a value
    /// of the wrong kind or out of range (the message says what is expected).
    pub fn set(&mut self, name: &str, value: &str) -> Result<()> {
        let k = param(name)?;
        let v = k.parse(value)?;
        k.set(self, &v)
    }

    /// Parses `name=value` (the CLI's `--set`) and sets it.
    pub fn set_assignment(&mut self, assignment: &str) -> Result<()> {
        let (n, v) = split_assignment(assignment)?;
        self.set(n, v)
    }

    /// Checks every parameter against its range (for parameters built field by field, as the C
    /// API does); the error names the first bad one.
    pub fn validate(&self) -> Result<()> {
        for k in PARAMS {
            k.parse(&k.get(self).to_string())?;
        }
        Ok(())
    }

    /// The value of `name`.
    pub fn get(&self, name: &str) -> Result<ParamValue> {
        Ok(param(name)?.get(self))
    }

    /// Every `(name, value)` of a section (`corner`, ..., `lloyd`).
    pub fn section(&self, section: &str) -> Vec<(&'static str, ParamValue)> {
        PARAMS
            .iter()
            .filter(|k| k.section() == section)
            .map(|k| (k.name, k.get(self)))
            .collect()
    }
}

/// Splits `name=value`.
pub fn split_assignment(s: &str) -> Result<(&str, &str)> {
    s.split_once('=')
        .map(|(n, v)| (n.trim(), v.trim()))
        .ok_or_else(|| Error::invalid(format!("expected NAME=VALUE, got `{s}`")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_sectioned_and_read_back_their_defaults() {
        let mut names: Vec<&str> = PARAMS.iter().map(|k| k.name).collect();
        names.sort_unstable();
        let n = names.len();
        names.dedup();
        assert_eq!(names.len(), n, "duplicate parameter names");
        let sections = sections();
        assert_eq!(
            sections,
            [
                "corner", "harris", "edge", "keypoint", "dominant", "modal", "extrema", "random",
                "grid", "hex", "poisson", "lloyd"
            ]
        );
        // Each section appears in one piece.
        assert_eq!(
            sections.len(),
            PARAMS
                .windows(2)
                .filter(|w| w[0].section() != w[1].section())
                .count()
                + 1
        );
        let d = StudyParams::default();
        for k in PARAMS {
            // The default's text form parses back to itself, and setting it changes nothing.
            let v = k.get(&d);
            assert_eq!(k.parse(&v.to_string()).unwrap(), v, "{}", k.name);
            let mut p = d.clone();
            p.set(k.name, &v.to_string()).unwrap();
            assert_eq!(p, d, "{}", k.name);
            assert!(!k.doc.is_empty());
        }
    }

    #[test]
    fn defaults_are_the_documented_ones() {
        let d = StudyParams::default();
        assert_eq!(d.corner, GfttParams::default());
        assert_eq!(d.keypoint, SiftParams::default());
        assert_eq!((d.edge.canny.low, d.edge.canny.high), (50.0, 150.0));
        assert_eq!(d.edge.max_sites, 4000);
        assert_eq!(d.dominant.a, 10);
        assert_eq!(d.dominant.cap.max_count, 2000);
        assert_eq!(d.lloyd.steps, vec![1]);
        assert_eq!(
            d.get("lloyd.density").unwrap(),
            ParamValue::Choice("intensity")
        );
    }

    #[test]
    fn every_field_is_set_by_its_name() {
        let mut p = StudyParams::default();
        p.set("edge.low", "30").unwrap();
        p.set("edge.max_sites", " 2000 ").unwrap();
        p.set("dominant.a", "20").unwrap();
        p.set("corner.use_harris", "yes").unwrap();
        p.set("lloyd.steps", "0,1,3,10").unwrap();
        p.set("lloyd.density", "Uniform").unwrap();
        p.set("random.seed", "9223372036854775807").unwrap();
        p.set_assignment("keypoint.sigma=2.5").unwrap();
        assert_eq!(p.edge.canny.low, 30.0);
        assert_eq!(p.edge.max_sites, 2000);
        assert_eq!(p.dominant.a, 20);
        assert!(p.corner.use_harris);
        assert_eq!(p.lloyd.steps, vec![0, 1, 3, 10]);
        assert_eq!(p.lloyd.counts(), vec![1, 3, 10]);
        assert_eq!(p.lloyd.density, DensityKind::Uniform);
        assert_eq!(p.random.seed, i64::MAX as u64);
        assert!(p.set("random.seed", "9223372036854775808").is_err());
        assert_eq!(p.keypoint.sigma, 2.5);
    }

    #[test]
    fn unknown_names_and_bad_values_are_rejected_with_what_is_valid() {
        let mut p = StudyParams::default();
        let e = p.set("edge.lowest", "3").unwrap_err();
        assert_eq!(e.kind(), crate::error::ErrorKind::InvalidArgument);
        assert!(e.message().contains("edge.low, edge.high"), "{e}");
        assert!(!e.message().contains("corner."), "{e}");
        let e = p.set("nothing", "3").unwrap_err();
        assert!(e.message().contains("corner.max_corners") && e.message().contains("lloyd.floor"));
        // One bad value of every kind.
        for (name, bad, expect) in [
            ("corner.use_harris", "maybe", "true or false"),
            ("corner.max_corners", "-1", "an integer from 0"),
            ("corner.max_corners", "1.5", "not a non-negative integer"),
            ("corner.block_size", "0", "from 1 to 255"),
            ("corner.gradient_size", "4", "one of 3, 5, 7"),
            ("corner.quality_level", "0", "> 0 and <= 1"),
            ("corner.quality_level", "1.5", "out of range"),
            ("edge.low", "nan", "not finite"),
            ("edge.low", "-3", ">= 0"),
            ("edge.high", "abc", "not a number"),
            ("keypoint.sigma", "33", "<= 32"),
            (
                "lloyd.density",
                "bright",
                "one of intensity, inverted, uniform",
            ),
            ("lloyd.steps", "1,x", "not a non-negative integer"),
            ("lloyd.steps", "1,20000", "out of range"),
            ("dominant.a", "256", "from 0 to 255"),
        ] {
            let before = p.clone();
            let e = p.set(name, bad).unwrap_err();
            assert!(e.message().contains(name), "{name}: {e}");
            assert!(e.message().contains(expect), "{name}={bad}: {e}");
            assert_eq!(p, before, "a rejected value changes nothing");
        }
        assert!(p.set_assignment("edge.low").is_err());
        p.validate().unwrap();
        p.edge.canny.aperture_size = 4;
        assert!(p
            .validate()
            .unwrap_err()
            .message()
            .contains("edge.aperture_size"));
        p = StudyParams::default();
        p.keypoint.sigma = f64::NAN;
        assert!(p
            .validate()
            .unwrap_err()
            .message()
            .contains("keypoint.sigma"));
    }
}
