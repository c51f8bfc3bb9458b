// Agreement of vq_ssim with OpenCV contrib's cv::quality::QualitySSIM (OpenCV 4.6, Debian's
// libopencv-contrib-dev, library opencv_quality), through the C API.
//
// What QualitySSIM::compute(ref, cmp, map) computes (modules/quality/src/qualityssim.cpp and
// include/opencv2/quality/quality_utils.hpp of opencv_contrib 4.6):
//   * the input is converted with expand_mat: 8-bit to CV_32F (float), CV_32F / CV_32S / CV_64F to
//     CV_64F (double);
//   * mu = GaussianBlur(I, Size(11, 11), 1.5): the kernel exp(-x^2 / (2 1.5^2)), x = -5..5,
//     normalised (getGaussianKernel), separable, with border BORDER_DEFAULT = BORDER_REFLECT_101
//     (`d c b | a b c d | c b a`: the edge pixel not repeated);
//   * sigma^2 = blur(I^2) - mu^2, sigma12 = blur(I1 I2) - mu1 mu2 (population moments);
//   * C1 = 6.5025 = (0.01 * 255)^2, C2 = 58.5225 = (0.03 * 255)^2, whatever the input type;
//   * map = (2 mu1 mu2 + C1)(2 sigma12 + C2) / ((mu1^2 + mu2^2 + C1)(sigma1^2 + sigma2^2 + C2));
//   * the score is cv::mean of the whole map, border included.
// What vq_ssim computes (scikit-image's structural_similarity(gaussian_weights=True, sigma=1.5,
// use_sample_covariance=False, data_range=255), see src/ssim.rs):
//   * double precision throughout; the map is returned as float;
//   * the same 11-tap kernel (scipy truncates at 3.5 sigma: radius int(3.5 * 1.5 + 0.5) = 5);
//   * border mode `reflect` (`d c b a | a b c d | d c b a`: the edge pixel repeated);
//   * the same moments, constants and map formula;
//   * the mean over the map with (11 - 1) / 2 = 5 pixels cropped from each side.
// So the definitions differ in exactly three places: (1) the padding (reflect vs reflect-101),
// which changes the map only within 5 pixels of the border; (2) the score (whole map vs the map
// cropped by 5 pixels); (3) the precision (float for 8-bit input in OpenCV). A pixel at least 5
// pixels from every border sees no padding in either, so there the maps are the same function.
//
// For each image pair (the test images of tests/data and blurred, noisy, shifted, JPEG-compressed,
// contrast-changed, rescaled versions of them, made with OpenCV), the test checks:
//   (a) double: QualitySSIM on CV_64F copies of the pixels (the same definition in double):
//       max |map difference| over the interior <= 1e-7 (vq's map is float: rounding to float is
//       at most 2^-25 = 3e-8 for |SSIM| <= 1, double errors are ~1e-13), and OpenCV's map
//       averaged over the same cropped region == vq's mean within 1e-10 (two double sums of the
//       same values in different orders);
//   (b) border: vq_ssim on the images padded by 5 pixels with BORDER_REFLECT_101 equals OpenCV's
//       whole map (every pixel, within 1e-7) and its mean equals OpenCV's score within 1e-10: the
//       whole-map difference is the padding and the crop, nothing else;
//   (c) vq's border: QualitySSIM on the CV_64F images padded by 5 pixels with BORDER_REFLECT
//       (scipy's `reflect`) equals vq's whole map 5 pixels in (every pixel, within 1e-7);
//   (d) 8-bit (QualitySSIM's usual call, in float): max |map difference| over the interior <=
//       1e-3. The float bound: a variance is a difference of blurred squares up to
//       255^2 = 65025, each rounded to float (unit 2^-24 = 6e-8, so 65025 * 6e-8 = 3.9e-3 per
//       ulp); allowing 4 such ulps per moment (two 11-tap passes, the squares, the difference),
//       and since |dS| <= (|dA2| + |dB2|) / C2 with |A1/B1|, |A2/B2| <= 1 and four moments in
//       A2 and B2, |dS| <= 4 * 4 * 3.9e-3 / 58.5 = 1.1e-3. The means (cropped, and the padded
//       vq mean against OpenCV's score) of N interior pixels: never off by more than the map
//       bound, and for large N the rounding errors, of either sign, cancel: the bound is
//       max(1e-5, 1e-3 / sqrt(N)).
// and prints the figures and the definitional differences per pair: OpenCV's score - vq's mean,
// and the largest map difference (in the band within 5 pixels of the border). Exits non-zero when any bound is missed.

#include "voronoi_quality.h"
#include "vq_opencv_common.hpp"

#include <opencv2/core.hpp>
#include <opencv2/core/ocl.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/quality.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

