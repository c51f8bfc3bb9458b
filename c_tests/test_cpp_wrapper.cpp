// Tests of the C++17 wrapper include/voronoi_quality.hpp, with its OpenCV overloads:
//   * version macros against vq_version();
//   * RAII handles: move-only, moves leave an empty source, moved-from use throws;
//   * error paths: vq::error carries the status and vq_last_error_message();
//   * an ROI of a larger cv::Mat is used in place (no copy) and gives the same maps, corners,
//     edges, density and tessellation as a copied ROI; maps are written into an output ROI in
//     place without touching the pixels around it;
//   * BGR / BGRA input converted exactly as cv::cvtColor; unsupported Mat types throw.
//   * vq::study (the paper's experiment in one call) and vq::ssim: RAII, rows against the
//     individual calls they summarise, ROI against copy, bad generators and sizes throw.
//   * vq::study_params: defaults, set/get by name (bad names and values throw, change nothing),
//     a value type; vq::study with them against the individual calls, against vq::study with
//     a Lloyd count, on a Mat and an ROI; bad fields (density, NaN, struct_size) throw.
// Exits non-zero when any check fails.

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "voronoi_quality.hpp"
// Included twice on purpose: the guards make the second inclusion a no-op.
#include "voronoi_quality.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <string>
#include <type_traits>
#include <vector>

#include <unistd.h>

static int failures = 0;
static int checks = 0;

#define CHECK(cond)                                                                            \
    do {                                                                                       \
        checks++;                                                                              \
        if (!(cond)) {                                                                         \
            std::printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);                        \
            failures++;                                                                        \
        }                                                                                      \
    } while (0)

// Runs `f`, which must throw vq::error with `expected` and a message containing `needle`.
static void expect_error(const char *what, vq_status expected, const char *needle,
                         const std::function<void()> &f) {
    checks++;
    try {
        f();
        std::printf("FAIL %s: no exception (expected %s)\n", what, vq_status_name(expected));
        failures++;
    } catch (const vq::error &e) {
        const bool ok = e.status() == expected && !e.message().empty() &&
                        e.message().find(needle) != std::string::npos &&
                        std::string(e.what()).find(vq_status_name(expected)) == 0;
        if (!ok) {
            std::printf("FAIL %s: got %s \"%s\", expected %s with \"%s\"\n", what,
                        vq_status_name(e.status()), e.what(), vq_status_name(expected), needle);
            failures++;
        }
    }
}

static bool same_points(const vq::points &a, const vq::points &b) {
    if (a.size() != b.size()) return false;
    for (std::size_t i = 0; i < a.size(); i++)
        if (a[i].x != b[i].x || a[i].y != b[i].y) return false;
    return true;
}

static bool same_mat(const cv::Mat &a, const cv::Mat &b) {
    if (a.size() != b.size() || a.type() != b.type()) return false;
    for (int r = 0; r < a.rows; r++)
        if (std::memcmp(a.ptr(r), b.ptr(r), a.cols * a.elemSize()) != 0) return false;
    return true;
}

static void test_version() {
    CHECK(std::string(vq::version()) == VQ_VERSION_STRING);
    const std::string composed = std::to_string(VQ_VERSION_MAJOR) + "." +
                                 std::to_string(VQ_VERSION_MINOR) + "." +
                                 std::to_string(VQ_VERSION_PATCH);
    CHECK(composed == VQ_VERSION_STRING);
}

