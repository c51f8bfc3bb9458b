#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <voronoi_quality.hpp>

#include <cstdio>
#include <vector>

int main(int argc, char **argv) {
    const char *path = argc > 1 ? argv[1] : "tests/data/astronaut_face_181x241.png";
    cv::Mat frame = cv::imread(path);                              // BGR
    if (frame.empty()) {
        std::fprintf(stderr, "%s: cannot read the image\n", path);
        return 1;
    }
    try {
        cv::Mat gray = vq::to_gray(frame);                         // CV_8UC1
        vq::points corners = vq::good_features_to_track(gray);
        cv::Rect top_left(0, 0, (gray.cols + 1) / 2, (gray.rows + 1) / 2);  // of any size
        cv::Mat edges = vq::canny(gray(top_left));                 // a CV_8UC1 ROI: no copy
        cv::Mat harris = vq::corner_harris(frame);                 // CV_32F (BGR converted)
        std::vector<vq_point> sites = corners.to_vector();
        vq::tessellation t(sites, vq::rect_for(frame));
        std::printf("%dx%d: %zu corners, q_all %.4f; %d edge pixels in the top-left quarter; "
                    "Harris %dx%d\n", frame.cols, frame.rows, sites.size(), t.q_all(),
                    cv::countNonZero(edges), harris.cols, harris.rows);
    } catch (const vq::error &e) {
        std::fprintf(stderr, "%s: %s\n", path, e.what());
        return 1;
    }
    return 0;
}
