// Benchmark: keypoint detection, this library (vq_keypoints_detect) vs OpenCV 4.6's
// cv::SIFT::create(0, 3, 0.04, 10, 1.6)->detect, at 512x512 (camera.png) and 3840x2160
// (camera.png upscaled with cv::resize, INTER_LINEAR). OpenCV on one thread
// (cv::setNumThreads(1)); ours on one thread, then two. Every measurement runs in a forked
// child, so that its peak resident memory (ru_maxrss from wait4) is its own; the child reports
// its best time and its resident memory before detecting (the image and the libraries), and
// "detect MB" is the difference. CPU ms is the process CPU time (all threads) per detection:
// on a loaded machine it is the steadier figure for the one-thread comparison.

#include "voronoi_quality.h"
#include "vq_bench_child.hpp"

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <vector>

struct Result {
    double ms;
    double cpu_ms;
    long base_kb;
    long peak_kb;
    size_t count;
};

static double cpu_now_ms() {
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

// Best (smallest) wall time, and smallest process CPU time (all threads), of `reps` runs: the
// machine may be shared, and the minimum is the figure least disturbed by other processes.
static double best_ms(const std::function<size_t()> &f, int reps, size_t *count, double *cpu_ms) {
    std::vector<double> t, c;
    for (int i = 0; i < reps; i++) {
        double c0 = cpu_now_ms();
        auto a = std::chrono::steady_clock::now();
        *count = f();
        auto b = std::chrono::steady_clock::now();
        c.push_back(cpu_now_ms() - c0);
        t.push_back(std::chrono::duration<double, std::milli>(b - a).count());
    }
    std::sort(t.begin(), t.end());
    std::sort(c.begin(), c.end());
    *cpu_ms = c[0];
    return t[0];
}

static cv::Mat image_of(bool big) {
    cv::Mat img = cv::imread("tests/data/camera.png", cv::IMREAD_GRAYSCALE);
    if (img.empty()) {
        std::printf("cannot read tests/data/camera.png\n");
        std::exit(2);
    }
    if (big) {
        cv::Mat b;
        cv::resize(img, b, cv::Size(3840, 2160), 0, 0, cv::INTER_LINEAR);
        img = b;
    }
    return img;
}

// which: 0 OpenCV, 1 ours one thread, 2 ours two threads.
static Result measure(bool big, int which, int reps) {
    return vqb::run_in_child<Result>([&]() -> Result {
        cv::setNumThreads(1);
        cv::Mat img = image_of(big);
        auto sift = cv::SIFT::create(0, 3, 0.04, 10, 1.6);
        vq_sites_set_num_threads(which == 2 ? 2 : 1);
        vq_gray_view v = {img.data, (size_t)img.cols, (size_t)img.rows, img.step[0]};
        struct rusage ru;
        getrusage(RUSAGE_SELF, &ru);
        Result r;
        r.base_kb = ru.ru_maxrss;
        r.peak_kb = 0;
        auto run = [&]() -> size_t {
            if (which == 0) {
                std::vector<cv::KeyPoint> kps;
                sift->detect(img, kps);
                return kps.size();
            }
            vq_keypoints *k = nullptr;
            if (vq_keypoints_detect(&v, nullptr, &k) != VQ_STATUS_OK) std::abort();
            size_t n = vq_keypoints_count(k);
            vq_keypoints_free(k);
            return n;
        };
        r.ms = best_ms(run, reps, &r.count, &r.cpu_ms);
        return r;
    });
}

int main() {
    std::printf("%-10s %-14s %9s %7s %9s %7s %9s %9s %9s %6s\n", "size", "detector", "best ms", "ratio", "CPU ms",
                "ratio", "peak MB", "detect MB", "mem ratio", "kps");
    for (bool big : {false, true}) {
        const int reps = big ? 4 : 25;
        Result cv = measure(big, 0, reps);
        Result o1 = measure(big, 1, reps);
        Result o2 = measure(big, 2, reps);
        const char *size = big ? "3840x2160" : "512x512";
        auto mb = [](long kb) { return kb / 1024.0; };
        double cv_det = mb(cv.peak_kb - cv.base_kb);
        std::printf("%-10s %-14s %9.1f %7s %9.1f %7s %9.1f %9.1f %9s %6zu\n", size, "OpenCV (1 thr)", cv.ms, "1.00",
                    cv.cpu_ms, "1.00", mb(cv.peak_kb), cv_det, "1.00", cv.count);
        for (auto p : {std::make_pair("ours (1 thr)", o1), std::make_pair("ours (2 thr)", o2)}) {
            double det = mb(p.second.peak_kb - p.second.base_kb);
            std::printf("%-10s %-14s %9.1f %7.2f %9.1f %7.2f %9.1f %9.1f %9.2f %6zu\n", size, p.first, p.second.ms,
                        p.second.ms / cv.ms, p.second.cpu_ms, p.second.cpu_ms / cv.cpu_ms, mb(p.second.peak_kb), det,
                        det / cv_det, p.second.count);
        }
    }
    return 0;
}
