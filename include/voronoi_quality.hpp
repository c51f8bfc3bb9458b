/*
 * voronoi_quality.hpp: optional, header-only C++17 wrapper of the voronoi_quality C API.
 *
 *  - Every failing call throws vq::error, which carries the vq_status and the library's
 *    vq_last_error_message() (see error::status()).
 *  - Every handle has a move-only RAII owner that calls the matching vq_*_free: vq::points,
 *    vq::keypoints, vq::image, vq::density, vq::tessellation, vq::study. vq::study_params is a
 *    plain value (the struct vq_study_params).
 *  - Outputs are std::vector (owned) or vq::span (borrowed from a handle, valid while it lives).
 *  - When <opencv2/core.hpp> is included before this header, overloads taking const cv::Mat&
 *    (CV_8UC1 used in place with step[0] as the stride, so an ROI costs no copy; CV_8UC3 BGR /
 *    CV_8UC4 BGRA converted with vq_gray_from_interleaved; anything else throws) and returning
 *    maps as cv::Mat written directly by the library are declared as well. Including this header
 *    again after OpenCV adds them. On an ROI only its own pixels are read: the results are
 *    OpenCV's on roi.clone(), not those of cv::cornerHarris / goodFeaturesToTrack / Canny on the
 *    ROI itself, which read the parent's pixels beyond it for their borders.
 *
 * The C header voronoi_quality.h stays the reference for the semantics of every function.
 */
#ifndef __cplusplus
#error "voronoi_quality.hpp is a C++17 header; from C include voronoi_quality.h"
#endif

#ifndef VORONOI_QUALITY_HPP
#define VORONOI_QUALITY_HPP

#if __cplusplus < 201703L && !(defined(_MSVC_LANG) && _MSVC_LANG >= 201703L)
#error "voronoi_quality.hpp needs C++17"
#endif

