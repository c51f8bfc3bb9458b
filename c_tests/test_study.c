/* C99 test of the study call (vq_study_*) and of vq_ssim through the C API, error paths included:
 *  - the study of the face image with every generator: one row per generator and per centroid
 *    set, in order, with sane figures (q_all in (0, 1], min <= q_all <= max, the histogram sums
 *    to the cell count, cells <= sites), and the corner rows equal to goodFeaturesToTrack's sites
 *    and their centroid sites tessellated by hand;
 *  - generators without sites (a constant image) give rows of 0 sites and NaN figures;
 *  - NULL pointers, zero sizes, values that are not generators, images too small;
 *  - vq_ssim: 1 for identical images, symmetric, lower with more noise, the mean is the map's
 *    mean 5 pixels in from the border, and its errors (NULL, sizes, too small, short map buffer).
 * Built with -std=c99 -Wall -Wextra -Wpedantic -Werror and run under valgrind (see Makefile). */
#include "voronoi_quality.h"
#include "vq_check.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>


#define FACE "tests/data/astronaut_face_181x241.png"

static int same_histogram(const uint64_t *a, const uint64_t *b) {
    return memcmp(a, b, VQ_STUDY_BINS * sizeof *a) == 0;
}

/* Field by field: the struct has padding after `generator`, which memcmp must not read. */
static int same_row(const vq_study_row *a, const vq_study_row *b) {
    return a->generator == b->generator && a->centroidal_steps == b->centroidal_steps &&
           a->sites == b->sites && a->cells == b->cells && a->q_all == b->q_all &&
           a->interior_q_all == b->interior_q_all && a->min == b->min && a->max == b->max &&
           a->std_dev == b->std_dev && same_histogram(a->histogram, b->histogram) &&
           a->sites_seconds == b->sites_seconds &&
           a->tessellation_seconds == b->tessellation_seconds;
}

