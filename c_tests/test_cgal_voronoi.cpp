// Cell-by-cell comparison of the library's clipped Voronoi tessellation with one built
// independently from CGAL's Delaunay_triangulation_2 (Exact_predicates_inexact_constructions_kernel).
//
// CGAL side, for every distinct site v: the domain rectangle clipped (Sutherland-Hodgman, in a
// frame relative to v) by the bisector half-planes of its Delaunay neighbours w, skipping w when
// the edge vw is degenerate (the 4 points of its two finite incident faces are co-circular,
// decided by CGAL's exact side_of_oriented_circle), then dropping consecutive bitwise-identical
// vertices. In dimension 1 (all sites collinear) the neighbours are CGAL's 1-D edges (previous
// and next site along the line); dimension 0 (one site) gives the whole rectangle.
//
// Compared per cell: area (relative 1e-9), vertex count (equal), q (absolute 1e-9); and q_all.
// Also checked on our side: every input site maps to the cell of its (distinct) site, cell areas
// sum to the domain area, threads=1 and threads=0 give bitwise-identical results, the square
// lattice gives exact unit squares with q = 1.
#include <CGAL/Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include "vq_cgal_common.hpp"
#include "vq_checkf.hpp"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <numeric>

typedef CGAL::Exact_predicates_inexact_constructions_kernel K;
typedef CGAL::Triangulation_vertex_base_with_info_2<unsigned, K> Vb;
typedef CGAL::Triangulation_data_structure_2<Vb> Tds;
typedef CGAL::Delaunay_triangulation_2<K, Tds> DT;
typedef K::Point_2 Point;

using namespace vqc;


struct RefCells {
    std::vector<vq_point> site;        // distinct sites
    std::vector<unsigned> distinct_of;  // input index -> distinct index
    std::vector<PolyStats> stats;
    std::vector<std::vector<P2>> polys;  // absolute coordinates
    int dimension = 0;
    size_t degenerate_edges = 0;
};

static RefCells cgal_cells(const Dataset& ds) {
    RefCells R;
    size_t n = ds.sites.size();
    // Distinct sites (-0.0 == 0.0), numbered in order of first appearance.
    std::vector<size_t> idx(n);
    std::iota(idx.begin(), idx.end(), 0);
    auto key = [&](size_t i) { return std::make_pair(ds.sites[i].x + 0.0, ds.sites[i].y + 0.0); };
    std::stable_sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return key(a) < key(b); });
    std::vector<size_t> rep(n);
    for (size_t k = 0; k < n; k++)
        rep[idx[k]] = (k > 0 && key(idx[k]) == key(idx[k - 1])) ? rep[idx[k - 1]] : idx[k];
    R.distinct_of.assign(n, ~0u);
    for (size_t i = 0; i < n; i++) {
        if (rep[i] == i) {
            R.distinct_of[i] = (unsigned)R.site.size();
            R.site.push_back(vq_point{ds.sites[i].x + 0.0, ds.sites[i].y + 0.0});
        }
    }
    for (size_t i = 0; i < n; i++) R.distinct_of[i] = R.distinct_of[rep[i]];
    size_t m = R.site.size();

    std::vector<std::pair<Point, unsigned>> pts(m);
    for (size_t c = 0; c < m; c++) pts[c] = {Point(R.site[c].x, R.site[c].y), (unsigned)c};
    DT t;
    t.insert(pts.begin(), pts.end());
    R.dimension = t.dimension();
    if (t.number_of_vertices() != m) {
        std::printf("  FAIL: CGAL has %zu vertices for %zu distinct sites\n", (size_t)t.number_of_vertices(), m);
        g_failures++;
    }

    std::vector<std::vector<unsigned>> nb(m);
    if (t.dimension() >= 1) {
        for (auto e = t.finite_edges_begin(); e != t.finite_edges_end(); ++e) {
            DT::Face_handle f = e->first;
            int i = e->second;
            DT::Vertex_handle u = f->vertex(DT::cw(i)), v = f->vertex(DT::ccw(i));
            if (t.dimension() == 2) {
                DT::Face_handle g = f->neighbor(i);
                if (!t.is_infinite(f) && !t.is_infinite(g)) {
                    const Point& q = g->vertex(t.mirror_index(f, i))->point();
                    if (CGAL::side_of_oriented_circle(f->vertex(0)->point(), f->vertex(1)->point(),
                                                      f->vertex(2)->point(), q) == CGAL::ON_ORIENTED_BOUNDARY) {
                        R.degenerate_edges++;
                        continue;
                    }
                }
            }
            nb[u->info()].push_back(v->info());
            nb[v->info()].push_back(u->info());
        }
    }
    R.stats.resize(m);
    R.polys.resize(m);
    std::vector<P2> a, b;
    for (size_t c = 0; c < m; c++) {
        double sx = R.site[c].x, sy = R.site[c].y;
        rect_rel(ds.domain, sx, sy, a);
        for (unsigned w : nb[c]) {
            clip_bisector(a, P2{R.site[w].x - sx, R.site[w].y - sy}, b);
            std::swap(a, b);
        }
        dedup(a);
        R.stats[c] = poly_stats(a);
        R.polys[c].resize(a.size());
        for (size_t k = 0; k < a.size(); k++) R.polys[c][k] = P2{a[k].x + sx, a[k].y + sy};
    }
    return R;
}