static void test_handles_are_move_only() {
    static_assert(!std::is_copy_constructible_v<vq::tessellation>, "move-only");
    static_assert(!std::is_copy_assignable_v<vq::tessellation>, "move-only");
    static_assert(!std::is_copy_constructible_v<vq::points>, "move-only");
    static_assert(!std::is_copy_constructible_v<vq::density>, "move-only");
    static_assert(!std::is_copy_constructible_v<vq::image>, "move-only");
    static_assert(std::is_nothrow_move_constructible_v<vq::tessellation>, "noexcept move");
    static_assert(std::is_nothrow_move_assignable_v<vq::points>, "noexcept move");
    static_assert(std::is_nothrow_move_constructible_v<vq::density>, "noexcept move");
    static_assert(std::is_nothrow_move_constructible_v<vq::image>, "noexcept move");

    // A 10 x 8 lattice on pixel centres: every cell is its pixel, q_all = 1.
    std::vector<vq_point> sites;
    for (int j = 0; j < 8; j++)
        for (int i = 0; i < 10; i++) sites.push_back(vq_point{double(i), double(j)});
    vq::tessellation t(sites, vq_rect_for_image(10, 8), 1);
    CHECK(t.cell_count() == 80 && t.site_count() == 80);
    CHECK(t.q_all() == 1.0);
    vq_tessellation *raw = t.get();
    vq::tessellation moved(std::move(t));
    CHECK(t.get() == nullptr && moved.get() == raw);
    CHECK(moved.cell_count() == 80);
    // Move assignment over a live handle frees the old one (leaks show under valgrind/ASan).
    vq::tessellation other(sites.data(), 3, vq_rect_for_image(10, 8), 1);
    CHECK(other.cell_count() == 3);
    other = std::move(moved);
    CHECK(moved.get() == nullptr && other.get() == raw && other.cell_count() == 80);
    // A moved-from handle is NULL to the library: a clear error, not a crash.
    expect_error("moved-from tessellation", VQ_STATUS_NULL_POINTER, "", [&] { (void)t.cell_count(); });

    // Cell accessors through the wrapper.
    // Cells are numbered along a Hilbert curve: go through the site -> cell map.
    const std::size_t c11 = other.site_cell(11), c0 = other.site_cell(0); // interior, corner
    const vq_cell c = other.cell(c11);
    CHECK(c.vertex_count == 4 && c.area == 1.0 && !c.on_border && c.site.x == 1 && c.site.y == 1);
    CHECK(other.cell_neighbors(c11).size() == 4);
    CHECK(other.cell_neighbors(c0).size() == 2);
    const std::vector<double> lengths = other.cell_edge_lengths(c11);
    CHECK(lengths.size() == 4 && lengths[0] == 1.0);
    CHECK(other.cell_vertices(c11).size() == 4 && other.cell_vertices(c11).data() == c.vertices);
    const vq::tessellation_arrays a = other.arrays();
    CHECK(a.offsets.size() == 81 && a.offsets[80] == 320 && a.vertices.size() == 320);
    CHECK(a.site_cells.size() == 80 && a.site_cells[42] == other.site_cell(42));
    CHECK(other.areas().size() == 80 && other.qualities()[5] == 1.0 && other.perimeters()[7] == 4.0);
    const vq::quality_summary s = other.summary(4);
    std::uint64_t total = 0;
    for (std::uint64_t h : s.histogram) total += h;
    CHECK(s.histogram.size() == 4 && total == 80 && s.histogram[3] == 80);
    CHECK(s.stats.interior_count == 8 * 6 && s.stats.mean == 1.0);

    vq::points p = vq::sites_square_grid(vq_rect_for_image(20, 10), 5.0);
    const std::size_t n = p.size();
    CHECK(n == 8);
    vq::points q;
    CHECK(q.empty() && q.data() == nullptr);
    q = std::move(p);
    CHECK(p.empty() && q.size() == n);
    CHECK(q.to_vector().size() == n);
}

static void test_error_paths() {
    const vq_rect dom = vq_rect_for_image(10, 10);
    std::vector<vq_point> none;
    expect_error("no sites", VQ_STATUS_INVALID_ARGUMENT, "n_sites is 0",
                 [&] { vq::tessellation t(none, dom); });
    std::vector<vq_point> outside = {{1, 1}, {50, 2}};
    expect_error("outside", VQ_STATUS_OUTSIDE_DOMAIN, "", [&] { vq::tessellation t(outside, dom); });
    std::vector<vq_point> nan = {{1, 1}, {2, 2}, {NAN, 3}};
    expect_error("nan", VQ_STATUS_NON_FINITE, "2", [&] { vq::tessellation t(nan, dom); });
    // The exception's message is the library's message for that failure.
    try {
        vq::tessellation t(outside, dom);
        CHECK(false);
    } catch (const vq::error &e) {
        CHECK(e.message() == vq_last_error_message());
    }
    std::vector<vq_point> two = {{1, 1}, {5, 5}};
    vq::tessellation t(two, dom, 1);
    expect_error("cell index", VQ_STATUS_INDEX_OUT_OF_RANGE, "", [&] { (void)t.cell(2); });
    expect_error("neighbours index", VQ_STATUS_INDEX_OUT_OF_RANGE, "",
                 [&] { (void)t.cell_neighbors(7); });
    expect_error("missing file", VQ_STATUS_IO, "no/such/file.png",
                 [] { (void)vq::image::load("no/such/file.png"); });
    expect_error("bad spacing", VQ_STATUS_INVALID_ARGUMENT, "",
                 [&] { (void)vq::sites_square_grid(dom, -1.0); });
    expect_error("span at", VQ_STATUS_INDEX_OUT_OF_RANGE, "index 2",
                 [&] { (void)t.qualities().at(2); });
    vq_canny_params bad = vq_canny_params_default();
    bad.aperture_size = 4;
    cv::Mat img(20, 20, CV_8UC1, cv::Scalar(7));
    expect_error("canny aperture", VQ_STATUS_INVALID_ARGUMENT, "", [&] { (void)vq::canny(img, bad); });
}

