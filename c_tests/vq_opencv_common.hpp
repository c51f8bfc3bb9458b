// Helpers shared by the C++ tests that compare with OpenCV: a borrowed view of a CV_8UC1
// cv::Mat (its step is the stride, no copy), and a fatal status check.
#pragma once

#include "voronoi_quality.h"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdio>
#include <cstdlib>
#include <string>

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

// Test image `tests/data/<name>` as gray (BGR2GRAY, as the library converts colour); exits with
// status 2 when it cannot be read.
static inline cv::Mat test_image_gray(const std::string &name) {
    std::string path = "tests/data/" + name;
    cv::Mat colour = cv::imread(path, cv::IMREAD_COLOR);
    if (colour.empty()) {
        std::printf("FAIL cannot read %s\n", path.c_str());
        std::exit(2);
    }
    cv::Mat gray;
    cv::cvtColor(colour, gray, cv::COLOR_BGR2GRAY);
    return gray;
}
