// The tessellation against CGAL's exact kernel (Exact_predicates_exact_constructions_kernel):
// every cell clipped exactly (the domain cut by the bisector of each Delaunay neighbour, in
// CGAL's exact number type), converted to double at the end, on near-degenerate input (issue
// 12): near-duplicate pairs, clusters far apart, 1e12 offsets with tiny cells, ulp-spaced grids,
// collinear ulp triples, decimal lattices with holes and the reproducers.
//
// With edge_tolerance = 0 (the exact diagram of the double inputs), per cell: the vertex count
// equal, every vertex within 2 ulps of an exact one (decided in exact arithmetic), relative
// area error <= 1e-12, the same neighbours; per data set: areas summing to the rectangle
// within 1e-12 and symmetric neighbour lists. The figures measured are printed.

#include <CGAL/Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "voronoi_quality.h"
#include "vq_checkf.hpp"

typedef CGAL::Exact_predicates_exact_constructions_kernel K;
typedef K::FT FT;
typedef CGAL::Triangulation_vertex_base_with_info_2<unsigned, K> Vb;
typedef CGAL::Triangulation_data_structure_2<Vb> Tds;
typedef CGAL::Delaunay_triangulation_2<K, Tds> DT;


struct EP {
    FT x, y;
};

struct Dataset {
    std::string name;
    std::vector<vq_point> sites;
    vq_rect domain;
};

// The exact cell of site c: the domain clipped by the bisector of each Delaunay neighbour
// (keep |p - s|^2 <= |p - w|^2); labels: neighbour index, or -1 on the border.
static std::vector<std::pair<EP, int>> exact_cell(const std::vector<EP>& s, size_t c,
                                                  const std::vector<unsigned>& nb, const vq_rect& d) {
    std::vector<std::pair<EP, int>> poly = {{{FT(d.x_min), FT(d.y_min)}, -1},
                                            {{FT(d.x_max), FT(d.y_min)}, -1},
                                            {{FT(d.x_max), FT(d.y_max)}, -1},
                                            {{FT(d.x_min), FT(d.y_max)}, -1}};
    const EP& a = s[c];
    for (unsigned j : nb) {
        const EP& w = s[j];
        FT dx = w.x - a.x, dy = w.y - a.y;
        FT k = w.x * w.x + w.y * w.y - a.x * a.x - a.y * a.y;
        auto f = [&](const EP& p) { return FT(2) * (dx * p.x + dy * p.y) - k; };
        std::vector<FT> fs;
        for (auto& v : poly) fs.push_back(f(v.first));
        std::vector<std::pair<EP, int>> out;
        size_t n = poly.size();
        for (size_t i = 0; i < n; i++) {
            size_t i1 = (i + 1) % n;
            CGAL::Sign s0 = CGAL::sign(fs[i]), s1 = CGAL::sign(fs[i1]);
            if (s0 != CGAL::POSITIVE) out.push_back({poly[i].first, (s0 == CGAL::ZERO && s1 == CGAL::POSITIVE) ? (int)j : poly[i].second});
            if ((s0 == CGAL::NEGATIVE && s1 == CGAL::POSITIVE) || (s0 == CGAL::POSITIVE && s1 == CGAL::NEGATIVE)) {
                FT t = fs[i] / (fs[i] - fs[i1]);
                const EP &p = poly[i].first, &q = poly[i1].first;
                out.push_back({{p.x + t * (q.x - p.x), p.y + t * (q.y - p.y)}, s0 == CGAL::NEGATIVE ? (int)j : poly[i].second});
            }
        }
        poly.swap(out);
    }
    return poly;
}

static double ulp(double v) {
    double a = std::fabs(v);
    return std::nextafter(a, INFINITY) - a;
}

struct Figures {
    size_t cells = 0, count_mismatch = 0, far_vertices = 0, neighbour_mismatch = 0;
    double max_area_rel = 0;
};