static void test_bad_mats() {
    expect_error("CV_16UC1", VQ_STATUS_INVALID_ARGUMENT, "CV_16UC1",
                 [] { (void)vq::canny(cv::Mat(10, 10, CV_16UC1, cv::Scalar(1))); });
    expect_error("CV_32FC3", VQ_STATUS_INVALID_ARGUMENT, "CV_32FC3",
                 [] { (void)vq::good_features_to_track(cv::Mat(10, 10, CV_32FC3)); });
    expect_error("CV_8UC2", VQ_STATUS_INVALID_ARGUMENT, "CV_8UC2",
                 [] { (void)vq::corner_harris(cv::Mat(10, 10, CV_8UC2)); });
    expect_error("empty", VQ_STATUS_INVALID_ARGUMENT, "empty", [] { (void)vq::to_gray(cv::Mat()); });
    int sizes[3] = {4, 4, 4};
    expect_error("3-D", VQ_STATUS_INVALID_ARGUMENT, "2-D",
                 [&] { (void)vq::to_gray(cv::Mat(3, sizes, CV_8UC1)); });
}

// Pixels of `m` placed in a larger random Mat; returns the ROI (step > cols).
static cv::Mat embed(const cv::Mat &m, int dx, int dy) {
    cv::Mat big(m.rows + dy + 13, m.cols + dx + 29, m.type());
    cv::randu(big, cv::Scalar::all(0), cv::Scalar::all(256));
    cv::Mat roi = big(cv::Rect(dx, dy, m.cols, m.rows));
    m.copyTo(roi);
    return roi;
}