static vq_tessellation* build_ours(const Dataset& ds, uint32_t threads, double edge_tolerance = 0.0) {
    vq_tessellation_options o = vq_tessellation_options_default();
    o.threads = threads;
    // CGAL gives the exact-predicate diagram of the double inputs: compare with ours without
    // the edge tolerance (run_dataset prints what the default tolerance collapses).
    o.edge_tolerance = edge_tolerance;
    vq_tessellation* t = nullptr;
    vq_status st = vq_tessellation_new(ds.sites.data(), ds.sites.size(), ds.domain, &o, &t);
    if (st != VQ_STATUS_OK) {
        std::printf("  FAIL: vq_tessellation_new: %s: %s\n", vq_status_name(st), vq_last_error_message());
        g_failures++;
        return nullptr;
    }
    return t;
}

static void print_poly(const char* who, const std::vector<P2>& p) {
    std::printf("    %s (%zu):", who, p.size());
    for (auto& v : p) std::printf(" (%.17g, %.17g)", v.x, v.y);
    std::printf("\n");
}

struct Expect {
    bool unit_squares = false;  // every cell an exact unit square, q == 1
    int min_vertices = 0, max_vertices = 1000;
    // Ill-conditioned for floating-point constructions (Voronoi vertices within ~1e-16 of the
    // domain border): the vertex count is not decidable without exact constructions, so only
    // areas and our own invariants are compared.
    bool compare_counts = true;
};

// Our own invariants: at least 3 vertices, positive area, and (unless `allow_equal`: the exact
// diagram, edge_tolerance 0, lists both ends of an edge shorter than their rounding, equal) no
// two consecutive (cyclically) bitwise-identical vertices.
static size_t check_invariants(const Dataset& ds, vq_tessellation* t, size_t m, bool allow_equal) {
    size_t bad = 0;
    for (size_t c = 0; c < m; c++) {
        vq_cell cell;
        if (vq_tessellation_cell(t, c, &cell) != VQ_STATUS_OK) { bad++; continue; }
        size_t n = cell.vertex_count;
        bool ok = n >= 3 && cell.area > 0;
        for (size_t k = 0; k < n && ok; k++) {
            const vq_point &a = cell.vertices[k], &b = cell.vertices[(k + 1) % n];
            if (!allow_equal && a.x == b.x && a.y == b.y) ok = false;
        }
        if (!ok) {
            if (bad < 3) {
                std::printf("  invariant violated (%s): cell %zu site (%.17g, %.17g) n=%zu area=%.17g q=%.17g:\n",
                            ds.name.c_str(), c, cell.site.x, cell.site.y, n, cell.area, cell.quality);
                for (size_t k = 0; k < n; k++)
                    std::printf("      (%.17g, %.17g) label %d\n", cell.vertices[k].x, cell.vertices[k].y, cell.edge_labels[k]);
            }
            bad++;
        }
    }
    return bad;
}

