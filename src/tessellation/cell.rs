//! One cell: the ring of circumcentres around a site, the unbounded cell of a hull site cut to a
//! far box, the strips of collinear sites, and the clipping to the domain with exact decisions.

use super::construct::{self, Counts, Vertex};
use super::triangle_cache::TriangleCache;
use super::triangulate::SiteVertex;
use super::{BORDER_X_MAX, BORDER_X_MIN, BORDER_Y_MAX, BORDER_Y_MIN};
use crate::geometry::{Point, Rect};
use spade::Point2;
use std::cmp::Ordering;

/// A Delaunay neighbour of a cell's site.
#[derive(Clone, Copy, Debug)]
pub(super) struct Neighbor {
    /// Its position.
    pub p: Point,
    /// Its cell.
    pub cell: i32,
    /// Whether the face to the left of the edge towards it is an inner face.
    pub inner: bool,
    /// Whether the edge towards it is degenerate (its two triangles co-circular).
    pub deg: bool,
    /// Whether the edge opposite the site in the left face is degenerate.
    pub opp_deg: bool,
}

/// A vertex of a cell polygon under construction, with the edge that starts at it: the edge's
/// label (neighbour cell, `BORDER_*` or [`FAR_BOX`]) and, for a neighbour, its site (the edge
/// lies on their bisector).
#[derive(Clone, Copy, Debug)]
pub(super) struct PVertex {
    pub v: Vertex,
    pub label: i32,
    pub w: Point,
}

/// Reusable scratch buffers of one worker.
#[derive(Default)]
pub(super) struct Scratch {
    pub a: Vec<PVertex>,
    pub b: Vec<PVertex>,
    pub nbr: Vec<Neighbor>,
    pub counts: Counts,
    pub cache: TriangleCache,
}

impl Scratch {
    /// The scratch of a worker that builds about `cells` cells.
    pub fn for_cells(cells: usize) -> Self {
        Scratch {
            cache: TriangleCache::for_cells(cells),
            ..Scratch::default()
        }
    }
}

#[inline]
fn p(v: Point2<f64>) -> Point {
    Point::new(v.x, v.y)
}

/// Label of the edges of the far bounding box in [`hull_chain`]; they are always clipped away.
pub(super) const FAR_BOX: i32 = i32::MIN;

/// Computes the clipped cell of the site `s` (Delaunay vertex `vh`) into `sc.a`; `deg` holds the
/// triangulation's degenerate edges ([`super::triangulate::degenerate_edges`]).
pub(super) fn delaunay_cell(
    s: Point,
    vh: spade::handles::VertexHandle<'_, SiteVertex>,
    deg: &[bool],
    domain: &Rect,
    sc: &mut Scratch,
) {
    // Neighbours in counter-clockwise order.
    sc.nbr.clear();
    let mut all_inner = true;
    for e in vh.out_edges() {
        let inner = !e.face().is_outer();
        all_inner &= inner;
        let opp_deg = inner && deg[e.next().as_undirected().fix().index()];
        sc.nbr.push(Neighbor {
            p: p(e.to().position()),
            cell: e.to().data().cell as i32,
            inner,
            deg: deg[e.as_undirected().fix().index()],
            opp_deg,
        });
    }
    ring_cell(s, vh.data().cell, all_inner, domain, sc);
}