static int failures = 0;
static int checks = 0;

// The bounds of the header comment.
static const double MAP_TOL_DOUBLE = 1e-7;
static const double MEAN_TOL_DOUBLE = 1e-10;
static const double MAP_TOL_FLOAT = 1e-3;
static const double MEAN_TOL_FLOAT = 1e-5; // for large images; see mean_tol_float()
// Pixels from each border where the two paddings differ, and skimage's crop.
static const int PAD = 5;

static void check(bool ok, const std::string &what) {
    ++checks;
    if (!ok) {
        ++failures;
        std::printf("FAIL %s\n", what.c_str());
    }
}

struct VqSsim {
    double mean;
    cv::Mat map; // CV_32F
};

static VqSsim vq_ssim_of(const cv::Mat &a, const cv::Mat &b) {
    VqSsim r;
    r.map.create(a.size(), CV_32F);
    const vq_gray_view va = view_of(a), vb = view_of(b);
    check_status(vq_ssim(&va, &vb, &r.mean, r.map.ptr<float>(), r.map.step[0] / sizeof(float),
                         r.map.total()),
                 "vq_ssim");
    return r;
}

struct CvSsim {
    double score; // mean of the whole map
    cv::Mat map;  // CV_64F
};

static CvSsim cv_ssim_of(const cv::Mat &a, const cv::Mat &b) {
    CvSsim r;
    cv::Mat map;
    r.score = cv::quality::QualitySSIM::compute(a, b, map)[0];
    map.convertTo(r.map, CV_64F);
    return r;
}

static double max_abs_diff(const cv::Mat &a, const cv::Mat &b) {
    cv::Mat da, db;
    a.convertTo(da, CV_64F);
    b.convertTo(db, CV_64F);
    double m = 0.0;
    cv::minMaxLoc(cv::abs(da - db), nullptr, &m);
    return m;
}

static cv::Rect interior(const cv::Mat &m) {
    return cv::Rect(PAD, PAD, m.cols - 2 * PAD, m.rows - 2 * PAD);
}

// The float-path bound of a mean over the n interior pixels (see the header comment).
static double mean_tol_float(const cv::Mat &m) {
    const double n = (double)(m.cols - 2 * PAD) * (m.rows - 2 * PAD);
    return std::max(MEAN_TOL_FLOAT, MAP_TOL_FLOAT / std::sqrt(n));
}

struct Totals {
    double map_double = 0, mean_double = 0, border_map = 0, border_mean = 0, own_border = 0;
    double band = 0;
    double map_float = 0, mean_float_large = 0, score_diff = 0;
};

