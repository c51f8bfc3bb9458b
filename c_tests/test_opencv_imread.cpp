// Files decoded as OpenCV 4.6 decodes them: a corpus written here with libjpeg and libpng (the
// libraries OpenCV reads with) and by hand (PNM) in every variant the loader supports, each
// file loaded by vq_image_load and by cv::imread. Reference: cvtColor(imread(path), BGR2GRAY)
// (colour files) and imread(path, IMREAD_GRAYSCALE) (gray files). Tolerance: 0 differing
// pixels, every file; the figures are printed per family.
//
// Also: the statuses of undecodable files (VQ_STATUS_DECODE) and unreadable ones
// (VQ_STATUS_IO), EXIF orientation (applied, or ignored as IMREAD_IGNORE_ORIENTATION), and the
// scan limit of progressive JPEGs.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <jpeglib.h>
#include <png.h>
#include <unistd.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "voronoi_quality.h"
#include "vq_checkf.hpp"

namespace fs = std::filesystem;

static fs::path g_dir;
static int g_files = 0;

// Per family: files, pixels, differing pixels, largest difference.
struct Tally {
    int files = 0;
    long long pixels = 0, differing = 0;
    int max_diff = 0;
};
static std::map<std::string, Tally> g_tally;

static cv::Mat vq_load(const std::string &path, const vq_load_options *o, vq_status *st) {
    vq_image *img = nullptr;
    *st = o ? vq_image_load_with_options(path.c_str(), o, &img) : vq_image_load(path.c_str(), nullptr, &img);
    if (*st != VQ_STATUS_OK) return cv::Mat();
    vq_gray_view v;
    vq_image_view(img, &v);
    cv::Mat m = cv::Mat((int)v.height, (int)v.width, CV_8UC1, (void *)v.data, v.stride).clone();
    vq_image_free(img);
    return m;
}

// Loads `path` both ways and tallies the differences under `family`.
static void compare(const std::string &family, const std::string &path, bool gray_file,
                    int imread_flags = cv::IMREAD_COLOR, const vq_load_options *o = nullptr) {
    g_files++;
    cv::Mat ref = cv::imread(path, imread_flags);
    CHECK(!ref.empty(), "%s: cv::imread read nothing", path.c_str());
    if (ref.empty()) return;
    if (ref.channels() == 3) cv::cvtColor(ref, ref, cv::COLOR_BGR2GRAY);
    if (gray_file) {
        // For a gray file the two OpenCV calls agree; the grayscale read is the reference.
        int gflags = cv::IMREAD_GRAYSCALE | (imread_flags & cv::IMREAD_IGNORE_ORIENTATION);
        cv::Mat g = cv::imread(path, gflags);
        CHECK(g.size() == ref.size() && cv::countNonZero(g != ref) == 0,
              "%s: imread GRAYSCALE and cvtColor(imread) differ", path.c_str());
        ref = g;
    }
    vq_status st;
    cv::Mat ours = vq_load(path, o, &st);
    CHECK(st == VQ_STATUS_OK, "%s: vq_image_load: %s", path.c_str(), vq_last_error_message());
    if (st != VQ_STATUS_OK) return;
    CHECK(ours.size() == ref.size(), "%s: %dx%d, OpenCV %dx%d", path.c_str(), ours.cols,
          ours.rows, ref.cols, ref.rows);
    Tally &t = g_tally[family];
    t.files++;
    if (ours.size() != ref.size()) return;
    cv::Mat diff;
    cv::absdiff(ours, ref, diff);
    double mx;
    cv::minMaxLoc(diff, nullptr, &mx);
    long long n = cv::countNonZero(diff);
    t.pixels += (long long)ref.total();
    t.differing += n;
    t.max_diff = std::max(t.max_diff, (int)mx);
    CHECK(n == 0, "%s: %lld of %zu pixels differ from OpenCV's (by up to %d)", path.c_str(), n,
          ref.total(), (int)mx);
}

// ---------------------------------------------------------------------------------------------
// JPEG files written with libjpeg.

