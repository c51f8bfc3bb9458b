// Benchmark: clipped Voronoi tessellation with cell areas, perimeters and q, CGAL vs ours.
//
// CGAL side (the fast standard approach): Delaunay_triangulation_2 (Epick) range insert (with
// info), then for every vertex the ring of circumcentres t.dual(face) of its incident faces,
// clipped to the box when it crosses it; hull vertices (unbounded cells) clip the box by the
// bisectors of their neighbours; dimension 1 (collinear) uses the previous/next site. Polygons are
// stored in flat arrays with area, perimeter and q, like ours.
// Ours: vq_tessellation_new (threads = 1, 2, 0) and the per-cell value arrays; the speedup
// over one thread at 2 threads and, where the machine has that many CPUs, at 4 and 8.
//
// Every (data set, implementation) pair runs in its own forked child, which generates the data
// itself; the parent reads the child's peak RSS from wait4(). Times are medians of 3-5 runs.
// For each data set it also prints our vq_tessellation_construction_stats (vertices certified
// by double-double, vertices and areas computed exactly, collapsed edges).
//
// Usage: bench_tessellation [NAME [IMPL]]
//   NAME  runs only the data sets whose name contains it ("lattice", "hex", "uniform 1M", ...)
//   IMPL  cgal | framed | <threads>: one run of that implementation on the first matching data
//         set, in this process (no fork), for instruction counts, e.g.
//         valgrind --tool=callgrind c_tests/build/bench_tessellation "lattice 1000" cgal
#include <CGAL/Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include "vq_cgal_common.hpp"

#include <sys/resource.h>
#include <sys/time.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>

typedef CGAL::Exact_predicates_inexact_constructions_kernel K;
typedef CGAL::Triangulation_vertex_base_with_info_2<unsigned, K> Vb;
typedef CGAL::Triangulation_data_structure_2<Vb> Tds;
typedef CGAL::Delaunay_triangulation_2<K, Tds> DT;
typedef K::Point_2 Point;

using namespace vqc;

enum Kind { UNIFORM, COLLINEAR, COLLINEAR_PLUS_ONE, LATTICE, HOLED_LATTICE, HEX_LATTICE };
struct Spec {
    const char* name;
    Kind kind;
    size_t n;
};

static Dataset make(const Spec& s) {
    switch (s.kind) {
        case UNIFORM: return uniform_random(s.n, s.n);
        case COLLINEAR: return collinear_diagonal(s.n, 5);
        case COLLINEAR_PLUS_ONE: {
            Dataset d = collinear_diagonal(s.n, 5);
            d.sites.push_back(vq_point{3000.0, 100.0});
            return d;
        }
        case LATTICE: return square_lattice((int)s.n, (int)s.n);
        case HOLED_LATTICE: {
            // The n x n lattice with 20% of its sites removed (fixed seed): co-circular squares
            // next to the larger empty circles of the holes.
            Dataset d = square_lattice((int)s.n, (int)s.n);
            Rng r(7);
            std::vector<vq_point> kept;
            kept.reserve(d.sites.size());
            for (const vq_point& p : d.sites)
                if (r.uniform() >= 0.2) kept.push_back(p);
            d.sites.swap(kept);
            return d;
        }
        case HEX_LATTICE: {
            // n columns, rows sqrt(3)/2 apart, odd rows shifted by 1/2 (as in
            // test_cgal_voronoi.cpp): interior cells are hexagons (rounded: not co-circular).
            Dataset d;
            const double h = std::sqrt(3.0) / 2.0;
            int cols = (int)s.n, rows = (int)(s.n / h);
            d.domain = vq_rect{-0.25, -0.4, cols - 0.25, (rows - 1) * h + 0.4};
            d.sites.reserve((size_t)rows * cols);
            for (int j = 0; j < rows; j++)
                for (int i = 0; i < cols; i++) d.sites.push_back(vq_point{i + 0.5 * (j & 1), j * h});
            return d;
        }
    }
    return Dataset();
}

struct Result {
    double ms = 0, insert_ms = 0, cells_ms = 0;
    double qsum = 0;
    long base_rss_kb = 0;
    int reps = 0;
    size_t sites = 0;
    vq_construction_stats stats{};
};

static double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

// Flat output of the CGAL side.
struct Flat {
    std::vector<uint32_t> offsets, cell;
    std::vector<P2> verts;
    std::vector<double> area, perim, q;
};

static void store(Flat& F, unsigned cell, std::vector<P2>& p) {
    dedup(p);
    PolyStats s = poly_stats(p);
    F.cell.push_back(cell);
    F.verts.insert(F.verts.end(), p.begin(), p.end());
    F.offsets.push_back((uint32_t)F.verts.size());
    F.area.push_back(s.area);
    F.perim.push_back(s.perimeter);
    F.q.push_back(s.quality);
}