static void test_roi(const cv::Mat &gray) {
    cv::Mat roi = embed(gray, 17, 9);
    CHECK(!roi.isContinuous() && roi.step[0] > (size_t)roi.cols);
    cv::Mat copy = roi.clone();
    CHECK(copy.isContinuous());

    // CV_8UC1 is used in place: the view is the ROI's memory with its step.
    vq::gray_mat g(roi);
    CHECK(g.view().data == roi.data && g.view().stride == roi.step[0]);
    CHECK(vq::to_gray(roi).data == roi.data);

    cv::Mat h1 = vq::corner_harris(roi), h2 = vq::corner_harris(copy);
    CHECK(h1.type() == CV_32FC1 && h1.size() == roi.size());
    CHECK(same_mat(h1, h2));
    // Against OpenCV, as test_opencv_corners_edges does for the C API.
    cv::Mat ref;
    cv::cornerHarris(copy, ref, 3, 3, 0.04);
    double maxref = 0, maxdiff = 0;
    cv::minMaxLoc(cv::abs(ref), nullptr, &maxref);
    cv::minMaxLoc(cv::abs(ref - h1), nullptr, &maxdiff);
    CHECK(maxref > 0 && maxdiff <= 1e-4 * maxref);
    CHECK(same_mat(vq::corner_min_eigen_val(roi), vq::corner_min_eigen_val(copy)));

    cv::Mat e1 = vq::canny(roi), e2 = vq::canny(copy);
    CHECK(e1.type() == CV_8UC1 && same_mat(e1, e2));
    CHECK(cv::countNonZero(e1) > 100);

    // Output into an ROI of a larger Mat: written in place, the frame around it untouched.
    cv::Mat frame(roi.rows + 10, roi.cols + 10, CV_32FC1, cv::Scalar(-12345.0f));
    cv::Mat out = frame(cv::Rect(5, 5, roi.cols, roi.rows));
    const uchar *before = out.data;
    vq::corner_harris(roi, out);
    CHECK(out.data == before && same_mat(out, h2));
    CHECK(frame.at<float>(4, 4) == -12345.0f && frame.at<float>(frame.rows - 1, 7) == -12345.0f &&
          frame.at<float>(7, frame.cols - 5) == -12345.0f);
    cv::Mat eframe(roi.rows + 4, roi.cols + 4, CV_8UC1, cv::Scalar(77));
    cv::Mat eout = eframe(cv::Rect(2, 2, roi.cols, roi.rows));
    vq::canny(roi, eout);
    CHECK(same_mat(eout, e2) && eframe.at<uchar>(0, 0) == 77 && eframe.at<uchar>(eframe.rows - 1, 3) == 77);

    vq::points c1 = vq::good_features_to_track(roi), c2 = vq::good_features_to_track(copy);
    CHECK(c1.size() > 10 && same_points(c1, c2));
    CHECK(same_points(vq::harris_maxima(roi), vq::harris_maxima(copy)));
    vq_canny_params cp = vq_canny_params_default();
    cp.thinning = VQ_THINNING_AT_MOST;
    cp.thinning_value = 400;
    vq::points s1 = vq::canny_sites(roi, cp), s2 = vq::canny_sites(copy, cp);
    CHECK(s1.size() == 400 && same_points(s1, s2));
    CHECK(same_points(vq::sites_extrema(roi), vq::sites_extrema(copy)));
    // Keypoints: RAII handle, ROI equals its copy, sites are the merged locations.
    const vq::keypoints k1 = vq::detect_keypoints(roi), k2 = vq::detect_keypoints(copy);
    CHECK(k1.size() > 10 && k1.size() == k2.size());
    bool same_kp = k1.size() == k2.size();
    for (std::size_t i = 0; same_kp && i < k1.size(); i++)
        same_kp = k1[i].x == k2[i].x && k1[i].y == k2[i].y && k1[i].size == k2[i].size;
    CHECK(same_kp);
    CHECK(same_points(k1.sites(), vq::keypoint_sites(copy)) && k1.sites().size() <= k1.size());
    {
        vq_sift_params bad = vq_sift_params_default();
        bad.sigma = -1.0;
        expect_error("bad SIFT sigma", VQ_STATUS_INVALID_ARGUMENT, "sigma",
                     [&] { (void)vq::detect_keypoints(copy, bad); });
    }

    vq::density d1 = vq::density_of(roi), d2 = vq::density_of(copy);
    CHECK(d1.total_mass() == d2.total_mass());
    CHECK(std::fabs(d1.total_mass() - cv::sum(copy)[0]) <= 1e-9 * cv::sum(copy)[0]);

    // Corners + edges -> tessellation: identical for the ROI and the copy.
    std::vector<vq_point> sites = c1.to_vector();
    sites.insert(sites.end(), s1.begin(), s1.end());
    vq::tessellation t1(sites, vq::rect_for(roi));
    std::vector<vq_point> sites2 = c2.to_vector();
    sites2.insert(sites2.end(), s2.begin(), s2.end());
    vq::tessellation t2(sites2, vq::rect_for(copy));
    const double q1 = t1.q_all(), q2 = t2.q_all();
    CHECK(q1 == q2 && q1 > 0.3 && q1 < 1.0);
    std::printf("ROI %dx%d (step %zu): %zu corners, %zu edge sites, q_all %.6f\n", roi.cols,
                roi.rows, roi.step[0], c1.size(), s1.size(), q1);

    // Lloyd through the wrapper: the energy never increases.
    vq_lloyd_options lo = vq_lloyd_options_default();
    lo.max_iterations = 5;
    lo.threads = 1;
    vq::lloyd_result r = d1.lloyd(sites, lo);
    CHECK(!r.steps.empty() && r.steps.size() <= 5 && r.sites.size() <= sites.size());
    for (std::size_t k = 1; k < r.steps.size(); k++)
        CHECK(r.steps[k].energy <= r.steps[k - 1].energy * (1 + 1e-12));
}

