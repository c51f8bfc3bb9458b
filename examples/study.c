/* The paper's experiment from C: the four paper generators on an image, each generator's
 * sites and its centroid sites after one Lloyd step, one row per tessellation.
 *
 *   study [IMAGE]        (default: tests/data/astronaut_face_181x241.png, run from the root)
 */
#include <stdio.h>
#include <voronoi_quality.h>

int main(int argc, char **argv) {
    const char *path = argc > 1 ? argv[1] : "tests/data/astronaut_face_181x241.png";
    vq_generator gens[] = {VQ_GENERATOR_CORNER, VQ_GENERATOR_EDGE, VQ_GENERATOR_DOMINANT,
                           VQ_GENERATOR_KEYPOINT};
    vq_image *img = NULL;
    vq_gray_view view;
    vq_study *study = NULL;
    vq_status st = vq_image_load(path, NULL, &img);
    if (st == VQ_STATUS_OK) st = vq_image_view(img, &view);
    /* each generator's sites, then its centroid sites after 1 Lloyd step: 8 rows */
    if (st == VQ_STATUS_OK) st = vq_study_new(&view, gens, 4, 1, &study);
    if (st != VQ_STATUS_OK) {
        fprintf(stderr, "%s: %s: %s\n", path, vq_status_name(st), vq_last_error_message());
        vq_image_free(img); /* NULL is allowed */
        return 1;
    }
    const vq_study_row *rows = NULL;
    size_t n = 0;
    vq_study_rows(study, &rows, &n); /* or vq_study_row_count + vq_study_row_at */
    for (size_t i = 0; i < n; i++)
        printf("%-8s %-8s %5zu sites  q_all %.4f  interior %.4f\n",
               vq_generator_name(rows[i].generator),
               rows[i].centroidal_steps ? "centroid" : "sites", rows[i].sites, rows[i].q_all,
               rows[i].interior_q_all);
    vq_study_free(study);
    vq_image_free(img);
    return 0;
}
