//! A whole study configuration: the generators, every parameter, and the sweep. Read from and
//! written to a TOML study file (`vq study --config`, `--print-config`, `OUT/config.toml`).
//!
//! The file has a `[study]` table with `generators`, one table per parameter section
//! (`[corner]`, ..., `[lloyd]`) whose keys are the parameters of [`super::params::PARAMS`], and
//! a `[sweep]` table whose keys are dotted parameter names with lists of values:
//!
//! ```toml
//! [study]
//! generators = ["corner", "edge"]
//!
//! [edge]
//! low = 30.0
//!
//! [sweep]
//! corner.min_distance = [1.0, 5.0, 10.0]
//! ```
//!
//! Keys left out keep their defaults; unknown sections, unknown keys and bad values are errors
//! that name them.

use super::generator::{parse_generators, Generator};
use super::params::{param, sections, ParamValue, StudyParams, PARAMS};
use super::sweep::Sweep;
use crate::error::{Error, Result};
use std::fmt::Write as _;

/// The generators, the parameters and the sweep of a study.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyConfig {
    /// The generators, in order.
    pub generators: Vec<Generator>,
    /// The parameters (the base of the sweep).
    pub params: StudyParams,
    /// The parameter grid (empty: one point).
    pub sweep: Sweep,
}

impl Default for StudyConfig {
    /// The paper's four generators, every default parameter, no sweep.
    fn default() -> Self {
        StudyConfig {
            generators: Generator::PAPER.to_vec(),
            params: StudyParams::default(),
            sweep: Sweep::default(),
        }
    }
}

/// The text form of a TOML value, as `--set` takes it.
fn toml_text(name: &str, v: &toml::Value) -> Result<String> {
    Ok(match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(f) => format!("{f:?}"),
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::Array(a) => {
            let parts = a
                .iter()
                .map(|x| match x {
                    toml::Value::Array(_) | toml::Value::Table(_) => Err(Error::invalid(format!(
                        "{name}: nested lists and tables are not values"
                    ))),
                    x => toml_text(name, x),
                })
                .collect::<Result<Vec<_>>>()?;
            parts.join(",")
        }
        _ => {
            return Err(Error::invalid(format!(
                "{name}: expected a number, a boolean, a string or a list"
            )))
        }
    })
}

/// Flattens nested tables into dotted names (`corner.min_distance`).
fn flatten(prefix: &str, t: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in t {
        let name = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(sub) => flatten(&name, sub, out),
            v => out.push((name, v.clone())),
        }
    }
}