static void run_dataset(const Dataset& ds, Expect ex = Expect()) {
    double t0 = now_ms();
    RefCells R = cgal_cells(ds);
    double t1 = now_ms();
    vq_tessellation* t = build_ours(ds, 1);
    double t2 = now_ms();
    if (!t) return;
    size_t m = R.site.size();
    size_t cells = 0, nsites = 0;
    vq_tessellation_cell_count(t, &cells);
    vq_tessellation_site_count(t, &nsites);
    CHECK(cells == m, "%s: %zu cells, %zu distinct sites", ds.name.c_str(), cells, m);
    CHECK(nsites == ds.sites.size(), "%s: site count %zu != %zu", ds.name.c_str(), nsites, ds.sites.size());

    // Map: distinct CGAL index -> our cell, via the site-to-cell map.
    std::vector<size_t> ours_of(m, (size_t)-1);
    size_t map_errors = 0;
    for (size_t i = 0; i < ds.sites.size(); i++) {
        size_t c = 0;
        if (vq_tessellation_site_cell(t, i, &c) != VQ_STATUS_OK) { map_errors++; continue; }
        unsigned d = R.distinct_of[i];
        if (ours_of[d] == (size_t)-1) ours_of[d] = c;
        else if (ours_of[d] != c) map_errors++;
    }
    CHECK(map_errors == 0, "%s: %zu site-to-cell mapping errors", ds.name.c_str(), map_errors);

    double max_rel = 0, max_dq = 0, sum_q_ref = 0, sum_area = 0;
    size_t count_mismatch = 0, shown = 0, worst_area = 0, worst_q = 0;
    std::vector<int> hist_n(16, 0);
    for (size_t d = 0; d < m; d++) {
        if (ours_of[d] == (size_t)-1) continue;
        vq_cell c;
        if (vq_tessellation_cell(t, ours_of[d], &c) != VQ_STATUS_OK) { g_failures++; continue; }
        const PolyStats& s = R.stats[d];
        sum_q_ref += s.quality;
        sum_area += c.area;
        CHECK(c.site.x == R.site[d].x && c.site.y == R.site[d].y, "%s: cell %zu site mismatch", ds.name.c_str(), ours_of[d]);
        double rel = std::fabs(c.area - s.area) / std::fabs(s.area);
        if (!(rel <= max_rel)) { max_rel = rel; worst_area = d; }
        double dq = std::fabs(c.quality - s.quality);
        if (!(dq <= max_dq)) { max_dq = dq; worst_q = d; }
        hist_n[std::min<size_t>(c.vertex_count, 15)]++;
        bool bad = (ex.compare_counts && (c.vertex_count != s.n || !(dq <= 1e-9))) || !(rel <= 1e-9);
        if (c.vertex_count != s.n) count_mismatch++;
        if (ex.unit_squares && !(c.vertex_count == 4 && c.area == 1.0 && c.quality == 1.0)) {
            CHECK(false, "%s: cell %zu is not an exact unit square (n=%zu area=%.17g q=%.17g)",
                  ds.name.c_str(), ours_of[d], c.vertex_count, c.area, c.quality);
        }
        if ((int)c.vertex_count < ex.min_vertices || (int)c.vertex_count > ex.max_vertices) {
            CHECK(false, "%s: cell %zu has %zu vertices, expected %d..%d", ds.name.c_str(), ours_of[d],
                  c.vertex_count, ex.min_vertices, ex.max_vertices);
        }
        if (bad && shown < 3) {
            shown++;
            std::printf("  mismatch: site %zu (%.17g, %.17g): ours n=%zu area=%.17g q=%.17g | CGAL n=%zu area=%.17g q=%.17g\n",
                        d, R.site[d].x, R.site[d].y, c.vertex_count, c.area, c.quality, s.n, s.area, s.quality);
            std::vector<P2> ov(c.vertex_count);
            for (size_t k = 0; k < c.vertex_count; k++) ov[k] = P2{c.vertices[k].x, c.vertices[k].y};
            print_poly("ours", ov);
            print_poly("CGAL", R.polys[d]);
        }
    }
    (void)worst_area;
    (void)worst_q;
    double q_ref = sum_q_ref / (double)m;
    vq_quality_summary sum;
    std::memset(&sum, 0, sizeof sum);
    CHECK(vq_tessellation_summary(t, 0, nullptr, &sum) == VQ_STATUS_OK, "summary");
    double dom_area = (ds.domain.x_max - ds.domain.x_min) * (ds.domain.y_max - ds.domain.y_min);

    std::printf("%-34s cells %7zu  dim %d  degen.edges %6zu  max area rel err %.2e  n mismatches %zu  max |dq| %.2e  q_all ours %.9f CGAL %.9f  (CGAL %.0f ms, ours %.0f ms)\n",
                ds.name.c_str(), m, R.dimension, R.degenerate_edges, max_rel, count_mismatch, max_dq, sum.mean,
                q_ref, t1 - t0, t2 - t1);
    CHECK(max_rel <= 1e-9, "%s: max area relative error %.3e", ds.name.c_str(), max_rel);
    if (ex.compare_counts) {
        CHECK(count_mismatch == 0, "%s: %zu vertex-count mismatches", ds.name.c_str(), count_mismatch);
        CHECK(max_dq <= 1e-9, "%s: max |dq| %.3e", ds.name.c_str(), max_dq);
        CHECK(std::fabs(sum.mean - q_ref) <= 1e-9, "%s: q_all ours %.12f CGAL %.12f", ds.name.c_str(), sum.mean, q_ref);
    } else {
        std::printf("  (ill-conditioned border: vertex counts / q not compared)\n");
    }
    size_t inv = check_invariants(ds, t, m, true);
    CHECK(inv == 0, "%s: %zu cells violate the polygon invariants", ds.name.c_str(), inv);
    CHECK(sum.count == m, "%s: summary count %zu", ds.name.c_str(), (size_t)sum.count);
    CHECK(std::fabs(sum_area - dom_area) <= 1e-9 * dom_area, "%s: areas sum to %.17g, domain %.17g",
          ds.name.c_str(), sum_area, dom_area);

    // What the default edge tolerance collapses on this data set.
    vq_tessellation* td = build_ours(ds, 1, vq_tessellation_options_default().edge_tolerance);
    if (td) {
        vq_construction_stats st{};
        st.struct_size = sizeof st;
        vq_tessellation_construction_stats(td, &st);
        size_t mt = 0;
        vq_tessellation_cell_count(td, &mt);
        size_t inv_d = check_invariants(ds, td, mt, false);
        CHECK(inv_d == 0, "%s (default edge tolerance): %zu cells violate the polygon invariants", ds.name.c_str(), inv_d);
        std::printf("  default edge tolerance: %llu edge ends collapsed; slow paths: %llu double-double, %llu exact vertices, %llu exact areas\n",
                    (unsigned long long)st.collapsed_edges, (unsigned long long)st.double_double_vertices,
                    (unsigned long long)st.exact_vertices, (unsigned long long)st.exact_areas);
        vq_tessellation_free(td);
    }

    // threads = 0 (all cores) must give exactly the same tessellation.
    vq_tessellation* t0p = build_ours(ds, 0);
    if (t0p) {
        const uint32_t *o1, *o0;
        const vq_point *v1, *v0;
        const double *a1, *a0, *q1, *q0;
        vq_tessellation_arrays(t, &o1, &v1, nullptr, nullptr);
        vq_tessellation_arrays(t0p, &o0, &v0, nullptr, nullptr);
        vq_tessellation_cell_values(t, &a1, nullptr, &q1);
        vq_tessellation_cell_values(t0p, &a0, nullptr, &q0);
        bool same = std::memcmp(o1, o0, (m + 1) * sizeof *o1) == 0 &&
                    std::memcmp(v1, v0, o1[m] * sizeof *v1) == 0 && std::memcmp(a1, a0, m * sizeof *a1) == 0 &&
                    std::memcmp(q1, q0, m * sizeof *q1) == 0;
        CHECK(same, "%s: threads=1 and threads=0 differ", ds.name.c_str());
        vq_tessellation_free(t0p);
    }
    vq_tessellation_free(t);
}

