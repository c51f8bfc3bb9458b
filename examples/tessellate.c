/* Tessellates sites read from standard input and prints the paper's q_all.
 *
 *   tessellate WIDTH HEIGHT < sites.txt
 *
 * sites.txt holds one site per line, "x y" in pixel coordinates of a WIDTH x HEIGHT image
 * (domain [-0.5, WIDTH - 0.5] x [-0.5, HEIGHT - 0.5]). Prints the number of cells, q_all and the
 * mean quality of the interior cells. C99; build against an installed prefix with
 *
 *   cc -std=c99 tessellate.c $(pkg-config --cflags --libs voronoi_quality) -o tessellate
 */
#include <voronoi_quality.h>

#include <stdio.h>
#include <stdlib.h>

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: %s WIDTH HEIGHT < sites.txt\n", argv[0]);
        return 2;
    }
    char *end1 = NULL, *end2 = NULL;
    unsigned long width = strtoul(argv[1], &end1, 10), height = strtoul(argv[2], &end2, 10);
    if (*end1 != '\0' || *end2 != '\0' || width == 0 || height == 0) {
        fprintf(stderr, "%s: WIDTH and HEIGHT must be positive integers\n", argv[0]);
        return 2;
    }

    size_t n = 0, capacity = 256;
    vq_point *sites = malloc(capacity * sizeof *sites);
    double x, y;
    while (sites != NULL && scanf("%lf %lf", &x, &y) == 2) {
        if (n == capacity) {
            vq_point *bigger = realloc(sites, 2 * capacity * sizeof *sites);
            if (bigger == NULL) break;
            sites = bigger;
            capacity *= 2;
        }
        sites[n].x = x;
        sites[n].y = y;
        n++;
    }
    if (sites == NULL || !feof(stdin)) {
        fprintf(stderr, "%s: cannot read the sites (expected lines \"x y\")\n", argv[0]);
        free(sites);
        return 1;
    }

    vq_tessellation *t = NULL;
    vq_status st = vq_tessellation_new(sites, n, vq_rect_for_image(width, height), NULL, &t);
    free(sites);
    if (st != VQ_STATUS_OK) {
        fprintf(stderr, "%s: %s: %s\n", argv[0], vq_status_name(st), vq_last_error_message());
        return 1;
    }
    vq_quality_summary s;
    st = vq_tessellation_summary(t, 0, NULL, &s);
    vq_tessellation_free(t);
    if (st != VQ_STATUS_OK) {
        fprintf(stderr, "%s: %s: %s\n", argv[0], vq_status_name(st), vq_last_error_message());
        return 1;
    }
    printf("cells %zu q_all %.6f interior %zu interior_q %.6f\n", s.count, s.mean,
           s.interior_count, s.interior_mean);
    return 0;
}