struct JpegSpec {
    const char *name;
    J_COLOR_SPACE space;  // JCS_YCbCr, JCS_RGB, JCS_GRAYSCALE (from RGB), JCS_CMYK, JCS_YCCK
    int h0, v0;           // sampling factors of the first component (the others 1x1)
    int quality;
    bool progressive, arithmetic, optimize;
    int restart_rows;
};

// An EXIF APP1 payload ("Exif\0\0" + little-endian TIFF) with IFD0 holding the orientation.
static std::vector<unsigned char> exif_payload(int orientation) {
    std::vector<unsigned char> e = {'E', 'x', 'i', 'f', 0, 0, 'I', 'I', 42, 0, 8, 0, 0, 0, 1, 0};
    const unsigned char entry[12] = {0x12, 0x01, 3, 0, 1, 0, 0, 0, (unsigned char)orientation,
                                     0, 0, 0};
    e.insert(e.end(), entry, entry + 12);
    e.insert(e.end(), {0, 0, 0, 0});
    return e;
}

static bool write_jpeg(const std::string &path, const cv::Mat &bgr, const JpegSpec &s,
                       int orientation = 0) {
    FILE *f = std::fopen(path.c_str(), "wb");
    if (!f) return false;
    jpeg_compress_struct c;
    jpeg_error_mgr err;
    c.err = jpeg_std_error(&err);
    jpeg_create_compress(&c);
    jpeg_stdio_dest(&c, f);
    c.image_width = (JDIMENSION)bgr.cols;
    c.image_height = (JDIMENSION)bgr.rows;
    bool cmyk = s.space == JCS_CMYK || s.space == JCS_YCCK;
    c.input_components = cmyk ? 4 : 3;
    c.in_color_space = cmyk ? JCS_CMYK : JCS_RGB;
    jpeg_set_defaults(&c);
    jpeg_set_colorspace(&c, s.space);
    jpeg_set_quality(&c, s.quality, TRUE);
    c.comp_info[0].h_samp_factor = s.h0;
    c.comp_info[0].v_samp_factor = s.v0;
    for (int i = 1; i < c.num_components; i++) {
        c.comp_info[i].h_samp_factor = 1;
        c.comp_info[i].v_samp_factor = 1;
    }
    if (s.progressive) jpeg_simple_progression(&c);
    c.arith_code = s.arithmetic ? TRUE : FALSE;
    c.optimize_coding = s.optimize ? TRUE : FALSE;
    c.restart_in_rows = s.restart_rows;
    jpeg_start_compress(&c, TRUE);
    if (orientation) {
        std::vector<unsigned char> e = exif_payload(orientation);
        jpeg_write_marker(&c, JPEG_APP0 + 1, e.data(), (unsigned)e.size());
    }
    std::vector<unsigned char> row((size_t)bgr.cols * 4);
    while (c.next_scanline < c.image_height) {
        const unsigned char *p = bgr.ptr((int)c.next_scanline);
        for (int x = 0; x < bgr.cols; x++) {
            unsigned char b = p[3 * x], g = p[3 * x + 1], r = p[3 * x + 2];
            if (cmyk) {
                // Inverted (Adobe-style) CMY with a varying K.
                row[4 * x] = (unsigned char)(255 - r);
                row[4 * x + 1] = (unsigned char)(255 - g);
                row[4 * x + 2] = (unsigned char)(255 - b);
                row[4 * x + 3] = (unsigned char)(128 + (x * 7 + (int)c.next_scanline * 3) % 128);
            } else {
                row[3 * x] = r;
                row[3 * x + 1] = g;
                row[3 * x + 2] = b;
            }
        }
        JSAMPROW rp = row.data();
        jpeg_write_scanlines(&c, &rp, 1);
    }
    jpeg_finish_compress(&c);
    jpeg_destroy_compress(&c);
    std::fclose(f);
    return true;
}

// ---------------------------------------------------------------------------------------------
// PNG files written with libpng.