static void test_generator_names(void) {
    const char *expected[VQ_GENERATOR_COUNT] = {"corner", "harris", "edge", "keypoint",
                                                "dominant", "modal", "extrema", "random",
                                                "grid", "hex", "poisson"};
    for (vq_generator g = 0; g < VQ_GENERATOR_COUNT; g++) {
        const char *name = vq_generator_name(g);
        CHECK(name != NULL && strcmp(name, expected[g]) == 0);
        vq_generator back = 999;
        CHECK_STATUS(vq_generator_from_name(name, &back), VQ_STATUS_OK);
        CHECK(back == g);
    }
    CHECK(vq_generator_name(VQ_GENERATOR_COUNT) == NULL);
    CHECK(vq_generator_name((vq_generator)-1) == NULL);
    vq_generator g = 999;
    CHECK_STATUS(vq_generator_from_name("  DOMINANT\n", &g), VQ_STATUS_OK);
    CHECK(g == VQ_GENERATOR_DOMINANT);
    CHECK_STATUS(vq_generator_from_name("triangle", &g), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(strstr(vq_last_error_message(), "triangle") != NULL);
    CHECK_STATUS(vq_generator_from_name(NULL, &g), VQ_STATUS_NULL_POINTER);
    CHECK_STATUS(vq_generator_from_name("edge", NULL), VQ_STATUS_NULL_POINTER);
    CHECK(g == VQ_GENERATOR_DOMINANT); /* untouched by the failures */

    vq_generator paper[4] = {99, 99, 99, 99};
    size_t n = 0;
    CHECK_STATUS(vq_paper_generators(NULL, 0, &n), VQ_STATUS_BUFFER_TOO_SMALL);
    CHECK(n == 4);
    CHECK_STATUS(vq_paper_generators(paper, 3, &n), VQ_STATUS_BUFFER_TOO_SMALL);
    CHECK(paper[0] == 99);
    CHECK_STATUS(vq_paper_generators(paper, 4, &n), VQ_STATUS_OK);
    CHECK(n == 4 && paper[0] == VQ_GENERATOR_CORNER && paper[1] == VQ_GENERATOR_EDGE &&
          paper[2] == VQ_GENERATOR_DOMINANT && paper[3] == VQ_GENERATOR_KEYPOINT);
    CHECK_STATUS(vq_paper_generators(paper, 4, NULL), VQ_STATUS_NULL_POINTER);
}

/* The corner rows recomputed from the individual calls they summarise. */
static void check_corner_rows(const vq_gray_view *face, const vq_study_row *sites_row,
                              const vq_study_row *centroid_row) {
    vq_gftt_params gp = vq_gftt_params_default();
    vq_points *corners = NULL;
    CHECK_STATUS(vq_good_features_to_track(face, &gp, &corners), VQ_STATUS_OK);
    size_t n = vq_points_count(corners);
    CHECK(n == sites_row->sites && n > 0);
    vq_rect dom = vq_rect_for_image(face->width, face->height);
    vq_tessellation *t = NULL;
    CHECK_STATUS(vq_tessellation_new(vq_points_data(corners), n, dom, NULL, &t), VQ_STATUS_OK);
    uint64_t hist[VQ_STUDY_BINS];
    vq_quality_summary s;
    CHECK_STATUS(vq_tessellation_summary(t, VQ_STUDY_BINS, hist, &s), VQ_STATUS_OK);
    CHECK(s.count == sites_row->cells && s.mean == sites_row->q_all);
    CHECK(s.interior_mean == sites_row->interior_q_all && s.min == sites_row->min &&
          s.max == sites_row->max && s.std_dev == sites_row->std_dev);
    CHECK(same_histogram(hist, sites_row->histogram));
    vq_tessellation_free(t);

    /* One Lloyd step under rho = max(I, 1). */
    vq_density *d = NULL;
    CHECK_STATUS(vq_density_new_u8(face->data, face->width, face->height, face->stride, false, 1.0, &d),
                 VQ_STATUS_OK);
    vq_point *c = malloc(n * sizeof *c);
    size_t nc = 0;
    CHECK_STATUS(vq_centroid_sites(d, vq_points_data(corners), n, 1, c, &nc), VQ_STATUS_OK);
    CHECK(nc == centroid_row->sites);
    CHECK_STATUS(vq_tessellation_new(c, nc, dom, NULL, &t), VQ_STATUS_OK);
    CHECK_STATUS(vq_tessellation_summary(t, VQ_STUDY_BINS, hist, &s), VQ_STATUS_OK);
    CHECK(s.mean == centroid_row->q_all && same_histogram(hist, centroid_row->histogram));
    vq_tessellation_free(t);
    free(c);
    vq_density_free(d);
    vq_points_free(corners);
}

static void test_study_of_the_face(void) {
    vq_image *img = NULL;
    CHECK_STATUS(vq_image_load(FACE, NULL, &img), VQ_STATUS_OK);
    if (img == NULL) return;
    vq_gray_view face;
    CHECK_STATUS(vq_image_view(img, &face), VQ_STATUS_OK);
    CHECK(face.width == 181 && face.height == 241);

    vq_generator all[VQ_GENERATOR_COUNT];
    for (vq_generator g = 0; g < VQ_GENERATOR_COUNT; g++) all[g] = g;
    vq_study *study = NULL;
    CHECK_STATUS(vq_study_new(&face, all, VQ_GENERATOR_COUNT, 1, &study), VQ_STATUS_OK);
    if (study == NULL) {
        vq_image_free(img);
        return;
    }
    size_t n = 0;
    CHECK_STATUS(vq_study_row_count(study, &n), VQ_STATUS_OK);
    CHECK(n == 2 * VQ_GENERATOR_COUNT);
    const vq_study_row *rows = NULL;
    size_t nrows = 0;
    CHECK_STATUS(vq_study_rows(study, &rows, &nrows), VQ_STATUS_OK);
    CHECK(nrows == n && rows != NULL);
    for (size_t i = 0; i < n && rows != NULL; i++) {
        vq_study_row r;
        memset(&r, 0xAB, sizeof r);
        CHECK_STATUS(vq_study_row_at(study, i, &r), VQ_STATUS_OK);
        CHECK(same_row(&r, &rows[i]));
        CHECK(r.generator == all[i / 2] && r.centroidal_steps == i % 2);
        uint64_t total = 0;
        for (size_t b = 0; b < VQ_STUDY_BINS; b++) total += r.histogram[b];
        CHECK(r.sites > 0 && r.cells > 0 && r.cells <= r.sites && total == r.cells);
        CHECK(r.q_all > 0.0 && r.q_all <= 1.0);
        /* A square cell's q is 1 up to rounding (tan(pi/4) and the sums): 1 + 1e-12 at most. */
        CHECK(r.min > 0.0 && r.min <= r.q_all && r.q_all <= r.max && r.max <= 1.0 + 1e-12);
        CHECK(r.interior_q_all > 0.0 && r.interior_q_all <= 1.0);
        CHECK(r.std_dev >= 0.0 && r.std_dev <= r.max - r.min);
        CHECK(isfinite(r.sites_seconds) && r.sites_seconds >= 0.0);
        CHECK(isfinite(r.tessellation_seconds) && r.tessellation_seconds >= 0.0);
        printf("%-8s %-8s %5zu sites %5zu cells  q_all %.6f  interior %.6f  min %.4f  max %.4f\n",
               vq_generator_name(r.generator), r.centroidal_steps ? "centroid" : "sites",
               r.sites, r.cells, r.q_all, r.interior_q_all, r.min, r.max);
    }
    if (rows != NULL) {
        check_corner_rows(&face, &rows[0], &rows[1]);
        /* Lattices: every interior grid cell is a square, so their q is 1. */
        const vq_study_row *grid = &rows[2 * VQ_GENERATOR_GRID];
        CHECK(grid->generator == VQ_GENERATOR_GRID && grid->sites >= 400 && grid->sites <= 600);
        CHECK(fabs(grid->interior_q_all - 1.0) < 1e-12);
    }

    vq_study_row r;
    CHECK_STATUS(vq_study_row_at(study, n, &r), VQ_STATUS_INDEX_OUT_OF_RANGE);
    CHECK(strstr(vq_last_error_message(), "out of range") != NULL);
    CHECK_STATUS(vq_study_row_at(study, 0, NULL), VQ_STATUS_NULL_POINTER);
    CHECK_STATUS(vq_study_row_at(NULL, 0, &r), VQ_STATUS_NULL_POINTER);
    CHECK_STATUS(vq_study_row_count(study, NULL), VQ_STATUS_NULL_POINTER);
    CHECK_STATUS(vq_study_rows(study, NULL, &nrows), VQ_STATUS_NULL_POINTER);
    CHECK_STATUS(vq_study_rows(study, &rows, NULL), VQ_STATUS_NULL_POINTER);
    vq_study_free(study);

    /* No centroid rows with 0 Lloyd steps; an ROI (stride > width) of the face; repeats. */
    vq_gray_view roi = face;
    roi.data = face.data + 20 * face.stride + 30;
    roi.width = 120;
    roi.height = 150;
    vq_generator two[3] = {VQ_GENERATOR_HEX, VQ_GENERATOR_EDGE, VQ_GENERATOR_HEX};
    CHECK_STATUS(vq_study_new(&roi, two, 3, 0, &study), VQ_STATUS_OK);
    CHECK_STATUS(vq_study_row_count(study, &n), VQ_STATUS_OK);
    CHECK(n == 3);
    vq_study_row a, b;
    CHECK_STATUS(vq_study_row_at(study, 0, &a), VQ_STATUS_OK);
    CHECK_STATUS(vq_study_row_at(study, 2, &b), VQ_STATUS_OK);
    CHECK(a.generator == VQ_GENERATOR_HEX && a.centroidal_steps == 0 && a.q_all == b.q_all);
    CHECK_STATUS(vq_study_row_at(study, 1, &a), VQ_STATUS_OK);
    CHECK(a.generator == VQ_GENERATOR_EDGE && a.sites > 0);
    vq_study_free(study);
    vq_image_free(img);
}

static void test_study_without_sites(void) {
    /* A constant image has no corner, no edge, no keypoint and no pixel at M - 10. */
    enum { W = 40, H = 30 };
    static uint8_t flat[W * H];
    memset(flat, 120, sizeof flat);
    vq_gray_view v = {flat, W, H, W};
    vq_generator g[5] = {VQ_GENERATOR_CORNER, VQ_GENERATOR_EDGE, VQ_GENERATOR_KEYPOINT,
                         VQ_GENERATOR_DOMINANT, VQ_GENERATOR_MODAL};
    vq_study *s = NULL;
    CHECK_STATUS(vq_study_new(&v, g, 5, 3, &s), VQ_STATUS_OK);
    size_t n = 0;
    CHECK_STATUS(vq_study_row_count(s, &n), VQ_STATUS_OK);
    CHECK(n == 10);
    for (size_t i = 0; i < n; i++) {
        vq_study_row r;
        CHECK_STATUS(vq_study_row_at(s, i, &r), VQ_STATUS_OK);
        CHECK(r.generator == g[i / 2] && r.centroidal_steps == (i % 2 ? 3u : 0u));
        uint64_t total = 0;
        for (size_t b = 0; b < VQ_STUDY_BINS; b++) total += r.histogram[b];
        CHECK(total == r.cells);
        if (r.generator == VQ_GENERATOR_MODAL) {
            /* Every pixel is modal: capped at 2000, so all 1200 pixel centres. */
            CHECK(r.sites == W * H && r.cells == W * H && r.q_all == 1.0);
        } else {
            CHECK(r.sites == 0 && r.cells == 0 && isnan(r.q_all) && isnan(r.interior_q_all) &&
                  isnan(r.min) && isnan(r.max) && isnan(r.std_dev));
        }
    }
    vq_study_free(s);
}

static void test_study_errors(void) {
    static uint8_t px[64 * 64];
    for (size_t i = 0; i < sizeof px; i++) px[i] = (uint8_t)(i * 7 % 251);
    vq_gray_view v = {px, 64, 64, 64};
    vq_generator ok[2] = {VQ_GENERATOR_GRID, VQ_GENERATOR_RANDOM};
    vq_study *s = (vq_study *)&v; /* garbage on purpose: every failure resets it to NULL */

    CHECK_STATUS(vq_study_new(NULL, ok, 2, 1, &s), VQ_STATUS_NULL_POINTER);
    CHECK(s == NULL && strstr(vq_last_error_message(), "image") != NULL);
    vq_gray_view nodata = v;
    nodata.data = NULL;
    s = (vq_study *)&v;
    CHECK_STATUS(vq_study_new(&nodata, ok, 2, 1, &s), VQ_STATUS_NULL_POINTER);
    CHECK(s == NULL && strstr(vq_last_error_message(), "image.data") != NULL);
    vq_gray_view empty = v;
    empty.width = 0;
    CHECK_STATUS(vq_study_new(&empty, ok, 2, 1, &s), VQ_STATUS_INVALID_ARGUMENT);
    vq_gray_view narrow = v;
    narrow.stride = 10;
    CHECK_STATUS(vq_study_new(&narrow, ok, 2, 1, &s), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(strstr(vq_last_error_message(), "stride") != NULL);
    CHECK_STATUS(vq_study_new(&v, NULL, 2, 1, &s), VQ_STATUS_NULL_POINTER);
    CHECK(strstr(vq_last_error_message(), "generators") != NULL);
    CHECK_STATUS(vq_study_new(&v, ok, 0, 1, &s), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(strstr(vq_last_error_message(), "n_generators is 0") != NULL);
    CHECK_STATUS(vq_study_new(&v, NULL, 0, 1, &s), VQ_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(vq_study_new(&v, ok, SIZE_MAX, 1, &s), VQ_STATUS_OVERFLOW);
    CHECK_STATUS(vq_study_new(&v, ok, 2, 1, NULL), VQ_STATUS_NULL_POINTER);
    /* Values that are not generators, whatever their bit pattern: an error naming the index. */
    vq_generator bad[3] = {VQ_GENERATOR_EDGE, VQ_GENERATOR_HEX, VQ_GENERATOR_COUNT};
    s = (vq_study *)&v;
    CHECK_STATUS(vq_study_new(&v, bad, 3, 1, &s), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(s == NULL && strstr(vq_last_error_message(), "generators[2]") != NULL);
    bad[2] = (vq_generator)-1;
    CHECK_STATUS(vq_study_new(&v, bad, 3, 1, &s), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(strstr(vq_last_error_message(), "4294967295") != NULL);
    /* An image too small for the keypoint detector (its first octave's kernel). */
    vq_gray_view tiny = {px, 8, 8, 64};
    vq_generator kp = VQ_GENERATOR_KEYPOINT;
    CHECK_STATUS(vq_study_new(&tiny, &kp, 1, 0, &s), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(s == NULL);
    /* ... which the other generators handle. */
    vq_generator grid = VQ_GENERATOR_GRID;
    CHECK_STATUS(vq_study_new(&tiny, &grid, 1, 1, &s), VQ_STATUS_OK);
    vq_study_row r;
    CHECK_STATUS(vq_study_row_at(s, 1, &r), VQ_STATUS_OK);
    CHECK(r.sites > 0 && r.q_all > 0.0 && r.q_all <= 1.0);
    vq_study_free(s);
    vq_study_free(NULL);
    size_t n;
    CHECK_STATUS(vq_study_row_count(NULL, &n), VQ_STATUS_NULL_POINTER);
    CHECK(strstr(vq_last_error_message(), "study") != NULL);
}

static void test_ssim(void) {
    enum { W = 48, H = 40, STRIDE = 53 };
    static uint8_t a[STRIDE * H], b[STRIDE * H], c[STRIDE * H];
    unsigned long long st = 42;
    for (int y = 0; y < H; y++)
        for (int x = 0; x < STRIDE; x++) {
            double v = 128.0 + 90.0 * sin(x / 5.0) * cos(y / 7.0);
            st = st * 6364136223846793005ULL + 1442695040888963407ULL;
            double u = (double)(st >> 11) / 9007199254740992.0 - 0.5;
            a[y * STRIDE + x] = (uint8_t)v;
            b[y * STRIDE + x] = (uint8_t)fmin(255.0, fmax(0.0, v + 20.0 * u));
            c[y * STRIDE + x] = (uint8_t)fmin(255.0, fmax(0.0, v + 120.0 * u));
        }
    vq_gray_view va = {a, W, H, STRIDE}, vb = {b, W, H, STRIDE}, vc = {c, W, H, STRIDE};
    double m = -9.0, mb = -9.0, mc = -9.0, mr = -9.0;
    CHECK_STATUS(vq_ssim(&va, &va, &m, NULL, 0, 0), VQ_STATUS_OK);
    CHECK(fabs(m - 1.0) < 1e-12);
    enum { MS = W + 3 };
    static float map[MS * H];
    for (size_t i = 0; i < MS * H; i++) map[i] = -42.0f;
    CHECK_STATUS(vq_ssim(&va, &vb, &mb, map, MS, MS * H), VQ_STATUS_OK);
    CHECK_STATUS(vq_ssim(&vb, &va, &mr, NULL, 0, 0), VQ_STATUS_OK);
    CHECK_STATUS(vq_ssim(&va, &vc, &mc, NULL, 0, 0), VQ_STATUS_OK);
    CHECK(mb < 1.0 && mc < mb && mc > -1.0 && fabs(mb - mr) < 1e-12);
    /* The mean is the map's mean over the pixels at least 5 from the border. */
    double sum = 0.0, lo = 2.0, hi = -2.0;
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            float s = map[y * MS + x];
            if (s < lo) lo = s;
            if (s > hi) hi = s;
            if (x >= 5 && x < W - 5 && y >= 5 && y < H - 5) sum += s;
        }
    CHECK(lo >= -1.0 && hi <= 1.0 && lo < hi);
    CHECK(fabs(sum / ((W - 10) * (H - 10)) - mb) < 1e-6);
    CHECK(map[W] == -42.0f && map[MS - 1] == -42.0f); /* the stride padding is untouched */
    printf("SSIM: noise 20 %.6f, noise 120 %.6f\n", mb, mc);

    double keep = 7.0;
    CHECK_STATUS(vq_ssim(NULL, &vb, &keep, NULL, 0, 0), VQ_STATUS_NULL_POINTER);
    CHECK_STATUS(vq_ssim(&va, NULL, &keep, NULL, 0, 0), VQ_STATUS_NULL_POINTER);
    CHECK_STATUS(vq_ssim(&va, &vb, NULL, NULL, 0, 0), VQ_STATUS_NULL_POINTER);
    vq_gray_view other = {b, W - 1, H, STRIDE};
    CHECK_STATUS(vq_ssim(&va, &other, &keep, NULL, 0, 0), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(strstr(vq_last_error_message(), "same size") != NULL);
    vq_gray_view small_a = {a, 10, 30, STRIDE}, small_b = {b, 10, 30, STRIDE};
    CHECK_STATUS(vq_ssim(&small_a, &small_b, &keep, NULL, 0, 0), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(strstr(vq_last_error_message(), "at least 11") != NULL);
    vq_gray_view zero = {a, 0, 30, STRIDE};
    CHECK_STATUS(vq_ssim(&zero, &zero, &keep, NULL, 0, 0), VQ_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(vq_ssim(&va, &vb, &keep, map, MS, MS * (H - 1)), VQ_STATUS_BUFFER_TOO_SMALL);
    CHECK_STATUS(vq_ssim(&va, &vb, &keep, map, W - 1, MS * H), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(keep == 7.0); /* never written on failure */
    /* The smallest image: 11 x 11, whose mean is the single centre pixel of the map. */
    vq_gray_view a11 = {a, 11, 11, STRIDE}, b11 = {b, 11, 11, STRIDE};
    float m11[121];
    CHECK_STATUS(vq_ssim(&a11, &b11, &m, m11, 11, 121), VQ_STATUS_OK);
    CHECK(fabs(m - m11[5 * 11 + 5]) < 1e-7);
}

int main(void) {
    test_generator_names();
    test_study_of_the_face();
    test_study_without_sites();
    test_study_errors();
    test_ssim();
    if (failures) {
        fprintf(stderr, "%d checks failed\n", failures);
        return 1;
    }
    printf("C study and SSIM test passed\n");
    return 0;
}