// framed: also insert 4 far dummy sites (a diamond at 3 box diagonals from the centre), so that
// every real site has a closed ring of circumcentres (clipped cells are unchanged: any point of
// the box is closer to every real site than to a dummy) and CGAL never works in dimension 1.
static void cgal_run(const Dataset& ds, bool framed, double& insert_ms, double& cells_ms, double& qsum) {
    double t0 = now_ms();
    size_t n = ds.sites.size();
    std::vector<std::pair<Point, unsigned>> pts(n);
    for (size_t i = 0; i < n; i++) pts[i] = {Point(ds.sites[i].x, ds.sites[i].y), (unsigned)i};
    if (framed) {
        const vq_rect& r = ds.domain;
        double cx = 0.5 * (r.x_min + r.x_max), cy = 0.5 * (r.y_min + r.y_max);
        double D = 3.0 * std::hypot(r.x_max - r.x_min, r.y_max - r.y_min);
        for (P2 q : {P2{cx - D, cy}, P2{cx + D, cy}, P2{cx, cy - D}, P2{cx, cy + D}})
            pts.push_back({Point(q.x, q.y), ~0u});
    }
    DT t;
    t.insert(pts.begin(), pts.end());
    double t1 = now_ms();

    const vq_rect& d = ds.domain;
    Flat F;
    size_t m = t.number_of_vertices();
    F.offsets.reserve(m + 1);
    F.offsets.push_back(0);
    F.cell.reserve(m);
    F.verts.reserve(7 * m);
    F.area.reserve(m);
    F.perim.reserve(m);
    F.q.reserve(m);
    std::vector<P2> a, b;
    auto box = [&](std::vector<P2>& out) {
        out.assign({{d.x_min, d.y_min}, {d.x_max, d.y_min}, {d.x_max, d.y_max}, {d.x_min, d.y_max}});
    };
    auto clip_bis = [&](P2 s, P2 w) {
        // |x - s| <= |x - w|  <=>  (w - s) . x <= (|w|^2 - |s|^2) / 2
        P2 nrm{w.x - s.x, w.y - s.y};
        double c = 0.5 * ((w.x * w.x + w.y * w.y) - (s.x * s.x + s.y * s.y));
        double axis = nrm.y == 0 ? 0.5 * (s.x + w.x) : 0.5 * (s.y + w.y);
        clip(a, nrm, c, axis, b);
        std::swap(a, b);
    };
    if (t.dimension() < 2) {
        std::vector<std::vector<unsigned>> nb(n);
        for (auto e = t.finite_edges_begin(); e != t.finite_edges_end(); ++e) {
            unsigned u = e->first->vertex(DT::cw(e->second))->info(), v = e->first->vertex(DT::ccw(e->second))->info();
            nb[u].push_back(v);
            nb[v].push_back(u);
        }
        for (auto v = t.finite_vertices_begin(); v != t.finite_vertices_end(); ++v) {
            unsigned c = v->info();
            P2 s{ds.sites[c].x, ds.sites[c].y};
            box(a);
            for (unsigned w : nb[c]) clip_bis(s, P2{ds.sites[w].x, ds.sites[w].y});
            store(F, c, a);
        }
    } else {
        for (auto v = t.finite_vertices_begin(); v != t.finite_vertices_end(); ++v) {
            if (v->info() == ~0u) continue;  // a dummy frame site
            P2 s{v->point().x(), v->point().y()};
            a.clear();
            bool hull = false, inside = true;
            DT::Face_circulator fc = t.incident_faces(v), done = fc;
            do {
                if (t.is_infinite(fc)) {
                    hull = true;
                    break;
                }
                Point c = t.dual(fc);
                P2 p{c.x(), c.y()};
                inside &= p.x >= d.x_min && p.x <= d.x_max && p.y >= d.y_min && p.y <= d.y_max;
                a.push_back(p);
            } while (++fc != done);
            if (hull) {
                box(a);
                DT::Vertex_circulator vc = t.incident_vertices(v), vdone = vc;
                do {
                    if (!t.is_infinite(vc)) clip_bis(s, P2{vc->point().x(), vc->point().y()});
                } while (++vc != vdone);
            } else if (!inside) {
                clip(a, P2{1, 0}, d.x_max, d.x_max, b), std::swap(a, b);
                clip(a, P2{-1, 0}, -d.x_min, d.x_min, b), std::swap(a, b);
                clip(a, P2{0, 1}, d.y_max, d.y_max, b), std::swap(a, b);
                clip(a, P2{0, -1}, -d.y_min, d.y_min, b), std::swap(a, b);
            }
            store(F, v->info(), a);
        }
    }
    double t2 = now_ms();
    insert_ms = t1 - t0;
    cells_ms = t2 - t1;
    qsum = 0;
    for (double x : F.q) qsum += x;
}