struct PngSpec {
    const char *name;
    int color_type;  // PNG_COLOR_TYPE_*
    int bit_depth;
    bool trns, interlace;
};

static bool write_png(const std::string &path, const cv::Mat &bgr, const PngSpec &s) {
    FILE *f = std::fopen(path.c_str(), "wb");
    if (!f) return false;
    png_structp p = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    png_infop info = png_create_info_struct(p);
    if (setjmp(png_jmpbuf(p))) {
        png_destroy_write_struct(&p, &info);
        std::fclose(f);
        return false;
    }
    png_init_io(p, f);
    const int w = bgr.cols, h = bgr.rows;
    png_set_IHDR(p, info, (png_uint_32)w, (png_uint_32)h, s.bit_depth, s.color_type,
                 s.interlace ? PNG_INTERLACE_ADAM7 : PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    cv::Mat gray;
    cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
    // The palette: a 6x6x6 colour cube; pixels take the nearest entry.
    std::vector<png_color> pal(216);
    for (int i = 0; i < 216; i++)
        pal[i] = {(png_byte)(51 * (i / 36)), (png_byte)(51 * (i / 6 % 6)), (png_byte)(51 * (i % 6))};
    if (s.color_type == PNG_COLOR_TYPE_PALETTE) {
        png_set_PLTE(p, info, pal.data(), 216);
        if (s.trns) {
            std::vector<png_byte> a(216);
            for (int i = 0; i < 216; i++) a[i] = (png_byte)(i * 255 / 215);
            png_set_tRNS(p, info, a.data(), 216, nullptr);
        }
    } else if (s.trns && s.color_type == PNG_COLOR_TYPE_GRAY) {
        png_color_16 t = {};
        t.gray = 0;
        png_set_tRNS(p, info, nullptr, 0, &t);
    } else if (s.trns && s.color_type == PNG_COLOR_TYPE_RGB) {
        png_color_16 t = {};
        t.red = t.green = t.blue = 0;
        png_set_tRNS(p, info, nullptr, 0, &t);
    }
    png_write_info(p, info);
    const int channels = s.color_type == PNG_COLOR_TYPE_GRAY         ? 1
                         : s.color_type == PNG_COLOR_TYPE_GRAY_ALPHA ? 2
                         : s.color_type == PNG_COLOR_TYPE_RGB        ? 3
                         : s.color_type == PNG_COLOR_TYPE_RGB_ALPHA  ? 4
                                                                     : 1;
    const int bytes = s.bit_depth == 16 ? 2 : 1;
    std::vector<std::vector<png_byte>> rows((size_t)h);
    for (int y = 0; y < h; y++) {
        std::vector<png_byte> &row = rows[(size_t)y];
        row.assign((size_t)w * channels * bytes + 1, 0);
        const unsigned char *b = bgr.ptr(y), *g = gray.ptr(y);
        for (int x = 0; x < w; x++) {
            // A 16-bit sample whose low byte varies: only the high byte may count.
            auto put = [&](int i, int v8) {
                if (s.bit_depth == 16) {
                    int v = v8 * 256 + (x * 37 + y * 11 + i * 101) % 256;
                    row[(size_t)(2 * i)] = (png_byte)(v >> 8);
                    row[(size_t)(2 * i + 1)] = (png_byte)(v & 255);
                } else if (s.bit_depth == 8) {
                    row[(size_t)i] = (png_byte)v8;
                } else {
                    // Packed gray: `bit_depth` bits per sample, most significant first.
                    int v = v8 >> (8 - s.bit_depth);
                    int per = 8 / s.bit_depth, k = i % per;
                    row[(size_t)(i / per)] |= (png_byte)(v << (8 - s.bit_depth * (k + 1)));
                }
            };
            int base = x * channels;
            switch (s.color_type) {
            case PNG_COLOR_TYPE_GRAY: put(base, g[x]); break;
            case PNG_COLOR_TYPE_GRAY_ALPHA:
                put(base, g[x]);
                put(base + 1, (x * 13 + y) % 256);
                break;
            case PNG_COLOR_TYPE_RGB:
            case PNG_COLOR_TYPE_RGB_ALPHA:
                put(base, b[3 * x + 2]);
                put(base + 1, b[3 * x + 1]);
                put(base + 2, b[3 * x]);
                if (channels == 4) put(base + 3, (x + y * 5) % 256);
                break;
            default:  // palette
                row[(size_t)x] = (png_byte)(36 * ((b[3 * x + 2] + 25) / 51) +
                                            6 * ((b[3 * x + 1] + 25) / 51) + (b[3 * x] + 25) / 51);
            }
        }
    }
    std::vector<png_bytep> ptrs((size_t)h);
    for (int y = 0; y < h; y++) ptrs[(size_t)y] = rows[(size_t)y].data();
    png_write_image(p, ptrs.data());
    png_write_end(p, info);
    png_destroy_write_struct(&p, &info);
    std::fclose(f);
    return true;
}

// ---------------------------------------------------------------------------------------------
// PNM files written by hand.

static bool write_pnm(const std::string &path, const cv::Mat &bgr, int kind, int maxval) {
    FILE *f = std::fopen(path.c_str(), "wb");
    if (!f) return false;
    const int w = bgr.cols, h = bgr.rows;
    std::fprintf(f, "P%d\n# written by test_opencv_imread\n%d %d\n", kind, w, h);
    if (kind != 1 && kind != 4) std::fprintf(f, "%d\n", maxval);
    cv::Mat gray;
    cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
    const bool colour = kind == 3 || kind == 6;
    for (int y = 0; y < h; y++) {
        const unsigned char *b = bgr.ptr(y), *g = gray.ptr(y);
        if (kind == 4) {
            for (int x = 0; x < w; x += 8) {
                int byte = 0;
                for (int k = 0; k < 8 && x + k < w; k++) byte |= (g[x + k] < 128) << (7 - k);
                std::fputc(byte, f);
            }
            continue;
        }
        for (int x = 0; x < w; x++) {
            int vals[3] = {b[3 * x + 2], b[3 * x + 1], b[3 * x]};
            int n = colour ? 3 : 1;
            if (!colour) vals[0] = g[x];
            for (int i = 0; i < n; i++) {
                int v = vals[i];
                if (kind == 1) {
                    std::fputc(v < 128 ? '1' : '0', f);  // no separators: one digit each
                    continue;
                }
                // Samples within [0, maxval]: scaled from 8 bits, low bits varying.
                long s = (long)v * maxval / 255;
                if (maxval > 255) s = std::min<long>(maxval, s + (x * 7 + y) % 97);
                if (kind == 2 || kind == 3) {
                    std::fprintf(f, "%ld%c", s, (x + i) % 17 == 16 ? '\n' : ' ');
                } else if (maxval > 255) {
                    std::fputc((int)(s >> 8), f);
                    std::fputc((int)(s & 255), f);
                } else {
                    std::fputc((int)s, f);
                }
            }
        }
        if (kind == 1 || kind == 2 || kind == 3) std::fputc('\n', f);
    }
    std::fclose(f);
    return true;
}

// ---------------------------------------------------------------------------------------------

static std::vector<cv::Mat> sources() {
    std::vector<cv::Mat> v;
    for (const char *name : {"astronaut.png", "camera.png", "coins.png", "brick.png"}) {
        cv::Mat m = cv::imread(std::string("tests/data/") + name, cv::IMREAD_COLOR);
        if (m.empty()) {
            std::printf("cannot read tests/data/%s (run from the repository root)\n", name);
            std::exit(2);
        }
        v.push_back(m);
    }
    // Odd sizes (MCU remainders, single pixels) cut from the colour image.
    const cv::Mat a = v[0];  // a copy: push_back reallocates
    for (cv::Size s : {cv::Size(37, 23), cv::Size(1, 1), cv::Size(17, 9), cv::Size(181, 241),
                       cv::Size(255, 129)})
        v.push_back(a(cv::Rect(3, 5, s.width, s.height)).clone());
    return v;
}

static std::string file(const std::string &stem) {
    char n[32];
    std::snprintf(n, sizeof n, "_%d", g_files);
    return (g_dir / (stem + n)).string();
}

static void test_jpeg(const std::vector<cv::Mat> &src) {
    const JpegSpec specs[] = {
        {"jpeg 4:2:0 q75", JCS_YCbCr, 2, 2, 75, false, false, false, 0},
        {"jpeg 4:4:4 q95", JCS_YCbCr, 1, 1, 95, false, false, false, 0},
        {"jpeg 4:2:2 q50", JCS_YCbCr, 2, 1, 50, false, false, true, 0},
        {"jpeg 4:4:0 q90", JCS_YCbCr, 1, 2, 90, false, false, false, 0},
        {"jpeg 4:1:1 q80", JCS_YCbCr, 4, 1, 80, false, false, false, 0},
        {"jpeg 4:2:0 q100", JCS_YCbCr, 2, 2, 100, false, false, false, 0},
        {"jpeg 4:2:0 q10 restarts", JCS_YCbCr, 2, 2, 10, false, false, false, 1},
        {"jpeg progressive 4:2:0", JCS_YCbCr, 2, 2, 85, true, false, false, 0},
        {"jpeg progressive 4:4:4", JCS_YCbCr, 1, 1, 60, true, false, false, 0},
        {"jpeg arithmetic 4:2:0", JCS_YCbCr, 2, 2, 75, false, true, false, 0},
        {"jpeg RGB (no YCbCr)", JCS_RGB, 1, 1, 90, false, false, false, 0},
        {"jpeg CMYK", JCS_CMYK, 1, 1, 90, false, false, false, 0},
        {"jpeg YCCK", JCS_YCCK, 2, 2, 85, false, false, false, 0},
        {"jpeg progressive CMYK", JCS_CMYK, 1, 1, 75, true, false, false, 0},
    };
    for (const JpegSpec &s : specs)
        for (const cv::Mat &m : src) {
            std::string p = file("j") + ".jpg";
            CHECK(write_jpeg(p, m, s), "cannot write %s", p.c_str());
            compare(s.name, p, false);
        }
    const JpegSpec grays[] = {
        {"jpeg gray q75", JCS_GRAYSCALE, 1, 1, 75, false, false, false, 0},
        {"jpeg gray progressive q90", JCS_GRAYSCALE, 1, 1, 90, true, false, false, 0},
        {"jpeg gray 2x2 sampled q50", JCS_GRAYSCALE, 2, 2, 50, false, false, false, 0},
    };
    for (const JpegSpec &s : grays)
        for (const cv::Mat &m : src) {
            std::string p = file("g") + ".jpg";
            CHECK(write_jpeg(p, m, s), "cannot write %s", p.c_str());
            compare(s.name, p, true);
        }
    // EXIF orientation: applied as imread applies it, or ignored on request.
    const JpegSpec base = {"", JCS_YCbCr, 2, 2, 80, false, false, false, 0};
    vq_load_options ignore = vq_load_options_default();
    ignore.ignore_orientation = true;
    for (int o = 1; o <= 8; o++)
        for (size_t i : {(size_t)0, (size_t)5}) {
            std::string p = file("o") + ".jpg";
            CHECK(write_jpeg(p, src[i], base, o), "cannot write %s", p.c_str());
            compare("jpeg EXIF orientation 1-8", p, false);
            compare("jpeg EXIF orientation ignored", p, false,
                    cv::IMREAD_COLOR | cv::IMREAD_IGNORE_ORIENTATION, &ignore);
        }
}

static void test_png(const std::vector<cv::Mat> &src) {
    const PngSpec specs[] = {
        {"png gray 8", PNG_COLOR_TYPE_GRAY, 8, false, false},
        {"png gray 16", PNG_COLOR_TYPE_GRAY, 16, false, false},
        {"png gray 1", PNG_COLOR_TYPE_GRAY, 1, false, false},
        {"png gray 2", PNG_COLOR_TYPE_GRAY, 2, false, false},
        {"png gray 4", PNG_COLOR_TYPE_GRAY, 4, false, false},
        {"png gray 8 tRNS", PNG_COLOR_TYPE_GRAY, 8, true, false},
        {"png gray+alpha 8", PNG_COLOR_TYPE_GRAY_ALPHA, 8, false, false},
        {"png gray+alpha 16", PNG_COLOR_TYPE_GRAY_ALPHA, 16, false, false},
        {"png RGB 8", PNG_COLOR_TYPE_RGB, 8, false, false},
        {"png RGB 16", PNG_COLOR_TYPE_RGB, 16, false, false},
        {"png RGB 8 tRNS", PNG_COLOR_TYPE_RGB, 8, true, false},
        {"png RGBA 8", PNG_COLOR_TYPE_RGB_ALPHA, 8, false, false},
        {"png RGBA 16", PNG_COLOR_TYPE_RGB_ALPHA, 16, false, false},
        {"png palette", PNG_COLOR_TYPE_PALETTE, 8, false, false},
        {"png palette tRNS", PNG_COLOR_TYPE_PALETTE, 8, true, false},
        {"png RGB 16 interlaced", PNG_COLOR_TYPE_RGB, 16, false, true},
        {"png gray 8 interlaced", PNG_COLOR_TYPE_GRAY, 8, false, true},
    };
    for (const PngSpec &s : specs)
        for (const cv::Mat &m : src) {
            std::string p = file("p") + ".png";
            CHECK(write_png(p, m, s), "cannot write %s", p.c_str());
            bool gray = s.color_type == PNG_COLOR_TYPE_GRAY ||
                        s.color_type == PNG_COLOR_TYPE_GRAY_ALPHA;
            compare(s.name, p, gray);
        }
}

static void test_pnm(const std::vector<cv::Mat> &src) {
    struct {
        const char *name;
        int kind, maxval;
    } specs[] = {
        {"pbm ascii (P1)", 1, 1},      {"pbm binary (P4)", 4, 1},
        {"pgm ascii 255", 2, 255},     {"pgm ascii 100", 2, 100},
        {"pgm ascii 1000", 2, 1000},   {"pgm binary 255", 5, 255},
        {"pgm binary 100", 5, 100},    {"pgm binary 65535", 5, 65535},
        {"pgm binary 1000", 5, 1000},  {"ppm ascii 255", 3, 255},
        {"ppm ascii 4095", 3, 4095},   {"ppm binary 255", 6, 255},
        {"ppm binary 31", 6, 31},      {"ppm binary 65535", 6, 65535},
    };
    for (const auto &s : specs)
        for (const cv::Mat &m : src) {
            std::string p = file("n") + (s.kind == 3 || s.kind == 6 ? ".ppm" : ".pgm");
            CHECK(write_pnm(p, m, s.kind, s.maxval), "cannot write %s", p.c_str());
            compare(s.name, p, !(s.kind == 3 || s.kind == 6));
        }
}

static void expect_status(const std::string &path, vq_status want, const char *what,
                          const vq_load_options *o = nullptr) {
    vq_status st;
    (void)vq_load(path, o, &st);
    CHECK(st == want, "%s: status %d (%s), expected %d", what, (int)st, vq_last_error_message(),
          (int)want);
    std::printf("  %-44s -> %d: %s\n", what, (int)st, st ? vq_last_error_message() : "ok");
}

static std::vector<unsigned char> read_bytes(const std::string &path) {
    std::vector<unsigned char> bytes;
    FILE *f = std::fopen(path.c_str(), "rb");
    CHECK(f != nullptr, "cannot read %s", path.c_str());
    if (!f) return bytes;
    int c;
    while ((c = std::fgetc(f)) != EOF) bytes.push_back((unsigned char)c);
    std::fclose(f);
    return bytes;
}

// Writes the first num/den of `bytes` to `path`.
static void write_prefix(const std::string &path, const std::vector<unsigned char> &bytes,
                         size_t num, size_t den) {
    FILE *f = std::fopen(path.c_str(), "wb");
    CHECK(f != nullptr, "cannot write %s", path.c_str());
    if (!f) return;
    std::fwrite(bytes.data(), 1, bytes.size() * num / den, f);
    std::fclose(f);
}

static void test_statuses(const std::vector<cv::Mat> &src) {
    std::printf("statuses:\n");
    std::string empty = (g_dir / "empty.png").string();
    std::fclose(std::fopen(empty.c_str(), "wb"));
    expect_status(empty, VQ_STATUS_DECODE, "an empty file");
    std::string good = file("s") + ".png";
    CHECK(cv::imwrite(good, src[0]), "cannot write %s", good.c_str());
    std::string half = (g_dir / "half.png").string();
    write_prefix(half, read_bytes(good), 1, 2);
    expect_status(half, VQ_STATUS_DECODE, "a PNG cut to half its bytes");
    vq_load_options lenient = vq_load_options_default();
    lenient.lenient = true;
    expect_status(half, VQ_STATUS_DECODE, "the same, lenient", &lenient);
    std::string junk = (g_dir / "junk.jpg").string();
    {
        FILE *f = std::fopen(junk.c_str(), "wb");
        std::fputs("this is not an image at all", f);
        std::fclose(f);
    }
    expect_status(junk, VQ_STATUS_DECODE, "text named .jpg");
    expect_status((g_dir / "missing.png").string(), VQ_STATUS_IO, "a missing file");
    expect_status(g_dir.string(), VQ_STATUS_IO, "a directory");
    // A JPEG cut before its end: strict refuses it, lenient decodes it as OpenCV does.
    std::string jp = file("t") + ".jpg";
    write_jpeg(jp, src[0], {"", JCS_YCbCr, 2, 2, 75, false, false, false, 0});
    std::string cut = (g_dir / "cut.jpg").string();
    write_prefix(cut, read_bytes(jp), 3, 4);
    expect_status(cut, VQ_STATUS_DECODE, "a JPEG cut at 3/4");
    compare("jpeg truncated, lenient (as imread)", cut, false, cv::IMREAD_COLOR, &lenient);
    // The scan limit: a progressive JPEG has 10 scans with jpeg_simple_progression.
    std::string prog = file("t") + ".jpg";
    write_jpeg(prog, src[0], {"", JCS_YCbCr, 2, 2, 75, true, false, false, 0});
    vq_load_options few = vq_load_options_default();
    few.max_scans = 3;
    expect_status(prog, VQ_STATUS_DECODE, "a progressive JPEG, max_scans 3", &few);
    few.max_scans = 0;
    expect_status(prog, VQ_STATUS_INVALID_ARGUMENT, "max_scans 0", &few);
    // A caller of the first layout (up to `lenient`): the new fields are not read.
    vq_load_options v1 = vq_load_options_default();
    v1.struct_size = offsetof(vq_load_options, ignore_orientation) + 7;  // padded to 8
    v1.max_scans = 0;
    expect_status(prog, VQ_STATUS_OK, "struct_size of the first layout", &v1);
}

int main() {
    g_dir = fs::temp_directory_path() / ("vq_imread_" + std::to_string(getpid()));
    fs::create_directories(g_dir);
    std::vector<cv::Mat> src = sources();
    test_jpeg(src);
    test_png(src);
    test_pnm(src);
    test_statuses(src);
    std::printf("%d files, each loaded by vq_image_load and cv::imread (OpenCV %s):\n",
                g_files, CV_VERSION);
    std::printf("  %-40s %6s %12s %10s %8s\n", "family", "files", "pixels", "differing",
                "max diff");
    for (const auto &kv : g_tally)
        std::printf("  %-40s %6d %12lld %10lld %8d\n", kv.first.c_str(), kv.second.files,
                    kv.second.pixels, kv.second.differing, kv.second.max_diff);
    fs::remove_all(g_dir);
    if (g_failures) {
        std::printf("%d failures\n", g_failures);
        return 1;
    }
    std::printf("all passed\n");
    return 0;
}
