// Shared helpers of the CGAL comparison test and benchmark: a fixed-seed generator, the test
// data sets, and an independent (CGAL-side) clipped-polygon toolkit.
//
// Everything here is deliberately independent of the library's algorithm: it only uses the
// public C API types (vq_point, vq_rect).
#ifndef VQ_CGAL_COMMON_HPP
#define VQ_CGAL_COMMON_HPP

#include "voronoi_quality.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace vqc {

// ---------------------------------------------------------------------------------------------
// Fixed-seed generator (SplitMix64); uniform doubles with 53 random bits.
// ---------------------------------------------------------------------------------------------
struct Rng {
    uint64_t s;
    explicit Rng(uint64_t seed) : s(seed) {}
    uint64_t next() {
        uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
        z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
        z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
        return z ^ (z >> 31);
    }
    // [0, 1)
    double uniform() { return (double)(next() >> 11) * 0x1.0p-53; }
    double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
    double normal() {
        // Box-Muller.
        double u1 = uniform(), u2 = uniform();
        if (u1 < 1e-300) u1 = 1e-300;
        return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
    }
    uint64_t below(uint64_t n) { return next() % n; }
};

inline double now_ms() {
    using namespace std::chrono;
    return duration<double, std::milli>(steady_clock::now().time_since_epoch()).count();
}

struct Dataset {
    std::string name;
    std::vector<vq_point> sites;
    vq_rect domain;
};

inline vq_rect box_4k() { return vq_rect{0.0, 0.0, 3840.0, 2160.0}; }

inline Dataset uniform_random(size_t n, uint64_t seed, vq_rect d = box_4k()) {
    Dataset ds;
    ds.name = "uniform " + std::to_string(n);
    ds.domain = d;
    Rng r(seed);
    ds.sites.resize(n);
    for (size_t i = 0; i < n; i++) {
        ds.sites[i].x = r.uniform(d.x_min, d.x_max);
        ds.sites[i].y = r.uniform(d.y_min, d.y_max);
    }
    return ds;
}

// w x h integer lattice, pixel-convention domain [-0.5, w-0.5] x [-0.5, h-0.5].
inline Dataset square_lattice(int w, int h) {
    Dataset ds;
    ds.name = "square lattice " + std::to_string(w) + "x" + std::to_string(h);
    ds.domain = vq_rect{-0.5, -0.5, w - 0.5, h - 0.5};
    ds.sites.reserve((size_t)w * h);
    for (int j = 0; j < h; j++)
        for (int i = 0; i < w; i++) ds.sites.push_back(vq_point{(double)i, (double)j});
    return ds;
}

// Exactly collinear points (x, y) = k * (15/8, 135/128): all coordinates exact, slope 9/16.
inline Dataset collinear_diagonal(size_t n, uint64_t shuffle_seed) {
    Dataset ds;
    ds.name = "collinear diagonal " + std::to_string(n);
    double sx = 1.875, sy = 1.0546875;
    // Scale down for large n so that it fits the 3840x2160 box (powers of two keep it exact).
    while ((double)(n - 1) * sx > 3840.0 || (double)(n - 1) * sy > 2160.0) {
        sx *= 0.5;
        sy *= 0.5;
    }
    ds.domain = box_4k();
    for (size_t k = 0; k < n; k++) ds.sites.push_back(vq_point{k * sx, k * sy});
    Rng r(shuffle_seed);
    for (size_t i = n; i > 1; i--) std::swap(ds.sites[i - 1], ds.sites[r.below(i)]);
    return ds;
}

// ---------------------------------------------------------------------------------------------
// Convex polygon clipping in a frame relative to a site (independent implementation).
// ---------------------------------------------------------------------------------------------
struct P2 {
    double x, y;
};
inline bool same_bits(P2 a, P2 b) { return a.x == b.x && a.y == b.y; }

// The rectangle d relative to the site s, counter-clockwise (positive shoelace area).
inline void rect_rel(const vq_rect& d, double sx, double sy, std::vector<P2>& out) {
    double xl = d.x_min - sx, xh = d.x_max - sx, yl = d.y_min - sy, yh = d.y_max - sy;
    out.assign({{xl, yl}, {xh, yl}, {xh, yh}, {xl, yh}});
}

// Clips `in` to the half-plane { x : n.x <= c } into `out` (Sutherland-Hodgman). A vertex exactly
// on the line is kept and creates no intersection point. When the line is vertical (n.y == 0) or
// horizontal (n.x == 0), intersection points get the exact coordinate `axis` of the line.
inline void clip(const std::vector<P2>& in, P2 n, double c, double axis, std::vector<P2>& out) {
    out.clear();
    size_t m = in.size();
    if (m == 0) return;
    auto f = [&](P2 p) { return c - (n.x * p.x + n.y * p.y); };
    double fa = f(in[0]);
    for (size_t i = 0; i < m; i++) {
        P2 a = in[i], b = in[(i + 1) % m];
        double fb = f(b);
        if (fa >= 0) out.push_back(a);
        if ((fa > 0 && fb < 0) || (fa < 0 && fb > 0)) {
            double t = fa / (fa - fb);
            P2 x{a.x + (b.x - a.x) * t, a.y + (b.y - a.y) * t};
            if (n.y == 0) x.x = axis;
            else if (n.x == 0) x.y = axis;
            out.push_back(x);
        }
        fa = fb;
    }
}

// Clips to the bisector half-plane of the origin (the site) and the relative point w.
inline void clip_bisector(const std::vector<P2>& in, P2 w, std::vector<P2>& out) {
    double axis = w.y == 0 ? 0.5 * w.x : 0.5 * w.y;
    clip(in, w, 0.5 * (w.x * w.x + w.y * w.y), axis, out);
}

// Drops consecutive bitwise-identical vertices (cyclically).
inline void dedup(std::vector<P2>& p) {
    size_t w = 0;
    for (size_t r = 0; r < p.size(); r++)
        if (w == 0 || !same_bits(p[w - 1], p[r])) p[w++] = p[r];
    p.resize(w);
    while (p.size() >= 2 && same_bits(p.front(), p.back())) p.pop_back();
}

struct PolyStats {
    double area, perimeter, quality;
    size_t n;
};

inline double tan_pi_over(size_t n) { return std::tan(M_PI / (double)n); }

inline PolyStats poly_stats(const std::vector<P2>& p) {
    PolyStats s{0, 0, 0, p.size()};
    size_t n = p.size();
    double a2 = 0, l2 = 0;
    for (size_t k = 0; k < n; k++) {
        P2 a = p[k], b = p[(k + 1) % n];
        a2 += a.x * b.y - a.y * b.x;
        double dx = b.x - a.x, dy = b.y - a.y, e = dx * dx + dy * dy;
        l2 += e;
        s.perimeter += std::sqrt(e);
    }
    s.area = 0.5 * a2;
    s.quality = (n >= 3 && l2 > 0) ? 4.0 * tan_pi_over(n) * s.area / l2 : 0.0;
    return s;
}

}  // namespace vqc

#endif