#include "voronoi_quality.h"

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace vq {

/** A failed vq_* call: the status and the library's message for it. */
class error : public std::runtime_error {
  public:
    error(vq_status status, const std::string &message)
        : std::runtime_error(std::string(vq_status_name(status)) + ": " + message),
          status_(status), message_(message) {}
    /** The status the C function returned. */
    vq_status status() const noexcept { return status_; }
    /** The message alone (what() is "STATUS_NAME: message"). */
    const std::string &message() const noexcept { return message_; }

  private:
    vq_status status_;
    std::string message_;
};

/** Throws vq::error for any status but VQ_STATUS_OK, with vq_last_error_message(). */
inline void check(vq_status status) {
    if (status != VQ_STATUS_OK) throw error(status, vq_last_error_message());
}

/** The library's version string, e.g. "0.1.0" (compare with VQ_VERSION_STRING). */
inline const char *version() noexcept { return vq_version(); }

/** A borrowed, contiguous, read-only range (C++17 has no std::span). */
template <class T>
class span {
  public:
    constexpr span() noexcept = default;
    constexpr span(const T *data, std::size_t size) noexcept : data_(data), size_(size) {}
    constexpr const T *data() const noexcept { return data_; }
    constexpr std::size_t size() const noexcept { return size_; }
    constexpr bool empty() const noexcept { return size_ == 0; }
    constexpr const T *begin() const noexcept { return data_; }
    constexpr const T *end() const noexcept { return data_ + size_; }
    const T &operator[](std::size_t i) const noexcept { return data_[i]; }
    /** Bounds-checked access (throws vq::error with VQ_STATUS_INDEX_OUT_OF_RANGE). */
    const T &at(std::size_t i) const {
        if (i >= size_)
            throw error(VQ_STATUS_INDEX_OUT_OF_RANGE,
                        "index " + std::to_string(i) + " of a span of " + std::to_string(size_));
        return data_[i];
    }
    std::vector<T> to_vector() const { return std::vector<T>(begin(), end()); }

  private:
    const T *data_ = nullptr;
    std::size_t size_ = 0;
};

namespace detail {
/** Move-only owner of a C handle released by Free. */
template <class T, void (*Free)(T *)>
class handle {
  public:
    handle() noexcept = default;
    explicit handle(T *p) noexcept : p_(p) {}
    handle(const handle &) = delete;
    handle &operator=(const handle &) = delete;
    handle(handle &&o) noexcept : p_(std::exchange(o.p_, nullptr)) {}
    handle &operator=(handle &&o) noexcept {
        if (this != &o) {
            Free(p_);
            p_ = std::exchange(o.p_, nullptr);
        }
        return *this;
    }
    ~handle() { Free(p_); }
    T *get() const noexcept { return p_; }
    T *release() noexcept { return std::exchange(p_, nullptr); }

  private:
    T *p_ = nullptr;
};

inline void require(const void *p, const char *what) {
    if (p == nullptr) throw error(VQ_STATUS_NULL_POINTER, std::string(what) + " is empty (moved from)");
}
} // namespace detail

/** An owned vq_points array (from the site generators). */
class points {
  public:
    points() noexcept = default;
    /** Takes ownership of `p` (may be NULL: an empty array). */
    explicit points(vq_points *p) noexcept : h_(p) {}
    std::size_t size() const noexcept { return vq_points_count(h_.get()); }
    bool empty() const noexcept { return size() == 0; }
    const vq_point *data() const noexcept { return vq_points_data(h_.get()); }
    const vq_point *begin() const noexcept { return data(); }
    const vq_point *end() const noexcept { return data() + size(); }
    const vq_point &operator[](std::size_t i) const noexcept { return data()[i]; }
    span<vq_point> view() const noexcept { return span<vq_point>(data(), size()); }
    std::vector<vq_point> to_vector() const { return view().to_vector(); }
    vq_points *get() const noexcept { return h_.get(); }
    vq_points *release() noexcept { return h_.release(); }

  private:
    detail::handle<vq_points, vq_points_free> h_;
};

/** An owned vq_keypoints array (DoG keypoints from vq_keypoints_detect). */
class keypoints {
  public:
    keypoints() noexcept = default;
    /** Takes ownership of `p` (may be NULL: an empty array). */
    explicit keypoints(vq_keypoints *p) noexcept : h_(p) {}
    std::size_t size() const noexcept { return vq_keypoints_count(h_.get()); }
    bool empty() const noexcept { return size() == 0; }
    const vq_keypoint *data() const noexcept { return vq_keypoints_data(h_.get()); }
    const vq_keypoint *begin() const noexcept { return data(); }
    const vq_keypoint *end() const noexcept { return data() + size(); }
    const vq_keypoint &operator[](std::size_t i) const noexcept { return data()[i]; }
    span<vq_keypoint> view() const noexcept { return span<vq_keypoint>(data(), size()); }
    /** The keypoint locations with exact duplicates merged (vq_keypoints_sites). */
    points sites() const {
        vq_points *p = nullptr;
        check(vq_keypoints_sites(h_.get(), &p));
        return points(p);
    }
    vq_keypoints *get() const noexcept { return h_.get(); }

  private:
    detail::handle<vq_keypoints, vq_keypoints_free> h_;
};

/** An owned 8-bit gray image loaded from a file (vq_image_load). */
class image {
  public:
    image() noexcept = default;
    explicit image(vq_image *p) noexcept : h_(p) {}
    /** Loads a PNG, JPEG or PNM file as gray; `limits` NULL: vq_load_limits_default(). */
    static image load(const std::string &path, const vq_load_limits *limits = nullptr) {
        vq_image *p = nullptr;
        check(vq_image_load(path.c_str(), limits, &p));
        return image(p);
    }
    /** The pixels, valid while this image lives. */
    vq_gray_view view() const {
        detail::require(h_.get(), "vq::image");
        vq_gray_view v;
        check(vq_image_view(h_.get(), &v));
        return v;
    }
    std::size_t width() const { return view().width; }
    std::size_t height() const { return view().height; }
    vq_image *get() const noexcept { return h_.get(); }

  private:
    detail::handle<vq_image, vq_image_free> h_;
};

/** An owned gray image converted from interleaved colour (vq_gray_from_interleaved). */
struct gray_buffer {
    std::vector<std::uint8_t> pixels; ///< height rows of width bytes
    std::size_t width = 0;
    std::size_t height = 0;
    /** A view of `pixels`, valid while the buffer lives and is not resized. */
    vq_gray_view view() const noexcept { return vq_gray_view{pixels.data(), width, height, width}; }
};

/** Interleaved 8-bit colour (rows `stride` bytes apart) to gray, as OpenCV's cvtColor. */
inline gray_buffer gray_from_interleaved(const std::uint8_t *data, std::size_t width,
                                         std::size_t height, std::size_t stride,
                                         vq_channel_order order) {
    gray_buffer g;
    g.width = width;
    g.height = height;
    if (width != 0 && height != 0 && height > SIZE_MAX / width)
        throw error(VQ_STATUS_OVERFLOW, "width * height overflows");
    g.pixels.resize(width * height);
    check(vq_gray_from_interleaved(data, width, height, stride, order, g.pixels.data(), width,
                                   g.pixels.size()));
    return g;
}

/** Result of vq::density::lloyd. */
struct lloyd_result {
    std::vector<vq_point> sites;          ///< one per distinct input site
    std::vector<vq_lloyd_step> steps;     ///< per-iteration figures
    bool converged = false;               ///< whether the tolerance was reached
};

/** An owned density on an image domain (vq_density_new_*). */
class density {
  public:
    density() noexcept = default;
    explicit density(vq_density *p) noexcept : h_(p) {}
    /** rho = 1 on a width x height image. */
    static density uniform(std::size_t width, std::size_t height) {
        vq_density *p = nullptr;
        check(vq_density_new_uniform(width, height, &p));
        return density(p);
    }
    /** rho = max(I, floor) (or max(255 - I, floor) when inverted) of a gray image. */
    static density from_gray(const vq_gray_view &img, bool inverted = false, double floor = 0.0) {
        vq_density *p = nullptr;
        check(vq_density_new_u8(img.data, img.width, img.height, img.stride, inverted, floor, &p));
        return density(p);
    }
    /** rho = max(v, floor) of a float map: height rows of `stride` floats. */
    static density from_floats(const float *data, std::size_t width, std::size_t height,
                               std::size_t stride, double floor = 0.0) {
        vq_density *p = nullptr;
        check(vq_density_new_f32(data, width, height, stride, floor, &p));
        return density(p);
    }
    double total_mass() const {
        double m = 0.0;
        check(vq_density_total_mass(h_.get(), &m));
        return m;
    }
    /** Mass, centroid and energy of each site's cell (`threads` 0: all cores). */
    std::vector<vq_cell_moments> cell_moments(const vq_point *sites, std::size_t n,
                                              std::size_t threads = 0) const {
        std::vector<vq_cell_moments> out(n);
        check(vq_cell_moments_compute(h_.get(), sites, n, threads, out.data()));
        return out;
    }
    std::vector<vq_cell_moments> cell_moments(const std::vector<vq_point> &sites,
                                              std::size_t threads = 0) const {
        return cell_moments(sites.data(), sites.size(), threads);
    }
    /** Lloyd iterations toward a centroidal tessellation. */
    lloyd_result lloyd(const vq_point *sites, std::size_t n,
                       const vq_lloyd_options &options = vq_lloyd_options_default()) const {
        lloyd_result r;
        r.sites.resize(n);
        r.steps.resize(options.max_iterations);
        std::size_t site_count = 0, step_count = 0;
        check(vq_lloyd(h_.get(), sites, n, &options, r.sites.data(), &site_count,
                       r.steps.empty() ? nullptr : r.steps.data(), r.steps.size(), &step_count,
                       &r.converged));
        r.sites.resize(site_count);
        r.steps.resize(step_count);
        return r;
    }
    lloyd_result lloyd(const std::vector<vq_point> &sites,
                       const vq_lloyd_options &options = vq_lloyd_options_default()) const {
        return lloyd(sites.data(), sites.size(), options);
    }
    /** The centroid sites after `steps` Lloyd iterations. */
    std::vector<vq_point> centroid_sites(const vq_point *sites, std::size_t n,
                                         std::size_t steps = 1) const {
        std::vector<vq_point> out(n);
        std::size_t count = 0;
        check(vq_centroid_sites(h_.get(), sites, n, steps, out.data(), &count));
        out.resize(count);
        return out;
    }
    std::vector<vq_point> centroid_sites(const std::vector<vq_point> &sites,
                                         std::size_t steps = 1) const {
        return centroid_sites(sites.data(), sites.size(), steps);
    }
    vq_density *get() const noexcept { return h_.get(); }

  private:
    detail::handle<vq_density, vq_density_free> h_;
};

/** Quality statistics and histogram of a tessellation. */
struct quality_summary {
    vq_quality_summary stats{};          ///< stats.mean is the paper's q_all
    std::vector<std::uint64_t> histogram; ///< `bins` counts over [0, 1]
};

/** Flat arrays of a tessellation, borrowed from it (see vq_tessellation_arrays). */
struct tessellation_arrays {
    span<std::uint32_t> offsets;    ///< cell count + 1 entries
    span<vq_point> vertices;        ///< offsets.back() entries
    span<std::int32_t> edge_labels; ///< offsets.back() entries
    span<std::uint32_t> site_cells; ///< site count entries
};

/** An owned clipped Voronoi tessellation (vq_tessellation_new). */
class tessellation {
  public:
    tessellation() noexcept = default;
    explicit tessellation(vq_tessellation *p) noexcept : h_(p) {}
    /** The tessellation of `n` sites in `domain` on `threads` threads (0: all cores). */
    tessellation(const vq_point *sites, std::size_t n, const vq_rect &domain,
                 std::uint32_t threads = 0) {
        vq_tessellation_options options = vq_tessellation_options_default();
        options.threads = threads;
        vq_tessellation *p = nullptr;
        check(vq_tessellation_new(sites, n, domain, &options, &p));
        h_ = handle_type(p);
    }
    /** The tessellation with explicit options (from vq_tessellation_options_default()). */
    tessellation(const vq_point *sites, std::size_t n, const vq_rect &domain,
                 const vq_tessellation_options &options) {
        vq_tessellation *p = nullptr;
        check(vq_tessellation_new(sites, n, domain, &options, &p));
        h_ = handle_type(p);
    }
    tessellation(const std::vector<vq_point> &sites, const vq_rect &domain,
                 const vq_tessellation_options &options)
        : tessellation(sites.data(), sites.size(), domain, options) {}
    tessellation(const std::vector<vq_point> &sites, const vq_rect &domain,
                 std::uint32_t threads = 0)
        : tessellation(sites.data(), sites.size(), domain, threads) {}
    tessellation(const points &sites, const vq_rect &domain, std::uint32_t threads = 0)
        : tessellation(sites.data(), sites.size(), domain, threads) {}

    std::size_t cell_count() const { return get_size(vq_tessellation_cell_count); }
    /** How often the vertices and areas took the certified slow paths. */
    vq_construction_stats construction_stats() const {
        vq_construction_stats s{};
        s.struct_size = sizeof s;
        check(vq_tessellation_construction_stats(h_.get(), &s));
        return s;
    }
    std::size_t site_count() const { return get_size(vq_tessellation_site_count); }
    vq_rect domain() const {
        vq_rect r;
        check(vq_tessellation_domain(h_.get(), &r));
        return r;
    }
    /** Everything about one cell; its pointers borrow from this tessellation. */
    vq_cell cell(std::size_t i) const {
        vq_cell c;
        check(vq_tessellation_cell(h_.get(), i, &c));
        return c;
    }
    span<vq_point> cell_vertices(std::size_t i) const {
        const vq_point *v = nullptr;
        std::size_t n = 0;
        check(vq_tessellation_cell_vertices(h_.get(), i, &v, &n));
        return span<vq_point>(v, n);
    }
    std::vector<std::uint32_t> cell_neighbors(std::size_t i) const {
        return sized<std::uint32_t>(vq_tessellation_cell_neighbors, i);
    }
    std::vector<double> cell_edge_lengths(std::size_t i) const {
        return sized<double>(vq_tessellation_cell_edge_lengths, i);
    }
    std::size_t site_cell(std::size_t site) const {
        std::size_t c = 0;
        check(vq_tessellation_site_cell(h_.get(), site, &c));
        return c;
    }
    tessellation_arrays arrays() const {
        const std::uint32_t *offsets = nullptr, *site_cells = nullptr;
        const vq_point *vertices = nullptr;
        const std::int32_t *labels = nullptr;
        check(vq_tessellation_arrays(h_.get(), &offsets, &vertices, &labels, &site_cells));
        const std::size_t cells = cell_count();
        const std::size_t nv = offsets[cells];
        return tessellation_arrays{span<std::uint32_t>(offsets, cells + 1),
                                   span<vq_point>(vertices, nv),
                                   span<std::int32_t>(labels, nv),
                                   span<std::uint32_t>(site_cells, site_count())};
    }
    span<double> areas() const { return values(0); }
    span<double> perimeters() const { return values(1); }
    span<double> qualities() const { return values(2); }
    /** Summary of the cell qualities, with a histogram of `bins` bins (0: none). */
    quality_summary summary(std::size_t bins = 0) const {
        quality_summary s;
        s.histogram.resize(bins);
        check(vq_tessellation_summary(h_.get(), bins, bins ? s.histogram.data() : nullptr,
                                      &s.stats));
        return s;
    }
    /** The paper's q_all: the mean cell quality. */
    double q_all() const { return summary().stats.mean; }
    vq_tessellation *get() const noexcept { return h_.get(); }

  private:
    using handle_type = detail::handle<vq_tessellation, vq_tessellation_free>;
    handle_type h_;

    std::size_t get_size(vq_status (*f)(const vq_tessellation *, std::size_t *)) const {
        std::size_t n = 0;
        check(f(h_.get(), &n));
        return n;
    }
    template <class T>
    std::vector<T> sized(vq_status (*f)(const vq_tessellation *, std::size_t, T *, std::size_t,
                                        std::size_t *),
                         std::size_t i) const {
        std::size_t n = 0;
        vq_status st = f(h_.get(), i, nullptr, 0, &n);
        if (st != VQ_STATUS_OK && st != VQ_STATUS_BUFFER_TOO_SMALL) check(st);
        std::vector<T> out(n);
        check(f(h_.get(), i, out.data(), out.size(), &n));
        out.resize(n);
        return out;
    }
    span<double> values(int which) const {
        const double *v[3] = {nullptr, nullptr, nullptr};
        check(vq_tessellation_cell_values(h_.get(), &v[0], &v[1], &v[2]));
        return span<double>(v[which], cell_count());
    }
};

// ---- site generators --------------------------------------------------------------------------

namespace detail {
inline vq_points *take(vq_status st, vq_points *p) {
    if (st != VQ_STATUS_OK) {
        vq_points_free(p);
        check(st);
    }
    return p;
}
} // namespace detail

/** Pixel centres at the most frequent intensity (`cap` NULL: no cap). */
inline points sites_modal(const vq_gray_view &img, const vq_site_cap *cap = nullptr) {
    vq_points *p = nullptr;
    vq_status st = vq_sites_modal(img.data, img.width, img.height, img.stride, cap, &p);
    return points(detail::take(st, p));
}
/** Pixel centres at the minimum, then at the maximum intensity. */
inline points sites_extrema(const vq_gray_view &img, const vq_site_cap *cap = nullptr) {
    vq_points *p = nullptr;
    vq_status st = vq_sites_extrema(img.data, img.width, img.height, img.stride, cap, &p);
    return points(detail::take(st, p));
}
/** Pixel centres at intensity M - a. */
inline points sites_dominant(const vq_gray_view &img, std::uint32_t a,
                             const vq_site_cap *cap = nullptr) {
    vq_points *p = nullptr;
    vq_status st = vq_sites_dominant(img.data, img.width, img.height, img.stride, a, cap, &p);
    return points(detail::take(st, p));
}
inline points sites_uniform_random(const vq_rect &domain, std::size_t n, std::uint64_t seed) {
    vq_points *p = nullptr;
    vq_status st = vq_sites_uniform_random(&domain, n, seed, &p);
    return points(detail::take(st, p));
}
inline points sites_square_grid(const vq_rect &domain, double spacing) {
    vq_points *p = nullptr;
    vq_status st = vq_sites_square_grid(&domain, spacing, &p);
    return points(detail::take(st, p));
}
inline points sites_hexagonal_lattice(const vq_rect &domain, double spacing) {
    vq_points *p = nullptr;
    vq_status st = vq_sites_hexagonal_lattice(&domain, spacing, &p);
    return points(detail::take(st, p));
}
inline points sites_jittered_grid(const vq_rect &domain, double spacing, double jitter,
                                  std::uint64_t seed) {
    vq_points *p = nullptr;
    vq_status st = vq_sites_jittered_grid(&domain, spacing, jitter, seed, &p);
    return points(detail::take(st, p));
}
inline points sites_poisson_disk(const vq_rect &domain, double radius, std::size_t attempts,
                                 std::uint64_t seed) {
    vq_points *p = nullptr;
    vq_status st = vq_sites_poisson_disk(&domain, radius, attempts, seed, &p);
    return points(detail::take(st, p));
}
/** Threads of the site generators (0: all cores). */
inline void set_site_threads(std::size_t n) noexcept { vq_sites_set_num_threads(n); }

// ---- corners and edges ------------------------------------------------------------------------

namespace detail {
inline std::size_t pixel_count(const vq_gray_view &img) {
    if (img.width != 0 && img.height > SIZE_MAX / img.width)
        throw error(VQ_STATUS_OVERFLOW, "width * height overflows");
    return img.width * img.height;
}
} // namespace detail

/** The Harris response (width * height floats, row-major). */
inline std::vector<float> corner_harris(const vq_gray_view &img,
                                        const vq_corner_params &params = vq_corner_params_default()) {
    std::vector<float> out(detail::pixel_count(img));
    check(vq_corner_harris(&img, &params, out.data(), img.width, out.size()));
    return out;
}
/** The minimum-eigenvalue map (width * height floats, row-major). */
inline std::vector<float>
corner_min_eigen_val(const vq_gray_view &img,
                     const vq_corner_params &params = vq_corner_params_default()) {
    std::vector<float> out(detail::pixel_count(img));
    check(vq_corner_min_eigen_val(&img, &params, out.data(), img.width, out.size()));
    return out;
}
inline points good_features_to_track(const vq_gray_view &img,
                                     const vq_gftt_params &params = vq_gftt_params_default()) {
    vq_points *p = nullptr;
    vq_status st = vq_good_features_to_track(&img, &params, &p);
    return points(detail::take(st, p));
}
inline points harris_maxima(const vq_gray_view &img, double quality_level = 0.01,
                            const vq_corner_params &params = vq_corner_params_default()) {
    vq_points *p = nullptr;
    vq_status st = vq_harris_maxima(&img, &params, quality_level, &p);
    return points(detail::take(st, p));
}
/** The Canny edge map (0 or 255; width * height bytes, row-major). */
inline std::vector<std::uint8_t> canny(const vq_gray_view &img,
                                       const vq_canny_params &params = vq_canny_params_default()) {
    std::vector<std::uint8_t> out(detail::pixel_count(img));
    check(vq_canny(&img, &params, out.data(), img.width, out.size()));
    return out;
}
inline points canny_sites(const vq_gray_view &img,
                          const vq_canny_params &params = vq_canny_params_default()) {
    vq_points *p = nullptr;
    vq_status st = vq_canny_sites(&img, &params, &p);
    return points(detail::take(st, p));
}

/** DoG keypoints of `img` (OpenCV SIFT's detector; no descriptors). */
inline keypoints detect_keypoints(const vq_gray_view &img,
                                  const vq_sift_params &params = vq_sift_params_default()) {
    vq_keypoints *k = nullptr;
    check(vq_keypoints_detect(&img, &params, &k));
    return keypoints(k);
}
/** Keypoint sites of `img` (locations, duplicates merged). */
inline points keypoint_sites(const vq_gray_view &img,
                             const vq_sift_params &params = vq_sift_params_default()) {
    vq_points *p = nullptr;
    vq_status st = vq_keypoint_sites(&img, &params, &p);
    return points(detail::take(st, p));
}

// ---- SSIM and the study ----------------------------------------------------------------------

/** Mean SSIM of two gray images of the same size (at least 11 x 11), as scikit-image (vq_ssim). */
inline double ssim(const vq_gray_view &a, const vq_gray_view &b) {
    double mean = 0.0;
    check(vq_ssim(&a, &b, &mean, nullptr, 0, 0));
    return mean;
}
/** Mean SSIM, and the SSIM of every pixel into `map` (a.width * a.height floats, row-major). */
inline double ssim(const vq_gray_view &a, const vq_gray_view &b, std::vector<float> &map) {
    if (a.width != 0 && a.height > SIZE_MAX / a.width)
        throw error(VQ_STATUS_OVERFLOW, "width * height overflows");
    map.resize(a.width * a.height);
    double mean = 0.0;
    check(vq_ssim(&a, &b, &mean, map.empty() ? nullptr : map.data(), a.width, map.size()));
    return mean;
}

/** The name of a generator ("corner", ...); throws vq::error for a value that is not one. */
inline std::string generator_name(vq_generator g) {
    const char *s = vq_generator_name(g);
    if (s == nullptr)
        throw error(VQ_STATUS_INVALID_ARGUMENT,
                    "vq: " + std::to_string(g) + " is not a vq_generator (expected 0 to " +
                        std::to_string(VQ_GENERATOR_COUNT - 1) + ")");
    return s;
}
/** The generator called `name` (case-insensitive, as vq_generator_from_name). */
inline vq_generator generator_from_name(const std::string &name) {
    vq_generator g = 0;
    check(vq_generator_from_name(name.c_str(), &g));
    return g;
}
/** The paper's four generators: corner, edge, dominant, keypoint (vq_paper_generators). */
inline std::vector<vq_generator> paper_generators() {
    std::size_t n = 0;
    const vq_status st = vq_paper_generators(nullptr, 0, &n);
    if (st != VQ_STATUS_OK && st != VQ_STATUS_BUFFER_TOO_SMALL) check(st);
    std::vector<vq_generator> out(n);
    check(vq_paper_generators(out.data(), out.size(), &n));
    out.resize(n);
    return out;
}
/** Every generator, VQ_GENERATOR_CORNER to VQ_GENERATOR_COUNT - 1. */
inline std::vector<vq_generator> all_generators() {
    std::vector<vq_generator> out;
    for (vq_generator g = 0; g < VQ_GENERATOR_COUNT; g++) out.push_back(g);
    return out;
}

/**
 * Every parameter of the study, a value type over vq_study_params: default-constructed from
 * vq_study_params_default(), set by dotted name from text as `vq study --set` does (set()
 * throws vq::error and leaves the parameters unchanged on a bad name or value), read back by
 * name as text, and the raw struct for direct access to its fields (checked when a study uses
 * them; see vq_study_params in voronoi_quality.h).
 *
 *     vq::study_params p;
 *     p.set("corner.min_distance", "10").set("lloyd.steps", "0,1,3");
 *     p.raw().edge_canny.low_threshold = 30;
 *     vq::study s(img, {VQ_GENERATOR_CORNER, VQ_GENERATOR_EDGE}, p);
 */
class study_params {
  public:
    /** The defaults (vq_study_params_default()). */
    study_params() noexcept : p_(vq_study_params_default()) {}
    /** A copy of `p` (its struct_size included: checked when it is used). */
    explicit study_params(const vq_study_params &p) noexcept : p_(p) {}
    /** Sets parameter `name` ("edge.low", ...) from its text form ("30", "true", "0,1,3"). */
    study_params &set(const std::string &name, const std::string &value) {
        check(vq_study_params_set(&p_, name.c_str(), value.c_str()));
        return *this;
    }
    /** The text form of parameter `name` (as set() reads it). */
    std::string get(const std::string &name) const {
        std::size_t size = 0;
        const vq_status st = vq_study_params_get(&p_, name.c_str(), nullptr, 0, &size);
        if (st != VQ_STATUS_BUFFER_TOO_SMALL) check(st);
        std::vector<char> buf(size);
        check(vq_study_params_get(&p_, name.c_str(), buf.data(), buf.size(), &size));
        return std::string(buf.data(), size - 1);
    }
    /** The struct, for its fields. */
    vq_study_params &raw() noexcept { return p_; }
    const vq_study_params &raw() const noexcept { return p_; }
    /** The struct, for the C functions. */
    const vq_study_params *c_params() const noexcept { return &p_; }

  private:
    vq_study_params p_;
};

/**
 * An owned study (vq_study_new, vq_study_new_with_params): the paper's experiment on one image,
 * one row per tessellation (for each generator in order its sites, then its centroid sites
 * after each Lloyd count).
 */
class study {
  public:
    study() noexcept = default;
    /** Takes ownership of `p` (may be NULL: every accessor then throws). */
    explicit study(vq_study *p) noexcept : h_(p) {}
    /** Runs `generators` on `img`, with `centroidal_steps` Lloyd steps for the centroid rows. */
    explicit study(const vq_gray_view &img,
                   const std::vector<vq_generator> &generators = paper_generators(),
                   std::size_t centroidal_steps = 1) {
        vq_study *p = nullptr;
        check(vq_study_new(&img, generators.data(), generators.size(), centroidal_steps, &p));
        h_ = handle_type(p);
    }
    /**
     * Runs `generators` on `img` with `params`: for each generator its sites, then its centroid
     * sites after each Lloyd count of params lloyd.steps (vq_study_new_with_params).
     */
    study(const vq_gray_view &img, const std::vector<vq_generator> &generators,
          const study_params &params) {
        vq_study *p = nullptr;
        check(vq_study_new_with_params(&img, generators.data(), generators.size(),
                                       params.c_params(), &p));
        h_ = handle_type(p);
    }
    /** Number of rows. */
    std::size_t size() const {
        std::size_t n = 0;
        check(vq_study_row_count(h_.get(), &n));
        return n;
    }
    /** A copy of row `i` (throws with VQ_STATUS_INDEX_OUT_OF_RANGE past the end). */
    vq_study_row row(std::size_t i) const {
        vq_study_row r;
        check(vq_study_row_at(h_.get(), i, &r));
        return r;
    }
    /** All rows, borrowed from this study. */
    span<vq_study_row> rows() const {
        const vq_study_row *p = nullptr;
        std::size_t n = 0;
        check(vq_study_rows(h_.get(), &p, &n));
        return span<vq_study_row>(p, n);
    }
    vq_study *get() const noexcept { return h_.get(); }
    vq_study *release() noexcept { return h_.release(); }

  private:
    using handle_type = detail::handle<vq_study, vq_study_free>;
    handle_type h_;
};

// ---- quality of single elements ---------------------------------------------------------------

inline double polygon_quality(const vq_point *vertices, std::size_t n) {
    double q = 0.0;
    check(vq_polygon_quality(vertices, n, &q));
    return q;
}
inline double polygon_quality(const std::vector<vq_point> &vertices) {
    return polygon_quality(vertices.data(), vertices.size());
}
inline double triangle_quality(vq_point a, vq_point b, vq_point c) {
    double q = 0.0;
    check(vq_triangle_quality(a, b, c, &q));
    return q;
}
inline double quad_quality(vq_point a, vq_point b, vq_point c, vq_point d) {
    double q = 0.0;
    check(vq_quad_quality(a, b, c, d, &q));
    return q;
}
/** `xyz`: the 12 coordinates of the four vertices. */
inline double tetrahedron_quality(const double *xyz) {
    double q = 0.0;
    check(vq_tetrahedron_quality(xyz, &q));
    return q;
}

} // namespace vq