static void compare(const std::string &name, const cv::Mat &a, const cv::Mat &b, Totals &t) {
    const VqSsim ours = vq_ssim_of(a, b);
    const cv::Rect in = interior(a);

    // (a) The same definition in double precision: OpenCV on CV_64F pixels.
    cv::Mat a64, b64;
    a.convertTo(a64, CV_64F);
    b.convertTo(b64, CV_64F);
    const CvSsim d = cv_ssim_of(a64, b64);
    const double map_d = max_abs_diff(ours.map(in), d.map(in));
    const double crop_d = cv::mean(d.map(in))[0];
    const double mean_d = std::fabs(crop_d - ours.mean);
    check(map_d <= MAP_TOL_DOUBLE, name + ": interior map vs QualitySSIM (double) " +
                                       std::to_string(map_d));
    check(mean_d <= MEAN_TOL_DOUBLE, name + ": cropped mean vs QualitySSIM (double) " +
                                         std::to_string(mean_d));

    // (b) The whole map: vq_ssim on reflect-101 padded images reproduces OpenCV's border.
    cv::Mat pa, pb;
    // BORDER_ISOLATED: an ROI is padded from its own pixels, as QualitySSIM does (it blurs a
    // converted copy), not from its parent's.
    cv::copyMakeBorder(a, pa, PAD, PAD, PAD, PAD, cv::BORDER_REFLECT_101 | cv::BORDER_ISOLATED);
    cv::copyMakeBorder(b, pb, PAD, PAD, PAD, PAD, cv::BORDER_REFLECT_101 | cv::BORDER_ISOLATED);
    const VqSsim padded = vq_ssim_of(pa, pb);
    const double border_map = max_abs_diff(padded.map(interior(pa)), d.map);
    const double border_mean = std::fabs(padded.mean - d.score);
    check(border_map <= MAP_TOL_DOUBLE,
          name + ": padded vq map vs QualitySSIM's whole map " + std::to_string(border_map));
    check(border_mean <= MEAN_TOL_DOUBLE,
          name + ": padded vq mean vs QualitySSIM's score " + std::to_string(border_mean));

    // (c) vq's border: QualitySSIM on the double images padded by 5 pixels with BORDER_REFLECT
    // (scipy's `reflect`) gives vq's whole map 5 pixels in. The band within 5 pixels of the border
    // is where the two maps differ by definition; its largest difference is printed.
    cv::Mat ra, rb;
    cv::copyMakeBorder(a64, ra, PAD, PAD, PAD, PAD, cv::BORDER_REFLECT);
    cv::copyMakeBorder(b64, rb, PAD, PAD, PAD, PAD, cv::BORDER_REFLECT);
    const CvSsim reflected = cv_ssim_of(ra, rb);
    const double own_border = max_abs_diff(ours.map, reflected.map(interior(ra)));
    check(own_border <= MAP_TOL_DOUBLE,
          name + ": vq's whole map vs QualitySSIM on reflect-padded images " +
              std::to_string(own_border));
    const double band = max_abs_diff(ours.map, d.map);

    // (d) QualitySSIM's usual call on the 8-bit images: float arithmetic.
    const CvSsim f = cv_ssim_of(a, b);
    const double map_f = max_abs_diff(ours.map(in), f.map(in));
    const double mean_f = std::fabs(cv::mean(f.map(in))[0] - ours.mean);
    const double border_mean_f = std::fabs(padded.mean - f.score);
    check(map_f <= MAP_TOL_FLOAT,
          name + ": interior map vs QualitySSIM (8-bit, float) " + std::to_string(map_f));
    const double mtol = mean_tol_float(a);
    check(mean_f <= mtol,
          name + ": cropped mean vs QualitySSIM (8-bit, float) " + std::to_string(mean_f));
    check(border_mean_f <= mtol,
          name + ": padded vq mean vs QualitySSIM's score (8-bit) " + std::to_string(border_mean_f));

    const double score_diff = f.score - ours.mean;
    std::printf("%-24s %3dx%-3d vq %9.6f cv %9.6f (cv-vq %+.1e, border band %.1e) | double: "
                "map %.0e mean %.0e, cv border map %.0e score %.0e, vq border %.0e | 8-bit: map "
                "%.1e mean %.0e score %.0e\n",
                name.c_str(), a.cols, a.rows, ours.mean, f.score, score_diff, band, map_d, mean_d,
                border_map, border_mean, own_border, map_f, mean_f, border_mean_f);
    t.map_double = std::max(t.map_double, map_d);
    t.mean_double = std::max(t.mean_double, mean_d);
    t.border_map = std::max(t.border_map, border_map);
    t.border_mean = std::max(t.border_mean, border_mean);
    t.own_border = std::max(t.own_border, own_border);
    t.band = std::max(t.band, band);
    t.map_float = std::max(t.map_float, map_f);
    if (a.cols >= 100 && a.rows >= 100)
        t.mean_float_large = std::max(t.mean_float_large, std::max(mean_f, border_mean_f));
    t.score_diff = std::max(t.score_diff, std::fabs(score_diff));
}

static cv::Mat load(const std::string &file) {
    const std::string path = "tests/data/" + file;
    cv::Mat m = cv::imread(path, cv::IMREAD_GRAYSCALE);
    if (m.empty()) {
        std::printf("FAIL cannot read %s (run from the repository root)\n", path.c_str());
        std::exit(2);
    }
    return m;
}

static cv::Mat blurred(const cv::Mat &m, double sigma) {
    cv::Mat out;
    cv::GaussianBlur(m, out, cv::Size(0, 0), sigma);
    return out;
}

static cv::Mat noisy(const cv::Mat &m, double sigma, uint64 seed) {
    cv::RNG rng(seed);
    cv::Mat n(m.size(), CV_32F), f;
    rng.fill(n, cv::RNG::NORMAL, 0.0, sigma);
    m.convertTo(f, CV_32F);
    cv::Mat out;
    cv::Mat(f + n).convertTo(out, CV_8U); // rounded and saturated
    return out;
}

static cv::Mat shifted(const cv::Mat &m, int dx, int dy) {
    cv::Mat t = (cv::Mat_<double>(2, 3) << 1, 0, dx, 0, 1, dy), out;
    cv::warpAffine(m, out, t, m.size(), cv::INTER_NEAREST, cv::BORDER_REPLICATE);
    return out;
}

static cv::Mat jpeg(const cv::Mat &m, int quality) {
    std::vector<uchar> buf;
    cv::imencode(".jpg", m, buf, {cv::IMWRITE_JPEG_QUALITY, quality});
    return cv::imdecode(buf, cv::IMREAD_GRAYSCALE);
}