int main() {
    double start = now_ms();
    std::printf("voronoi_quality %s vs CGAL %s\n", vq_version(), CGAL_VERSION_STR);

    // 1-2. Uniform random sites in the 3840x2160 box.
    for (size_t n : {10000, 100000}) {
        Dataset ds = uniform_random(n, n);
        run_dataset(ds);
        vq_tessellation* t = build_ours(ds, 1);
        if (t) {
            vq_quality_summary s;
            vq_tessellation_summary(t, 0, nullptr, &s);
            double ref = n == 10000 ? 0.629101293 : 0.629004954;
            std::printf("  q_all %zu uniform: ours %.9f, issue's CGAL reference (other generator) %.9f, diff %.2e\n", n,
                        s.mean, ref, s.mean - ref);
            CHECK(std::fabs(s.mean - 0.6291) < 0.003, "q_all sanity %.9f", s.mean);
            vq_tessellation_free(t);
        }
    }

    // 3. 100x100 square lattice, pixel-convention domain: every cell an exact unit square.
    {
        Expect ex;
        ex.unit_squares = true;
        run_dataset(square_lattice(100, 100), ex);
    }
    // 3b. The same lattice with the domain through the sites: sites on the border and corners,
    // Voronoi vertices on the border.
    {
        Dataset ds = square_lattice(60, 40);
        ds.name = "square lattice, sites on border";
        ds.domain = vq_rect{0, 0, 59, 39};
        run_dataset(ds, Expect{false, 4, 4});
    }
    // 3c. Rotated (45 degree) square lattice: (i + j, i - j), also all co-circular.
    {
        Dataset ds;
        ds.name = "rotated square lattice";
        ds.domain = vq_rect{-0.5, -60.5, 120.5, 60.5};
        for (int i = 0; i <= 60; i++)
            for (int j = -30; j <= 30; j++)
                if (i + j >= 0 && i + j <= 120 && i - j >= -60 && i - j <= 60)
                    ds.sites.push_back(vq_point{(double)(i + j), (double)(i - j)});
        run_dataset(ds);
    }
    // 4. Hexagonal lattice (rows offset by 1/2, spacing sqrt(3)/2): interior cells hexagons.
    // The domain avoids the Voronoi vertices (x = k/2, y = k h/3).
    {
        Dataset ds;
        ds.name = "hexagonal lattice";
        const double h = std::sqrt(3.0) / 2.0;
        int rows = 115, cols = 100;
        ds.domain = vq_rect{-0.25, -0.4, cols - 0.25, (rows - 1) * h + 0.4};
        for (int j = 0; j < rows; j++)
            for (int i = 0; i < cols; i++) ds.sites.push_back(vq_point{i + 0.5 * (j & 1), j * h});
        run_dataset(ds, Expect{false, 3, 6, true});
        // The same with x_min = -0.5 through the Voronoi vertices (-0.5, (2k+1) h) of the odd rows
        // (exactly for the ideal lattice; within 1e-16 for the rounded coordinates).
        ds.name = "hex lattice, border through vertices";
        ds.domain = vq_rect{-0.5, -0.5, (double)cols, rows * h};
        run_dataset(ds, Expect{false, 3, 6, false});
        // Minimal case of the same: 3 sites; the Voronoi vertex lies 3e-16 outside x = -0.5
        // (exactly), so the cell of site 1 has a border edge far shorter than one ulp of y.
        ds.name = "hex rows 4-6 (3 sites)";
        ds.sites = {{0.0, 4 * h}, {0.5, 5 * h}, {0.0, 6 * h}};
        ds.domain = vq_rect{-0.5, 3.0, 1.0, 6.0};
        run_dataset(ds, Expect{false, 3, 4, false});
    }
    // 5. Gaussian clusters.
    {
        Dataset ds;
        ds.name = "gaussian clusters 20k";
        ds.domain = box_4k();
        Rng r(77);
        std::vector<vq_point> centres;
        for (int k = 0; k < 25; k++) centres.push_back(vq_point{r.uniform(0, 3840), r.uniform(0, 2160)});
        while (ds.sites.size() < 20000) {
            const vq_point& c = centres[r.below(centres.size())];
            double sigma = 5.0 + 60.0 * ((&c - centres.data()) % 5) / 4.0;
            vq_point p{c.x + sigma * r.normal(), c.y + sigma * r.normal()};
            if (p.x >= 0 && p.x <= 3840 && p.y >= 0 && p.y <= 2160) ds.sites.push_back(p);
        }
        run_dataset(ds);
    }
    // 6. Sites on the border and at the corners (plus random interior sites).
    {
        Dataset ds;
        ds.name = "border and corners";
        ds.domain = box_4k();
        Rng r(6);
        for (vq_point c : {vq_point{0, 0}, vq_point{3840, 0}, vq_point{3840, 2160}, vq_point{0, 2160}})
            ds.sites.push_back(c);
        for (int k = 0; k < 300; k++) {
            ds.sites.push_back(vq_point{r.uniform(0, 3840), 0});
            ds.sites.push_back(vq_point{r.uniform(0, 3840), 2160});
            ds.sites.push_back(vq_point{0, r.uniform(0, 2160)});
            ds.sites.push_back(vq_point{3840, r.uniform(0, 2160)});
            ds.sites.push_back(vq_point{(double)(k * 12), 0});  // integer positions too
            ds.sites.push_back(vq_point{3840, (double)(k * 7)});
        }
        for (int k = 0; k < 3000; k++) ds.sites.push_back(vq_point{r.uniform(0, 3840), r.uniform(0, 2160)});
        run_dataset(ds);
    }
    // 6b. Only border sites (all on the hull, interior empty).
    {
        Dataset ds;
        ds.name = "border only";
        ds.domain = box_4k();
        Rng r(66);
        for (int k = 0; k < 500; k++) {
            ds.sites.push_back(vq_point{r.uniform(0, 3840), 0});
            ds.sites.push_back(vq_point{0, r.uniform(0, 2160)});
            ds.sites.push_back(vq_point{r.uniform(0, 3840), 2160});
        }
        run_dataset(ds);
    }
    // 7. All collinear: exact diagonal, horizontal, vertical; collinear plus one point.
    run_dataset(collinear_diagonal(2000, 7));
    {
        Dataset ds;
        ds.name = "collinear horizontal 1000";
        ds.domain = box_4k();
        Rng r(71);
        for (int k = 0; k < 1000; k++) ds.sites.push_back(vq_point{r.uniform(0, 3840), 1000.25});
        run_dataset(ds);
        ds.name = "collinear vertical 1000";
        for (auto& p : ds.sites) p = vq_point{1234.5, p.x * (2160.0 / 3840.0)};
        run_dataset(ds);
        ds.name = "collinear on the border y=0";
        for (auto& p : ds.sites) p = vq_point{p.y * (3840.0 / 2160.0), 0};
        run_dataset(ds);
    }
    {
        Dataset ds = collinear_diagonal(2000, 8);
        ds.name = "collinear 2000 plus one point";
        ds.sites.push_back(vq_point{3000, 100});
        run_dataset(ds);
    }
    // 7b. Nearly collinear: the box diagonal with rounded coordinates (not exactly collinear).
    {
        Dataset ds;
        ds.name = "nearly collinear diagonal 2000";
        ds.domain = box_4k();
        for (int k = 0; k < 2000; k++) ds.sites.push_back(vq_point{3840.0 * k / 1999.0, 2160.0 * k / 1999.0});
        run_dataset(ds);
    }
    // 8. 1 and 2 sites.
    {
        Dataset ds;
        ds.domain = box_4k();
        ds.name = "1 site";
        ds.sites = {{100.5, 2000}};
        run_dataset(ds, Expect{false, 4, 4});
        ds.name = "2 sites";
        ds.sites = {{100.5, 2000}, {3000, 10}};
        run_dataset(ds);
        ds.name = "2 sites, vertical bisector";
        ds.sites = {{1000, 500}, {2000, 500}};
        run_dataset(ds, Expect{false, 4, 4});
        ds.name = "3 sites, corners";
        ds.sites = {{0, 0}, {3840, 2160}, {3840, 0}};
        run_dataset(ds);
    }
    // 9. A few duplicates, including 0.0 / -0.0.
    {
        Dataset ds = uniform_random(5000, 9);
        ds.name = "duplicates";
        Rng r(99);
        for (int k = 0; k < 300; k++) ds.sites.push_back(ds.sites[r.below(5000)]);
        ds.sites.push_back(vq_point{0.0, 100.0});
        ds.sites.push_back(vq_point{-0.0, 100.0});
        ds.sites.push_back(vq_point{-0.0, -0.0});
        ds.sites.push_back(vq_point{0.0, 0.0});
        for (size_t i = ds.sites.size(); i > 1; i--) std::swap(ds.sites[i - 1], ds.sites[r.below(i)]);
        run_dataset(ds);
    }
    // 10. Co-circular rings: the 12 integer points on circles of radius 5 and 20 of radius 25
    // around integer centres (with and without the centre).
    {
        Dataset ds;
        ds.name = "co-circular rings";
        ds.domain = box_4k();
        int ring25[][2] = {{0, 25}, {7, 24}, {15, 20}, {20, 15}, {24, 7}, {25, 0}};
        for (int cy = 100; cy < 2100; cy += 120)
            for (int cx = 100; cx < 3800; cx += 120) {
                bool with_centre = ((cx + cy) / 120) % 2 == 0;
                if (with_centre) ds.sites.push_back(vq_point{(double)cx, (double)cy});
                for (auto& q : ring25)
                    for (int sx : {1, -1})
                        for (int sy : {1, -1}) {
                            if ((q[0] == 0 && sx < 0) || (q[1] == 0 && sy < 0)) continue;
                            ds.sites.push_back(vq_point{(double)(cx + sx * q[0]), (double)(cy + sy * q[1])});
                        }
            }
        run_dataset(ds);
    }
    // 11. Large offset: uniform sites in a box at 1e9.
    {
        Dataset ds = uniform_random(10000, 11, vq_rect{1e9, 1e9, 1e9 + 3840, 1e9 + 2160});
        ds.name = "uniform 10000 at offset 1e9";
        run_dataset(ds);
    }
    // 12. Integer grid jittered by tiny amounts: many near-co-circular (not exactly) quadruples.
    {
        Dataset ds;
        ds.name = "near-lattice (jitter 1e-9)";
        ds.domain = vq_rect{-0.5, -0.5, 99.5, 99.5};
        Rng r(12);
        for (int j = 0; j < 100; j++)
            for (int i = 0; i < 100; i++) ds.sites.push_back(vq_point{i + 1e-9 * r.uniform(), j + 1e-9 * r.uniform()});
        run_dataset(ds);
    }

    double total = now_ms() - start;
    std::printf("total %.1f s\n", total / 1000.0);
    if (g_failures) {
        std::printf("test_cgal_voronoi: %d FAILURES\n", g_failures);
        return 1;
    }
    std::printf("test_cgal_voronoi: all comparisons passed\n");
    return 0;
}