/// Computes the clipped cell of the site `s` (cell `cell`) into `sc.a` from its Delaunay
/// neighbours in `sc.nbr` (counter-clockwise; `all_inner`: every left face is inner, the site
/// is not on the hull).
pub(super) fn ring_cell(s: Point, cell: u32, all_inner: bool, domain: &Rect, sc: &mut Scratch) {
    let k = sc.nbr.len();
    // Edge j (to neighbour j) is degenerate (dual to a zero-length Voronoi edge) when both its
    // triangles, left (s, w_j, w_{j+1}) and right (s, w_{j-1}, w_j), are inner and co-circular.
    let degenerate = |nbr: &[Neighbor], j: usize| nbr[j].deg;

    if all_inner {
        // Ring of circumcentres: vertex j is the circumcentre of the left face of edge j; the
        // edge from vertex j to vertex j+1 is dual to Delaunay edge j+1.
        sc.a.clear();
        let mut inside = true;
        for j in 0..k {
            let jn = (j + 1) % k;
            if degenerate(&sc.nbr, jn) {
                continue;
            }
            let c = ring_vertex(s, cell, j, sc);
            // Strictly inside, decided exactly: beyond the vertex's error bound.
            let e = c.abs_err;
            inside &= c.abs.x - domain.x_min > e
                && domain.x_max - c.abs.x > e
                && c.abs.y - domain.y_min > e
                && domain.y_max - c.abs.y > e;
            sc.a.push(PVertex {
                v: c,
                label: sc.nbr[jn].cell,
                w: sc.nbr[jn].p,
            });
        }
        if !inside {
            clip_to_domain(s, domain, sc);
        }
        return;
    }
    hull_chain(s, cell, domain, sc, &degenerate);
    clip_to_domain(s, domain, sc);
}

/// Vertex `j` of the ring of `s`: the circumcentre of the left face of edge `j`,
/// `(s, w_j, w_{j+1})`.
///
/// When the vertex is shared by more than three cells (a co-circular neighbour across one of
/// the triangle's edges) it is correctly rounded, so that every cell gets the same absolute
/// position whichever triangle it computes it from, and it is computed from the triangle of `s`
/// and its two neighbours on the co-circular polygon: `w_{j+1}` and the neighbour before the run
/// of degenerate edges that ends at edge `j` (the polygon's sides are never degenerate, its
/// diagonals always are). That triangle is the same in every triangulation of the sites, so the
/// position relative to `s` (and its error bound, from which the area is summed) is the same
/// too, whichever diagonals the triangulation chose (one thread's or a half's in the two-thread
/// construction). Otherwise the triangle's canonical vertex, from the worker's cache when
/// another cell of the triangle computed it.
fn ring_vertex(s: Point, cell: u32, j: usize, sc: &mut Scratch) -> Vertex {
    let nbr = &sc.nbr;
    let k = nbr.len();
    let jn = (j + 1) % k;
    let (b, c) = (nbr[j], nbr[jn]);
    if b.deg || c.deg || b.opp_deg {
        // Back over the degenerate edges to the polygon side: an inner site has at least two
        // non-degenerate edges, a hull site's outer edge is never degenerate.
        let mut a = j;
        for _ in 0..k {
            if !nbr[a].deg {
                break;
            }
            a = if a == 0 { k - 1 } else { a - 1 };
        }
        debug_assert!(!nbr[a].deg, "a ring of degenerate edges only");
        return construct::circumcenter(s, nbr[a].p, c.p, true, &mut sc.counts);
    }
    let canonical = sc
        .cache
        .canonical(s, b.p, c.p, cell, b.cell as u32, c.cell as u32);
    construct::from_canonical(canonical, s, b.p, c.p, &mut sc.counts)
}

