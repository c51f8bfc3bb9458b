//! The paper's question answered over the images of a study: per generator, sweep point and
//! Lloyd count, the mean `q_all` with a 95% confidence interval, how often each generator
//! ranks first and last, how often the paper's ordering holds, and how often the centroid sites
//! raise `q_all`.
//!
//! * The confidence interval is Student's t: `mean +- t(0.975, n - 1) s / sqrt(n)`, `s` the
//!   sample standard deviation over the `n` images with a finite `q_all` (none for `n < 2`).
//! * Ranks compare the generators of one image at one sweep point and Lloyd count (those with a
//!   finite `q_all`, at least two): the highest is first, the lowest last (ties count for each).
//! * The paper's ordering (section 6, Figs. 22 and 23): keypoint sites give the highest `q_all`,
//!   edge sites the lowest, corner and dominant in between, i.e. `q(keypoint) > max(q(corner),
//!   q(dominant))` and `min(q(corner), q(dominant)) > q(edge)`; counted over the images where
//!   all four have a finite `q_all`.
//! * Raised: the images where `q_all` after `k` Lloyd steps exceeds the generator's own.

use super::generator::Generator;
use super::params::ParamValue;
use super::run::StudyRow;
use super::sweep::Sweep;
use statrs::distribution::{ContinuousCDF, StudentsT};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// The figures of one generator at one sweep point and Lloyd count.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupStats {
    /// The generator.
    pub generator: Generator,
    /// The sweep point.
    pub point: usize,
    /// The swept values at that point.
    pub swept: Vec<ParamValue>,
    /// The Lloyd count (0: the generator's own sites).
    pub centroidal_steps: usize,
    /// Images with a finite `q_all`.
    pub images: usize,
    /// Mean `q_all` over them (NaN without any).
    pub mean: f64,
    /// Sample standard deviation (NaN below 2 images).
    pub std_dev: f64,
    /// The 95% confidence interval of the mean (NaN below 2 images).
    pub ci95: (f64, f64),
    /// Images where this generator ranks first.
    pub first: usize,
    /// Images where it ranks last.
    pub last: usize,
    /// Images where it was ranked (at least two generators with a finite `q_all`).
    pub ranked: usize,
    /// Lloyd rows: `(raised, compared)`: the images where `q_all` exceeds the generator's own,
    /// out of those where both are finite.
    pub raised: Option<(usize, usize)>,
}

/// The paper's ordering at one sweep point and Lloyd count.
#[derive(Debug, Clone, PartialEq)]
pub struct OrderingStats {
    /// The sweep point.
    pub point: usize,
    /// The swept values.
    pub swept: Vec<ParamValue>,
    /// The Lloyd count.
    pub centroidal_steps: usize,
    /// Images where the ordering holds.
    pub holds: usize,
    /// Images where all four paper generators have a finite `q_all`.
    pub images: usize,
}

/// The figures across the images of a study ([module docs](self)).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Aggregate {
    /// Per generator, sweep point and Lloyd count, in the order of the rows.
    pub groups: Vec<GroupStats>,
    /// Per sweep point and Lloyd count (empty unless the four paper generators were run).
    pub ordering: Vec<OrderingStats>,
}

/// `t(0.975, df)`.
fn t975(df: usize) -> f64 {
    StudentsT::new(0.0, 1.0, df as f64)
        .map(|t| t.inverse_cdf(0.975))
        .unwrap_or(f64::NAN)
}

type Key = (usize, usize); // (point, centroidal_steps)