static void test_colour(const cv::Mat &bgr) {
    cv::Mat ref;
    cv::cvtColor(bgr, ref, cv::COLOR_BGR2GRAY);
    cv::Mat g = vq::to_gray(bgr);
    CHECK(g.type() == CV_8UC1 && same_mat(g, ref));
    cv::Mat bgra;
    cv::cvtColor(bgr, bgra, cv::COLOR_BGR2BGRA);
    CHECK(same_mat(vq::to_gray(bgra), ref));
    cv::Mat rgb, ref_rgb;
    cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
    CHECK(same_mat(vq::to_gray(rgb, VQ_CHANNELS_RGB), ref));
    // A colour ROI is converted from its own memory (its step).
    cv::Mat roi = embed(bgr, 3, 11);
    CHECK(same_mat(vq::to_gray(roi), ref));
    CHECK(same_points(vq::good_features_to_track(roi), vq::good_features_to_track(ref)));
    CHECK(same_mat(vq::canny(bgr), vq::canny(ref)));
    CHECK(same_mat(vq::corner_harris(bgra), vq::corner_harris(ref)));
    // The file loader converts colour the same way.
    // Written where any checkout can write (a clean one has no build folder).
    const std::string file = (std::filesystem::temp_directory_path() /
                              ("vq_cpp_wrapper_colour_" + std::to_string(getpid()) + ".png"))
                                 .string();
    CHECK(cv::imwrite(file, bgr));
    vq::image img = vq::image::load(file);
    CHECK(img.width() == (size_t)bgr.cols && img.height() == (size_t)bgr.rows);
    CHECK(same_mat(vq::as_mat(img.view()), ref));
    // A JPEG through libjpeg, as cv::imread decodes it (under valgrind with this test).
    const std::string jpg = (std::filesystem::temp_directory_path() /
                             ("vq_cpp_wrapper_colour_" + std::to_string(getpid()) + ".jpg"))
                                .string();
    CHECK(cv::imwrite(jpg, bgr));
    cv::Mat jref;
    cv::cvtColor(cv::imread(jpg), jref, cv::COLOR_BGR2GRAY);
    CHECK(same_mat(vq::as_mat(vq::image::load(jpg).view()), jref));
    std::remove(jpg.c_str());
    vq::image moved = std::move(img);
    CHECK(img.get() == nullptr && moved.width() == (size_t)bgr.cols);
    expect_error("moved-from image", VQ_STATUS_NULL_POINTER, "", [&] { (void)img.view(); });
    std::remove(file.c_str());
}

static bool same_row(const vq_study_row &a, const vq_study_row &b) {
    // Everything but the timings; NaN figures (no interior cell) compare equal.
    auto eq = [](double x, double y) { return x == y || (std::isnan(x) && std::isnan(y)); };
    return a.generator == b.generator && a.centroidal_steps == b.centroidal_steps &&
           a.sites == b.sites && a.cells == b.cells && eq(a.q_all, b.q_all) &&
           eq(a.interior_q_all, b.interior_q_all) && eq(a.min, b.min) && eq(a.max, b.max) &&
           eq(a.std_dev, b.std_dev) &&
           std::memcmp(a.histogram, b.histogram, sizeof a.histogram) == 0;
}

