//! Validation of the sites: finite, in the supported range, inside the domain.

use crate::error::{check_finite, Error, ErrorKind, Result};
use crate::geometry::{check_coordinate_range, Point, Rect};

pub(super) fn validate_sites(sites: &[Point], domain: &Rect) -> Result<Vec<Point>> {
    let mut pts = Vec::with_capacity(sites.len());
    for (i, p) in sites.iter().enumerate() {
        check_finite(p.x, || format!("site {i} x"))?;
        check_finite(p.y, || format!("site {i} y"))?;
        check_coordinate_range(p.x, || format!("site {i} x"))?;
        check_coordinate_range(p.y, || format!("site {i} y"))?;
        if !domain.contains(*p) {
            return Err(Error::new(
                ErrorKind::OutsideDomain,
                format!(
                    "site {i} ({}, {}) lies outside the domain [{}, {}] x [{}, {}]",
                    p.x, p.y, domain.x_min, domain.x_max, domain.y_min, domain.y_max
                ),
            ));
        }
        // `+ 0.0` turns -0.0 into 0.0 so that both are the same site.
        pts.push(Point::new(p.x + 0.0, p.y + 0.0));
    }
    Ok(pts)
}