static cv::Mat contrast(const cv::Mat &m, double alpha, double beta) {
    cv::Mat out;
    m.convertTo(out, CV_8U, alpha, beta);
    return out;
}

static cv::Mat rescaled(const cv::Mat &m, double f) {
    cv::Mat small, out;
    cv::resize(m, small, cv::Size(), f, f, cv::INTER_AREA);
    cv::resize(small, out, m.size(), 0, 0, cv::INTER_LINEAR);
    return out;
}

int main() {
    // QualitySSIM works on UMat: keep it on the CPU so that the figures do not depend on an
    // OpenCL device being installed.
    cv::ocl::setUseOpenCL(false);
    std::printf("vq_ssim vs cv::quality::QualitySSIM (OpenCV %s)\n", CV_VERSION);
    std::printf("definitions: both 11x11 Gaussian sigma 1.5, C1 = 6.5025, C2 = 58.5225, population "
                "moments; they differ in the padding (vq: reflect `dcba|abcd`, OpenCV: "
                "BORDER_REFLECT_101 `dcb|abcd`), the score (vq: mean of the map %d px in from the "
                "border, OpenCV: mean of the whole map) and the precision (OpenCV: float for "
                "8-bit input, double for CV_64F input)\n",
                PAD);

    const cv::Mat face = load("astronaut_face_181x241.png"), astronaut = load("astronaut.png"),
                  camera = load("camera.png"), brick = load("brick.png"), coins = load("coins.png"),
                  rocket = load("rocket.png"), text = load("text.png");
    struct Pair {
        std::string name;
        cv::Mat a, b;
    };
    std::vector<Pair> pairs = {
        {"face identical", face, face.clone()},
        {"face blurred s1.5", face, blurred(face, 1.5)},
        {"face noise s10", face, noisy(face, 10.0, 1)},
        {"astronaut shifted (2,1)", astronaut, shifted(astronaut, 2, 1)},
        {"astronaut jpeg q20", astronaut, jpeg(astronaut, 20)},
        {"camera noise s25", camera, noisy(camera, 25.0, 2)},
        {"camera blurred s3", camera, blurred(camera, 3.0)},
        {"brick contrast 0.7,+40", brick, contrast(brick, 0.7, 40.0)},
        {"coins rescaled 0.5", coins, rescaled(coins, 0.5)},
        {"rocket jpeg q10", rocket, jpeg(rocket, 10)},
        {"text noise s40", text, noisy(text, 40.0, 3)},
        {"camera vs astronaut", camera, astronaut},
        {"inverted face", face, 255 - face},
        // Small images: 11 x 11 (the map's single interior pixel), 12 x 17, and an ROI view.
        {"face 11x11", face(cv::Rect(80, 100, 11, 11)), noisy(face, 10.0, 4)(cv::Rect(80, 100, 11, 11))},
        {"camera 12x17", camera(cv::Rect(200, 50, 12, 17)), blurred(camera, 1.0)(cv::Rect(200, 50, 12, 17))},
        {"astronaut ROI 150x97", astronaut(cv::Rect(101, 203, 150, 97)),
         jpeg(astronaut, 30)(cv::Rect(101, 203, 150, 97))},
    };
    Totals t;
    for (const Pair &p : pairs) compare(p.name, p.a, p.b, t);
    check(!pairs.back().a.isContinuous(), "the ROI pair is a non-contiguous view");

    std::printf("largest differences over %zu pairs:\n", pairs.size());
    std::printf("  (a) double, interior map %.2e (bound %.0e), cropped mean %.2e (bound %.0e)\n",
                t.map_double, MAP_TOL_DOUBLE, t.mean_double, MEAN_TOL_DOUBLE);
    std::printf("  (b) reflect-101 padded vq vs the whole OpenCV map %.2e (bound %.0e), vs its "
                "score %.2e (bound %.0e)\n",
                t.border_map, MAP_TOL_DOUBLE, t.border_mean, MEAN_TOL_DOUBLE);
    std::printf("  (c) vq's whole map vs QualitySSIM on BORDER_REFLECT padded images %.2e (bound "
                "%.0e)\n",
                t.own_border, MAP_TOL_DOUBLE);
    std::printf("  (d) 8-bit (float), interior map %.2e (bound %.0e), means of the images of at "
                "least 100x100 %.2e (bound %.0e)\n",
                t.map_float, MAP_TOL_FLOAT, t.mean_float_large, MEAN_TOL_FLOAT);
    std::printf("  definitional differences: the scores |cv - vq| up to %.2e, the maps within %d px "
                "of the border up to %.2e\n",
                t.score_diff, PAD, t.band);
    std::printf("SSIM vs QualitySSIM: %d checks, %d failures\n", checks, failures);
    return failures == 0 ? 0 : 1;
}