static void test_study(const cv::Mat &gray) {
    static_assert(!std::is_copy_constructible_v<vq::study>, "move-only");
    static_assert(std::is_nothrow_move_constructible_v<vq::study>, "noexcept move");
    static_assert(std::is_nothrow_move_assignable_v<vq::study>, "noexcept move");

    CHECK(vq::generator_name(VQ_GENERATOR_HEX) == "hex");
    CHECK(vq::generator_from_name("Keypoint") == VQ_GENERATOR_KEYPOINT);
    const std::vector<vq_generator> paper = vq::paper_generators();
    CHECK((paper == std::vector<vq_generator>{VQ_GENERATOR_CORNER, VQ_GENERATOR_EDGE,
                                              VQ_GENERATOR_DOMINANT, VQ_GENERATOR_KEYPOINT}));
    const std::vector<vq_generator> all = vq::all_generators();
    CHECK(all.size() == VQ_GENERATOR_COUNT && all.back() == VQ_GENERATOR_POISSON);
    for (vq_generator g : all) CHECK(vq::generator_from_name(vq::generator_name(g)) == g);
    expect_error("generator name", VQ_STATUS_INVALID_ARGUMENT, "11",
                 [] { (void)vq::generator_name(VQ_GENERATOR_COUNT); });
    expect_error("generator from name", VQ_STATUS_INVALID_ARGUMENT, "unknown generator",
                 [] { (void)vq::generator_from_name("voronoi"); });

    // The paper's study (default generators, one Lloyd step) on a Mat and on an ROI of it.
    const vq::study s = vq::study_of(gray);
    CHECK(s.size() == 2 * paper.size());
    const vq::span<vq_study_row> rows = s.rows();
    CHECK(rows.size() == s.size());
    for (std::size_t i = 0; i < rows.size(); i++) {
        const vq_study_row &r = rows[i];
        CHECK(r.generator == paper[i / 2] && r.centroidal_steps == i % 2);
        CHECK(same_row(r, s.row(i)));
        std::uint64_t total = 0;
        for (std::uint64_t h : r.histogram) total += h;
        CHECK(r.sites > 0 && r.cells > 0 && r.cells <= r.sites && total == r.cells);
        CHECK(r.q_all > 0.0 && r.q_all <= 1.0 && r.min <= r.q_all && r.q_all <= r.max);
        CHECK(r.sites_seconds >= 0.0 && r.tessellation_seconds >= 0.0);
        std::printf("study %-8s %s: %5zu sites, q_all %.6f, interior %.6f\n",
                    vq::generator_name(r.generator).c_str(),
                    r.centroidal_steps ? "centroid" : "sites   ", r.sites, r.q_all,
                    r.interior_q_all);
    }
    // The corner row is goodFeaturesToTrack's sites, tessellated in the image rectangle.
    const vq::points corners = vq::good_features_to_track(gray);
    vq::tessellation tc(corners, vq::rect_for(gray));
    const vq::quality_summary qc = tc.summary(VQ_STUDY_BINS);
    CHECK(rows[0].sites == corners.size() && rows[0].cells == tc.cell_count());
    CHECK(rows[0].q_all == qc.stats.mean && rows[0].min == qc.stats.min);
    CHECK(std::equal(qc.histogram.begin(), qc.histogram.end(), rows[0].histogram));
    // Its centroid row: one Lloyd step under max(I, 1).
    const std::vector<vq_point> cs = vq::density_of(gray, false, 1.0).centroid_sites(corners.to_vector(), 1);
    CHECK(rows[1].sites == cs.size() && rows[1].q_all == vq::tessellation(cs, vq::rect_for(gray)).q_all());

    cv::Mat roi = embed(gray, 5, 7);
    const vq::study sr = vq::study_of(roi, {VQ_GENERATOR_EDGE, VQ_GENERATOR_GRID}, 0);
    CHECK(sr.size() == 2);
    CHECK(same_row(sr.row(0), s.row(2)));
    CHECK(sr.row(1).generator == VQ_GENERATOR_GRID && sr.row(1).centroidal_steps == 0);

    // Moves, errors.
    vq::study moved(vq::study_of(gray, {VQ_GENERATOR_HEX}, 2));
    vq_study *raw = moved.get();
    vq::study other = std::move(moved);
    CHECK(moved.get() == nullptr && other.get() == raw && other.size() == 2);
    CHECK(other.row(1).centroidal_steps == 2);
    expect_error("moved-from study", VQ_STATUS_NULL_POINTER, "study", [&] { (void)moved.size(); });
    expect_error("row index", VQ_STATUS_INDEX_OUT_OF_RANGE, "row 2", [&] { (void)other.row(2); });
    expect_error("bad generator", VQ_STATUS_INVALID_ARGUMENT, "generators[1]",
                 [&] { vq::study_of(gray, {VQ_GENERATOR_EDGE, 4000000000u}); });
    expect_error("no generator", VQ_STATUS_INVALID_ARGUMENT, "n_generators is 0",
                 [&] { vq::study_of(gray, {}); });
    expect_error("study CV_16UC1", VQ_STATUS_INVALID_ARGUMENT, "CV_16UC1",
                 [] { vq::study_of(cv::Mat(20, 20, CV_16UC1, cv::Scalar(3))); });
}

