// Agreement of the keypoint detector (vq_keypoints_detect) with OpenCV 4.6's SIFT detector,
// cv::SIFT::create(0, 3, 0.04, 10, 1.6)->detect, through the C API.
//
// On every real image of tests/data and on a synthetic image of Gaussian blobs: an OpenCV
// keypoint is matched when one of ours lies within 1 pixel of it with a size within 20% of its
// size (and conversely for precision). OpenCV reports orientation duplicates (one keypoint per
// orientation peak); they share position and size, so OpenCV's keypoints are counted once per
// distinct (pt, size). Bars on every image: recall >= 90% and precision >= 90%. The mean
// position error of the matches is printed.
//
// Coordinates: with the 2x upsampling OpenCV reports upsampled pixel X at X/2, whose centre is
// at X/2 - 1/4 of the input; the library reports the centre (vq_keypoint's documentation), so
// OpenCV's pt is shifted by -1/4 before comparing. The raw (unshifted) error is printed too.
//
// Orientations and n_features: for n in {0, 50, 500, 5000}, cv::SIFT::create(n)->detect against
// vq_keypoints_detect with n_features = n, keypoint for keypoint (orientation duplicates
// included): a keypoint matches when the other side has one at the same position (1e-3 px),
// size (relative 1e-4) and angle (1e-3 degrees, circularly). Bars: recall and precision >= 99%
// for every n and image, and every keypoint matched by position and size (the nearest angle
// within 1 degree) within 1e-3 degrees; the largest angle error and the share within 1e-3
// degrees are printed. The synthetic image is held to the same bars: its blobs are rotationally
// symmetric, so their orientation histograms are flat but for rounding and their peaks (about 6
// per blob) are decided by the last bits of the Gaussian levels. They match because the levels
// are OpenCV's bit for bit (the kernel taps of getGaussianKernel, every tap of the horizontal
// pass in turn, the vertical pass in symmetric pairs, fused multiply-adds as OpenCV's AVX2 path);
// the angles of 2026-12-21 differed by at most 3.8e-5 degrees (about an ulp of float at 300
// degrees, from the orientation histogram's float sums), positions by 0.
//
// Also prints q_all of the keypoint-site tessellation of astronaut_face_181x241.png, ours beside
// OpenCV's. Exits non-zero when a bar is missed.

#include "voronoi_quality.h"
#include "vq_keypoint_match.hpp"

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include "voronoi_quality.hpp"
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <set>
#include <string>
#include <utility>
#include <vector>

static int failures = 0;

// OpenCV's keypoints, one per distinct (pt, size), shifted by `shift` into our convention.
static std::vector<Kp> opencv_of(const cv::Mat &gray, double shift, size_t *raw_count) {
    std::vector<cv::KeyPoint> kps;
    cv::SIFT::create(0, 3, 0.04, 10, 1.6)->detect(gray, kps);
    *raw_count = kps.size();
    std::set<std::pair<std::pair<float, float>, float>> seen;
    std::vector<Kp> out;
    for (const cv::KeyPoint &k : kps)
        if (seen.insert({{k.pt.x, k.pt.y}, k.size}).second)
            out.push_back({k.pt.x + shift, k.pt.y + shift, k.size});
    return out;
}

// A keypoint with its angle, in our convention.
struct OKp {
    double x, y, size, angle;
};

static std::vector<OKp> opencv_oriented(const cv::Mat &gray, int n, double shift) {
    std::vector<cv::KeyPoint> kps;
    cv::SIFT::create(n, 3, 0.04, 10, 1.6)->detect(gray, kps);
    std::vector<OKp> out;
    for (const cv::KeyPoint &k : kps) out.push_back({k.pt.x + shift, k.pt.y + shift, k.size, k.angle});
    return out;
}

static std::vector<OKp> ours_oriented(const cv::Mat &gray, int n) {
    vq_gray_view v = view_of(gray);
    vq_sift_params p = vq_sift_params_default();
    p.n_features = (size_t)n;
    vq_keypoints *k = nullptr;
    check_status(vq_keypoints_detect(&v, &p, &k), "vq_keypoints_detect");
    std::vector<OKp> out;
    const vq_keypoint *d = vq_keypoints_data(k);
    for (size_t i = 0; i < vq_keypoints_count(k); i++) out.push_back({d[i].x, d[i].y, d[i].size, d[i].angle});
    vq_keypoints_free(k);
    return out;
}

static double angle_diff(double a, double b) {
    double d = std::fabs(a - b);
    d = std::fmod(d, 360.0);
    return std::min(d, 360.0 - d);
}