static void ours_run(const Dataset& ds, uint32_t threads, double& ms, double& qsum, vq_construction_stats* stats) {
    vq_tessellation_options o = vq_tessellation_options_default();
    o.threads = threads;
    double t0 = now_ms();
    vq_tessellation* t = nullptr;
    vq_status st = vq_tessellation_new(ds.sites.data(), ds.sites.size(), ds.domain, &o, &t);
    if (st != VQ_STATUS_OK) {
        std::fprintf(stderr, "vq_tessellation_new: %s\n", vq_last_error_message());
        std::exit(2);
    }
    const double *areas, *perims, *qs;
    vq_tessellation_cell_values(t, &areas, &perims, &qs);
    double t1 = now_ms();
    size_t m = 0;
    vq_tessellation_cell_count(t, &m);
    qsum = 0;
    for (size_t i = 0; i < m; i++) qsum += qs[i];
    ms = t1 - t0;
    stats->struct_size = sizeof *stats;
    vq_tessellation_construction_stats(t, stats);
    vq_tessellation_free(t);
}

// impl: -1 = CGAL, -2 = CGAL framed, otherwise ours with that many threads.
static Result child_run(const Spec& s, int impl, int max_reps = 5) {
    Dataset ds = make(s);
    Result r;
    r.sites = ds.sites.size();
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    r.base_rss_kb = ru.ru_maxrss;
    int reps = s.n >= 1000000 || (s.kind >= LATTICE && s.n >= 1000) ? 3 : 5;
    reps = std::min(reps, max_reps);
    std::vector<double> tot, ins, cel;
    for (int k = 0; k < reps; k++) {
        double a = 0, b = 0, q = 0;
        if (impl < 0) {
            cgal_run(ds, impl == -2, a, b, q);
            ins.push_back(a);
            cel.push_back(b);
            tot.push_back(a + b);
        } else {
            ours_run(ds, (uint32_t)impl, a, q, &r.stats);
            tot.push_back(a);
        }
        r.qsum = q;
        r.reps++;
        if (a + b > 5000) break;  // a pathological (quadratic) case: one run is enough
    }
    r.ms = median(tot);
    if (impl < 0) {
        r.insert_ms = median(ins);
        r.cells_ms = median(cel);
    }
    return r;
}

struct Measured {
    Result r;
    long peak_kb = 0;
    bool ok = false;
};

static Measured measure(const Spec& s, int impl) {
    std::fflush(stdout);
    int fds[2];
    if (pipe(fds) != 0) std::abort();
    pid_t pid = fork();
    if (pid == 0) {
        close(fds[0]);
        Result r = child_run(s, impl);
        ssize_t w = write(fds[1], &r, sizeof r);
        (void)w;
        close(fds[1]);
        _exit(0);
    }
    close(fds[1]);
    Measured m;
    ssize_t got = read(fds[0], &m.r, sizeof m.r);
    close(fds[0]);
    int status = 0;
    struct rusage ru;
    std::memset(&ru, 0, sizeof ru);
    wait4(pid, &status, 0, &ru);
    m.peak_kb = ru.ru_maxrss;
    m.ok = got == (ssize_t)sizeof m.r && WIFEXITED(status) && WEXITSTATUS(status) == 0;
    return m;
}

