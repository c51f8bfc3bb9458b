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
// Also prints q_all of the keypoint-site tessellation of astronaut_face_181x241.png, ours beside
// OpenCV's. Exits non-zero when a bar is missed.

#include "voronoi_quality.h"
#include "vq_keypoint_match.hpp"

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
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