/// The unbounded cell of the hull site `s`, cut to a far box that contains the domain and every
/// circumcentre with a margin: the ring of circumcentres of the inner faces, the two rays dual
/// to the hull edges, and the far box's corners between them. Left in `sc.a`. The far points
/// are not vertices of the diagram: the clipping to the domain decides them approximately
/// (they are far outside) and takes every point it keeps from the labelled lines.
fn hull_chain(
    s: Point,
    cell: u32,
    domain: &Rect,
    sc: &mut Scratch,
    degenerate: &dyn Fn(&[Neighbor], usize) -> bool,
) {
    let k = sc.nbr.len();
    // The out-edge whose left face is the outer face.
    let j0 = (0..k).find(|&j| !sc.nbr[j].inner).expect("a hull vertex");
    sc.a.clear();
    let (mut bx0, mut bx1) = (domain.x_min - s.x, domain.x_max - s.x);
    let (mut by0, mut by1) = (domain.y_min - s.y, domain.y_max - s.y);
    // Circumcentres of the inner faces j0+1 .. j0-1 (CCW); vertex j starts the edge dual to j+1.
    for step in 1..k {
        let j = (j0 + step) % k;
        let jn = (j + 1) % k;
        if jn != j0 && degenerate(&sc.nbr, jn) {
            continue;
        }
        let c = ring_vertex(s, cell, j, sc);
        let r = c.rel;
        if r.x.is_finite() && r.y.is_finite() {
            bx0 = bx0.min(r.x);
            bx1 = bx1.max(r.x);
            by0 = by0.min(r.y);
            by1 = by1.max(r.y);
        }
        sc.a.push(PVertex {
            v: c,
            label: sc.nbr[jn].cell,
            w: sc.nbr[jn].p,
        });
    }
    let margin = (bx1 - bx0).max(by1 - by0);
    let (bx0, bx1, by0, by1) = (bx0 - margin, bx1 + margin, by0 - margin, by1 + margin);
    // Where the ray from c in direction u leaves the far box, and on which side
    // (0: y = by0, 1: x = bx1, 2: y = by1, 3: x = bx0).
    let exit = |c: Point, u: Point| -> (Point, usize) {
        let mut best = (f64::INFINITY, 0usize);
        let mut consider = |t: f64, side: usize| {
            if t < best.0 {
                best = (t, side);
            }
        };
        if u.x > 0.0 {
            consider((bx1 - c.x) / u.x, 1);
        } else if u.x < 0.0 {
            consider((bx0 - c.x) / u.x, 3);
        }
        if u.y > 0.0 {
            consider((by1 - c.y) / u.y, 2);
        } else if u.y < 0.0 {
            consider((by0 - c.y) / u.y, 0);
        }
        let (t, side) = best;
        let mut e = Point::new(c.x + t * u.x, c.y + t * u.y);
        match side {
            0 => e.y = by0,
            1 => e.x = bx1,
            2 => e.y = by1,
            _ => e.x = bx0,
        }
        (e, side)
    };
    let w_in = sc.nbr[(j0 + 1) % k].p - s; // hull edge with the outer face on its right
    let w_out = sc.nbr[j0].p - s; // hull edge with the outer face on its left
    let first = sc.a[0].v.rel;
    let last = sc.a[sc.a.len() - 1].v.rel;
    let (e1, s1) = exit(first, Point::new(w_in.y, -w_in.x));
    let (e2, s2) = exit(last, Point::new(-w_out.y, w_out.x));
    let (in_label, in_site) = (sc.nbr[(j0 + 1) % k].cell, sc.nbr[(j0 + 1) % k].p);
    {
        let l = sc.a.last_mut().expect("non-empty");
        l.label = sc.nbr[j0].cell;
        l.w = sc.nbr[j0].p;
    }
    let far = |rel: Point, label: i32, w: Point| PVertex {
        v: construct::far(s, rel),
        label,
        w,
    };
    sc.a.push(far(e2, FAR_BOX, s));
    // Far-box corners from e2 counter-clockwise to e1.
    let corner = [
        Point::new(bx1, by0),
        Point::new(bx1, by1),
        Point::new(bx0, by1),
        Point::new(bx0, by0),
    ];
    let along = |e: Point, side: usize| [e.x, e.y, -e.x, -e.y][side];
    if !(s1 == s2 && along(e1, s1) >= along(e2, s2)) {
        let mut side = s2;
        loop {
            sc.a.push(far(corner[side], FAR_BOX, s));
            side = (side + 1) % 4;
            if side == s1 {
                break;
            }
        }
    }
    sc.a.push(far(e1, in_label, in_site));
    sc.a.rotate_right(1); // start at e1, for readability of the polygon
}

/// One side of the domain as a clipping line: vertical (`x = v`) or horizontal (`y = v`), and
/// which side is kept (`keep_above`: coordinates >= v).
#[derive(Clone, Copy)]
struct Side {
    vertical: bool,
    v: f64,
    keep_above: bool,
    label: i32,
}