#endif /* VORONOI_QUALITY_HPP */

/* ---- OpenCV overloads: declared once <opencv2/core.hpp> has been included ------------------ */
#if (defined(CV_VERSION_MAJOR) || defined(OPENCV_CORE_HPP)) && !defined(VORONOI_QUALITY_HPP_OPENCV)
#define VORONOI_QUALITY_HPP_OPENCV

#include <opencv2/core.hpp>

namespace vq {

/**
 * A gray view of a cv::Mat, with the storage it needs: for CV_8UC1 the Mat itself (a shallow
 * header: no copy, an ROI keeps its step), for CV_8UC3 / CV_8UC4 a converted CV_8UC1 Mat.
 * Keep it alive while the view is used.
 */
class gray_mat {
  public:
    /**
     * `order`: the channel order of 3- and 4-channel input; VQ_CHANNELS_BGR (OpenCV's) or
     * VQ_CHANNELS_RGB, and their 4-channel forms (BGR/BGRA and RGB/RGBA are interchangeable
     * here: the channel count comes from the Mat).
     */
    explicit gray_mat(const cv::Mat &m, vq_channel_order order = VQ_CHANNELS_BGR) {
        if (m.empty()) throw error(VQ_STATUS_INVALID_ARGUMENT, "vq: the cv::Mat is empty");
        if (m.dims != 2)
            throw error(VQ_STATUS_INVALID_ARGUMENT,
                        "vq: expected a 2-D cv::Mat, got " + std::to_string(m.dims) + " dimensions");
        const bool rgb = order == VQ_CHANNELS_RGB || order == VQ_CHANNELS_RGBA;
        switch (m.type()) {
        case CV_8UC1:
            mat_ = m;
            break;
        case CV_8UC3:
        case CV_8UC4: {
            const vq_channel_order o = m.channels() == 3 ? (rgb ? VQ_CHANNELS_RGB : VQ_CHANNELS_BGR)
                                                         : (rgb ? VQ_CHANNELS_RGBA : VQ_CHANNELS_BGRA);
            mat_.create(m.rows, m.cols, CV_8UC1);
            check(vq_gray_from_interleaved(m.data, static_cast<std::size_t>(m.cols),
                                           static_cast<std::size_t>(m.rows), m.step[0], o,
                                           mat_.data, mat_.step[0], mat_.step[0] * mat_.rows));
            break;
        }
        default:
            throw error(VQ_STATUS_INVALID_ARGUMENT,
                        "vq: unsupported cv::Mat type " + cv::typeToString(m.type()) +
                            ": expected CV_8UC1 (gray), CV_8UC3 (BGR) or CV_8UC4 (BGRA)");
        }
    }
    /** The view, valid while this object lives. */
    vq_gray_view view() const noexcept {
        return vq_gray_view{mat_.data, static_cast<std::size_t>(mat_.cols),
                            static_cast<std::size_t>(mat_.rows), mat_.step[0]};
    }
    /** The gray Mat (the input itself for CV_8UC1). */
    const cv::Mat &mat() const noexcept { return mat_; }
    operator vq_gray_view() const noexcept { return view(); }