impl Aggregate {
    /// The figures of `rows` (of any number of images; rows with an error or no site count as
    /// missing).
    pub fn of(rows: &[StudyRow]) -> Aggregate {
        // q_all per (point, steps) -> image -> generator.
        let mut by: BTreeMap<Key, BTreeMap<&str, BTreeMap<Generator, f64>>> = BTreeMap::new();
        let mut order: Vec<(Generator, usize, usize, Vec<ParamValue>)> = Vec::new();
        for r in rows {
            if !order
                .iter()
                .any(|o| (o.0, o.1, o.2) == (r.generator, r.point, r.centroidal_steps))
            {
                order.push((r.generator, r.point, r.centroidal_steps, r.swept.clone()));
            }
            if r.q_all.is_finite() && r.error.is_none() {
                by.entry((r.point, r.centroidal_steps))
                    .or_default()
                    .entry(r.image.as_str())
                    .or_default()
                    .insert(r.generator, r.q_all);
            }
        }
        let empty = BTreeMap::new();
        let mut groups = Vec::new();
        for (g, point, k, swept) in &order {
            let images = by.get(&(*point, *k)).unwrap_or(&empty);
            let v: Vec<f64> = images.values().filter_map(|m| m.get(g).copied()).collect();
            let n = v.len();
            let mean = if n > 0 {
                v.iter().sum::<f64>() / n as f64
            } else {
                f64::NAN
            };
            let (std_dev, ci95) = if n >= 2 {
                let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
                let sd = var.sqrt();
                let h = t975(n - 1) * sd / (n as f64).sqrt();
                (sd, (mean - h, mean + h))
            } else {
                (f64::NAN, (f64::NAN, f64::NAN))
            };
            let (mut first, mut last, mut ranked) = (0, 0, 0);
            for m in images.values() {
                let Some(&q) = m.get(g) else { continue };
                if m.len() < 2 {
                    continue;
                }
                ranked += 1;
                if m.values().all(|&o| q >= o) {
                    first += 1;
                }
                if m.values().all(|&o| q <= o) {
                    last += 1;
                }
            }
            let raised = (*k > 0).then(|| {
                let plain = by.get(&(*point, 0)).unwrap_or(&empty);
                let mut up = 0;
                let mut of = 0;
                for (img, m) in images {
                    if let (Some(q), Some(q0)) = (m.get(g), plain.get(img).and_then(|p| p.get(g))) {
                        of += 1;
                        if q > q0 {
                            up += 1;
                        }
                    }
                }
                (up, of)
            });
            groups.push(GroupStats {
                generator: *g,
                point: *point,
                swept: swept.clone(),
                centroidal_steps: *k,
                images: n,
                mean,
                std_dev,
                ci95,
                first,
                last,
                ranked,
                raised,
            });
        }
        let has_paper = Generator::PAPER
            .iter()
            .all(|g| order.iter().any(|o| o.0 == *g));
        let mut ordering = Vec::new();
        if has_paper {
            let mut seen: Vec<Key> = Vec::new();
            for (_, point, k, swept) in &order {
                if seen.contains(&(*point, *k)) {
                    continue;
                }
                seen.push((*point, *k));
                let (mut holds, mut n) = (0, 0);
                for m in by.get(&(*point, *k)).unwrap_or(&empty).values() {
                    let q = |g| m.get(&g).copied();
                    let (Some(kp), Some(c), Some(d), Some(e)) = (
                        q(Generator::Keypoint),
                        q(Generator::Corner),
                        q(Generator::Dominant),
                        q(Generator::Edge),
                    ) else {
                        continue;
                    };
                    n += 1;
                    if kp > c.max(d) && c.min(d) > e {
                        holds += 1;
                    }
                }
                ordering.push(OrderingStats {
                    point: *point,
                    swept: swept.clone(),
                    centroidal_steps: *k,
                    holds,
                    images: n,
                });
            }
        }
        Aggregate { groups, ordering }
    }

    /// The figures as a table (the swept values as columns), then the ordering counts.
    pub fn table(&self, sweep: &Sweep) -> String {
        let f = |v: f64| {
            if v.is_finite() {
                format!("{v:.6}")
            } else {
                "-".into()
            }
        };
        let mut s = String::new();
        let swept_head: String = sweep
            .axes
            .iter()
            .map(|a| format!(" {:>12}", a.key.name))
            .collect();
        writeln!(
            s,
            "{:9}{swept_head} {:>5} {:>6} {:>9} {:>21} {:>7} {:>7} {:>8}",
            "generator", "lloyd", "images", "q_all", "95% CI", "first", "last", "raised"
        )
        .unwrap();
        for g in &self.groups {
            let sw: String = g
                .swept
                .iter()
                .map(|v| format!(" {:>12}", v.to_string()))
                .collect();
            let ci = if g.ci95.0.is_finite() {
                format!("[{:.4}, {:.4}]", g.ci95.0, g.ci95.1)
            } else {
                "-".into()
            };
            let raised = g.raised.map_or("".to_string(), |(u, o)| format!("{u}/{o}"));
            writeln!(
                s,
                "{:9}{sw} {:>5} {:>6} {:>9} {:>21} {:>7} {:>7} {:>8}",
                g.generator.name(),
                g.centroidal_steps,
                g.images,
                f(g.mean),
                ci,
                format!("{}/{}", g.first, g.ranked),
                format!("{}/{}", g.last, g.ranked),
                raised
            )
            .unwrap();
        }
        if !self.ordering.is_empty() {
            s.push_str("\nthe paper's ordering, keypoint > corner, dominant > edge, holds on:\n");
            for o in &self.ordering {
                let sw: Vec<String> = sweep
                    .axes
                    .iter()
                    .zip(&o.swept)
                    .map(|(a, v)| format!("{}={v}", a.key.name))
                    .collect();
                let at = if sw.is_empty() {
                    String::new()
                } else {
                    format!(" at {}", sw.join(", "))
                };
                let what = if o.centroidal_steps == 0 {
                    "plain sites".to_string()
                } else {
                    format!("after {} Lloyd step(s)", o.centroidal_steps)
                };
                writeln!(s, "  {what}{at}: {} of {} images", o.holds, o.images).unwrap();
            }
        }
        s
    }

