// Agreement of the corner and edge site generators with OpenCV 4.6, through the C API.
//
// For the real images of tests/data and synthetic ones (checkerboard, rotated squares, noise),
// each as a contiguous cv::Mat and as an ROI of a larger Mat (step > width), and for several
// parameter sets, compares:
//   * cornerHarris / cornerMinEigenVal maps: max |ours - OpenCV| <= 1e-4 * max |OpenCV|;
//   * goodFeaturesToTrack corners: >= 99% of positions identical (same pixel, same rank);
//   * Canny edge maps: >= 99.9% of pixels identical (differing pixels are listed);
//   * cvtColor(BGR2GRAY) against vq_gray_from_interleaved: identical.
// Exits non-zero when any bar is missed. ROI views are isolated images (the library never reads
// outside a view), so OpenCV is run on a header over the ROI's memory without its parent.

#include "voronoi_quality.h"
#include "vq_opencv_common.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

static int failures = 0;
static int checks = 0;

// The same pixels as `m`, as an ROI of a larger Mat filled with other values (step > width).
static cv::Mat as_roi(const cv::Mat &m) {
    cv::Mat big(m.rows + 11, m.cols + 23, CV_8UC1);
    cv::randu(big, 0, 256);
    cv::Mat roi = big(cv::Rect(9, 5, m.cols, m.rows));
    m.copyTo(roi);
    return roi;
}

struct Img {
    std::string name;
    cv::Mat gray;
};

static std::vector<Img> images() {
    std::vector<Img> out;
    const char *files[] = {"astronaut_face_181x241.png", "astronaut.png", "brick.png", "camera.png",
                           "coins.png", "rocket.png", "text.png"};
    for (const char *f : files) {
        std::string path = std::string("tests/data/") + f;
        cv::Mat colour = cv::imread(path, cv::IMREAD_COLOR);
        if (colour.empty()) {
            std::printf("FAIL cannot read %s\n", path.c_str());
            std::exit(2);
        }
        cv::Mat gray;
        cv::cvtColor(colour, gray, cv::COLOR_BGR2GRAY);
        // Our conversion of the same BGR pixels must be identical.
        cv::Mat ours(gray.size(), CV_8UC1);
        check_status(vq_gray_from_interleaved(colour.data, (size_t)colour.cols, (size_t)colour.rows,
                                              colour.step[0], VQ_CHANNELS_BGR, ours.data, ours.step[0],
                                              ours.total()),
                     "vq_gray_from_interleaved");
        int diff = cv::countNonZero(ours != gray);
        ++checks;
        if (diff != 0) {
            ++failures;
            std::printf("FAIL gray conversion of %s: %d pixels differ\n", f, diff);
        }
        out.push_back({f, gray});
    }
    {
        cv::Mat cb(160, 200, CV_8UC1);
        for (int y = 0; y < cb.rows; y++)
            for (int x = 0; x < cb.cols; x++) cb.at<uchar>(y, x) = ((x / 20 + y / 20) % 2) ? 220 : 30;
        out.push_back({"checkerboard", cb});
    }
    {
        cv::Mat sq(240, 320, CV_8UC1, cv::Scalar(40));
        for (int i = 0; i < 6; i++) {
            cv::RotatedRect r(cv::Point2f(50.f + 45.f * i, 60.f + 25.f * (i % 3)), cv::Size2f(40.f, 30.f),
                              11.f + 13.f * i);
            cv::Point2f p[4];
            r.points(p);
            std::vector<cv::Point> pts;
            for (auto &q : p) pts.push_back(cv::Point((int)std::lround(q.x), (int)std::lround(q.y)));
            cv::fillConvexPoly(sq, pts, cv::Scalar(90 + 25 * i));
        }
        out.push_back({"rotated_squares", sq});
    }
    {
        cv::Mat noise(150, 170, CV_8UC1);
        cv::RNG rng(12345);
        rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
        out.push_back({"noise", noise});
        cv::Mat smooth;
        cv::GaussianBlur(noise, smooth, cv::Size(5, 5), 1.5);
        out.push_back({"smoothed_noise", smooth});
    }
    return out;
}

struct Stats {
    double worst_map = 0;   // worst max|diff| / max|ocv|
    double worst_gftt = 1;  // worst fraction of identical positions
    double worst_canny = 1; // worst fraction of identical pixels
    long map_pixels = 0, map_bit_equal = 0;
};

static void compare_map(const std::string &label, const cv::Mat &ocv, const cv::Mat &ours, Stats &st) {
    double maxabs = cv::norm(ocv, cv::NORM_INF);
    double diff = cv::norm(ocv, ours, cv::NORM_INF);
    double rel = maxabs > 0 ? diff / maxabs : diff;
    st.worst_map = std::max(st.worst_map, rel);
    st.map_pixels += (long)ocv.total();
    st.map_bit_equal += (long)ocv.total() - cv::countNonZero(ocv != ours);
    ++checks;
    if (!(rel <= 1e-4)) {
        ++failures;
        std::printf("FAIL %s: max |diff| %.3g, relative %.3g > 1e-4\n", label.c_str(), diff, rel);
    }
}