static void run(const Dataset& ds) {
    // Distinct sites, in input order.
    std::map<std::pair<double, double>, unsigned> id;
    std::vector<vq_point> site;
    std::vector<unsigned> distinct(ds.sites.size());
    for (size_t i = 0; i < ds.sites.size(); i++) {
        auto key = std::make_pair(ds.sites[i].x + 0.0, ds.sites[i].y + 0.0);
        auto it = id.find(key);
        if (it == id.end()) {
            it = id.emplace(key, (unsigned)site.size()).first;
            site.push_back(vq_point{key.first, key.second});
        }
        distinct[i] = it->second;
    }
    size_t m = site.size();
    std::vector<EP> es(m);
    for (size_t c = 0; c < m; c++) es[c] = EP{FT(site[c].x), FT(site[c].y)};
    // Delaunay neighbours (every site when the triangulation is degenerate: collinear input).
    std::vector<std::vector<unsigned>> nb(m);
    std::vector<std::pair<K::Point_2, unsigned>> pts;
    for (size_t c = 0; c < m; c++) pts.push_back({K::Point_2(site[c].x, site[c].y), (unsigned)c});
    DT t;
    t.insert(pts.begin(), pts.end());
    if (t.dimension() == 2) {
        for (auto e = t.finite_edges_begin(); e != t.finite_edges_end(); ++e) {
            unsigned u = e->first->vertex(DT::cw(e->second))->info(), v = e->first->vertex(DT::ccw(e->second))->info();
            nb[u].push_back(v);
            nb[v].push_back(u);
        }
    } else {
        for (size_t c = 0; c < m; c++)
            for (size_t w = 0; w < m; w++)
                if (w != c) nb[c].push_back((unsigned)w);
    }

    vq_tessellation_options o = vq_tessellation_options_default();
    o.threads = 1;
    o.edge_tolerance = 0.0;
    vq_tessellation* tess = nullptr;
    if (vq_tessellation_new(ds.sites.data(), ds.sites.size(), ds.domain, &o, &tess) != VQ_STATUS_OK) {
        CHECK(false, "%s: vq_tessellation_new: %s", ds.name.c_str(), vq_last_error_message());
        return;
    }
    Figures F;
    double area_sum = 0;
    std::vector<size_t> cell_of(m);
    for (size_t i = 0; i < ds.sites.size(); i++) vq_tessellation_site_cell(tess, i, &cell_of[distinct[i]]);
    for (size_t c = 0; c < m; c++) {
        auto poly = exact_cell(es, c, nb[c], ds.domain);
        vq_cell cell;
        vq_tessellation_cell(tess, cell_of[c], &cell);
        F.cells++;
        area_sum += cell.area;
        FT a2(0);
        for (size_t k = 0; k < poly.size(); k++) {
            const EP &p = poly[k].first, &q = poly[(k + 1) % poly.size()].first;
            a2 += p.x * q.y - q.x * p.y;
        }
        // to_double of a lazy number is the midpoint of its interval approximation, which a
        // long chain of operations widens: force the exact value first.
        FT area_ft = a2 / FT(2);
        area_ft.exact();
        double area = CGAL::to_double(area_ft);
        double rel = std::fabs(cell.area - area) / area;
        if (rel > 1e-12 && F.max_area_rel <= 1e-12)
            std::printf("  %s: site (%.17g, %.17g) n %zu on_border %d: area %.17g, exact %.17g\n", ds.name.c_str(),
                        site[c].x, site[c].y, cell.vertex_count, (int)cell.on_border, cell.area, area);
        if (rel > 1e-12 && F.max_area_rel <= 1e-12) {
            for (auto& e : poly) {
                e.first.x.exact();
                e.first.y.exact();
                std::printf("    exact (%.17g, %.17g)\n", CGAL::to_double(e.first.x), CGAL::to_double(e.first.y));
            }
            for (size_t k = 0; k < cell.vertex_count; k++) std::printf("    ours (%.17g, %.17g)\n", cell.vertices[k].x, cell.vertices[k].y);
        }
        F.max_area_rel = std::max(F.max_area_rel, rel);
        if (cell.vertex_count != poly.size()) {
            if (F.count_mismatch++ < 3)
                std::printf("  %s: site (%.17g, %.17g): %zu vertices, exact %zu\n", ds.name.c_str(), site[c].x,
                            site[c].y, cell.vertex_count, poly.size());
        }
        // Every vertex within 2 ulps (per coordinate, decided exactly) of an exact vertex.
        for (size_t k = 0; k < cell.vertex_count; k++) {
            vq_point v = cell.vertices[k];
            bool ok = false;
            for (auto& e : poly) {
                FT dx = FT(v.x) - e.first.x, dy = FT(v.y) - e.first.y;
                FT ux(2 * ulp(v.x)), uy(2 * ulp(v.y));
                if (CGAL::abs(dx) <= ux && CGAL::abs(dy) <= uy) {
                    ok = true;
                    break;
                }
            }
            if (!ok) F.far_vertices++;
        }
        std::set<size_t> want, got;
        for (auto& e : poly)
            if (e.second >= 0) want.insert(cell_of[e.second]);
        for (size_t k = 0; k < cell.vertex_count; k++)
            if (cell.edge_labels[k] >= 0) got.insert((size_t)cell.edge_labels[k]);
        if (want != got) F.neighbour_mismatch++;
    }
    // Symmetric neighbours.
    size_t asym = 0, cells = 0;
    vq_tessellation_cell_count(tess, &cells);
    for (size_t c = 0; c < cells; c++) {
        vq_cell a;
        vq_tessellation_cell(tess, c, &a);
        for (size_t k = 0; k < a.vertex_count; k++) {
            if (a.edge_labels[k] < 0) continue;
            vq_cell b;
            vq_tessellation_cell(tess, (size_t)a.edge_labels[k], &b);
            bool back = false;
            for (size_t j = 0; j < b.vertex_count; j++) back |= b.edge_labels[j] == (int32_t)c;
            if (!back) asym++;
        }
    }
    double dom = (ds.domain.x_max - ds.domain.x_min) * (ds.domain.y_max - ds.domain.y_min);
    std::printf("%-36s cells %5zu  n mismatches %zu  vertices beyond 2 ulps %zu  neighbour mismatches %zu  "
                "one-sided %zu  max area rel err %.2e  area sum rel err %.2e\n",
                ds.name.c_str(), F.cells, F.count_mismatch, F.far_vertices, F.neighbour_mismatch, asym,
                F.max_area_rel, std::fabs(area_sum - dom) / dom);
    CHECK(F.count_mismatch == 0, "%s: vertex counts differ from the exact cells", ds.name.c_str());
    CHECK(F.far_vertices == 0, "%s: vertices beyond 2 ulps of the exact ones", ds.name.c_str());
    CHECK(F.neighbour_mismatch == 0, "%s: neighbours differ", ds.name.c_str());
    CHECK(asym == 0, "%s: one-sided neighbour labels", ds.name.c_str());
    CHECK(F.max_area_rel <= 1e-12, "%s: area relative error %.3e", ds.name.c_str(), F.max_area_rel);
    CHECK(std::fabs(area_sum - dom) <= 1e-12 * dom, "%s: areas sum to %.17g, domain %.17g", ds.name.c_str(),
          area_sum, dom);
    vq_tessellation_free(tess);
}

