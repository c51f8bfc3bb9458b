// Helpers shared by the C++ tests that compare with OpenCV: a borrowed view of a CV_8UC1
// cv::Mat (its step is the stride, no copy), and a fatal status check.
#pragma once

#include "voronoi_quality.h"

#include <opencv2/core.hpp>

#include <cstdio>
#include <cstdlib>

// Exits with status 2 (a failed test) when `st` is not VQ_STATUS_OK.
static inline void check_status(vq_status st, const char *what) {
    if (st != VQ_STATUS_OK) {
        std::printf("FAIL %s: %s: %s\n", what, vq_status_name(st), vq_last_error_message());
        std::exit(2);
    }
}

// The gray view of a CV_8UC1 matrix, borrowed.
static inline vq_gray_view view_of(const cv::Mat &m) {
    vq_gray_view v;
    v.data = m.data;
    v.width = (size_t)m.cols;
    v.height = (size_t)m.rows;
    v.stride = m.step[0];
    return v;
}
