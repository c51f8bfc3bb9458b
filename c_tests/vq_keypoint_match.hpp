// The keypoint comparison shared by the OpenCV and VLFeat tests: our keypoints of a gray
// cv::Mat, and the matching rule (positions within 1 pixel, sizes within 20%).
#pragma once

#include "vq_opencv_common.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

struct Kp {
    double x, y, size;
};

// The library's keypoints of a CV_8UC1 image (default parameters).
static inline std::vector<Kp> ours_of(const cv::Mat &gray) {
    vq_gray_view v = view_of(gray);
    vq_keypoints *k = nullptr;
    check_status(vq_keypoints_detect(&v, nullptr, &k), "vq_keypoints_detect");
    std::vector<Kp> out;
    const vq_keypoint *d = vq_keypoints_data(k);
    for (size_t i = 0; i < vq_keypoints_count(k); i++) out.push_back({d[i].x, d[i].y, d[i].size});
    vq_keypoints_free(k);
    return out;
}

// Fraction of `a` having a match in `b` (within 1 px, size within 20% of a's), and the mean
// distance to the nearest matching keypoint.
static inline double matched(const std::vector<Kp> &a, const std::vector<Kp> &b, double *mean_err) {
    size_t m = 0;
    double err = 0;
    for (const Kp &p : a) {
        double best = 1e30;
        for (const Kp &q : b) {
            double d = std::hypot(p.x - q.x, p.y - q.y);
            if (d <= 1.0 && std::fabs(q.size - p.size) <= 0.2 * p.size) best = std::min(best, d);
        }
        if (best < 1e30) {
            m++;
            err += best;
        }
    }
    if (mean_err) *mean_err = m ? err / (double)m : 0.0;
    return a.empty() ? 1.0 : (double)m / (double)a.size();
}
