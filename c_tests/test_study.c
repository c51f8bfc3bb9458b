/* C99 test of the study call (vq_study_*) and of vq_ssim through the C API, error paths included:
 *  - the study of the face image with every generator: one row per generator and per centroid
 *    set, in order, with sane figures (q_all in (0, 1], min <= q_all <= max, the histogram sums
 *    to the cell count, cells <= sites), and the corner rows equal to goodFeaturesToTrack's sites
 *    and their centroid sites tessellated by hand;
 *  - generators without sites (a constant image) give rows of 0 sites and NaN figures;
 *  - NULL pointers, zero sizes, values that are not generators, images too small;
 *  - vq_study_params: the documented defaults (the embedded structs their own defaults), set
 *    and get by dotted name (every kind of bad value rejected, the struct unchanged), the size
 *    protocol of get, struct_size too small or too large (a newer header);
 *  - vq_study_new_with_params: corner.min_distance 10, edge.low 30, lloyd.steps 0,3,1,3 against
 *    the individual calls, the defaults against vq_study_new, bad fields naming themselves;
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

/* ---- vq_study_params ---------------------------------------------------------------------- */

/* The text form of parameter `name`, through the size protocol (malloc'ed; NULL on failure). */
static char *param_text(const vq_study_params *p, const char *name) {
    size_t size = 0;
    vq_status st = vq_study_params_get(p, name, NULL, 0, &size);
    if (st != VQ_STATUS_BUFFER_TOO_SMALL) return NULL;
    char *buf = malloc(size);
    size_t again = 0;
    if (buf == NULL) return NULL;
    st = vq_study_params_get(p, name, buf, size, &again);
    if (st != VQ_STATUS_OK || again != size || buf[size - 1] != '\0') {
        free(buf);
        return NULL;
    }
    return buf;
}

static int param_is(const vq_study_params *p, const char *name, const char *expected) {
    char *t = param_text(p, name);
    int ok = t != NULL && strcmp(t, expected) == 0;
    if (!ok) fprintf(stderr, "%s is \"%s\", expected \"%s\"\n", name, t ? t : "(error)", expected);
    free(t);
    return ok;
}

static void test_params_defaults(void) {
    vq_study_params p = vq_study_params_default();
    CHECK(p.struct_size == sizeof(vq_study_params));
    /* The embedded structs are their own defaults. */
    vq_gftt_params g = vq_gftt_params_default();
    CHECK(p.corner.max_corners == g.max_corners && p.corner.quality_level == g.quality_level &&
          p.corner.min_distance == g.min_distance && p.corner.block_size == g.block_size &&
          p.corner.gradient_size == g.gradient_size && p.corner.use_harris == g.use_harris &&
          p.corner.harris_k == g.harris_k);
    vq_canny_params c = vq_canny_params_default();
    CHECK(p.edge_canny.low_threshold == c.low_threshold &&
          p.edge_canny.high_threshold == c.high_threshold &&
          p.edge_canny.aperture_size == c.aperture_size &&
          p.edge_canny.l2_gradient == c.l2_gradient && p.edge_canny.thinning == VQ_THINNING_NONE &&
          p.edge_canny.thinning_value == 0);
    vq_sift_params k = vq_sift_params_default();
    CHECK(p.keypoint.n_features == k.n_features && p.keypoint.n_octave_layers == k.n_octave_layers &&
          p.keypoint.contrast_threshold == k.contrast_threshold &&
          p.keypoint.edge_threshold == k.edge_threshold && p.keypoint.sigma == k.sigma &&
          p.keypoint.upsample == k.upsample);
    /* The documented defaults of the other fields. */
    CHECK(p.harris_block_size == 2 && p.harris_aperture_size == 3 && p.harris_k == 0.04 &&
          p.harris_quality_level == 0.01);
    CHECK(p.edge_max_sites == 4000 && p.dominant_a == 10);
    CHECK(p.dominant_cap.max_count == 2000 && p.dominant_cap.min_spacing == 0.0);
    CHECK(p.modal_cap.max_count == 2000 && p.extrema_cap.max_count == 2000);
    CHECK(p.random_count == 500 && p.random_seed == 1 && p.grid_count == 500 && p.hex_count == 500);
    CHECK(p.poisson_count == 500 && p.poisson_attempts == 30 && p.poisson_seed == 1);
    CHECK(p.n_lloyd_steps == 1 && p.lloyd_steps[0] == 1 && p.lloyd_density == VQ_DENSITY_INTENSITY &&
          p.lloyd_floor == 1.0);
    CHECK(VQ_STUDY_MAX_LLOYD_COUNTS == 16 &&
          sizeof p.lloyd_steps == VQ_STUDY_MAX_LLOYD_COUNTS * sizeof(size_t));
    for (size_t i = 1; i < VQ_STUDY_MAX_LLOYD_COUNTS; i++) CHECK(p.lloyd_steps[i] == 0);
    /* ... and their text forms. */
    CHECK(param_is(&p, "edge.low", "50"));
    CHECK(param_is(&p, "corner.quality_level", "0.01"));
    CHECK(param_is(&p, "corner.k", "0.04"));
    CHECK(param_is(&p, "keypoint.sigma", "1.6"));
    CHECK(param_is(&p, "keypoint.upsample", "true"));
    CHECK(param_is(&p, "edge.l2_gradient", "false"));
    CHECK(param_is(&p, "lloyd.steps", "1"));
    CHECK(param_is(&p, "lloyd.density", "intensity"));
    CHECK(param_is(&p, "lloyd.floor", "1"));
}