// vq::study_params (over vq_study_params) and the vq::study constructor taking it, on a view
// (no OpenCV needed here).
static void test_study_params_view(const vq_gray_view &face) {
    static_assert(std::is_nothrow_default_constructible_v<vq::study_params>, "noexcept default");
    static_assert(std::is_copy_constructible_v<vq::study_params>, "a value type");
    const vq::study_params d;
    CHECK(d.raw().struct_size == sizeof(vq_study_params));
    CHECK(d.c_params() == &d.raw());
    CHECK(d.get("edge.low") == "50" && d.get("corner.quality_level") == "0.01");
    CHECK(d.get("lloyd.steps") == "1" && d.get("lloyd.density") == "intensity");
    CHECK(d.get("keypoint.upsample") == "true" && d.get("dominant.a") == "10");
    CHECK(d.raw().n_lloyd_steps == 1 && d.raw().lloyd_steps[0] == 1 &&
          d.raw().lloyd_density == VQ_DENSITY_INTENSITY && d.raw().lloyd_floor == 1.0);

    // set() chains, writes the fields, and a copy is independent.
    vq::study_params p;
    p.set("corner.min_distance", "10").set(" edge.low ", "30").set("lloyd.steps", "0,3,1");
    CHECK(p.raw().corner.min_distance == 10.0 && p.raw().edge_canny.low_threshold == 30.0);
    CHECK(p.raw().n_lloyd_steps == 3 && p.raw().lloyd_steps[1] == 3);
    CHECK(p.get("lloyd.steps") == "0,3,1" && p.get("edge.low") == "30");
    vq::study_params q = p;
    q.set("lloyd.density", "uniform");
    CHECK(q.raw().lloyd_density == VQ_DENSITY_UNIFORM && p.raw().lloyd_density == VQ_DENSITY_INTENSITY);
    q.raw().edge_canny.high_threshold = 99.5;
    CHECK(q.get("edge.high") == "99.5" && p.get("edge.high") == "150");
    const vq::study_params from_raw(q.raw());
    CHECK(from_raw.get("edge.high") == "99.5");

    // Bad names and values throw and change nothing.
    expect_error("params unknown name", VQ_STATUS_INVALID_ARGUMENT, "edge.low, edge.high",
                 [&] { p.set("edge.lowest", "3"); });
    expect_error("params bad value", VQ_STATUS_INVALID_ARGUMENT, "not a number",
                 [&] { p.set("edge.low", "abc"); });
    expect_error("params bad kind", VQ_STATUS_INVALID_ARGUMENT, "one of 3, 5, 7",
                 [&] { p.set("edge.aperture_size", "4"); });
    expect_error("params 17 counts", VQ_STATUS_INVALID_ARGUMENT, "VQ_STUDY_MAX_LLOYD_COUNTS",
                 [&] { p.set("lloyd.steps", "1,2,3,4,5,6,7,8,9,10,11,12,13,14,15,16,17"); });
    expect_error("params get unknown", VQ_STATUS_INVALID_ARGUMENT, "unknown parameter",
                 [&] { (void)p.get("nothing"); });
    CHECK(p.get("edge.low") == "30" && p.get("edge.aperture_size") == "3");

    // The study with them: for each generator its sites, then its centroid sites after 1 and
    // 3 Lloyd steps; the corner row is goodFeaturesToTrack's sites with min_distance 10.
    const std::vector<vq_generator> gens = {VQ_GENERATOR_CORNER, VQ_GENERATOR_EDGE};
    const vq::study s(face, gens, p);
    CHECK(s.size() == 6);
    for (std::size_t i = 0; i < s.size(); i++) {
        const vq_study_row r = s.row(i);
        const std::size_t steps[3] = {0, 1, 3};
        CHECK(r.generator == gens[i / 3] && r.centroidal_steps == steps[i % 3]);
        CHECK(r.sites > 0 && r.q_all > 0.0 && r.q_all <= 1.0);
    }
    vq_gftt_params gp = vq_gftt_params_default();
    gp.min_distance = 10.0;
    const vq::points corners = vq::good_features_to_track(face, gp);
    const vq::tessellation tc(corners, vq_rect_for_image(face.width, face.height));
    CHECK(s.row(0).sites == corners.size() && s.row(0).q_all == tc.q_all());
    CHECK(corners.size() < vq::good_features_to_track(face).size());
    // The default parameters with one Lloyd count k are vq::study(img, gens, k).
    vq::study_params two;
    two.set("lloyd.steps", "2");
    const vq::study a(face, gens, two), b(face, gens, 2);
    CHECK(a.size() == 4 && b.size() == 4);
    for (std::size_t i = 0; i < a.size(); i++) CHECK(same_row(a.row(i), b.row(i)));

    // Fields written directly are checked by the study.
    vq::study_params bad;
    bad.raw().lloyd_density = 9;
    expect_error("params density", VQ_STATUS_INVALID_ARGUMENT, "lloyd_density",
                 [&] { vq::study(face, gens, bad); });
    bad = vq::study_params();
    bad.raw().edge_canny.low_threshold = std::nan("");
    expect_error("params NaN", VQ_STATUS_NON_FINITE, "edge_canny.low_threshold",
                 [&] { vq::study(face, gens, bad); });
    bad = vq::study_params();
    bad.raw().struct_size = sizeof(vq_study_params) + 8;
    expect_error("params newer header", VQ_STATUS_INVALID_ARGUMENT, "newer than the library",
                 [&] { vq::study(face, gens, bad); });
    expect_error("params bad struct_size get", VQ_STATUS_INVALID_ARGUMENT, "struct_size",
                 [&] { (void)bad.get("edge.low"); });
}