fn sides(domain: &Rect) -> [Side; 4] {
    [
        Side {
            vertical: true,
            v: domain.x_min,
            keep_above: true,
            label: BORDER_X_MIN,
        },
        Side {
            vertical: true,
            v: domain.x_max,
            keep_above: false,
            label: BORDER_X_MAX,
        },
        Side {
            vertical: false,
            v: domain.y_min,
            keep_above: true,
            label: BORDER_Y_MIN,
        },
        Side {
            vertical: false,
            v: domain.y_max,
            keep_above: false,
            label: BORDER_Y_MAX,
        },
    ]
}

/// The line of a border label: (vertical, coordinate).
fn border_line(domain: &Rect, label: i32) -> (bool, f64) {
    match label {
        BORDER_X_MIN => (true, domain.x_min),
        BORDER_X_MAX => (true, domain.x_max),
        BORDER_Y_MIN => (false, domain.y_min),
        _ => (false, domain.y_max),
    }
}

/// Clips the convex polygon `sc.a` (labelled edges, vertices relative to `s`) to the domain,
/// one side after another (Sutherland-Hodgman, in place; `sc.b` takes the few vertices the
/// output overtakes). Every decision is exact: which side of a line
/// a vertex lies on ([`construct::cmp_axis`]); every new vertex is constructed from the two
/// lines that meet there (the edge's bisector or border, and the side).
fn clip_to_domain(s: Point, domain: &Rect, sc: &mut Scratch) {
    for side in sides(domain) {
        let f = |v: &Vertex| {
            let o = construct::cmp_axis(s, v, side.vertical, side.v);
            if side.keep_above {
                o
            } else {
                o.reverse()
            }
        };
        let Scratch { a, b, counts, .. } = sc;
        clip_polygon(a, b, side.label, &f, &mut |cur, nxt| {
            crossing(s, domain, cur, nxt, side, counts)
        });
    }
    debug_assert!(sc
        .a
        .iter()
        .all(|v| v.label != FAR_BOX && v.v.def != construct::Def::Far));
}

/// The point where the edge from `cur` to `nxt` crosses the side's line.
fn crossing(
    s: Point,
    domain: &Rect,
    cur: &PVertex,
    nxt: &PVertex,
    side: Side,
    counts: &mut Counts,
) -> Vertex {
    if cur.label >= 0 {
        if let Some(v) = construct::bisector_at(s, cur.w, side.vertical, side.v, counts) {
            return v;
        }
    } else if cur.label != FAR_BOX {
        let (vertical, c) = border_line(domain, cur.label);
        if vertical != side.vertical {
            return if vertical {
                construct::corner(s, c, side.v)
            } else {
                construct::corner(s, side.v, c)
            };
        }
    }
    // A far edge (or a line parallel to the side, which cannot cross it): interpolate; the
    // point is clipped away by another side.
    let o = if side.vertical { s.x } else { s.y };
    let pick = |p: Point| if side.vertical { p.x } else { p.y };
    let (fc, fn_) = (
        pick(cur.v.rel) - (side.v - o),
        pick(nxt.v.rel) - (side.v - o),
    );
    let t = fc / (fc - fn_);
    let (a, b) = (cur.v.rel, nxt.v.rel);
    let mut r = Point::new(a.x + (b.x - a.x) * t, a.y + (b.y - a.y) * t);
    if side.vertical {
        r.x = side.v - o;
    } else {
        r.y = side.v - o;
    }
    construct::far(s, r)
}