static void test_params_set_get(void) {
    vq_study_params p = vq_study_params_default();
    CHECK_STATUS(vq_study_params_set(&p, "corner.min_distance", "10"), VQ_STATUS_OK);
    CHECK_STATUS(vq_study_params_set(&p, "edge.low", " 30 "), VQ_STATUS_OK);
    CHECK_STATUS(vq_study_params_set(&p, "edge.l2_gradient", "yes"), VQ_STATUS_OK);
    CHECK_STATUS(vq_study_params_set(&p, "dominant.max_sites", "1500"), VQ_STATUS_OK);
    CHECK_STATUS(vq_study_params_set(&p, "keypoint.upsample", "false"), VQ_STATUS_OK);
    CHECK_STATUS(vq_study_params_set(&p, "lloyd.steps", "0,1,3"), VQ_STATUS_OK);
    CHECK_STATUS(vq_study_params_set(&p, "lloyd.density", "Inverted"), VQ_STATUS_OK);
    CHECK_STATUS(vq_study_params_set(&p, "random.seed", "9223372036854775807"), VQ_STATUS_OK);
    CHECK(p.corner.min_distance == 10.0 && p.edge_canny.low_threshold == 30.0 &&
          p.edge_canny.l2_gradient && p.dominant_cap.max_count == 1500 && !p.keypoint.upsample);
    CHECK(p.n_lloyd_steps == 3 && p.lloyd_steps[0] == 0 && p.lloyd_steps[1] == 1 &&
          p.lloyd_steps[2] == 3 && p.lloyd_density == VQ_DENSITY_INVERTED);
    CHECK(p.random_seed == 9223372036854775807ULL);
    CHECK(param_is(&p, "lloyd.steps", "0,1,3"));
    CHECK(param_is(&p, "lloyd.density", "inverted"));
    CHECK(param_is(&p, "edge.l2_gradient", "true"));
    CHECK(param_is(&p, "corner.min_distance", "10"));
    /* A field written directly reads back by name. */
    p.harris_k = 0.0625;
    CHECK(param_is(&p, "harris.k", "0.0625"));

    /* The size protocol of vq_study_params_get: "0,1,3" takes 6 bytes with its NUL. */
    char buf[8];
    size_t size = 0;
    memset(buf, '#', sizeof buf);
    CHECK_STATUS(vq_study_params_get(&p, "lloyd.steps", buf, 5, &size), VQ_STATUS_BUFFER_TOO_SMALL);
    CHECK(size == 6 && buf[0] == '#');
    CHECK_STATUS(vq_study_params_get(&p, "lloyd.steps", buf, 6, &size), VQ_STATUS_OK);
    CHECK(strcmp(buf, "0,1,3") == 0 && buf[6] == '#');
    CHECK_STATUS(vq_study_params_get(&p, "edge.nope", buf, 8, &size), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(strstr(vq_last_error_message(), "edge.max_sites") != NULL);
    CHECK_STATUS(vq_study_params_get(NULL, "edge.low", buf, 8, &size), VQ_STATUS_NULL_POINTER);
    CHECK_STATUS(vq_study_params_get(&p, NULL, buf, 8, &size), VQ_STATUS_NULL_POINTER);
    CHECK_STATUS(vq_study_params_get(&p, "edge.low", buf, 8, NULL), VQ_STATUS_NULL_POINTER);

    /* Bad names and values of every kind: INVALID_ARGUMENT, a message saying what is valid,
     * and the struct unchanged. */
    static const struct {
        const char *name, *value, *needle;
    } bad[] = {
        {"edge.lowest", "3", "edge.low, edge.high"},
        {"nothing", "3", "lloyd.floor"},
        {"corner.use_harris", "maybe", "true or false"},
        {"corner.max_corners", "-1", "not a non-negative integer"},
        {"corner.block_size", "0", "from 1 to 255"},
        {"corner.gradient_size", "4", "one of 3, 5, 7"},
        {"corner.quality_level", "1.5", "out of range"},
        {"edge.low", "nan", "not finite"},
        {"edge.high", "abc", "not a number"},
        {"lloyd.density", "bright", "one of intensity, inverted, uniform"},
        {"lloyd.steps", "1,x", "not a non-negative integer"},
        {"lloyd.steps", "1,2,3,4,5,6,7,8,9,10,11,12,13,14,15,16,17", "VQ_STUDY_MAX_LLOYD_COUNTS"},
        {"dominant.a", "256", "from 0 to 255"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        CHECK_STATUS(vq_study_params_set(&p, bad[i].name, bad[i].value), VQ_STATUS_INVALID_ARGUMENT);
        if (strstr(vq_last_error_message(), bad[i].needle) == NULL) {
            fprintf(stderr, "%s=%s: \"%s\" lacks \"%s\"\n", bad[i].name, bad[i].value,
                    vq_last_error_message(), bad[i].needle);
            failures++;
        }
    }
    CHECK(p.edge_canny.low_threshold == 30.0 && p.edge_canny.high_threshold == 150.0 &&
          p.corner.max_corners == 0 && p.corner.block_size == 3 && p.corner.gradient_size == 3 &&
          !p.corner.use_harris && p.dominant_a == 10 && p.n_lloyd_steps == 3 &&
          p.lloyd_steps[2] == 3 && p.lloyd_steps[3] == 0 && p.lloyd_density == VQ_DENSITY_INVERTED);
    CHECK_STATUS(vq_study_params_set(NULL, "edge.low", "3"), VQ_STATUS_NULL_POINTER);
    CHECK_STATUS(vq_study_params_set(&p, NULL, "3"), VQ_STATUS_NULL_POINTER);
    CHECK_STATUS(vq_study_params_set(&p, "edge.low", NULL), VQ_STATUS_NULL_POINTER);
    /* A bad struct_size: nothing read or written. */
    vq_study_params q = vq_study_params_default();
    q.struct_size = 0;
    CHECK_STATUS(vq_study_params_set(&q, "edge.low", "3"), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(strstr(vq_last_error_message(), "struct_size") != NULL && q.edge_canny.low_threshold == 50.0);
    q.struct_size = sizeof q + 8;
    CHECK_STATUS(vq_study_params_get(&q, "edge.low", buf, 8, &size), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(strstr(vq_last_error_message(), "newer than the library") != NULL);
}

static int same_figures(const vq_study_row *a, const vq_study_row *b) {
    return a->generator == b->generator && a->centroidal_steps == b->centroidal_steps &&
           a->sites == b->sites && a->cells == b->cells && a->q_all == b->q_all &&
           a->min == b->min && a->max == b->max && a->std_dev == b->std_dev &&
           same_histogram(a->histogram, b->histogram);
}

/* The q_all and cell count of `n` sites in the face's rectangle. */
static void summary_of(const vq_gray_view *face, const vq_point *sites, size_t n, double *q_all,
                       size_t *cells) {
    vq_tessellation *t = NULL;
    vq_quality_summary s;
    *q_all = NAN;
    *cells = 0;
    CHECK_STATUS(vq_tessellation_new(sites, n, vq_rect_for_image(face->width, face->height), NULL, &t),
                 VQ_STATUS_OK);
    CHECK_STATUS(vq_tessellation_summary(t, 0, NULL, &s), VQ_STATUS_OK);
    *q_all = s.mean;
    *cells = s.count;
    vq_tessellation_free(t);
}

static void test_study_with_params(void) {
    vq_image *img = NULL;
    CHECK_STATUS(vq_image_load(FACE, NULL, &img), VQ_STATUS_OK);
    if (img == NULL) return;
    vq_gray_view face;
    CHECK_STATUS(vq_image_view(img, &face), VQ_STATUS_OK);

    vq_study_params p = vq_study_params_default();
    CHECK_STATUS(vq_study_params_set(&p, "corner.min_distance", "10"), VQ_STATUS_OK);
    CHECK_STATUS(vq_study_params_set(&p, "edge.low", "30"), VQ_STATUS_OK);
    CHECK_STATUS(vq_study_params_set(&p, "edge.max_sites", "0"), VQ_STATUS_OK);
    CHECK_STATUS(vq_study_params_set(&p, "lloyd.steps", "0,3,1,3"), VQ_STATUS_OK);
    vq_generator gens[2] = {VQ_GENERATOR_CORNER, VQ_GENERATOR_EDGE};
    vq_study *s = NULL;
    CHECK_STATUS(vq_study_new_with_params(&face, gens, 2, &p, &s), VQ_STATUS_OK);
    const vq_study_row *rows = NULL;
    size_t n = 0;
    CHECK_STATUS(vq_study_rows(s, &rows, &n), VQ_STATUS_OK);
    CHECK(n == 6);
    for (size_t i = 0; i < n && rows != NULL; i++) {
        static const size_t steps[3] = {0, 1, 3};
        CHECK(rows[i].generator == gens[i / 3] && rows[i].centroidal_steps == steps[i % 3]);
        CHECK(rows[i].sites > 0 && rows[i].q_all > 0.0 && rows[i].q_all <= 1.0);
    }
    if (rows != NULL && n == 6) {
        /* The plain rows against the individual calls with the same parameters. */
        vq_gftt_params gp = p.corner;
        vq_points *corners = NULL;
        CHECK_STATUS(vq_good_features_to_track(&face, &gp, &corners), VQ_STATUS_OK);
        double q = 0.0;
        size_t cells = 0;
        summary_of(&face, vq_points_data(corners), vq_points_count(corners), &q, &cells);
        CHECK(vq_points_count(corners) == rows[0].sites && cells == rows[0].cells && q == rows[0].q_all);
        /* Their centroid sites after 1 and 3 Lloyd steps under max(I, 1). */
        vq_density *d = NULL;
        CHECK_STATUS(vq_density_new_u8(face.data, face.width, face.height, face.stride, false, 1.0, &d),
                     VQ_STATUS_OK);
        size_t nc = vq_points_count(corners), got = 0;
        vq_point *c = malloc(nc * sizeof *c);
        for (size_t k = 1; k <= 2 && c != NULL; k++) {
            CHECK_STATUS(vq_centroid_sites(d, vq_points_data(corners), nc, rows[k].centroidal_steps, c, &got),
                         VQ_STATUS_OK);
            summary_of(&face, c, got, &q, &cells);
            CHECK(got == rows[k].sites && q == rows[k].q_all);
        }
        free(c);
        vq_density_free(d);
        vq_points_free(corners);
        /* Fewer corners than with the default minimum distance of 1. */
        CHECK_STATUS(vq_good_features_to_track(&face, NULL, &corners), VQ_STATUS_OK);
        CHECK(vq_points_count(corners) > rows[0].sites);
        vq_points_free(corners);
        /* Every Canny (30, 150) edge pixel. */
        vq_canny_params cp = p.edge_canny;
        vq_points *edges = NULL;
        CHECK_STATUS(vq_canny_sites(&face, &cp, &edges), VQ_STATUS_OK);
        summary_of(&face, vq_points_data(edges), vq_points_count(edges), &q, &cells);
        CHECK(vq_points_count(edges) == rows[3].sites && q == rows[3].q_all);
        vq_points_free(edges);
    }
    vq_study_free(s);

    /* NULL params: the defaults, so vq_study_new with one Lloyd step; and the defaults with one
     * count k are vq_study_new with k. */
    vq_generator three[3] = {VQ_GENERATOR_DOMINANT, VQ_GENERATOR_HEX, VQ_GENERATOR_CORNER};
    for (size_t k = 0; k < 3; k++) {
        vq_study_params d = vq_study_params_default();
        d.lloyd_steps[0] = k;
        vq_study *a = NULL, *b = NULL;
        CHECK_STATUS(vq_study_new(&face, three, 3, k, &a), VQ_STATUS_OK);
        CHECK_STATUS(vq_study_new_with_params(&face, three, 3, k == 1 ? NULL : &d, &b), VQ_STATUS_OK);
        const vq_study_row *ra = NULL, *rb = NULL;
        size_t na = 0, nb = 0;
        CHECK_STATUS(vq_study_rows(a, &ra, &na), VQ_STATUS_OK);
        CHECK_STATUS(vq_study_rows(b, &rb, &nb), VQ_STATUS_OK);
        CHECK(na == nb && na == (k ? 6u : 3u));
        for (size_t i = 0; i < na && i < nb; i++) CHECK(same_figures(&ra[i], &rb[i]));
        vq_study_free(a);
        vq_study_free(b);
    }

    /* Bad fields: the call fails naming the field, *out is NULL. */
    vq_study *out = (vq_study *)&face;
    vq_study_params bad = vq_study_params_default();
    bad.lloyd_density = 3;
    CHECK_STATUS(vq_study_new_with_params(&face, gens, 2, &bad, &out), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(out == NULL && strstr(vq_last_error_message(), "lloyd_density") != NULL);
    bad = vq_study_params_default();
    bad.n_lloyd_steps = VQ_STUDY_MAX_LLOYD_COUNTS + 1;
    CHECK_STATUS(vq_study_new_with_params(&face, gens, 2, &bad, &out), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(strstr(vq_last_error_message(), "n_lloyd_steps") != NULL);
    bad = vq_study_params_default();
    bad.edge_canny.low_threshold = NAN;
    CHECK_STATUS(vq_study_new_with_params(&face, gens, 2, &bad, &out), VQ_STATUS_NON_FINITE);
    CHECK(strstr(vq_last_error_message(), "edge_canny.low_threshold") != NULL);
    bad = vq_study_params_default();
    bad.edge_canny.thinning = VQ_THINNING_AT_MOST;
    bad.edge_canny.thinning_value = 100;
    CHECK_STATUS(vq_study_new_with_params(&face, gens, 2, &bad, &out), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(strstr(vq_last_error_message(), "edge_max_sites") != NULL);
    bad = vq_study_params_default();
    bad.keypoint.n_octave_layers = 0;
    CHECK_STATUS(vq_study_new_with_params(&face, gens, 2, &bad, &out), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(strstr(vq_last_error_message(), "keypoint.n_octave_layers") != NULL);
    bad = vq_study_params_default();
    bad.struct_size = sizeof bad - 1;
    CHECK_STATUS(vq_study_new_with_params(&face, gens, 2, &bad, &out), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(strstr(vq_last_error_message(), "struct_size") != NULL &&
          strstr(vq_last_error_message(), "no older version") != NULL);
    /* A program built against a newer, larger header than the library. */
    struct newer {
        vq_study_params p;
        double appended;
    } future;
    future.p = vq_study_params_default();
    future.p.struct_size = sizeof future;
    future.appended = 1.0;
    CHECK_STATUS(vq_study_new_with_params(&face, gens, 2, &future.p, &out), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(strstr(vq_last_error_message(), "newer than the library") != NULL);
    /* The pointers, as vq_study_new. */
    CHECK_STATUS(vq_study_new_with_params(NULL, gens, 2, &p, &out), VQ_STATUS_NULL_POINTER);
    CHECK_STATUS(vq_study_new_with_params(&face, NULL, 2, &p, &out), VQ_STATUS_NULL_POINTER);
    CHECK_STATUS(vq_study_new_with_params(&face, gens, 0, &p, &out), VQ_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(vq_study_new_with_params(&face, gens, 2, &p, NULL), VQ_STATUS_NULL_POINTER);
    vq_generator sites = VQ_GENERATOR_SITES;
    CHECK_STATUS(vq_study_new_with_params(&face, &sites, 1, &p, &out), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(out == NULL && strstr(vq_last_error_message(), "generators[0]") != NULL);
    /* A failing generator fails the call: the keypoints on an image too small for them. */
    vq_gray_view tiny = {face.data, 8, 8, face.stride};
    vq_generator kp[2] = {VQ_GENERATOR_GRID, VQ_GENERATOR_KEYPOINT};
    CHECK_STATUS(vq_study_new_with_params(&tiny, kp, 2, NULL, &out), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(out == NULL);
    vq_image_free(img);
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
    test_params_defaults();
    test_params_set_get();
    test_study_with_params();
    test_ssim();
    if (failures) {
        fprintf(stderr, "%d checks failed\n", failures);
        return 1;
    }
    printf("C study and SSIM test passed\n");
    return 0;
}
