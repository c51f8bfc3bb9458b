/* The study on one image file: corner, DoG keypoint and Canny edge sites, their Voronoi tessellation, q_all.
 *
 *   image_quality IMAGE [MAX_EDGE_SITES]
 *
 * Loads IMAGE (PNG, JPEG or PNM; colour is converted to gray) with vq_image_load, takes the
 * goodFeaturesToTrack corners and at most MAX_EDGE_SITES (default 2000) Canny edge pixels as
 * sites, tessellates the image domain and prints the site counts and q_all. C99; build with
 *
 *   cc -std=c99 image_quality.c $(pkg-config --cflags --libs voronoi_quality) -o image_quality
 */
#include <voronoi_quality.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int fail(const char *what, vq_status st) {
    fprintf(stderr, "image_quality: %s: %s: %s\n", what, vq_status_name(st), vq_last_error_message());
    return 1;
}

int main(int argc, char **argv) {
    if (argc < 2 || argc > 3) {
        fprintf(stderr, "usage: %s IMAGE [MAX_EDGE_SITES]\n", argv[0]);
        return 2;
    }
    size_t max_edges = argc == 3 ? (size_t)strtoul(argv[2], NULL, 10) : 2000;

    vq_image *img = NULL;
    vq_status st = vq_image_load(argv[1], NULL, &img);
    if (st != VQ_STATUS_OK) return fail(argv[1], st);
    vq_gray_view view;
    st = vq_image_view(img, &view);
    if (st != VQ_STATUS_OK) {
        vq_image_free(img);
        return fail("vq_image_view", st);
    }

    vq_points *corners = NULL, *edges = NULL, *keys = NULL;
    st = vq_good_features_to_track(&view, NULL, &corners);
    if (st == VQ_STATUS_OK) st = vq_keypoint_sites(&view, NULL, &keys);
    if (st == VQ_STATUS_OK) {
        vq_canny_params canny = vq_canny_params_default();
        canny.thinning = VQ_THINNING_AT_MOST;
        canny.thinning_value = max_edges;
        st = vq_canny_sites(&view, &canny, &edges);
    }
    const size_t width = view.width, height = view.height;
    vq_image_free(img);
    if (st != VQ_STATUS_OK) {
        vq_points_free(corners);
        vq_points_free(keys);
        return fail("corner/keypoint/edge sites", st);
    }

    /* Corners, then keypoints, then edge pixels; equal sites share one cell. */
    const size_t nc = vq_points_count(corners), nk = vq_points_count(keys), ne = vq_points_count(edges);
    vq_point *sites = malloc((nc + nk + ne + 1) * sizeof *sites);
    if (sites == NULL) {
        vq_points_free(corners);
        vq_points_free(keys);
        vq_points_free(edges);
        fprintf(stderr, "image_quality: out of memory\n");
        return 1;
    }
    if (nc > 0) memcpy(sites, vq_points_data(corners), nc * sizeof *sites);
    if (nk > 0) memcpy(sites + nc, vq_points_data(keys), nk * sizeof *sites);
    if (ne > 0) memcpy(sites + nc + nk, vq_points_data(edges), ne * sizeof *sites);
    vq_points_free(corners);
    vq_points_free(keys);
    vq_points_free(edges);

    vq_tessellation *t = NULL;
    st = vq_tessellation_new(sites, nc + nk + ne, vq_rect_for_image(width, height), NULL, &t);
    free(sites);
    if (st != VQ_STATUS_OK) return fail("vq_tessellation_new", st);
    vq_quality_summary s;
    st = vq_tessellation_summary(t, 0, NULL, &s);
    vq_tessellation_free(t);
    if (st != VQ_STATUS_OK) return fail("vq_tessellation_summary", st);

    printf("image %zux%zu corners %zu keypoints %zu edges %zu cells %zu q_all %.6f\n", width, height,
           nc, nk, ne, s.count, s.mean);
    return 0;
}
