// Second opinion on the keypoint detector: VLFeat's SIFT detector (libvlfeat-dev, vl_sift_*),
// with OpenCV's settings: first octave -1 (2x upsampling), 3 levels per octave, sigma 1.6
// (VLFeat's default sigma0 = 1.6 * 2^(1/3) for level 0 is OpenCV's layer 1), edge threshold 10,
// and the peak threshold in OpenCV's convention: OpenCV keeps |D| * nOctaveLayers >= 0.04 for
// an image in [0, 1], so VLFeat gets peak_thresh = 0.04 / 3 on the image divided by 255.
//
// Same matching as test_opencv_keypoints.cpp (1 pixel, sizes within 20%; VLFeat's size is
// 2 sigma). VLFeat places upsampled pixel X at X / 2, the true centre, so its coordinates are
// compared as they are. No bar: the two detectors differ in details (octave count, base
// smoothing, borders); the figures are printed. The test fails only when VLFeat or the
// library fail to run, or when nothing at all matches (a broken comparison).

#include "voronoi_quality.h"
#include "vq_keypoint_match.hpp"

extern "C" {
#include <vl/sift.h>
}

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

static std::vector<Kp> vlfeat_of(const cv::Mat &gray) {
    cv::Mat f;
    gray.convertTo(f, CV_32F, 1.0 / 255.0);
    VlSiftFilt *filt = vl_sift_new(f.cols, f.rows, -1, 3, -1);
    vl_sift_set_peak_thresh(filt, 0.04 / 3);
    vl_sift_set_edge_thresh(filt, 10);
    std::vector<Kp> out;
    int err = vl_sift_process_first_octave(filt, (const vl_sift_pix *)f.data);
    while (err != VL_ERR_EOF) {
        vl_sift_detect(filt);
        const VlSiftKeypoint *k = vl_sift_get_keypoints(filt);
        for (int i = 0; i < vl_sift_get_nkeypoints(filt); i++) out.push_back({k[i].x, k[i].y, 2.0 * k[i].sigma});
        err = vl_sift_process_next_octave(filt);
    }
    vl_sift_delete(filt);
    return out;
}

int main() {
    std::printf("%-28s %7s %6s %8s %8s %9s\n", "image", "VLFeat", "ours", "recall", "precis.", "pos.err");
    double total_matched = 0;
    for (const char *f : {"astronaut_face_181x241.png", "astronaut.png", "brick.png", "camera.png", "coins.png",
                          "rocket.png", "text.png"}) {
        cv::Mat gray = test_image_gray(f);
        std::vector<Kp> vl = vlfeat_of(gray), ours = ours_of(gray);
        double err = 0;
        double recall = matched(vl, ours, &err);
        double precision = matched(ours, vl, nullptr);
        total_matched += recall * (double)vl.size();
        std::printf("%-28s %7zu %6zu %7.1f%% %7.1f%% %9.4f\n", f, vl.size(), ours.size(), 100 * recall,
                    100 * precision, err);
    }
    if (total_matched < 1) {
        std::printf("FAIL: no VLFeat keypoint matched at all\n");
        return 1;
    }
    std::printf("VLFeat comparison printed (no bar)\n");
    return 0;
}
