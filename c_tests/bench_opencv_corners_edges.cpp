// Benchmark: cornerHarris and Canny, this library (C API) vs OpenCV 4.6, at 512x512 and
// 3840x2160 (a 512x512 test image upscaled bilinearly plus mild noise). OpenCV runs on one
// thread (cv::setNumThreads(1)); ours on one thread, then on two. Median of several runs.

#include "voronoi_quality.h"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <vector>

static double median_ms(const std::function<void()> &f, int reps) {
    std::vector<double> t;
    f(); // warm-up
    for (int i = 0; i < reps; i++) {
        auto a = std::chrono::steady_clock::now();
        f();
        auto b = std::chrono::steady_clock::now();
        t.push_back(std::chrono::duration<double, std::milli>(b - a).count());
    }
    std::sort(t.begin(), t.end());
    return t[t.size() / 2];
}

int main() {
    cv::setNumThreads(1);
    cv::Mat base = cv::imread("tests/data/astronaut.png", cv::IMREAD_GRAYSCALE);
    if (base.empty()) {
        std::printf("cannot read tests/data/astronaut.png\n");
        return 2;
    }
    cv::Mat big;
    cv::resize(base, big, cv::Size(3840, 2160), 0, 0, cv::INTER_LINEAR);
    cv::Mat noise(big.size(), CV_8UC1);
    cv::RNG rng(7);
    rng.fill(noise, cv::RNG::UNIFORM, 0, 8);
    big += noise;
    std::printf("%-10s %-12s %10s %10s %8s %10s %8s\n", "size", "function", "OpenCV ms", "ours(1) ms", "ratio",
                "ours(2) ms", "ratio");
    for (const cv::Mat *img : {&base, &big}) {
        const int reps = img->total() > 1000000 ? 7 : 25;
        vq_gray_view v = {img->data, (size_t)img->cols, (size_t)img->rows, img->step[0]};
        cv::Mat ocv, ours(img->size(), CV_32F), edges(img->size(), CV_8UC1);
        vq_corner_params cp = vq_corner_params_default();
        cp.block_size = 3;
        double t_cv = median_ms([&] { cv::cornerHarris(*img, ocv, 3, 3, 0.04); }, reps);
        double t1, t2;
        auto harris = [&] {
            if (vq_corner_harris(&v, &cp, (float *)ours.data, (size_t)img->cols, ours.total()) != VQ_STATUS_OK)
                std::abort();
        };
        vq_sites_set_num_threads(1);
        t1 = median_ms(harris, reps);
        vq_sites_set_num_threads(2);
        t2 = median_ms(harris, reps);
        std::printf("%4dx%-5d %-12s %10.2f %10.2f %8.3f %10.2f %8.3f\n", img->cols, img->rows, "cornerHarris", t_cv,
                    t1, t1 / t_cv, t2, t2 / t_cv);
        vq_canny_params kp = vq_canny_params_default();
        t_cv = median_ms([&] { cv::Canny(*img, ocv, 50, 150); }, reps);
        auto canny = [&] {
            if (vq_canny(&v, &kp, edges.data, (size_t)img->cols, edges.total()) != VQ_STATUS_OK) std::abort();
        };
        vq_sites_set_num_threads(1);
        t1 = median_ms(canny, reps);
        vq_sites_set_num_threads(2);
        t2 = median_ms(canny, reps);
        std::printf("%4dx%-5d %-12s %10.2f %10.2f %8.3f %10.2f %8.3f\n", img->cols, img->rows, "Canny", t_cv, t1,
                    t1 / t_cv, t2, t2 / t_cv);
    }
    vq_sites_set_num_threads(0);
    return 0;
}