int main(int argc, char** argv) {
    const char* filter = argc > 1 ? argv[1] : "";
    const char* only = argc > 2 ? argv[2] : nullptr;
    std::printf("voronoi_quality %s vs CGAL %s; %ld online CPUs; medians of 3-5 runs, each implementation in its own child process\n",
                vq_version(), CGAL_VERSION_STR, sysconf(_SC_NPROCESSORS_ONLN));
    std::vector<Spec> specs = {
        {"uniform 10k", UNIFORM, 10000},
        {"uniform 100k", UNIFORM, 100000},
        {"uniform 200k", UNIFORM, 200000},
        {"uniform 1M", UNIFORM, 1000000},
        {"collinear 100k", COLLINEAR, 100000},
        {"collinear 100k + 1 point", COLLINEAR_PLUS_ONE, 100000},
        {"lattice 1000x1000", LATTICE, 1000},
        {"holed lattice 1000x1000", HOLED_LATTICE, 1000},
        {"hex lattice 1000x1154", HEX_LATTICE, 1000},
    };
    {
        std::vector<Spec> keep;
        for (const Spec& s : specs)
            if (std::strstr(s.name, filter)) keep.push_back(s);
        specs.swap(keep);
    }
    if (specs.empty()) {
        std::fprintf(stderr, "no data set matches \"%s\"\n", filter);
        return 2;
    }
    if (only) {
        // One run in this process, for valgrind --tool=callgrind.
        const Spec& s = specs[0];
        int impl = !std::strcmp(only, "cgal") ? -1 : !std::strcmp(only, "framed") ? -2 : std::atoi(only);
        Result r = child_run(s, impl, 1);
        std::printf("%s (%zu sites), %s: %.1f ms, q_all %.9f", s.name, r.sites, only, r.ms, r.qsum / r.sites);
        if (impl >= 0)
            std::printf(", double-double vertices %llu, exact vertices %llu, exact areas %llu, collapsed edges %llu",
                        (unsigned long long)r.stats.double_double_vertices, (unsigned long long)r.stats.exact_vertices,
                        (unsigned long long)r.stats.exact_areas, (unsigned long long)r.stats.collapsed_edges);
        std::printf("\n");
        return 0;
    }
    std::printf("\n%-26s %8s | %9s %9s %9s | %9s %6s | %9s %6s | %9s %6s | %9s %9s %9s %9s\n", "data set", "sites",
                "CGAL ins", "CGAL cell", "CGAL ms", "ours 1t", "ratio", "ours 2t", "ratio", "ours 0t", "ratio",
                "RSS CGAL", "RSS 1t", "RSS 2t", "RSS base");
    for (const Spec& s : specs) {
        Measured c = measure(s, -1);
        Measured cf = measure(s, -2);
        Measured o1 = measure(s, 1);
        Measured o2 = measure(s, 2);
        Measured o0 = measure(s, 0);
        size_t n = o1.r.sites;
        if (!(c.ok && o1.ok && o2.ok && o0.ok)) {
            std::printf("%-26s %8zu | a child failed (CGAL %d, ours %d %d %d)\n", s.name, n, c.ok, o1.ok, o2.ok, o0.ok);
            continue;
        }
        std::printf("%-26s %8zu | %9.1f %9.1f %9.1f | %9.1f %6.3f | %9.1f %6.3f | %9.1f %6.3f | %7.1fMB %7.1fMB %7.1fMB %7.1fMB\n",
                    s.name, n, c.r.insert_ms, c.r.cells_ms, c.r.ms, o1.r.ms, o1.r.ms / c.r.ms, o2.r.ms,
                    o2.r.ms / c.r.ms, o0.r.ms, o0.r.ms / c.r.ms, c.peak_kb / 1024.0, o1.peak_kb / 1024.0,
                    o2.peak_kb / 1024.0, c.r.base_rss_kb / 1024.0);
        std::printf("%-26s %8s   CGAL framed (4 far dummy sites): %.1f + %.1f = %.1f ms, ours 1t / framed = %.3f, 2t / framed = %.3f, RSS %.1fMB\n",
                    "", "", cf.r.insert_ms, cf.r.cells_ms, cf.r.ms, o1.r.ms / cf.r.ms, o2.r.ms / cf.r.ms, cf.peak_kb / 1024.0);
        std::printf("%-26s %8s   q_all CGAL %.9f, CGAL framed %.9f, ours %.9f; runs: CGAL %d, ours %d\n", "", "",
                    c.r.qsum / n, cf.r.qsum / n, o1.r.qsum / n, c.r.reps, o1.r.reps);
        {
            // Scaling: the speedup over one thread at 2 threads, and at 4 and 8 where the
            // machine has that many CPUs (a dedicated pool of that size each time).
            long cpus = sysconf(_SC_NPROCESSORS_ONLN);
            std::printf("%-26s %8s   speedup over 1 thread: 2t %.2f, 0t (all %ld CPUs) %.2f", "", "",
                        o1.r.ms / o2.r.ms, cpus, o1.r.ms / o0.r.ms);
            for (uint32_t k : {4u, 8u}) {
                if (cpus < (long)k) {
                    std::printf(", %ut not measured (%ld online CPUs)", k, cpus);
                    continue;
                }
                Measured ok = measure(s, (int)k);
                if (ok.ok)
                    std::printf(", %ut %.2f (RSS %.1fMB)", k, o1.r.ms / ok.r.ms, ok.peak_kb / 1024.0);
                else
                    std::printf(", %ut failed", k);
            }
            std::printf("\n");
        }
        const vq_construction_stats& st = o1.r.stats;
        std::printf("%-26s %8s   ours: double-double vertices %llu, exact vertices %llu, exact areas %llu, collapsed edges %llu\n",
                    "", "", (unsigned long long)st.double_double_vertices, (unsigned long long)st.exact_vertices,
                    (unsigned long long)st.exact_areas, (unsigned long long)st.collapsed_edges);
    }
    std::printf("\nratio = ours / CGAL (insert + cells). RSS = peak resident set of the child (ru_maxrss via wait4),\n"
                "including the generated input; RSS base = the child's peak after generating the input, before any run.\n");
    return 0;
}