impl StudyConfig {
    /// Parses a study file. `source` names it in the errors.
    pub fn from_toml(text: &str, source: &str) -> Result<Self> {
        let table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| Error::invalid(format!("{source}: {e}")))?;
        let mut c = StudyConfig::default();
        let secs = sections();
        let err = |e: Error| Error::new(e.kind(), format!("{source}: {}", e.message()));
        for (section, value) in &table {
            let toml::Value::Table(t) = value else {
                return Err(Error::invalid(format!(
                    "{source}: `{section}` must be a table ([{section}])"
                )));
            };
            match section.as_str() {
                "study" => {
                    for (k, v) in t {
                        match (k.as_str(), v) {
                            ("generators", toml::Value::Array(a)) => {
                                let names = a
                                    .iter()
                                    .map(|x| x.as_str().map(str::to_string))
                                    .collect::<Option<Vec<_>>>()
                                    .ok_or_else(|| {
                                        Error::invalid(format!(
                                            "{source}: study.generators must be a list of names"
                                        ))
                                    })?;
                                c.generators = parse_generators(&names).map_err(err)?;
                            }
                            ("generators", _) => {
                                return Err(Error::invalid(format!(
                                    "{source}: study.generators must be a list of names"
                                )))
                            }
                            (k, _) => {
                                return Err(Error::invalid(format!(
                                    "{source}: unknown key study.{k} (valid: study.generators)"
                                )))
                            }
                        }
                    }
                }
                "sweep" => {
                    let mut flat = Vec::new();
                    flatten("", t, &mut flat);
                    for (name, v) in flat {
                        if !matches!(v, toml::Value::Array(_)) {
                            return Err(Error::invalid(format!(
                                "{source}: sweep.{name} must be a list of values"
                            )));
                        }
                        let text = toml_text(&name, &v).map_err(err)?;
                        c.sweep.add(&name, &text).map_err(err)?;
                    }
                }
                s if secs.contains(&s) => {
                    for (k, v) in t {
                        let name = format!("{s}.{k}");
                        let key = param(&name).map_err(err)?;
                        let text = toml_text(&name, v).map_err(err)?;
                        let value = key.parse(&text).map_err(err)?;
                        key.set(&mut c.params, &value).map_err(err)?;
                    }
                }
                s => {
                    return Err(Error::invalid(format!(
                        "{source}: unknown section [{s}] (valid: study, {}, sweep)",
                        secs.join(", ")
                    )))
                }
            }
        }
        Ok(c)
    }

    /// Reads a study file.
    pub fn load(path: &std::path::Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            Error::new(
                crate::error::ErrorKind::Io,
                format!("{}: {e}", path.display()),
            )
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// The configuration as a study file: every parameter with its value, its documentation
    /// and its default, then the sweep. [`StudyConfig::from_toml`] reads it back to `self`.
    pub fn to_toml(&self) -> String {
        let mut s = String::new();
        s.push_str(
            "# vq study configuration: the generators, every parameter of every generator and of\n\
             # the Lloyd steps, and the sweep. `vq study --config FILE` reads it; keys left out\n\
             # keep their defaults. Each parameter: what it does, what it accepts, its default.\n\n",
        );
        let gens: Vec<String> = self
            .generators
            .iter()
            .map(|g| format!("\"{}\"", g.name()))
            .collect();
        let all: Vec<&str> = Generator::ALL.iter().map(|g| g.name()).collect();
        writeln!(
            s,
            "[study]\n# The generators, in order (any of {}).\ngenerators = [{}]",
            all.join(", "),
            gens.join(", ")
        )
        .unwrap();
        let mut section = "";
        for k in PARAMS {
            if k.section() != section {
                section = k.section();
                writeln!(s, "\n[{section}]\n# {}.", section_doc(section)).unwrap();
            }
            writeln!(
                s,
                "# {}.\n# {}; default {}.\n{} = {}",
                capitalise(k.doc),
                capitalise(&k.kind.to_string()),
                k.default_value().to_toml(),
                k.field(),
                k.get(&self.params).to_toml()
            )
            .unwrap();
        }
        s.push_str(
            "\n[sweep]\n# Each key is a parameter with the list of values to run; several keys give \
             the grid\n# of all their combinations (the first key varies slowest), e.g.\n\
             # corner.min_distance = [1.0, 5.0, 10.0]\n",
        );
        for a in &self.sweep.axes {
            let vals: Vec<String> = a.values.iter().map(ParamValue::to_toml).collect();
            writeln!(s, "{} = [{}]", a.key.name, vals.join(", ")).unwrap();
        }
        s
    }

    /// The default study file (`vq study --print-config`).
    pub fn default_toml() -> String {
        Self::default().to_toml()
    }

    /// The configuration as JSON: `generators`, `params` (section -> name -> value) and
    /// `sweep` (dotted name -> values).
    pub fn to_json(&self) -> serde_json::Value {
        let mut params = serde_json::Map::new();
        for sec in sections() {
            let mut m = serde_json::Map::new();
            for (name, v) in self.params.section(sec) {
                m.insert(name[sec.len() + 1..].to_string(), v.to_json());
            }
            params.insert(sec.to_string(), m.into());
        }
        let mut sweep = serde_json::Map::new();
        for a in &self.sweep.axes {
            sweep.insert(
                a.key.name.to_string(),
                a.values.iter().map(ParamValue::to_json).collect(),
            );
        }
        serde_json::json!({
            "generators": self.generators.iter().map(|g| g.name()).collect::<Vec<_>>(),
            "params": params,
            "sweep": sweep,
        })
    }
}

