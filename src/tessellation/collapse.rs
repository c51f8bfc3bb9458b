//! The edge tolerance: Voronoi edges shorter than a tolerance are collapsed into one vertex,
//! the same decision in both cells of an edge, and every cell using a merged vertex gets the
//! same value.

use super::cell::PVertex;
use super::construct::{self, Def};
use super::exact;
use crate::geometry::Point;
use std::collections::HashMap;

/// An edge is kept when two sites of its Delaunay triangles are closer than this many
/// tolerances: near-duplicate sites make thin cells whose short edges are real.
const PROTECT: f64 = 8.0;

/// Whether the edge from `a` to `b` (vertices of the cell of `s`) is shorter than `tol`,
/// decided on the rounded vertices where they leave no doubt and exactly otherwise; the result
/// does not depend on which of the edge's two cells asks.
fn is_short(s: Point, a: &PVertex, b: &PVertex, tol: f64) -> bool {
    let (pa, pb) = (a.v.abs, b.v.abs);
    let d = pb - pa;
    let len = d.x.hypot(d.y);
    let mag = pa.x.abs().max(pa.y.abs()).max(pb.x.abs()).max(pb.y.abs());
    // Each rounded vertex is within half an ulp of the exact one; the difference and hypot
    // add a few more roundings.
    let slack = 4.0 * f64::EPSILON * (mag + len) + f64::MIN_POSITIVE;
    if len > tol + slack {
        return false;
    }
    if len + slack < tol {
        return true;
    }
    match (
        construct::exact_point(s, &a.v),
        construct::exact_point(s, &b.v),
    ) {
        (Some(ea), Some(eb)) => {
            let t = exact::q(tol);
            exact::dist2(&ea, &eb) < &t * &t
        }
        _ => false,
    }
}

/// The sites that define a vertex of the cell of `s` (besides `s`).
fn defining_sites(v: &PVertex, out: &mut Vec<Point>) {
    match v.v.def {
        Def::Circum(b, c) => {
            out.push(b);
            out.push(c);
        }
        Def::BisX(w, _) | Def::BisY(w, _) => out.push(w),
        Def::Corner | Def::Far => {}
    }
}

/// Whether an interior edge may collapse: no two sites of the triangles at its ends are closer
/// than `PROTECT * tol` (the same set of sites in both cells of the edge).
fn collapsible(s: Point, a: &PVertex, b: &PVertex, tol: f64) -> bool {
    if a.label < 0 {
        return true; // a border edge belongs to one cell
    }
    let mut pts = vec![s, a.w];
    defining_sites(a, &mut pts);
    defining_sites(b, &mut pts);
    let lim = PROTECT * tol;
    for (i, &a) in pts.iter().enumerate() {
        for &b in &pts[i + 1..] {
            let d = b - a;
            if d != Point::default() && d.x.hypot(d.y) < lim {
                return false;
            }
        }
    }
    true
}

/// Collapses the edges of the cell polygon `poly` (of the site `s`) shorter than `tol`: the end
/// vertex of a collapsed edge is dropped and its outgoing edge starts at the edge's first
/// vertex. The end points of each collapsed edge are recorded in `merged` (their values are
/// unified across cells afterwards by [`unify_merged_vertices`]). `tmp` is scratch.
pub(super) fn collapse_short_edges(
    s: Point,
    poly: &mut Vec<PVertex>,
    tol: f64,
    merged: &mut Vec<(Point, Point)>,
    tmp: &mut Vec<PVertex>,
) {
    let n = poly.len();
    if n < 4 {
        return;
    }
    // The caller's filter found an edge near the tolerance; this one picks the edges.
    let near = |k: usize| {
        let (pa, pb) = (poly[k].v.abs, poly[(k + 1) % n].v.abs);
        let d = pb - pa;
        // Symmetric in the two ends, so that both cells of the edge filter alike.
        let mag = pa.x.abs().max(pa.y.abs()).max(pb.x.abs()).max(pb.y.abs());
        d.x.abs().max(d.y.abs()) <= tol + 16.0 * f64::EPSILON * mag + f64::MIN_POSITIVE
    };
    let short: Vec<bool> = (0..n)
        .map(|k| {
            near(k)
                && is_short(s, &poly[k], &poly[(k + 1) % n], tol)
                && collapsible(s, &poly[k], &poly[(k + 1) % n], tol)
        })
        .collect();
    let kept = short.iter().filter(|&&x| !x).count();
    if kept < 3 {
        return; // the cell keeps its exact polygon rather than degenerate
    }
    // Start at a vertex whose incoming edge is kept.
    let i0 = (0..n)
        .find(|&k| !short[(k + n - 1) % n])
        .expect("an edge is kept");
    tmp.clear();
    for step in 0..n {
        let k = (i0 + step) % n;
        let next = (k + 1) % n;
        if step == 0 {
            tmp.push(poly[k]);
        }
        if short[k] {
            let last = tmp.last_mut().expect("started");
            merged.push((last.v.abs, poly[next].v.abs));
            last.label = poly[next].label;
            last.w = poly[next].w;
        } else if next != i0 {
            tmp.push(poly[next]);
        }
    }
    std::mem::swap(poly, tmp);
}

/// Gives every vertex merged by a collapse (directly or through a chain of collapsed edges) the
/// smallest value (x, then y) of its group, in every cell.
pub(super) fn unify_merged_vertices(vertices: &mut [Point], merged: &[(Point, Point)]) {
    if merged.is_empty() {
        return;
    }
    let key = |p: Point| (p.x.to_bits(), p.y.to_bits());
    let mut id: HashMap<(u64, u64), usize> = HashMap::new();
    let mut pts: Vec<Point> = Vec::new();
    let mut parent: Vec<usize> = Vec::new();
    let mut intern = |p: Point, pts: &mut Vec<Point>, parent: &mut Vec<usize>| {
        *id.entry(key(p)).or_insert_with(|| {
            pts.push(p);
            parent.push(parent.len());
            parent.len() - 1
        })
    };
    fn find(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for &(a, b) in merged {
        let ia = intern(a, &mut pts, &mut parent);
        let ib = intern(b, &mut pts, &mut parent);
        let (ra, rb) = (find(&mut parent, ia), find(&mut parent, ib));
        if ra != rb {
            parent[ra.max(rb)] = ra.min(rb);
        }
    }
    let less = |p: Point, q: Point| p.x.total_cmp(&q.x).then(p.y.total_cmp(&q.y)).is_lt();
    let mut rep: Vec<Point> = pts.clone();
    for (i, &p) in pts.iter().enumerate() {
        let r = find(&mut parent, i);
        if less(p, rep[r]) {
            rep[r] = p;
        }
    }
    for v in vertices.iter_mut() {
        if let Some(&i) = id.get(&key(*v)) {
            let r = find(&mut parent, i);
            *v = rep[r];
        }
    }
}