// Candidates of `b` at p's position and size, by a sort on x.
struct Oriented_index {
    std::vector<OKp> s;
    explicit Oriented_index(std::vector<OKp> v) : s(std::move(v)) {
        std::sort(s.begin(), s.end(), [](const OKp &a, const OKp &b) { return a.x < b.x; });
    }
    // The smallest angle difference to a keypoint at p's position and size (1e30: none).
    double nearest_angle(const OKp &p) const {
        auto lo = std::lower_bound(s.begin(), s.end(), p.x - 1e-3, [](const OKp &a, double x) { return a.x < x; });
        double best = 1e30;
        for (auto it = lo; it != s.end() && it->x <= p.x + 1e-3; ++it)
            if (std::fabs(it->y - p.y) <= 1e-3 && std::fabs(it->size - p.size) <= 1e-4 * p.size)
                best = std::min(best, angle_diff(it->angle, p.angle));
        return best;
    }
};

static void oriented_comparison(const std::vector<std::pair<std::string, cv::Mat>> &imgs, double shift) {
    std::printf("\norientations and n_features (match: position 1e-3 px, size 1e-4, angle 1e-3 deg)\n");
    std::printf("%-28s %5s %7s %7s %8s %8s %10s %10s %9s\n", "image", "n", "OpenCV", "ours", "recall", "precis.",
                "max ang.err", "mean err", "<=1e-3");
    double worst_recall = 1, worst_precision = 1, worst_angle = 0;
    for (const auto &im : imgs) {
        for (int n : {0, 50, 500, 5000}) {
            std::vector<OKp> cv_kps = opencv_oriented(im.second, n, shift);
            std::vector<OKp> ours = ours_oriented(im.second, n);
            Oriented_index ci(cv_kps), oi(ours);
            size_t rec = 0, prec = 0, pairs = 0, close = 0;
            double max_err = 0, sum_err = 0;
            for (const OKp &p : cv_kps) {
                double d = oi.nearest_angle(p);
                if (d <= 1e-3) rec++;
                if (d <= 1.0) {
                    pairs++;
                    max_err = std::max(max_err, d);
                    sum_err += d;
                    if (d <= 1e-3) close++;
                }
            }
            for (const OKp &p : ours)
                if (ci.nearest_angle(p) <= 1e-3) prec++;
            double recall = cv_kps.empty() ? 1.0 : (double)rec / (double)cv_kps.size();
            double precision = ours.empty() ? 1.0 : (double)prec / (double)ours.size();
            bool ok = recall >= 0.99 && precision >= 0.99 && close == pairs;
            std::printf("%-28s %5d %7zu %7zu %7.2f%% %7.2f%% %10.2e %10.2e %8.2f%% %s\n", im.first.c_str(), n,
                        cv_kps.size(), ours.size(), 100 * recall, 100 * precision, max_err,
                        pairs ? sum_err / (double)pairs : 0.0, pairs ? 100.0 * (double)close / (double)pairs : 100.0,
                        ok ? "ok" : "FAIL");
            if (!ok) failures++;
            worst_recall = std::min(worst_recall, recall);
            worst_precision = std::min(worst_precision, precision);
            worst_angle = std::max(worst_angle, max_err);
        }
    }
    std::printf("all images: worst recall %.4f, worst precision %.4f, largest angle error of a position-size pair "
                "%.2e deg\n",
                worst_recall, worst_precision, worst_angle);
}

static double q_all(const std::vector<vq_point> &sites, int w, int h) {
    vq_tessellation *t = nullptr;
    check_status(vq_tessellation_new(sites.data(), sites.size(), vq_rect_for_image((size_t)w, (size_t)h),
                                     nullptr, &t),
                 "vq_tessellation_new");
    vq_quality_summary s;
    check_status(vq_tessellation_summary(t, 0, nullptr, &s), "vq_tessellation_summary");
    vq_tessellation_free(t);
    return s.mean;
}

static cv::Mat blobs() {
    cv::Mat img(300, 400, CV_8UC1);
    const double spec[][4] = {{60, 70, 3, 1},  {170, 60, 5, -1}, {300, 80, 8, 1},  {80, 200, 12, 1},
                              {220, 210, 2, 1}, {330, 220, 6, -1}, {150, 140, 4, 1}};
    for (int y = 0; y < img.rows; y++)
        for (int x = 0; x < img.cols; x++) {
            double v = 110;
            for (const auto &b : spec) {
                double d2 = (x - b[0]) * (x - b[0]) + (y - b[1]) * (y - b[1]);
                v += b[3] * 120 * std::exp(-d2 / (2 * b[2] * b[2]));
            }
            img.at<uchar>(y, x) = cv::saturate_cast<uchar>(v);
        }
    return img;
}

