/* C99 smoke test of the whole voronoi_quality C API, error paths included.
 * Built with -std=c99 -Wall -Wextra -Wpedantic -Werror and run under valgrind (see Makefile). */
#include "voronoi_quality.h"
#include "vq_check.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>


static void test_version(void) {
    const char *v = vq_version();
    CHECK(v != NULL && strlen(v) >= 5);
    CHECK(strcmp(vq_status_name(VQ_STATUS_OK), "VQ_STATUS_OK") == 0);
    printf("voronoi_quality %s\n", v);
}

static void test_lattice(void) {
    /* A 10 x 8 square lattice on pixel centres of a 10 x 8 image: every cell is its pixel. */
    enum { W = 10, H = 8 };
    vq_point sites[W * H];
    for (int j = 0; j < H; j++)
        for (int i = 0; i < W; i++) {
            sites[j * W + i].x = i;
            sites[j * W + i].y = j;
        }
    vq_rect domain = vq_rect_for_image(W, H);
    CHECK(domain.x_min == -0.5 && domain.y_max == H - 0.5);
    vq_tessellation_options opt = vq_tessellation_options_default();
    opt.threads = 1;
    vq_tessellation *t = NULL;
    CHECK_STATUS(vq_tessellation_new(sites, W * H, domain, &opt, &t), VQ_STATUS_OK);
    CHECK(t != NULL);

    size_t cells = 0, nsites = 0;
    CHECK_STATUS(vq_tessellation_cell_count(t, &cells), VQ_STATUS_OK);
    CHECK_STATUS(vq_tessellation_site_count(t, &nsites), VQ_STATUS_OK);
    CHECK(cells == W * H && nsites == W * H);

    vq_rect d2;
    CHECK_STATUS(vq_tessellation_domain(t, &d2), VQ_STATUS_OK);
    CHECK(memcmp(&d2, &domain, sizeof d2) == 0);

    double total = 0.0;
    for (size_t c = 0; c < cells; c++) {
        vq_cell cell;
        CHECK_STATUS(vq_tessellation_cell(t, c, &cell), VQ_STATUS_OK);
        CHECK(cell.vertex_count == 4);
        CHECK(cell.area == 1.0 && cell.perimeter == 4.0 && cell.quality == 1.0);
        total += cell.area;
        /* Cells are numbered along a Hilbert curve: the cell's site says which pixel it is. */
        int i = (int)cell.site.x, j = (int)cell.site.y;
        CHECK(cell.site.x == i && cell.site.y == j && i >= 0 && i < W && j >= 0 && j < H);
        size_t site_cell = 99999;
        CHECK_STATUS(vq_tessellation_site_cell(t, (size_t)(j * W + i), &site_cell), VQ_STATUS_OK);
        CHECK(site_cell == c);
        const vq_point *verts = NULL;
        size_t nv = 0;
        CHECK_STATUS(vq_tessellation_cell_vertices(t, c, &verts, &nv), VQ_STATUS_OK);
        CHECK(nv == 4 && verts == cell.vertices);
        /* Neighbours: query the size, then fetch. */
        size_t nn = 0;
        CHECK_STATUS(vq_tessellation_cell_neighbors(t, c, NULL, 0, &nn), cell.neighbor_count ? VQ_STATUS_BUFFER_TOO_SMALL : VQ_STATUS_OK);
        CHECK(nn == cell.neighbor_count);
        uint32_t nb[8];
        CHECK_STATUS(vq_tessellation_cell_neighbors(t, c, nb, 8, &nn), VQ_STATUS_OK);
        size_t expected = (size_t)((i > 0) + (i < W - 1) + (j > 0) + (j < H - 1));
        CHECK(nn == expected);
        CHECK(cell.on_border == (expected < 4));
        double len[8];
        size_t nl = 0;
        CHECK_STATUS(vq_tessellation_cell_edge_lengths(t, c, len, 8, &nl), VQ_STATUS_OK);
        CHECK(nl == 4 && len[0] == 1.0 && len[3] == 1.0);
        /* Edge labels: one border code per border side, or a neighbour index. */
        for (size_t k = 0; k < cell.vertex_count; k++) {
            int32_t l = cell.edge_labels[k];
            CHECK((l >= 0 && (size_t)l < cells) ||
                  l == VQ_BORDER_X_MIN || l == VQ_BORDER_X_MAX || l == VQ_BORDER_Y_MIN || l == VQ_BORDER_Y_MAX);
        }
    }
    CHECK(total == W * H);

    const uint32_t *offsets = NULL, *site_cells = NULL;
    const vq_point *vertices = NULL;
    const int32_t *labels = NULL;
    CHECK_STATUS(vq_tessellation_arrays(t, &offsets, &vertices, &labels, &site_cells), VQ_STATUS_OK);
    CHECK(offsets[0] == 0 && offsets[cells] == 4 * cells);
    for (size_t k = 0; k < cells; k++) {
        const vq_point *v = &vertices[offsets[site_cells[k]]];
        /* The first vertex of the cell of site k is a corner of pixel k. */
        CHECK(fabs(v->x - (double)(k % W)) == 0.5 && fabs(v->y - (double)(k / W)) == 0.5);
    }
    const double *areas = NULL, *qualities = NULL;
    CHECK_STATUS(vq_tessellation_cell_values(t, &areas, NULL, &qualities), VQ_STATUS_OK);
    CHECK(areas[5] == 1.0 && qualities[5] == 1.0);

    uint64_t hist[10];
    vq_quality_summary s;
    CHECK_STATUS(vq_tessellation_summary(t, 10, hist, &s), VQ_STATUS_OK);
    CHECK(s.count == cells && s.mean == 1.0 && s.min == 1.0 && s.max == 1.0 && s.std_dev == 0.0);
    CHECK(s.interior_count == (W - 2) * (H - 2) && s.interior_mean == 1.0);
    CHECK(hist[9] == cells && hist[0] == 0);
    printf("lattice %dx%d: %zu cells, q_all %.6f\n", W, H, cells, s.mean);

    /* Error paths on a valid handle. */
    vq_cell cell;
    CHECK_STATUS(vq_tessellation_cell(t, cells, &cell), VQ_STATUS_INDEX_OUT_OF_RANGE);
    CHECK(strstr(vq_last_error_message(), "out of range") != NULL);
    CHECK_STATUS(vq_tessellation_cell(t, 0, NULL), VQ_STATUS_NULL_POINTER);
    CHECK_STATUS(vq_tessellation_site_cell(t, nsites, &cells), VQ_STATUS_INDEX_OUT_OF_RANGE);
    CHECK_STATUS(vq_tessellation_summary(t, 10, NULL, &s), VQ_STATUS_NULL_POINTER);
    CHECK_STATUS(vq_tessellation_summary(t, 0, NULL, &s), VQ_STATUS_OK);
    vq_tessellation_free(t);
}