struct Rng {
    uint64_t s;
    double next() {
        s = s * 6364136223846793005ull + 1442695040888963407ull;
        return (double)(s >> 11) / 9007199254740992.0;
    }
};

int main() {
    std::printf("voronoi_quality %s vs CGAL %s exact constructions (edge_tolerance 0)\n", vq_version(),
                CGAL_VERSION_STR);
    // The reproducers.
    run({"F1 close pair", {{786.28303796307637, 26.918374125765784}, {802.94672933970435, 7.126603473491917},
                           {802.94672933970435, 7.1266034734929153}}, {0, 0, 1000, 1000}});
    run({"F2 1e12 offset", {{1000000000000.0475, 1000000000000.1421}, {1000000000000.0215, 1000000000000.1224},
                            {1000000000000.0179, 1000000000000.2346}}, {1e12, 1e12, 1e12 + 1, 1e12 + 1}});
    run({"F2 collinear ulp triple", {{1.0000000000000004, 1.0000000000000002}, {1.0000000000000007, 1.0000000000000002},
                                     {1.0000000000000002, 1.0000000000000002}}, {0, 0, 2, 2}});
    for (int e : {12, 9, 6, 4}) {
        Rng r{(uint64_t)e};
        Dataset ds{"near-duplicate pairs d=1e-" + std::to_string(e), {}, {0, 0, 1000, 1000}};
        double d = std::pow(10.0, -e);
        for (int i = 0; i < 150; i++) {
            double x = 1 + r.next() * 998, y = 1 + r.next() * 998, a = r.next() * 6.283185307179586;
            ds.sites.push_back({x, y});
            ds.sites.push_back({x + d * std::cos(a), y + d * std::sin(a)});
        }
        run(ds);
    }
    {
        Rng r{7};
        Dataset ds{"clusters near (1,1) and (1e6,1e6)", {}, {0, 0, 1e6 + 2, 1e6 + 2}};
        for (int i = 0; i < 200; i++) {
            double o = i % 2 ? 1e6 : 1.0;
            ds.sites.push_back({o + r.next(), o + r.next()});
        }
        run(ds);
    }
    {
        Rng r{8};
        Dataset ds{"1e12 offsets, tiny cells", {}, {1e12, 1e12, 1e12 + 1, 1e12 + 1}};
        for (int i = 0; i < 200; i++) ds.sites.push_back({1e12 + r.next(), 1e12 + r.next()});
        run(ds);
    }
    {
        Dataset ds{"ulp-spaced 6x6 grid", {}, {0, 0, 2, 2}};
        double x = 1.0;
        for (int i = 0; i < 6; i++, x = std::nextafter(x, 2.0)) {
            double y = 1.0;
            for (int j = 0; j < 6; j++, y = std::nextafter(y, 2.0)) ds.sites.push_back({x, y});
        }
        run(ds);
    }
    {
        Dataset ds{"lattice 0.1 with 20% holes", {}, {-0.05, -0.05, 1.65, 1.65}};
        Rng r{9};
        for (int j = 0; j < 17; j++)
            for (int i = 0; i < 17; i++)
                if (r.next() >= 0.2) ds.sites.push_back({i * 0.1, j * 0.1});
        run(ds);
    }
    if (g_failures) {
        std::printf("test_cgal_exact: %d failures\n", g_failures);
        return 1;
    }
    std::printf("test_cgal_exact: all checks passed\n");
    return 0;
}