int main() {
    const double shift = -0.25; // the upsampling convention (see the header comment)
    std::vector<std::pair<std::string, cv::Mat>> imgs;
    for (const char *f : {"astronaut_face_181x241.png", "astronaut.png", "brick.png", "camera.png",
                          "coins.png", "rocket.png", "text.png"}) {
        imgs.push_back({f, test_image_gray(f)});
    }
    imgs.push_back({"synthetic blobs 400x300", blobs()});

    std::printf("%-28s %8s %8s %6s %8s %8s %9s %9s\n", "image", "OpenCV", "distinct", "ours", "recall",
                "precis.", "pos.err", "raw err");
    for (auto &im : imgs) {
        size_t raw = 0;
        std::vector<Kp> cv_kps = opencv_of(im.second, shift, &raw);
        std::vector<Kp> cv_raw = opencv_of(im.second, 0.0, &raw);
        std::vector<Kp> ours = ours_of(im.second);
        double err = 0, raw_err = 0;
        double recall = matched(cv_kps, ours, &err);
        double precision = matched(ours, cv_kps, nullptr);
        matched(cv_raw, ours, &raw_err);
        bool ok = recall >= 0.9 && precision >= 0.9 && !ours.empty();
        std::printf("%-28s %8zu %8zu %6zu %7.1f%% %7.1f%% %9.2e %9.4f %s\n", im.first.c_str(), raw, cv_kps.size(),
                    ours.size(), 100 * recall, 100 * precision, err, raw_err, ok ? "ok" : "FAIL");
        if (!ok) failures++;
        if (im.first == "camera.png" && raw != 791)
            std::printf("note: OpenCV gives %zu keypoints on camera.png (the issue says 791)\n", raw);
    }

    oriented_comparison(imgs, shift);

    // The C++ wrapper's cv::KeyPoint conversion: pt, size, angle, response and the packed octave
    // of OpenCV's keypoints, on the face image (pt and size agree to about 3e-5, not bit for bit,
    // so the xi byte, cvRound((xi + 0.5) * 255), may differ by one).
    {
        const cv::Mat &face = imgs[0].second;
        std::vector<cv::KeyPoint> cvk, ours = vq::detect_cv_keypoints(face);
        cv::SIFT::create(0, 3, 0.04, 10, 1.6)->detect(face, cvk);
        size_t same = 0;
        for (const cv::KeyPoint &a : cvk)
            for (const cv::KeyPoint &b : ours)
                if (std::fabs(a.pt.x - b.pt.x) <= 1e-3 && std::fabs(a.pt.y - b.pt.y) <= 1e-3 &&
                    std::fabs(a.size - b.size) <= 1e-4 * a.size && std::fabs(a.angle - b.angle) <= 1e-3 &&
                    (a.octave & 0xffff) == (b.octave & 0xffff) &&
                    std::abs((a.octave >> 16) - (b.octave >> 16)) <= 1 &&
                    std::fabs(a.response - b.response) <= 1e-4 * a.response) {
                    same++;
                    break;
                }
        double share = cvk.empty() ? 1.0 : (double)same / (double)cvk.size();
        std::printf("vq::detect_cv_keypoints on the face: %zu of OpenCV's %zu keypoints (%.2f%%) agree: "
                    "pt (1e-3), size (1e-4 relative), angle (1e-3), octave and layer bytes (exactly), xi byte (1) and "
                    "response (1e-4 relative)\n",
                    same, cvk.size(), 100 * share);
        if (share < 0.99) {
            std::printf("FAIL cv::KeyPoint conversion\n");
            failures++;
        }
    }

    // q_all of the face image's keypoint sites, ours and OpenCV's.
    {
        const cv::Mat &face = imgs[0].second;
        vq_gray_view v = {face.data, (size_t)face.cols, (size_t)face.rows, face.step[0]};
        vq_points *pts = nullptr;
        check_status(vq_keypoint_sites(&v, nullptr, &pts), "vq_keypoint_sites");
        std::vector<vq_point> ours(vq_points_data(pts), vq_points_data(pts) + vq_points_count(pts));
        vq_points_free(pts);
        std::vector<cv::KeyPoint> kps;
        cv::SIFT::create(0, 3, 0.04, 10, 1.6)->detect(face, kps);
        std::set<std::pair<float, float>> seen;
        std::vector<vq_point> cv_raw, cv_shifted;
        for (const cv::KeyPoint &k : kps)
            if (seen.insert({k.pt.x, k.pt.y}).second) {
                cv_raw.push_back({k.pt.x, k.pt.y});
                cv_shifted.push_back({k.pt.x + shift, k.pt.y + shift});
            }
        double qo = q_all(ours, face.cols, face.rows);
        double qr = q_all(cv_raw, face.cols, face.rows);
        double qs = q_all(cv_shifted, face.cols, face.rows);
        std::printf("face keypoint sites: ours %zu sites, q_all %.4f; OpenCV %zu sites, q_all %.4f (pt as is), "
                    "%.4f (pt - 1/4); issue's reference: 231 sites, q_all 0.6027\n",
                    ours.size(), qo, cv_raw.size(), qr, qs);
        if (ours.size() < 100 || !(qo > 0 && qo < 1)) {
            std::printf("FAIL face keypoint sites\n");
            failures++;
        }
    }
    if (failures) {
        std::printf("FAIL: %d image(s) below the bars\n", failures);
        return 1;
    }
    std::printf("keypoints agree with OpenCV SIFT on every image\n");
    return 0;
}