/// Clips the convex polygon `poly` to the half-plane where `f >= 0` (`f` gives the exact side of
/// a vertex: Greater inside, Equal on the line), in place; the new edge along the line gets
/// `label`; `cross` constructs the point where an edge crosses the line.
///
/// Vertices on the line are kept and produce no extra point, so a line through existing
/// vertices creates no duplicate vertices.
///
/// The output is written over the input as it is read (Sutherland-Hodgman in one buffer), so a
/// cell of 100k vertices needs no second buffer of its size. A crossing adds a vertex, and
/// where the output would overtake the reading, the inputs it overwrites before they are read
/// wait in `spill` (empty on return). A convex polygon never needs it: between its leaving and
/// its entering crossing at least one vertex is dropped, so the output reaches at most the slot
/// just read. Returns the most vertices `spill` held (0 for a convex polygon).
fn clip_polygon(
    poly: &mut Vec<PVertex>,
    spill: &mut Vec<PVertex>,
    label: i32,
    f: &dyn Fn(&Vertex) -> Ordering,
    cross: &mut dyn FnMut(&PVertex, &PVertex) -> Vertex,
) -> usize {
    let len = poly.len();
    if len == 0 {
        return 0;
    }
    let mut most = 0;
    spill.clear();
    // spill[head..] are the inputs of the slots `at ..` (contiguous, the next ones to read).
    let (mut head, mut at) = (0usize, 0usize);
    let first = poly[0];
    let mut cur = first;
    let mut fc = f(&cur.v);
    let mut w = 0usize;
    for i in 0..len {
        let nxt = if i + 1 == len {
            first
        } else if head < spill.len() && at == i + 1 {
            let v = spill[head];
            head += 1;
            at += 1;
            if head == spill.len() {
                spill.clear();
                head = 0;
            }
            v
        } else {
            poly[i + 1]
        };
        let fnx = f(&nxt.v);
        // Slots up to i + 1 are read; a later one is saved before it is overwritten.
        let mut put = |v: PVertex, poly: &mut Vec<PVertex>| {
            if w < len {
                if w > i + 1 {
                    if head == spill.len() {
                        at = w;
                    }
                    spill.push(poly[w]);
                    most = most.max(spill.len() - head);
                }
                poly[w] = v;
            } else {
                poly.push(v);
            }
            w += 1;
        };
        if fc != Ordering::Less {
            // A vertex on the line whose successor is outside starts an edge along the line.
            let mut v = cur;
            if fc == Ordering::Equal && fnx == Ordering::Less {
                v.label = label;
            }
            put(v, poly);
        }
        let crosses = matches!(
            (fc, fnx),
            (Ordering::Greater, Ordering::Less) | (Ordering::Less, Ordering::Greater)
        );
        if crosses {
            let x = cross(&cur, &nxt);
            // Leaving: the edge from x runs along the line; entering: it continues cur -> nxt.
            let (l, wsite) = if fc == Ordering::Greater {
                (label, cur.w)
            } else {
                (cur.label, cur.w)
            };
            put(
                PVertex {
                    v: x,
                    label: l,
                    w: wsite,
                },
                poly,
            );
        }
        cur = nxt;
        fc = fnx;
    }
    debug_assert!(head == spill.len(), "every saved input was read");
    poly.truncate(w);
    spill.clear();
    most
}