    /// The figures as JSON.
    pub fn to_json(&self, sweep: &Sweep) -> serde_json::Value {
        let swept = |v: &[ParamValue]| -> serde_json::Map<String, serde_json::Value> {
            sweep
                .axes
                .iter()
                .zip(v)
                .map(|(a, v)| (a.key.name.to_string(), v.to_json()))
                .collect()
        };
        let num = |v: f64| -> serde_json::Value {
            if v.is_finite() {
                v.into()
            } else {
                serde_json::Value::Null
            }
        };
        let groups: Vec<serde_json::Value> = self
            .groups
            .iter()
            .map(|g| {
                serde_json::json!({
                    "generator": g.generator.name(),
                    "point": g.point,
                    "swept": swept(&g.swept),
                    "centroidal_steps": g.centroidal_steps,
                    "images": g.images,
                    "mean_q_all": num(g.mean),
                    "std_dev": num(g.std_dev),
                    "ci95": [num(g.ci95.0), num(g.ci95.1)],
                    "first": g.first,
                    "last": g.last,
                    "ranked": g.ranked,
                    "raised": g.raised.map(|(u, o)| serde_json::json!({"raised": u, "of": o})),
                })
            })
            .collect();
        let ordering: Vec<serde_json::Value> = self
            .ordering
            .iter()
            .map(|o| {
                serde_json::json!({
                    "point": o.point,
                    "swept": swept(&o.swept),
                    "centroidal_steps": o.centroidal_steps,
                    "holds": o.holds,
                    "images": o.images,
                })
            })
            .collect();
        serde_json::json!({"groups": groups, "paper_ordering": ordering})
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(image: &str, g: Generator, k: usize, q: f64) -> StudyRow {
        let mut r = super::super::run::tests_support::empty(g, k);
        r.image = image.into();
        r.q_all = q;
        r
    }

    #[test]
    fn t_quantiles_are_the_tabulated_ones() {
        for (df, t) in [
            (1, 12.706),
            (2, 4.303),
            (9, 2.262),
            (29, 2.045),
            (1000, 1.962),
        ] {
            assert!((t975(df) - t).abs() < 1e-3, "{df}: {}", t975(df));
        }
    }

    #[test]
    fn means_intervals_ranks_ordering_and_raises() {
        use Generator::*;
        let mut rows = Vec::new();
        // Image a: the paper's order; image b: edge first; image c: corner missing (error).
        for (img, kp, c, d, e) in [
            ("a", 0.7, 0.6, 0.65, 0.5),
            ("b", 0.6, 0.62, 0.55, 0.7),
            ("c", 0.8, f64::NAN, 0.6, 0.5),
        ] {
            rows.push(row(img, Corner, 0, c));
            rows.push(row(img, Corner, 1, c + 0.05));
            rows.push(row(img, Edge, 0, e));
            rows.push(row(img, Edge, 1, e - 0.01));
            rows.push(row(img, Dominant, 0, d));
            rows.push(row(img, Dominant, 1, d + 0.1));
            rows.push(row(img, Keypoint, 0, kp));
            rows.push(row(img, Keypoint, 1, kp + 0.01));
        }
        let a = Aggregate::of(&rows);
        assert_eq!(a.groups.len(), 8);
        let kp = &a.groups[6];
        assert_eq!((kp.generator, kp.centroidal_steps), (Keypoint, 0));
        assert_eq!(kp.images, 3);
        assert!((kp.mean - 0.7).abs() < 1e-12);
        // s = 0.1, t(0.975, 2) = 4.303: half-width 0.2484.
        assert!((kp.std_dev - 0.1).abs() < 1e-12);
        assert!((kp.ci95.1 - kp.mean - 4.302653 * 0.1 / 3f64.sqrt()).abs() < 1e-5);
        assert_eq!((kp.first, kp.last, kp.ranked), (2, 0, 3));
        let corner = &a.groups[0];
        assert_eq!(corner.images, 2);
        let edge = &a.groups[2];
        assert_eq!((edge.first, edge.last), (1, 2));
        assert_eq!(a.groups[1].raised, Some((2, 2)));
        assert_eq!(a.groups[3].raised, Some((0, 3)));
        assert_eq!(a.groups[0].raised, None);
        assert_eq!(a.ordering.len(), 2);
        assert_eq!((a.ordering[0].holds, a.ordering[0].images), (1, 2));
        let t = a.table(&Sweep::default());
        assert!(
            t.contains("holds on:") && t.contains("1 of 2 images"),
            "{t}"
        );
        let j = a.to_json(&Sweep::default());
        assert_eq!(j["groups"][6]["images"], 3);
        assert_eq!(j["paper_ordering"][0]["holds"], 1);
        // Without the four paper generators there is no ordering.
        let few: Vec<StudyRow> = rows.into_iter().filter(|r| r.generator != Edge).collect();
        assert!(Aggregate::of(&few).ordering.is_empty());
    }
}
