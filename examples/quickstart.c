#include <stdio.h>
#include "voronoi_quality.h"

int main(void) {
    vq_point sites[] = {{10, 10}, {40, 12}, {25, 30}, {5, 45}, {45, 45}};
    vq_tessellation *t = NULL;
    vq_status st = vq_tessellation_new(sites, 5, vq_rect_for_image(50, 50), NULL, &t);
    if (st != VQ_STATUS_OK) {
        fprintf(stderr, "%s: %s\n", vq_status_name(st), vq_last_error_message());
        return 1;
    }
    uint64_t hist[10];
    vq_quality_summary s;
    vq_tessellation_summary(t, 10, hist, &s);
    printf("q_all = %f over %zu cells\n", s.mean, s.count);
    for (size_t c = 0; c < s.count; c++) {
        vq_cell cell;
        vq_tessellation_cell(t, c, &cell);   /* vertices, edge labels, area, quality, ... */
        printf("cell %zu: %zu vertices, area %.2f, q %.3f\n", c, cell.vertex_count, cell.area, cell.quality);
    }
    vq_tessellation_free(t);
    return 0;
}