  private:
    cv::Mat mat_;
};

/** The input as a CV_8UC1 Mat: the same Mat (no copy) for CV_8UC1, converted otherwise. */
inline cv::Mat to_gray(const cv::Mat &m, vq_channel_order order = VQ_CHANNELS_BGR) {
    return gray_mat(m, order).mat();
}

/** A CV_8UC1 header over a gray view's pixels (no copy; valid while they live). */
inline cv::Mat as_mat(const vq_gray_view &v) {
    return cv::Mat(static_cast<int>(v.height), static_cast<int>(v.width), CV_8UC1,
                   const_cast<std::uint8_t *>(v.data), v.stride);
}

/** The sites as OpenCV points (vq_point is layout-compatible with cv::Point2d). */
inline std::vector<cv::Point2d> to_cv(const points &p) {
    std::vector<cv::Point2d> out;
    out.reserve(p.size());
    for (const vq_point &q : p) out.emplace_back(q.x, q.y);
    return out;
}
template <class T>
std::vector<vq_point> from_cv(const std::vector<cv::Point_<T>> &p) {
    std::vector<vq_point> out;
    out.reserve(p.size());
    for (const auto &q : p) out.push_back(vq_point{static_cast<double>(q.x), static_cast<double>(q.y)});
    return out;
}

/** The domain of an image: {-0.5, -0.5, cols - 0.5, rows - 0.5}. */
inline vq_rect rect_for(const cv::Mat &m) {
    return vq_rect_for_image(static_cast<std::size_t>(m.cols), static_cast<std::size_t>(m.rows));
}

namespace detail {
/** Makes `out` a rows x cols Mat of `type`, reusing it (and its step: an ROI works) if it fits. */
inline void prepare_output(cv::Mat &out, int rows, int cols, int type) {
    if (out.rows != rows || out.cols != cols || out.type() != type || out.dims != 2)
        out.create(rows, cols, type);
}
inline std::size_t elements_available(const cv::Mat &out) {
    return out.step[0] / out.elemSize() * static_cast<std::size_t>(out.rows - 1) +
           static_cast<std::size_t>(out.cols);
}
inline std::size_t float_stride(const cv::Mat &out) {
    if (out.step[0] % sizeof(float) != 0)
        throw error(VQ_STATUS_INVALID_ARGUMENT, "vq: output Mat step is not a multiple of 4");
    return out.step[0] / sizeof(float);
}
} // namespace detail

/** Harris response into `out` (CV_32FC1, same size; reused when it fits, ROI allowed). */
inline void corner_harris(const cv::Mat &img, cv::Mat &out,
                          const vq_corner_params &params = vq_corner_params_default()) {
    gray_mat g(img);
    detail::prepare_output(out, img.rows, img.cols, CV_32FC1);
    const vq_gray_view v = g.view();
    check(vq_corner_harris(&v, &params, out.ptr<float>(), detail::float_stride(out),
                           detail::elements_available(out)));
}
/** Harris response as a new CV_32FC1 Mat written by the library. */
inline cv::Mat corner_harris(const cv::Mat &img,
                             const vq_corner_params &params = vq_corner_params_default()) {
    cv::Mat out;
    corner_harris(img, out, params);
    return out;
}
inline void corner_min_eigen_val(const cv::Mat &img, cv::Mat &out,
                                 const vq_corner_params &params = vq_corner_params_default()) {
    gray_mat g(img);
    detail::prepare_output(out, img.rows, img.cols, CV_32FC1);
    const vq_gray_view v = g.view();
    check(vq_corner_min_eigen_val(&v, &params, out.ptr<float>(), detail::float_stride(out),
                                  detail::elements_available(out)));
}
inline cv::Mat corner_min_eigen_val(const cv::Mat &img,
                                    const vq_corner_params &params = vq_corner_params_default()) {
    cv::Mat out;
    corner_min_eigen_val(img, out, params);
    return out;
}
/** Canny edges into `out` (CV_8UC1, 0 or 255; reused when it fits, ROI allowed). */
inline void canny(const cv::Mat &img, cv::Mat &out,
                  const vq_canny_params &params = vq_canny_params_default()) {
    gray_mat g(img);
    detail::prepare_output(out, img.rows, img.cols, CV_8UC1);
    const vq_gray_view v = g.view();
    check(vq_canny(&v, &params, out.data, out.step[0], detail::elements_available(out)));
}
inline cv::Mat canny(const cv::Mat &img, const vq_canny_params &params = vq_canny_params_default()) {
    cv::Mat out;
    canny(img, out, params);
    return out;
}
inline points good_features_to_track(const cv::Mat &img,
                                     const vq_gftt_params &params = vq_gftt_params_default()) {
    return good_features_to_track(gray_mat(img).view(), params);
}
inline keypoints detect_keypoints(const cv::Mat &img,
                                  const vq_sift_params &params = vq_sift_params_default()) {
    return detect_keypoints(gray_mat(img).view(), params);
}
inline points keypoint_sites(const cv::Mat &img,
                             const vq_sift_params &params = vq_sift_params_default()) {
    return keypoint_sites(gray_mat(img).view(), params);
}
/** A keypoint as OpenCV's `cv::KeyPoint`: `pt` in OpenCV's convention (the library's `(x, y)`
 * minus VQ_UPSAMPLE_SHIFT when the image was upsampled, `upsampled`, as `vq_sift_params.upsample`
 * says), `size`, `angle`, `response`, and `octave` packed as OpenCV packs it (`octave & 255 |
 * layer << 8 | cvRound((xi + 0.5) * 255) << 16`); `class_id` -1. */
inline cv::KeyPoint to_cv_keypoint(const vq_keypoint &k, bool upsampled = true) {
    const double s = upsampled ? VQ_UPSAMPLE_SHIFT : 0.0;
    return cv::KeyPoint(cv::Point2f((float)(k.x - s), (float)(k.y - s)), (float)k.size, (float)k.angle,
                        (float)k.response, k.packed_octave);
}
/** Every keypoint of `k` as a `cv::KeyPoint` (to_cv_keypoint). */
inline std::vector<cv::KeyPoint> to_cv_keypoints(const keypoints &k, bool upsampled = true) {
    std::vector<cv::KeyPoint> out;
    out.reserve(k.size());
    for (const vq_keypoint &p : k) out.push_back(to_cv_keypoint(p, upsampled));
    return out;
}
/** The keypoints of `img` as OpenCV's `cv::SIFT::create(...)->detect` gives them. */
inline std::vector<cv::KeyPoint> detect_cv_keypoints(const cv::Mat &img,
                                                     const vq_sift_params &params = vq_sift_params_default()) {
    return to_cv_keypoints(detect_keypoints(img, params), params.upsample);
}
inline points harris_maxima(const cv::Mat &img, double quality_level = 0.01,
                            const vq_corner_params &params = vq_corner_params_default()) {
    return harris_maxima(gray_mat(img).view(), quality_level, params);
}
inline points canny_sites(const cv::Mat &img,
                          const vq_canny_params &params = vq_canny_params_default()) {
    return canny_sites(gray_mat(img).view(), params);
}
inline points sites_modal(const cv::Mat &img, const vq_site_cap *cap = nullptr) {
    return sites_modal(gray_mat(img).view(), cap);
}
inline points sites_extrema(const cv::Mat &img, const vq_site_cap *cap = nullptr) {
    return sites_extrema(gray_mat(img).view(), cap);
}
inline points sites_dominant(const cv::Mat &img, std::uint32_t a, const vq_site_cap *cap = nullptr) {
    return sites_dominant(gray_mat(img).view(), a, cap);
}
/** Density of an image: CV_32FC1 as a float map, 8-bit gray or colour through gray_mat. */
inline density density_of(const cv::Mat &img, bool inverted = false, double floor = 0.0) {
    if (!img.empty() && img.type() == CV_32FC1) {
        if (inverted)
            throw error(VQ_STATUS_INVALID_ARGUMENT, "vq: `inverted` applies to 8-bit images only");
        return density::from_floats(img.ptr<float>(), static_cast<std::size_t>(img.cols),
                                    static_cast<std::size_t>(img.rows), detail::float_stride(img),
                                    floor);
    }
    return density::from_gray(gray_mat(img).view(), inverted, floor);
}
/** Mean SSIM of two images of the same size (gray, or colour converted through gray_mat). */
inline double ssim(const cv::Mat &a, const cv::Mat &b) {
    return ssim(gray_mat(a).view(), gray_mat(b).view());
}
/** Mean SSIM, and the SSIM map into `map` (CV_32FC1, a's size; reused when it fits, ROI allowed). */
inline double ssim(const cv::Mat &a, const cv::Mat &b, cv::Mat &map) {
    gray_mat ga(a), gb(b);
    detail::prepare_output(map, a.rows, a.cols, CV_32FC1);
    const vq_gray_view va = ga.view(), vb = gb.view();
    double mean = 0.0;
    check(vq_ssim(&va, &vb, &mean, map.ptr<float>(), detail::float_stride(map),
                  detail::elements_available(map)));
    return mean;
}
/** The study of an image (gray, or colour converted through gray_mat; see vq::study). */
inline study study_of(const cv::Mat &img,
                      const std::vector<vq_generator> &generators = paper_generators(),
                      std::size_t centroidal_steps = 1) {
    return study(gray_mat(img).view(), generators, centroidal_steps);
}
/** The study of an image with every parameter given (see vq::study_params). */
inline study study_of(const cv::Mat &img, const std::vector<vq_generator> &generators,
                      const study_params &params) {
    return study(gray_mat(img).view(), generators, params);
}
/** The tessellation of OpenCV points in an image's domain. */
template <class T>
tessellation tessellate(const std::vector<cv::Point_<T>> &sites, const cv::Mat &img,
                        std::uint32_t threads = 0) {
    return tessellation(from_cv(sites), rect_for(img), threads);
}

} // namespace vq

#endif /* OpenCV overloads */
