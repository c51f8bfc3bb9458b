// Benchmark: decoding image files held in memory to 8-bit gray, this library (vq_image_decode,
// strict mode, the default) vs OpenCV 4.6 computing the same pixels: cv::imdecode with
// cv::IMREAD_GRAYSCALE for gray files, cv::imdecode (colour) then cv::cvtColor(BGR2GRAY) for
// colour ones (the reference of c_tests/test_opencv_imread.cpp), on one thread. OpenCV's
// IMREAD_GRAYSCALE of a colour file (libpng's and libjpeg's own gray conversions, other
// pixels) is timed beside it. The files are made here with OpenCV's own encoders from tests/data/camera.png: the
// gray PNG as it is, a colour PNG of it (the three channels scaled differently) at 512x512 and
// upscaled to 3840x2160, and that colour image as a JPEG of quality 90. Each measurement runs
// in a forked child, so that its peak resident memory (ru_maxrss from wait4) is its own; the
// child reports its best time of `reps` decodes and its resident memory before decoding (the
// file, the libraries), "decode MB" is the difference. Every decoded image is compared with
// OpenCV's: the pixels must be equal (the library's decoding matches OpenCV's bit for bit,
// c_tests/test_opencv_imread.cpp), else the benchmark fails.

#include "voronoi_quality.h"
#include "vq_bench_child.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

struct Result {
    double ms;
    long base_kb;
    long peak_kb;
    long long checksum;
};

static double best_ms(const std::function<long long()> &f, int reps, long long *sum) {
    std::vector<double> t;
    for (int i = 0; i < reps; i++) {
        auto a = std::chrono::steady_clock::now();
        *sum = f();
        auto b = std::chrono::steady_clock::now();
        t.push_back(std::chrono::duration<double, std::milli>(b - a).count());
    }
    std::sort(t.begin(), t.end());
    return t[0];
}

struct File {
    std::string name;
    std::vector<uchar> bytes;
    bool colour;
};

static std::vector<File> files() {
    cv::Mat gray = cv::imread("tests/data/camera.png", cv::IMREAD_GRAYSCALE);
    if (gray.empty()) {
        std::printf("cannot read tests/data/camera.png\n");
        std::exit(2);
    }
    std::vector<uchar> png_gray;
    {
        FILE *f = std::fopen("tests/data/camera.png", "rb");
        if (!f) std::exit(2);
        int c;
        while ((c = std::fgetc(f)) != EOF) png_gray.push_back((uchar)c);
        std::fclose(f);
    }
    // A colour image: the channels scaled differently, so that the gray conversion matters.
    std::vector<cv::Mat> ch = {gray * 0.6, gray * 0.9 + 10, 255 - gray};
    cv::Mat colour;
    cv::merge(ch, colour);
    cv::Mat big;
    cv::resize(colour, big, cv::Size(3840, 2160), 0, 0, cv::INTER_LINEAR);
    std::vector<File> out;
    out.push_back({"PNG gray 512x512 (camera.png)", png_gray, false});
    std::vector<uchar> b;
    cv::imencode(".png", colour, b);
    out.push_back({"PNG colour 512x512", b, true});
    cv::imencode(".png", big, b);
    out.push_back({"PNG colour 3840x2160", b, true});
    cv::imencode(".jpg", big, b, {cv::IMWRITE_JPEG_QUALITY, 90});
    out.push_back({"JPEG colour 3840x2160 q90", b, true});
    return out;
}

static long long sum_of(const uchar *p, size_t w, size_t h, size_t stride) {
    long long s = 0;
    for (size_t y = 0; y < h; y++)
        for (size_t x = 0; x < w; x++) s = s * 31 + p[y * stride + x];
    return s;
}

// which: 0 OpenCV's equal pixels, 1 ours, 2 OpenCV's IMREAD_GRAYSCALE.
static Result measure(const File &file, int which, int reps) {
    return vqb::run_in_child<Result>([&]() -> Result {
        cv::setNumThreads(1);
        struct rusage ru;
        getrusage(RUSAGE_SELF, &ru);
        Result r{};
        r.base_kb = ru.ru_maxrss;
        auto run = [&]() -> long long {
            if (which != 1) {
                cv::Mat m = cv::imdecode(file.bytes, which == 0 && file.colour ? cv::IMREAD_COLOR : cv::IMREAD_GRAYSCALE);
                if (m.empty()) std::abort();
                if (m.channels() == 3) cv::cvtColor(m, m, cv::COLOR_BGR2GRAY);
                return sum_of(m.data, m.cols, m.rows, m.step[0]);
            }
            vq_image *img = nullptr;
            if (vq_image_decode(file.bytes.data(), file.bytes.size(), nullptr, &img) != VQ_STATUS_OK) {
                std::printf("vq_image_decode: %s\n", vq_last_error_message());
                std::abort();
            }
            vq_gray_view v;
            if (vq_image_view(img, &v) != VQ_STATUS_OK) std::abort();
            long long s = sum_of(v.data, v.width, v.height, v.stride);
            vq_image_free(img);
            return s;
        };
        r.ms = best_ms(run, reps, &r.checksum);
        return r;
    });
}

int main() {
    std::printf("%-28s %9s %9s %9s %7s %10s %10s %9s %7s %s\n", "file", "bytes", "OpenCV ms", "ours ms", "ratio",
                "OpenCV MB", "ours MB", "mem ratio", "pixels", "  (OpenCV IMREAD_GRAYSCALE ms)");
    int bad = 0;
    for (const File &f : files()) {
        const bool big = f.name.find("3840") != std::string::npos;
        const int reps = big ? 7 : 41;
        Result cv = measure(f, 0, reps);
        Result ours = measure(f, 1, reps);
        Result direct = f.colour ? measure(f, 2, reps) : cv;
        auto mb = [](const Result &r) { return (r.peak_kb - r.base_kb) / 1024.0; };
        const bool same = cv.checksum == ours.checksum;
        bad += !same;
        std::printf("%-28s %9zu %9.2f %9.2f %7.2f %10.1f %10.1f %9.2f %7s", f.name.c_str(), f.bytes.size(), cv.ms,
                    ours.ms, ours.ms / cv.ms, mb(cv), mb(ours), mb(cv) > 0 ? mb(ours) / mb(cv) : 0.0,
                    same ? "equal" : "DIFF");
        if (f.colour)
            std::printf("  (%.2f ms, ours / that %.2f)", direct.ms, ours.ms / direct.ms);
        std::printf("\n");
    }
    std::printf("\nratio = ours / OpenCV (best of the decodes, one thread; the same pixels: 'equal' compares "
                "them); MB = the child's peak resident set above its resident set before decoding.\n");
    return bad ? 1 : 0;
}