/// The cell of `s` among collinear sites: the domain clipped by the bisectors with its
/// predecessor and successor along the line (`nbr`, at most two). Left in `sc.a`.
pub(super) fn strip_cell(s: Point, domain: &Rect, sc: &mut Scratch) {
    let (xl, xh, yl, yh) = (domain.x_min, domain.x_max, domain.y_min, domain.y_max);
    let corner = |x, y, label| PVertex {
        v: construct::corner(s, x, y),
        label,
        w: s,
    };
    sc.a.clear();
    sc.a.extend_from_slice(&[
        corner(xl, yl, BORDER_Y_MIN),
        corner(xh, yl, BORDER_X_MAX),
        corner(xh, yh, BORDER_Y_MAX),
        corner(xl, yh, BORDER_X_MIN),
    ]);
    for idx in 0..sc.nbr.len() {
        let (w, label) = (sc.nbr[idx].p, sc.nbr[idx].cell);
        // Keep the points closer to s than to w.
        let f = |v: &Vertex| construct::cmp_bisector(s, w, v).reverse();
        let Scratch { a, b, counts, .. } = sc;
        clip_polygon(a, b, label, &f, &mut |cur, _nxt| {
            // The bisectors of collinear sites are parallel: an edge crossing this one is a
            // border edge.
            let (vertical, c) = border_line(domain, cur.label);
            construct::bisector_at(s, w, vertical, c, counts)
                .expect("a border edge crossing a bisector is not parallel to it")
        });
        for v in a.iter_mut() {
            if v.label == label {
                v.w = w;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The two-buffer Sutherland-Hodgman step that [`clip_polygon`] does in place.
    fn clip_reference(
        poly: &[PVertex],
        label: i32,
        f: &dyn Fn(&Vertex) -> Ordering,
        cross: &mut dyn FnMut(&PVertex, &PVertex) -> Vertex,
    ) -> Vec<PVertex> {
        let mut out = Vec::new();
        for i in 0..poly.len() {
            let (cur, nxt) = (poly[i], poly[(i + 1) % poly.len()]);
            let (fc, fnx) = (f(&cur.v), f(&nxt.v));
            if fc != Ordering::Less {
                let mut v = cur;
                if fc == Ordering::Equal && fnx == Ordering::Less {
                    v.label = label;
                }
                out.push(v);
            }
            if matches!(
                (fc, fnx),
                (Ordering::Greater, Ordering::Less) | (Ordering::Less, Ordering::Greater)
            ) {
                let l = if fc == Ordering::Greater {
                    label
                } else {
                    cur.label
                };
                out.push(PVertex {
                    v: cross(&cur, &nxt),
                    label: l,
                    w: cur.w,
                });
            }
        }
        out
    }

    fn vertex(x: f64, y: f64, label: i32) -> PVertex {
        PVertex {
            v: construct::far(Point::new(0.0, 0.0), Point::new(x, y)),
            label,
            w: Point::new(x, -y),
        }
    }

    #[test]
    fn clip_in_place_equals_the_two_buffer_clip() {
        let mut st = 7u64;
        let mut rnd = move || {
            st = st
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (st >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut spill = Vec::new();
        let mut star_most = 0;
        for case in 0..3000 {
            // Convex polygons (points on a circle) and, one case in three, star-shaped ones
            // whose radius alternates, which cross a line many times (a long spill).
            let n = 3 + (rnd() * 40.0) as usize;
            let star = case % 3 == 2;
            let poly: Vec<PVertex> = (0..n)
                .map(|k| {
                    let t = std::f64::consts::TAU * k as f64 / n as f64;
                    let r = if star && k % 2 == 1 { 0.3 } else { 1.0 };
                    // Coordinates on a grid of 1/8, so that some vertices lie on the line.
                    let q = |v: f64| (v * 8.0).round() / 8.0;
                    vertex(q(r * t.cos()), q(r * t.sin()), k as i32)
                })
                .collect();
            let line = ((rnd() * 2.0 - 1.0) * 8.0).round() / 8.0;
            let keep_above = rnd() < 0.5;
            let f = |v: &Vertex| {
                let o = v.rel.x.partial_cmp(&line).unwrap();
                if keep_above {
                    o
                } else {
                    o.reverse()
                }
            };
            let mut cross = |a: &PVertex, b: &PVertex| {
                let t = (line - a.v.rel.x) / (b.v.rel.x - a.v.rel.x);
                let y = a.v.rel.y + (b.v.rel.y - a.v.rel.y) * t;
                construct::far(Point::new(0.0, 0.0), Point::new(line, y))
            };
            let want = clip_reference(&poly, -7, &f, &mut cross);
            let mut got = poly.clone();
            let most = clip_polygon(&mut got, &mut spill, -7, &f, &mut cross);
            if star {
                star_most = star_most.max(most);
            } else {
                assert_eq!(most, 0, "case {case}: a convex polygon needs no spill");
            }
            assert_eq!(got.len(), want.len(), "case {case}");
            for (g, w) in got.iter().zip(&want) {
                assert_eq!((g.v, g.label, g.w), (w.v, w.label, w.w), "case {case}");
            }
            assert!(spill.is_empty());
        }
        // The stars exercised the spill, beyond one vertex.
        assert!(star_most > 2, "{star_most}");
    }
}