static void test_bad_input(void) {
    vq_rect d = {0.0, 0.0, 10.0, 10.0};
    vq_point ok[2] = {{1.0, 1.0}, {5.0, 5.0}};
    vq_point nan_site[2] = {{1.0, 1.0}, {NAN, 2.0}};
    vq_point inf_site[1] = {{INFINITY, 2.0}};
    vq_point outside[2] = {{1.0, 1.0}, {11.0, 2.0}};
    vq_tessellation *t = (vq_tessellation *)&d; /* garbage on purpose: must be reset to NULL */

    CHECK_STATUS(vq_tessellation_new(nan_site, 2, d, NULL, &t), VQ_STATUS_NON_FINITE);
    CHECK(t == NULL);
    CHECK(strstr(vq_last_error_message(), "site 1") != NULL);
    CHECK_STATUS(vq_tessellation_new(inf_site, 1, d, NULL, &t), VQ_STATUS_NON_FINITE);
    CHECK_STATUS(vq_tessellation_new(outside, 2, d, NULL, &t), VQ_STATUS_OUTSIDE_DOMAIN);
    CHECK(strstr(vq_last_error_message(), "site 1") != NULL);
    CHECK_STATUS(vq_tessellation_new(NULL, 2, d, NULL, &t), VQ_STATUS_NULL_POINTER);
    CHECK_STATUS(vq_tessellation_new(ok, 0, d, NULL, &t), VQ_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(vq_tessellation_new(ok, 2, d, NULL, NULL), VQ_STATUS_NULL_POINTER);
    CHECK_STATUS(vq_tessellation_new(ok, SIZE_MAX, d, NULL, &t), VQ_STATUS_OVERFLOW);
    vq_rect empty = {0.0, 0.0, 0.0, 10.0}, inverted = {10.0, 0.0, 0.0, 10.0}, nan_rect = {0.0, 0.0, NAN, 1.0};
    CHECK_STATUS(vq_tessellation_new(ok, 2, empty, NULL, &t), VQ_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(vq_tessellation_new(ok, 2, inverted, NULL, &t), VQ_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(vq_tessellation_new(ok, 2, nan_rect, NULL, &t), VQ_STATUS_NON_FINITE);
    CHECK(t == NULL);

    size_t n;
    CHECK_STATUS(vq_tessellation_cell_count(NULL, &n), VQ_STATUS_NULL_POINTER);
    CHECK(strstr(vq_last_error_message(), "NULL") != NULL);
    vq_tessellation_free(NULL);

    /* Duplicates (0.0 and -0.0 included) share a cell. */
    vq_point dup[4] = {{0.0, 3.0}, {-0.0, 3.0}, {7.0, 7.0}, {0.0, 3.0}};
    CHECK_STATUS(vq_tessellation_new(dup, 4, d, NULL, &t), VQ_STATUS_OK);
    CHECK_STATUS(vq_tessellation_cell_count(t, &n), VQ_STATUS_OK);
    CHECK(n == 2);
    size_t c0 = 9, c1 = 9, c2 = 9, c3 = 9;
    CHECK_STATUS(vq_tessellation_site_cell(t, 0, &c0), VQ_STATUS_OK);
    CHECK_STATUS(vq_tessellation_site_cell(t, 1, &c1), VQ_STATUS_OK);
    CHECK_STATUS(vq_tessellation_site_cell(t, 2, &c2), VQ_STATUS_OK);
    CHECK_STATUS(vq_tessellation_site_cell(t, 3, &c3), VQ_STATUS_OK);
    CHECK(c0 < 2 && c1 == c0 && c3 == c0 && c2 == 1 - c0);
    vq_tessellation_free(t);
}

static void test_quality_functions(void) {
    double q = 0.0;
    vq_point a = {0, 0}, b = {1, 0}, c = {0.5, 0.8660254037844386}, d = {0, 1}, e = {1, 1};
    CHECK_STATUS(vq_triangle_quality(a, b, c, &q), VQ_STATUS_OK);
    CHECK(fabs(q - 1.0) < 1e-12);
    CHECK_STATUS(vq_quad_quality(a, b, e, d, &q), VQ_STATUS_OK);
    CHECK(q == 1.0);
    vq_point square[4] = {a, b, e, d};
    CHECK_STATUS(vq_polygon_quality(square, 4, &q), VQ_STATUS_OK);
    CHECK(q == 1.0);
    CHECK_STATUS(vq_polygon_quality(square, 2, &q), VQ_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(vq_polygon_quality(NULL, 4, &q), VQ_STATUS_NULL_POINTER);
    vq_point bad = {NAN, 0};
    CHECK_STATUS(vq_triangle_quality(a, b, bad, &q), VQ_STATUS_NON_FINITE);
    CHECK_STATUS(vq_triangle_quality(a, b, c, NULL), VQ_STATUS_NULL_POINTER);
    double s = 0.7071067811865476;
    double tet[12] = {1, 0, -s, -1, 0, -s, 0, 1, s, 0, -1, s};
    CHECK_STATUS(vq_tetrahedron_quality(tet, &q), VQ_STATUS_OK);
    CHECK(fabs(fabs(q) - 1.0) < 1e-12);
    CHECK_STATUS(vq_tetrahedron_quality(NULL, &q), VQ_STATUS_NULL_POINTER);
}

/* Enumerations taken from C are checked integers: an out-of-range value is an error, not UB. */
static void test_bad_enum_values(void) {
    CHECK(strcmp(vq_status_name(VQ_STATUS_INTERNAL), "VQ_STATUS_INTERNAL") == 0);
    CHECK(strcmp(vq_status_name((vq_status)12345), "VQ_STATUS_UNKNOWN") == 0);
    CHECK(strcmp(vq_status_name(VQ_STATUS_LIMIT_EXCEEDED + 1), "VQ_STATUS_UNKNOWN") == 0);
    CHECK(strcmp(vq_status_name(-1), "VQ_STATUS_UNKNOWN") == 0);

    /* One red and one blue pixel, BGR and RGB. */
    const uint8_t bgr[6] = {0, 0, 255, 255, 0, 0};
    uint8_t gray[2] = {0, 0};
    CHECK_STATUS(vq_gray_from_interleaved(bgr, 2, 1, 6, VQ_CHANNELS_BGR, gray, 2, 2), VQ_STATUS_OK);
    CHECK(gray[0] == 76 && gray[1] == 29);
    vq_channel_order order = VQ_CHANNELS_RGB;
    CHECK_STATUS(vq_gray_from_interleaved(bgr, 2, 1, 6, order, gray, 2, 2), VQ_STATUS_OK);
    CHECK(gray[0] == 29 && gray[1] == 76);
    gray[0] = gray[1] = 42;
    CHECK_STATUS(vq_gray_from_interleaved(bgr, 2, 1, 6, (vq_channel_order)99, gray, 2, 2),
                 VQ_STATUS_INVALID_ARGUMENT);
    CHECK(strstr(vq_last_error_message(), "`order` is 99") != NULL);
    CHECK(strstr(vq_last_error_message(), "vq_channel_order") != NULL);
    CHECK(gray[0] == 42 && gray[1] == 42);
    CHECK_STATUS(vq_gray_from_interleaved(bgr, 2, 1, 6, (vq_channel_order)-1, gray, 2, 2),
                 VQ_STATUS_INVALID_ARGUMENT);
    CHECK(strstr(vq_last_error_message(), "4294967295") != NULL);

    /* A vertical step edge. */
    enum { W = 24, H = 20 };
    uint8_t img[W * H];
    for (int p = 0; p < W * H; p++) img[p] = (p % W) >= 12 ? 220 : 20;
    vq_gray_view v = {img, W, H, W};
    vq_canny_params cp = vq_canny_params_default();
    CHECK(cp.thinning == VQ_THINNING_NONE);
    vq_points *pts = NULL;
    CHECK_STATUS(vq_canny_sites(&v, &cp, &pts), VQ_STATUS_OK);
    size_t all = vq_points_count(pts);
    CHECK(all >= 10);
    vq_points_free(pts);
    cp.thinning = VQ_THINNING_AT_MOST;
    cp.thinning_value = 3;
    CHECK_STATUS(vq_canny_sites(&v, &cp, &pts), VQ_STATUS_OK);
    CHECK(vq_points_count(pts) == 3);
    vq_points_free(pts);
    cp.thinning = 99;
    pts = (vq_points *)&cp; /* garbage on purpose: must be reset to NULL */
    CHECK_STATUS(vq_canny_sites(&v, &cp, &pts), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(pts == NULL);
    CHECK(strstr(vq_last_error_message(), "`params->thinning` is 99") != NULL);
    CHECK(strstr(vq_last_error_message(), "vq_thinning") != NULL);
    /* vq_canny ignores the thinning. */
    uint8_t edges[W * H];
    CHECK_STATUS(vq_canny(&v, &cp, edges, W, sizeof edges), VQ_STATUS_OK);

    /* The study's generators (see also test_study.c). */
    CHECK(vq_generator_name((vq_generator)99) == NULL);
}

static void test_random(void) {
    enum { N = 20000 };
    vq_point *sites = malloc(N * sizeof *sites);
    unsigned long long st = 1234567;
    for (int i = 0; i < N; i++) {
        st = st * 6364136223846793005ULL + 1442695040888963407ULL;
        sites[i].x = (double)(st >> 11) / 9007199254740992.0 * 3840.0;
        st = st * 6364136223846793005ULL + 1442695040888963407ULL;
        sites[i].y = (double)(st >> 11) / 9007199254740992.0 * 2160.0;
    }
    vq_rect d = {0, 0, 3840, 2160};
    vq_tessellation *t = NULL;
    CHECK_STATUS(vq_tessellation_new(sites, N, d, NULL, &t), VQ_STATUS_OK);
    vq_quality_summary s;
    CHECK_STATUS(vq_tessellation_summary(t, 0, NULL, &s), VQ_STATUS_OK);
    const double *areas = NULL;
    CHECK_STATUS(vq_tessellation_cell_values(t, &areas, NULL, NULL), VQ_STATUS_OK);
    double total = 0;
    for (size_t i = 0; i < s.count; i++) total += areas[i];
    CHECK(fabs(total - 3840.0 * 2160.0) < 1e-9 * 3840.0 * 2160.0);
    CHECK(fabs(s.mean - 0.629) < 0.01);
    printf("random %d: q_all %.9f, interior %.9f, min %.4f, max %.4f\n", N, s.mean, s.interior_mean, s.min, s.max);
    vq_tessellation_free(t);
    free(sites);
}

int main(void) {
    test_version();
    test_lattice();
    test_bad_input();
    test_quality_functions();
    test_bad_enum_values();
    test_random();
    if (failures) {
        fprintf(stderr, "%d checks failed\n", failures);
        return 1;
    }
    printf("C smoke test passed\n");
    return 0;
}