static void test_study_params(const cv::Mat &gray) {
    const vq::gray_mat g(gray);
    test_study_params_view(g.view());
    // The OpenCV overload: the same rows as the view's, and an ROI used in place.
    vq::study_params p;
    p.set("edge.low", "30").set("lloyd.steps", "0,2");
    const std::vector<vq_generator> gens = {VQ_GENERATOR_EDGE, VQ_GENERATOR_DOMINANT};
    const vq::study m = vq::study_of(gray, gens, p), v(g.view(), gens, p);
    const vq::study r = vq::study_of(embed(gray, 4, 9), gens, p);
    CHECK(m.size() == 4 && v.size() == 4 && r.size() == 4);
    for (std::size_t i = 0; i < m.size(); i++) {
        CHECK(same_row(m.row(i), v.row(i)));
        CHECK(same_row(m.row(i), r.row(i)));
    }
    CHECK(m.row(1).centroidal_steps == 2);
}

static void test_ssim(const cv::Mat &gray) {
    cv::Mat blurred;
    cv::GaussianBlur(gray, blurred, cv::Size(5, 5), 1.2);
    CHECK(std::fabs(vq::ssim(gray, gray) - 1.0) < 1e-12);
    const double m = vq::ssim(gray, blurred);
    CHECK(m > 0.3 && m < 0.99);
    // ROIs are read in place; the map goes into an output ROI, the frame around it untouched.
    cv::Mat ra = embed(gray, 3, 4), rb = embed(blurred, 8, 1);
    cv::Mat frame(gray.rows + 6, gray.cols + 6, CV_32FC1, cv::Scalar(-7.0f));
    cv::Mat out = frame(cv::Rect(3, 3, gray.cols, gray.rows));
    const uchar *before = out.data;
    CHECK(vq::ssim(ra, rb, out) == m);
    CHECK(out.data == before && frame.at<float>(2, 2) == -7.0f &&
          frame.at<float>(frame.rows - 1, frame.cols - 1) == -7.0f);
    std::vector<float> v;
    CHECK(vq::ssim(gray.clone(), blurred.clone(), out) == m);
    const vq_gray_view va = vq::gray_mat(gray).view(), vb = vq::gray_mat(blurred).view();
    CHECK(vq::ssim(va, vb, v) == m && v.size() == gray.total());
    CHECK(v[7 * gray.cols + 9] == out.at<float>(7, 9));
    // The mean is the map's mean with 5 pixels cropped from each side.
    CHECK(std::fabs(cv::mean(out(cv::Rect(5, 5, gray.cols - 10, gray.rows - 10)))[0] - m) < 1e-6);
    expect_error("ssim sizes", VQ_STATUS_INVALID_ARGUMENT, "same size",
                 [&] { (void)vq::ssim(gray, gray(cv::Rect(0, 0, 50, 50))); });
    expect_error("ssim too small", VQ_STATUS_INVALID_ARGUMENT, "at least 11",
                 [&] { (void)vq::ssim(gray(cv::Rect(0, 0, 10, 40)), gray(cv::Rect(1, 1, 10, 40))); });
    std::printf("SSIM face vs blurred: %.6f\n", m);
}

int main() {
    const cv::Mat gray = cv::imread("tests/data/astronaut_face_181x241.png", cv::IMREAD_GRAYSCALE);
    if (gray.empty()) {
        std::printf("FAIL cannot read tests/data/astronaut_face_181x241.png (run from the root)\n");
        return 2;
    }
    // The test images are gray: a colour image whose channels differ (B the face, G the face
    // mirrored, R a gradient plus noise), so a wrong channel order shows.
    cv::Mat flipped, noise(gray.size(), CV_8UC1), ramp(gray.size(), CV_8UC1), bgr;
    cv::flip(gray, flipped, 1);
    cv::randu(noise, 0, 64);
    for (int r = 0; r < ramp.rows; r++)
        for (int c = 0; c < ramp.cols; c++) ramp.at<uchar>(r, c) = (uchar)((c * 191) / ramp.cols);
    std::vector<cv::Mat> channels = {gray, flipped, ramp + noise};
    cv::merge(channels, bgr);
    try {
        test_version();
        test_handles_are_move_only();
        test_error_paths();
        test_bad_mats();
        test_roi(gray);
        test_colour(bgr);
        test_study(gray);
        test_study_params(gray);
        test_ssim(gray);
    } catch (const vq::error &e) {
        std::printf("FAIL unexpected vq::error: %s\n", e.what());
        return 2;
    }
    std::printf("C++ wrapper: %d checks, %d failures\n", checks, failures);
    return failures == 0 ? 0 : 1;
}
