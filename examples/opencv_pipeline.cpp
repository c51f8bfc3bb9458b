// An OpenCV pipeline: read a frame, take corner and Canny edge sites through the C++ wrapper,
// tessellate, draw the Voronoi mesh with cv::line and write PNGs.
//
//   opencv_pipeline IMAGE OUTDIR [MAX_EDGE_SITES]
//
// Writes OUTDIR/mesh.png (the frame with the cells in green and the sites in red) and
// OUTDIR/edges.png (the Canny map, written by the library straight into a cv::Mat), and prints
// the site counts and q_all. The sites are those of image_quality.c, so both print the same
// q_all for the same file. C++17; build against an installed prefix with
//
//   c++ -std=c++17 opencv_pipeline.cpp $(pkg-config --cflags --libs voronoi_quality opencv4)

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <voronoi_quality.hpp>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

int main(int argc, char **argv) {
    if (argc < 3 || argc > 4) {
        std::fprintf(stderr, "usage: %s IMAGE OUTDIR [MAX_EDGE_SITES]\n", argv[0]);
        return 2;
    }
    const std::string out_dir = argv[2];
    const std::size_t max_edges = argc == 4 ? std::strtoul(argv[3], nullptr, 10) : 2000;
    try {
        const cv::Mat frame = cv::imread(argv[1], cv::IMREAD_COLOR); // BGR
        if (frame.empty()) {
            std::fprintf(stderr, "%s: cannot read %s\n", argv[0], argv[1]);
            return 1;
        }
        // One gray conversion (vq_gray_from_interleaved), shared by both site generators.
        const vq::gray_mat gray(frame);

        vq::points corners = vq::good_features_to_track(gray.mat());
        const vq::keypoints keys = vq::detect_keypoints(gray.mat()); // DoG (SIFT detector)
        const vq::points key_sites = keys.sites();
        vq_canny_params canny = vq_canny_params_default();
        cv::Mat edges = vq::canny(gray.mat(), canny); // CV_8UC1, filled by the library
        canny.thinning = VQ_THINNING_AT_MOST;
        canny.thinning_value = max_edges;
        vq::points edge_sites = vq::canny_sites(gray.mat(), canny);

        std::vector<vq_point> sites = corners.to_vector();
        sites.insert(sites.end(), key_sites.begin(), key_sites.end());
        sites.insert(sites.end(), edge_sites.begin(), edge_sites.end());
        const vq::tessellation t(sites, vq::rect_for(frame));
        const vq::quality_summary s = t.summary();

        // The mesh: every edge once (a shared edge is drawn by its lower-numbered cell), in
        // sub-pixel precision (4 fractional bits). Pixel (i, j) is centred on (i, j), as in
        // OpenCV's drawing functions.
        cv::Mat mesh = frame.clone();
        const int shift = 4;
        const double scale = 1 << shift;
        auto to_px = [&](const vq_point &p) {
            return cv::Point(cvRound(p.x * scale), cvRound(p.y * scale));
        };
        const vq::tessellation_arrays a = t.arrays();
        for (std::size_t c = 0; c + 1 < a.offsets.size(); c++) {
            const std::uint32_t begin = a.offsets[c], end = a.offsets[c + 1];
            for (std::uint32_t k = begin; k < end; k++) {
                const std::int32_t label = a.edge_labels[k];
                if (label >= 0 && static_cast<std::size_t>(label) < c) continue;
                const vq_point &p = a.vertices[k];
                const vq_point &q = a.vertices[k + 1 < end ? k + 1 : begin];
                cv::line(mesh, to_px(p), to_px(q), cv::Scalar(0, 200, 0), 1, cv::LINE_AA, shift);
            }
        }
        for (const vq_point &p : sites)
            cv::circle(mesh, to_px(p), 1 << shift, cv::Scalar(0, 0, 255), cv::FILLED, cv::LINE_8,
                       shift);

        const std::string mesh_png = out_dir + "/mesh.png", edges_png = out_dir + "/edges.png";
        if (!cv::imwrite(mesh_png, mesh) || !cv::imwrite(edges_png, edges)) {
            std::fprintf(stderr, "%s: cannot write into %s\n", argv[0], out_dir.c_str());
            return 1;
        }
        std::printf("image %dx%d corners %zu keypoints %zu edges %zu cells %zu q_all %.6f\n",
                    frame.cols, frame.rows, corners.size(), key_sites.size(), edge_sites.size(),
                    s.stats.count, s.stats.mean);
        std::printf("wrote %s and %s\n", mesh_png.c_str(), edges_png.c_str());
    } catch (const vq::error &e) {
        std::fprintf(stderr, "%s: %s\n", argv[0], e.what());
        return 1;
    } catch (const cv::Exception &e) {
        std::fprintf(stderr, "%s: OpenCV: %s\n", argv[0], e.what());
        return 1;
    }
    return 0;
}
