//! Parameter sweeps: several parameters, each over a list of values; the study runs on every
//! point of their grid.

use super::params::{param, ParamKey, ParamValue, StudyParams};
use crate::error::{Error, Result};

/// One swept parameter and its values, in the order given.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepAxis {
    /// The parameter.
    pub key: &'static ParamKey,
    /// Its values (at least one, checked).
    pub values: Vec<ParamValue>,
}

/// A grid of parameter points: the Cartesian product of its axes, the first axis varying
/// slowest. No axis: one point, the base parameters.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Sweep {
    /// The axes, in the order they were added.
    pub axes: Vec<SweepAxis>,
}

/// Most points of a sweep grid.
pub const MAX_SWEEP_POINTS: usize = 10_000;

impl Sweep {
    /// Adds (or replaces) the axis of `name` with the values of `values`, a comma-separated
    /// list (`1,5,10`). Errors: an unknown name, a bad value (the message names it), an empty
    /// list, `lloyd.steps` (a list already: its counts give rows of their own), a grid above
    /// [`MAX_SWEEP_POINTS`].
    pub fn add(&mut self, name: &str, values: &str) -> Result<()> {
        let key = param(name)?;
        if key.name == "lloyd.steps" {
            return Err(Error::invalid(
                "lloyd.steps cannot be swept: it is a list already (--centroidal 0,1,3,10 gives a \
                 row per count)",
            ));
        }
        let values: Vec<ParamValue> = values
            .split(',')
            .filter(|s| !s.trim().is_empty())
            .map(|s| key.parse(s))
            .collect::<Result<_>>()?;
        if values.is_empty() {
            return Err(Error::invalid(format!(
                "sweep of {}: no value (expected a comma-separated list)",
                key.name
            )));
        }
        let axis = SweepAxis { key, values };
        match self.axes.iter_mut().find(|a| a.key.name == key.name) {
            Some(a) => *a = axis,
            None => self.axes.push(axis),
        }
        if self.len() > MAX_SWEEP_POINTS {
            return Err(Error::invalid(format!(
                "the sweep has {} points, more than {MAX_SWEEP_POINTS}",
                self.len()
            )));
        }
        Ok(())
    }

    /// Parses `name=v1,v2,...` (the CLI's `--sweep`) and adds it.
    pub fn add_assignment(&mut self, s: &str) -> Result<()> {
        let (n, v) = super::params::split_assignment(s)?;
        self.add(n, v)
    }

    /// Number of points (1 without axes).
    pub fn len(&self) -> usize {
        self.axes
            .iter()
            .map(|a| a.values.len())
            .fold(1usize, |n, k| n.saturating_mul(k))
    }

    /// Whether the grid has no axis (one point).
    pub fn is_empty(&self) -> bool {
        self.axes.is_empty()
    }

    /// The values of point `index` (`< len()`), one per axis.
    pub fn point(&self, index: usize) -> Vec<ParamValue> {
        let mut rest = index;
        let mut out = vec![ParamValue::Bool(false); self.axes.len()];
        for (k, a) in self.axes.iter().enumerate().rev() {
            out[k] = a.values[rest % a.values.len()].clone();
            rest /= a.values.len();
        }
        out
    }

    /// `base` with the values of point `index` set.
    pub fn apply(&self, base: &StudyParams, index: usize) -> Result<StudyParams> {
        let mut p = base.clone();
        for (a, v) in self.axes.iter().zip(self.point(index)) {
            a.key.set(&mut p, &v)?;
        }
        Ok(p)
    }

    /// Whether an axis belongs to `section` (a generator name or `lloyd`).
    pub fn touches(&self, section: &str) -> bool {
        self.axes.iter().any(|a| a.key.section() == section)
    }

    /// The indices (into `axes`) of the axes of `section`.
    pub fn axes_of(&self, section: &str) -> Vec<usize> {
        (0..self.axes.len())
            .filter(|&k| self.axes[k].key.section() == section)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_is_the_product_of_the_axes_first_slowest() {
        let mut s = Sweep::default();
        assert_eq!(s.len(), 1);
        assert!(s.point(0).is_empty());
        s.add_assignment("corner.min_distance=1,5,10").unwrap();
        s.add("edge.low", "30, 50").unwrap();
        assert_eq!(s.len(), 6);
        let pts: Vec<String> = (0..6)
            .map(|i| {
                s.point(i)
                    .iter()
                    .map(|v| v.to_string())
                    .collect::<Vec<_>>()
                    .join("/")
            })
            .collect();
        assert_eq!(pts, ["1/30", "1/50", "5/30", "5/50", "10/30", "10/50"]);
        let p = s.apply(&StudyParams::default(), 3).unwrap();
        assert_eq!((p.corner.min_distance, p.edge.canny.low), (5.0, 50.0));
        assert!(s.touches("edge") && !s.touches("keypoint"));
        assert_eq!(s.axes_of("edge"), vec![1]);
        // Re-adding an axis replaces it.
        s.add("edge.low", "10").unwrap();
        assert_eq!(s.len(), 3);
    }

    #[test]
    fn bad_sweeps_are_rejected() {
        let mut s = Sweep::default();
        assert!(s
            .add("edge.lo", "1,2")
            .unwrap_err()
            .message()
            .contains("edge.low"));
        let e = s.add("edge.low", "1,x").unwrap_err();
        assert!(
            e.message().contains("edge.low") && e.message().contains("`x`"),
            "{e}"
        );
        assert!(s.add("edge.low", " , ").is_err());
        assert!(s.add("lloyd.steps", "1,2").is_err());
        assert!(s.add_assignment("edge.low").is_err());
        let many: Vec<String> = (0..200).map(|k| k.to_string()).collect();
        s.add("random.seed", &many.join(",")).unwrap();
        assert!(s.add("poisson.seed", &many.join(",")).is_err());
    }
}