int main() {
    cv::setNumThreads(1);
    Stats st;
    const std::vector<Img> imgs = images();
    struct CornerP {
        int bs, ks;
        double k;
    };
    const CornerP cps[] = {{2, 3, 0.04}, {3, 3, 0.04}, {3, 5, 0.06}, {5, 7, 0.04}, {1, 3, 0.05}};
    struct GfttP {
        int max_corners;
        double quality, min_dist;
        int bs;
        bool harris;
        double k;
    };
    const GfttP gps[] = {{0, 0.01, 1, 3, false, 0.04},
                         {300, 0.01, 10, 3, false, 0.04},
                         {100, 0.05, 5, 3, true, 0.04},
                         {0, 0.02, 3.5, 5, false, 0.04},
                         {0, 0.01, 0, 2, true, 0.06}};
    struct CannyP {
        double lo, hi;
        int ap;
        bool l2;
    };
    const CannyP kps[] = {{50, 150, 3, false}, {100, 200, 3, true}, {30, 90, 5, false},
                          {150, 50, 5, true},  {400, 1000, 7, false}, {200, 600, 7, true}};
    long gftt_total = 0, gftt_same = 0, canny_total = 0, canny_same = 0;

    for (const Img &img : imgs) {
        for (int roi = 0; roi < 2; roi++) {
            cv::Mat holder = roi ? as_roi(img.gray) : img.gray.clone();
            // A vq_gray_view is the whole image: pixels outside it are extrapolated, never read.
            // OpenCV's filters read an ROI's parent pixels unless BORDER_ISOLATED, so OpenCV gets
            // a header over the same memory without the parent (as cv::Canny does internally).
            cv::Mat src((int)holder.rows, (int)holder.cols, CV_8UC1, holder.data, holder.step[0]);
            vq_gray_view v = view_of(src);
            if (roi && src.step[0] == (size_t)src.cols) {
                std::printf("FAIL ROI view is contiguous\n");
                return 2;
            }
            std::string tag = img.name + (roi ? " [roi]" : "");
            // Response maps.
            for (const CornerP &p : cps) {
                vq_corner_params cp = vq_corner_params_default();
                cp.block_size = (size_t)p.bs;
                cp.ksize = (size_t)p.ks;
                cp.harris_k = p.k;
                cv::Mat ocv, ours(src.size(), CV_32F);
                cv::cornerHarris(src, ocv, p.bs, p.ks, p.k);
                check_status(vq_corner_harris(&v, &cp, (float *)ours.data, ours.step[0] / sizeof(float),
                                              ours.total()),
                             "vq_corner_harris");
                compare_map(tag + " cornerHarris bs=" + std::to_string(p.bs) + " ks=" + std::to_string(p.ks),
                            ocv, ours, st);
                cv::cornerMinEigenVal(src, ocv, p.bs, p.ks);
                check_status(vq_corner_min_eigen_val(&v, &cp, (float *)ours.data, ours.step[0] / sizeof(float),
                                                     ours.total()),
                             "vq_corner_min_eigen_val");
                compare_map(tag + " cornerMinEigenVal bs=" + std::to_string(p.bs) +
                                " ks=" + std::to_string(p.ks),
                            ocv, ours, st);
            }
            // goodFeaturesToTrack.
            for (const GfttP &p : gps) {
                std::vector<cv::Point2f> ocv;
                cv::goodFeaturesToTrack(src, ocv, p.max_corners, p.quality, p.min_dist, cv::noArray(), p.bs,
                                        p.harris, p.k);
                vq_gftt_params gp = vq_gftt_params_default();
                gp.max_corners = (size_t)p.max_corners;
                gp.quality_level = p.quality;
                gp.min_distance = p.min_dist;
                gp.block_size = (size_t)p.bs;
                gp.use_harris = p.harris;
                gp.harris_k = p.k;
                vq_points *pts = nullptr;
                check_status(vq_good_features_to_track(&v, &gp, &pts), "vq_good_features_to_track");
                size_t n = vq_points_count(pts);
                const double *xy = reinterpret_cast<const double *>(vq_points_data(pts));
                size_t same = 0, m = std::min(n, ocv.size());
                for (size_t i = 0; i < m; i++)
                    if (xy[2 * i] == ocv[i].x && xy[2 * i + 1] == ocv[i].y) same++;
                size_t denom = std::max(n, ocv.size());
                double frac = denom ? (double)same / (double)denom : 1.0;
                gftt_total += (long)denom;
                gftt_same += (long)same;
                st.worst_gftt = std::min(st.worst_gftt, frac);
                ++checks;
                if (frac < 0.99) {
                    ++failures;
                    std::printf("FAIL %s goodFeaturesToTrack(%d, %g, %g, bs %d, harris %d): %zu of %zu/%zu "
                                "identical (%.4f)\n",
                                tag.c_str(), p.max_corners, p.quality, p.min_dist, p.bs, (int)p.harris, same, n,
                                ocv.size(), frac);
                    for (size_t i = 0, shown = 0; i < m && shown < 5; i++)
                        if (!(xy[2 * i] == ocv[i].x && xy[2 * i + 1] == ocv[i].y)) {
                            std::printf("   rank %zu: ours (%g,%g) opencv (%g,%g)\n", i, xy[2 * i], xy[2 * i + 1],
                                        ocv[i].x, ocv[i].y);
                            shown++;
                        }
                }
                vq_points_free(pts);
            }
            // Canny.
            for (const CannyP &p : kps) {
                cv::Mat ocv;
                cv::Canny(src, ocv, p.lo, p.hi, p.ap, p.l2);
                vq_canny_params kp = vq_canny_params_default();
                kp.low_threshold = p.lo;
                kp.high_threshold = p.hi;
                kp.aperture_size = (size_t)p.ap;
                kp.l2_gradient = p.l2;
                cv::Mat ours(src.size(), CV_8UC1);
                check_status(vq_canny(&v, &kp, ours.data, ours.step[0], ours.total()), "vq_canny");
                cv::Mat d = ocv != ours;
                int nd = cv::countNonZero(d);
                double frac = 1.0 - (double)nd / (double)ocv.total();
                canny_total += (long)ocv.total();
                canny_same += (long)ocv.total() - nd;
                st.worst_canny = std::min(st.worst_canny, frac);
                ++checks;
                if (nd != 0) {
                    std::printf("%s %s Canny(%g, %g, %d, L2 %d): %d pixels differ (%.5f identical):",
                                frac < 0.999 ? "FAIL" : "note", tag.c_str(), p.lo, p.hi, p.ap, (int)p.l2, nd, frac);
                    std::vector<cv::Point> where;
                    cv::findNonZero(d, where);
                    for (size_t i = 0; i < where.size() && i < 20; i++)
                        std::printf(" (%d,%d ocv %d)", where[i].x, where[i].y, ocv.at<uchar>(where[i]));
                    std::printf("%s\n", where.size() > 20 ? " ..." : "");
                }
                if (frac < 0.999) ++failures;
                // The edge sites are the edge pixels in raster order.
                vq_points *pts = nullptr;
                check_status(vq_canny_sites(&v, &kp, &pts), "vq_canny_sites");
                ++checks;
                if (vq_points_count(pts) != (size_t)cv::countNonZero(ours)) {
                    ++failures;
                    std::printf("FAIL %s Canny sites: %zu sites, %d edge pixels\n", tag.c_str(), vq_points_count(pts),
                                cv::countNonZero(ours));
                }
                vq_points_free(pts);
            }
        }
    }

    // The reference figures of the issue on the face image (site counts; q_all is printed by
    // tests/face_sites.rs from the same sites).
    {
        cv::Mat face = imgs[0].gray;
        vq_gray_view v = view_of(face);
        std::vector<cv::Point2f> ocv;
        cv::goodFeaturesToTrack(face, ocv, 0, 0.01, 1);
        vq_points *pts = nullptr;
        check_status(vq_good_features_to_track(&v, nullptr, &pts), "gftt face");
        std::printf("face: goodFeaturesToTrack(0, 0.01, 1): OpenCV %zu corners, ours %zu (reference 727)\n",
                    ocv.size(), vq_points_count(pts));
        vq_points_free(pts);
        cv::Mat canny;
        cv::Canny(face, canny, 50, 150);
        vq_canny_params kp = vq_canny_params_default();
        check_status(vq_canny_sites(&v, &kp, &pts), "canny face");
        std::printf("face: Canny(50, 150): OpenCV %d edge pixels, ours %zu (reference 6606)\n",
                    cv::countNonZero(canny), vq_points_count(pts));
        vq_points_free(pts);
    }

    std::printf("response maps: worst max|diff|/max|OpenCV| = %.3g (bar 1e-4); bit-identical pixels %.6f\n",
                st.worst_map, (double)st.map_bit_equal / (double)st.map_pixels);
    std::printf("goodFeaturesToTrack: %ld of %ld positions identical (%.6f), worst case %.4f (bar 0.99)\n", gftt_same,
                gftt_total, gftt_total ? (double)gftt_same / (double)gftt_total : 1.0, st.worst_gftt);
    std::printf("Canny: %ld of %ld pixels identical (%.7f), worst case %.6f (bar 0.999)\n", canny_same, canny_total,
                (double)canny_same / (double)canny_total, st.worst_canny);
    std::printf("%d passed, %d failed\n", checks - failures, failures);
    return failures ? 1 : 0;
}