/// What a section's parameters drive.
fn section_doc(section: &str) -> &'static str {
    match section {
        "corner" => "corner: goodFeaturesToTrack corners, OpenCV's parameters and defaults",
        "harris" => "harris: 3x3 maxima of the Harris response",
        "edge" => "edge: Canny edge pixels (OpenCV's Canny), capped",
        "keypoint" => "keypoint: DoG keypoints as OpenCV's SIFT detects them",
        "dominant" => "dominant: pixels at the displaced modal intensity M - a (M + a when M < a)",
        "modal" => "modal: pixels at the modal intensity M",
        "extrema" => "extrema: pixels at the minimum and at the maximum intensity",
        "random" => "random: uniform random sites",
        "grid" => "grid: square lattice",
        "hex" => "hex: hexagonal lattice",
        "poisson" => "poisson: Poisson-disk sites",
        "lloyd" => "lloyd: the centroid sites, Lloyd steps under an image density",
        _ => "parameters",
    }
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().chain(c).collect(),
        None => String::new(),
    }
}

/// The parameter table of the README (Markdown): name, default, accepted values, meaning.
pub fn params_markdown() -> String {
    let mut s = String::from("| parameter | default | accepts | meaning |\n|---|---|---|---|\n");
    for k in PARAMS {
        writeln!(
            s,
            "| `{}` | `{}` | {} | {} |",
            k.name,
            k.default_value(),
            k.kind,
            k.doc.replace('|', "\\|")
        )
        .unwrap();
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_file_reads_back_to_the_default() {
        let text = StudyConfig::default_toml();
        assert_eq!(
            StudyConfig::from_toml(&text, "default").unwrap(),
            StudyConfig::default()
        );
        // Every parameter is in it with its documentation.
        for k in PARAMS {
            assert!(text.contains(&format!("\n{} = ", k.field())), "{}", k.name);
            assert!(text.contains(&k.doc[1..]), "{}", k.name);
        }
    }

    #[test]
    fn a_changed_config_round_trips() {
        let mut c = StudyConfig {
            generators: vec![Generator::Hex, Generator::Corner],
            ..StudyConfig::default()
        };
        c.params.set("edge.low", "31.5").unwrap();
        c.params.set("lloyd.steps", "0,2,5").unwrap();
        c.params.set("lloyd.density", "inverted").unwrap();
        c.params.set("random.seed", "9223372036854775807").unwrap();
        c.params.set("corner.quality_level", "0.1").unwrap();
        c.sweep.add("corner.min_distance", "1,5,10").unwrap();
        c.sweep.add("keypoint.upsample", "true,false").unwrap();
        let back = StudyConfig::from_toml(&c.to_toml(), "x").unwrap();
        assert_eq!(back, c);
        assert_eq!(back.to_toml(), c.to_toml());
    }

    #[test]
    fn partial_files_nested_sweeps_and_errors() {
        let c = StudyConfig::from_toml(
            "[study]\ngenerators = [\"edge\"]\n[edge]\nlow = 30\n[sweep]\n\"corner.k\" = [0.04, 0.06]\n[sweep.edge]\nhigh = [100, 200]\n",
            "f",
        )
        .unwrap();
        assert_eq!(c.generators, vec![Generator::Edge]);
        assert_eq!(c.params.edge.canny.low, 30.0);
        assert_eq!(c.sweep.len(), 4);
        for (text, expect) in [
            ("[edge]\nlowest = 3\n", "edge.low, edge.high"),
            ("[edges]\nlow = 3\n", "unknown section [edges]"),
            ("[edge]\nlow = \"x\"\n", "`x` is not a number"),
            ("[edge]\nlow = -1\n", ">= 0"),
            ("[study]\ngenerators = [\"nope\"]\n", "unknown generator"),
            ("[study]\nthreads = 3\n", "unknown key study.threads"),
            ("[sweep]\n\"edge.low\" = 3\n", "must be a list"),
            ("[edge\n", "f:"),
        ] {
            let e = StudyConfig::from_toml(text, "f").unwrap_err();
            assert!(e.message().contains(expect), "{text}: {e}");
        }
    }

    #[test]
    fn the_markdown_table_lists_every_parameter() {
        let t = params_markdown();
        assert_eq!(t.lines().count(), PARAMS.len() + 2);
        assert!(t.contains("| `edge.low` | `50` |"));
    }
}
