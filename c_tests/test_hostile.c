/* Hostile input through the C API (issue 15): decompression bombs and forged headers refused
 * quickly with the limit in the message, strict decoding of truncated and inconsistent files
 * (lenient as an option), FIFOs and devices refused without blocking, non-UTF-8 paths,
 * resource limits on every entry point, allocation failures as VQ_STATUS_OUT_OF_MEMORY,
 * validated counts, non-finite results refused, scale-invariant quality functions, and a
 * caught panic that stays silent. */
#define _POSIX_C_SOURCE 200809L
#include "vq_check.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static int contains(const char *s, const char *needle) { return strstr(s, needle) != NULL; }

/* ---- A minimal PNG writer: 8-bit gray, one stored (uncompressed) deflate block. */

static uint32_t crc_table[256];

static void crc_init(void) {
    for (uint32_t n = 0; n < 256; n++) {
        uint32_t c = n;
        for (int k = 0; k < 8; k++) c = (c & 1) ? 0xedb88320u ^ (c >> 1) : c >> 1;
        crc_table[n] = c;
    }
}

static uint32_t crc32_of(const unsigned char *p, size_t n) {
    uint32_t c = 0xffffffffu;
    for (size_t i = 0; i < n; i++) c = crc_table[(c ^ p[i]) & 0xff] ^ (c >> 8);
    return c ^ 0xffffffffu;
}

static size_t put32(unsigned char *p, uint32_t v) {
    p[0] = (unsigned char)(v >> 24);
    p[1] = (unsigned char)(v >> 16);
    p[2] = (unsigned char)(v >> 8);
    p[3] = (unsigned char)v;
    return 4;
}

static size_t chunk(unsigned char *out, const char *type, const unsigned char *data, size_t n) {
    size_t k = put32(out, (uint32_t)n);
    memcpy(out + k, type, 4);
    if (n) memcpy(out + k + 4, data, n);
    k += 4 + n;
    k += put32(out + k, crc32_of(out + 4, n + 4));
    return k;
}

/* A `w x h` gray PNG (declared size `dw x dh`, for forged headers) whose pixels are
 * (x + y) & 255, into `out` (large enough); returns its size. */
static size_t make_png(unsigned char *out, uint32_t w, uint32_t h, uint32_t dw, uint32_t dh) {
    static unsigned char raw[1 << 16], z[(1 << 16) + 64];
    size_t n = 0;
    for (uint32_t y = 0; y < h; y++) {
        raw[n++] = 0; /* filter: none */
        for (uint32_t x = 0; x < w; x++) raw[n++] = (unsigned char)((x + y) & 255);
    }
    size_t k = 0;
    z[k++] = 0x78;
    z[k++] = 0x01;
    z[k++] = 1; /* final stored block */
    z[k++] = (unsigned char)(n & 255);
    z[k++] = (unsigned char)(n >> 8);
    z[k++] = (unsigned char)(~n & 255);
    z[k++] = (unsigned char)((~n >> 8) & 255);
    memcpy(z + k, raw, n);
    k += n;
    uint32_t a = 1, b = 0;
    for (size_t i = 0; i < n; i++) {
        a = (a + raw[i]) % 65521;
        b = (b + a) % 65521;
    }
    k += put32(z + k, (b << 16) | a);
    unsigned char ihdr[13];
    put32(ihdr, dw);
    put32(ihdr + 4, dh);
    ihdr[8] = 8;
    ihdr[9] = 0;
    ihdr[10] = ihdr[11] = ihdr[12] = 0;
    size_t m = 0;
    memcpy(out, "\x89PNG\r\n\x1a\n", 8);
    m = 8;
    m += chunk(out + m, "IHDR", ihdr, 13);
    m += chunk(out + m, "IDAT", z, k);
    m += chunk(out + m, "IEND", NULL, 0);
    return m;
}

static vq_status decode(const unsigned char *p, size_t n, bool lenient, vq_image **img) {
    vq_load_options o = vq_load_options_default();
    o.lenient = lenient;
    return vq_image_decode(p, n, &o, img);
}

static void write_file(const char *path, const unsigned char *p, size_t n) {
    FILE *f = fopen(path, "wb");
    CHECK(f != NULL);
    if (!f) return;
    CHECK(fwrite(p, 1, n, f) == n);
    fclose(f);
}

static void test_limits_api(void) {
    vq_limits d = vq_limits_default();
    CHECK(d.struct_size == sizeof(vq_limits));
    CHECK(d.max_pixels == 4096u * 4096u);
    CHECK(d.max_memory == (uint64_t)2 << 30);
    vq_limits got = {sizeof(vq_limits), 0, 0};
    CHECK_STATUS(vq_get_limits(&got), VQ_STATUS_OK);
    CHECK(got.max_pixels == d.max_pixels && got.max_memory == d.max_memory);
    vq_limits bad = d;
    bad.struct_size = 3;
    CHECK_STATUS(vq_set_limits(&bad), VQ_STATUS_INVALID_ARGUMENT);
    CHECK(contains(vq_last_error_message(), "struct_size"));
    bad = d;
    bad.max_memory = 0;
    CHECK_STATUS(vq_set_limits(&bad), VQ_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(vq_set_limits(NULL), VQ_STATUS_NULL_POINTER);
    CHECK_STATUS(vq_get_limits(NULL), VQ_STATUS_NULL_POINTER);
    CHECK(strcmp(vq_status_name(VQ_STATUS_LIMIT_EXCEEDED), "VQ_STATUS_LIMIT_EXCEEDED") == 0);
}

/* Case 1: small files, huge work. */
static void test_bombs(void) {
    static unsigned char png[1 << 17];
    vq_image *img = NULL;
    uint32_t sizes[] = {8192, 16384, 40000};
    for (int i = 0; i < 3; i++) {
        size_t n = make_png(png, 4, 4, sizes[i], sizes[i]);
        double t = now();
        vq_status st = decode(png, n, false, &img);
        double dt = now() - t;
        CHECK(st == VQ_STATUS_LIMIT_EXCEEDED || st == VQ_STATUS_DECODE);
        CHECK(contains(vq_last_error_message(), "max_pixels") ||
              contains(vq_last_error_message(), "decoding limits"));
        /* Refused from the header (the message names the limit): the time is a figure. */
        printf("  %u x %u PNG bomb refused in %.2f ms\n", sizes[i], sizes[i], dt * 1e3);
        CHECK(img == NULL);
    }
    /* The study, SSIM, the density, the corner detector of a 20000^2 view: refused by the
     * limits before anything is allocated (the pixels are never read). */
    size_t side = 20000;
    unsigned char *big = calloc(side * side, 1);
    CHECK(big != NULL);
    if (!big) return;
    vq_gray_view v = {big, side, side, side};
    vq_generator g = VQ_GENERATOR_CORNER;
    vq_study *study = NULL;
    double t = now();
    CHECK_STATUS(vq_study_new(&v, &g, 1, 1, &study), VQ_STATUS_LIMIT_EXCEEDED);
    CHECK(contains(vq_last_error_message(), "max_pixels"));
    CHECK(study == NULL);
    double mean = 0;
    CHECK_STATUS(vq_ssim(&v, &v, &mean, NULL, 0, 0), VQ_STATUS_LIMIT_EXCEEDED);
    vq_density *dens = NULL;
    CHECK_STATUS(vq_density_new_u8(big, side, side, side, false, 1.0, &dens),
                 VQ_STATUS_LIMIT_EXCEEDED);
    CHECK(dens == NULL);
    vq_points *pts = NULL;
    vq_gftt_params gp = vq_gftt_params_default();
    CHECK_STATUS(vq_good_features_to_track(&v, &gp, &pts), VQ_STATUS_LIMIT_EXCEEDED);
    CHECK(pts == NULL);
    /* A 3000^2 view under the pixel limit but a tiny memory limit: the memory is named. */
    vq_limits l = vq_limits_default();
    l.max_memory = 1 << 20;
    CHECK_STATUS(vq_set_limits(&l), VQ_STATUS_OK);
    vq_gray_view small = {big, 3000, 3000, 3000};
    CHECK_STATUS(vq_study_new(&small, &g, 1, 1, &study), VQ_STATUS_LIMIT_EXCEEDED);
    CHECK(contains(vq_last_error_message(), "max_memory"));
    CHECK(contains(vq_last_error_message(), "vq_set_limits"));
    l = vq_limits_default();
    CHECK_STATUS(vq_set_limits(&l), VQ_STATUS_OK);
    /* A figure, not an assertion: timings are noisy (valgrind, a loaded machine). */
    printf("  the study refusals took %.2f ms\n", (now() - t) * 1e3);
    free(big);
}

/* Case 2: strict decoding. */
static void test_strict_decoding(void) {
    static unsigned char png[1 << 17];
    vq_image *img = NULL;
    size_t n = make_png(png, 16, 16, 16, 16);
    CHECK_STATUS(decode(png, n, false, &img), VQ_STATUS_OK);
    vq_gray_view v;
    if (img) {
        CHECK_STATUS(vq_image_view(img, &v), VQ_STATUS_OK);
        CHECK(v.width == 16 && v.data[17] == 2);
    }
    vq_image_free(img);
    /* Every truncation is refused. */
    int refused = 0;
    for (size_t cut = 1; cut < n; cut++) {
        vq_status st = decode(png, cut, false, &img);
        refused += st == VQ_STATUS_DECODE;
        CHECK(img == NULL);
    }
    CHECK(refused == (int)n - 1);
    /* A broken IEND CRC. */
    png[n - 1] ^= 1;
    CHECK_STATUS(decode(png, n, false, &img), VQ_STATUS_DECODE);
    CHECK(contains(vq_last_error_message(), "CRC"));
    CHECK_STATUS(decode(png, n, true, &img), VQ_STATUS_OK);
    vq_image_free(img);
    png[n - 1] ^= 1;
    /* A missing IEND. */
    CHECK_STATUS(decode(png, n - 12, false, &img), VQ_STATUS_DECODE);
    CHECK(contains(vq_last_error_message(), "IEND"));
    /* PGM samples above maxval. */
    const unsigned char pgm[] = "P5\n2 2\n100\n\x01\x02\x03\xc8";
    CHECK_STATUS(decode(pgm, sizeof pgm - 1, false, &img), VQ_STATUS_DECODE);
    CHECK(contains(vq_last_error_message(), "maxval"));
    CHECK_STATUS(decode(pgm, sizeof pgm - 1, true, &img), VQ_STATUS_OK);
    vq_image_free(img);
    /* A JPEG whose SOF0 claims 16000 x 16000 with a few bytes of data. */
    const unsigned char jpeg[] = {
        0xFF, 0xD8, 0xFF, 0xC0, 0x00, 0x0B, 0x08, 0x3E, 0x80, 0x3E, 0x80, 0x01, 0x01, 0x11,
        0x00, 0xFF, 0xDA, 0x00, 0x08, 0x01, 0x01, 0x00, 0x00, 0x3F, 0x00, 0x12, 0x34, 0x56,
        0xFF, 0xD9};
    double t = now();
    vq_status st = decode(jpeg, sizeof jpeg, false, &img);
    CHECK(st == VQ_STATUS_DECODE);
    printf("  a JPEG forging 16000 x 16000 refused in %.2f ms\n", (now() - t) * 1e3);
    CHECK(img == NULL);
    /* The same without its EOI: truncated. */
    CHECK_STATUS(decode(jpeg, sizeof jpeg - 2, false, &img), VQ_STATUS_DECODE);
    CHECK(contains(vq_last_error_message(), "EOI"));
    /* Options are versioned. */
    vq_load_options o = vq_load_options_default();
    CHECK(o.struct_size == sizeof o && !o.lenient);
    o.struct_size = 1;
    CHECK_STATUS(vq_image_decode(png, n, &o, &img), VQ_STATUS_INVALID_ARGUMENT);
}

/* Case 6: FIFOs and devices refused without blocking; non-UTF-8 paths. */
static void test_paths(void) {
    char fifo[64];
    snprintf(fifo, sizeof fifo, "/tmp/vq_hostile_fifo_%ld", (long)getpid());
    unlink(fifo);
    CHECK(mkfifo(fifo, 0600) == 0);
    vq_image *img = NULL;
    double t = now();
    CHECK_STATUS(vq_image_load(fifo, NULL, &img), VQ_STATUS_IO);
    CHECK(contains(vq_last_error_message(), "not a regular file"));
    CHECK_STATUS(vq_image_load("/dev/zero", NULL, &img), VQ_STATUS_IO);
    CHECK_STATUS(vq_image_load("/tmp", NULL, &img), VQ_STATUS_IO);
    printf("  a FIFO, /dev/zero and a directory refused in %.2f ms\n", (now() - t) * 1e3);
    unlink(fifo);
    static unsigned char png[1 << 16];
    size_t n = make_png(png, 8, 8, 8, 8);
    char path[64];
    snprintf(path, sizeof path, "/tmp/vq_hostile_\xff\xfe_%ld.png", (long)getpid());
    write_file(path, png, n);
    CHECK_STATUS(vq_image_load(path, NULL, &img), VQ_STATUS_OK);
    vq_image_free(img);
    vq_load_options o = vq_load_options_default();
    o.max_file_size = 10;
    CHECK_STATUS(vq_image_load_with_options(path, &o, &img), VQ_STATUS_DECODE);
    CHECK(contains(vq_last_error_message(), "max_file_size"));
    unlink(path);
}

/* Case 3: allocation sizes from the caller. */
static void test_allocations(void) {
    vq_rect d = {0, 0, 100, 100};
    vq_points *pts = NULL;
    CHECK_STATUS(vq_sites_uniform_random(&d, 2147483647u, 1, &pts), VQ_STATUS_LIMIT_EXCEEDED);
    CHECK(contains(vq_last_error_message(), "max_memory"));
    CHECK(pts == NULL);
    /* The Poisson grid of a tiny radius. */
    CHECK_STATUS(vq_sites_poisson_disk(&d, 0.01, 30, 1, &pts), VQ_STATUS_LIMIT_EXCEEDED);
    CHECK(pts == NULL);
}

/* Cases 4 and 5: validated counts. */
static void test_counts(void) {
    vq_density *dens = NULL;
    CHECK_STATUS(vq_density_new_uniform(64, 64, &dens), VQ_STATUS_OK);
    vq_point sites[3] = {{10, 10}, {40, 20}, {30, 50}};
    vq_point out[3];
    size_t count = 0;
    CHECK_STATUS(vq_centroid_sites(dens, sites, 3, 1000000000u, out, &count),
                 VQ_STATUS_INVALID_ARGUMENT);
    CHECK(contains(vq_last_error_message(), "100000"));
    vq_lloyd_options lo = vq_lloyd_options_default();
    lo.max_iterations = SIZE_MAX;
    lo.tolerance = 0;
    size_t steps = 0;
    CHECK_STATUS(vq_lloyd(dens, sites, 3, &lo, out, &count, NULL, 0, &steps, NULL),
                 VQ_STATUS_INVALID_ARGUMENT);
    lo = vq_lloyd_options_default();
    lo.threads = 2000;
    CHECK_STATUS(vq_lloyd(dens, sites, 3, &lo, out, &count, NULL, 0, &steps, NULL),
                 VQ_STATUS_INVALID_ARGUMENT);
    CHECK(contains(vq_last_error_message(), "256"));
    vq_cell_moments m[3];
    CHECK_STATUS(vq_cell_moments_compute(dens, sites, 3, 2000, m), VQ_STATUS_INVALID_ARGUMENT);
    vq_density_free(dens);
    vq_rect d = {0, 0, 100, 100};
    vq_points *pts = NULL;
    CHECK_STATUS(vq_sites_poisson_disk(&d, 5, SIZE_MAX, 1, &pts), VQ_STATUS_INVALID_ARGUMENT);
    unsigned char px[64 * 64];
    for (int i = 0; i < 64 * 64; i++) px[i] = (unsigned char)(i * 7);
    vq_gray_view v = {px, 64, 64, 64};
    vq_generator g = VQ_GENERATOR_GRID;
    vq_study *study = NULL;
    CHECK_STATUS(vq_study_new(&v, &g, 1, SIZE_MAX, &study), VQ_STATUS_INVALID_ARGUMENT);
    /* min_spacing 1e-300 in the histogram generators: quick. */
    memset(px, 9, sizeof px);
    vq_site_cap cap = {2000, 1e-300};
    double t = now();
    CHECK_STATUS(vq_sites_modal(px, 64, 64, 64, &cap, &pts), VQ_STATUS_OK);
    printf("  min_spacing 1e-300 on a flat 64 x 64 image: %.2f ms\n", (now() - t) * 1e3);
    vq_points_free(pts);
}

/* Case 6: non-finite results, scale invariance. */
static void test_results(void) {
    unsigned char px[32 * 32];
    for (int i = 0; i < 32 * 32; i++) px[i] = (unsigned char)((i % 32) * (i / 32) * 5);
    vq_gray_view v = {px, 32, 32, 32};
    float resp[32 * 32];
    vq_corner_params p = vq_corner_params_default();
    p.harris_k = 1e308;
    CHECK_STATUS(vq_corner_harris(&v, &p, resp, 32, 32 * 32), VQ_STATUS_NON_FINITE);
    CHECK(contains(vq_last_error_message(), "Harris k"));
    p = vq_corner_params_default();
    CHECK_STATUS(vq_corner_harris(&v, &p, resp, 32, 32 * 32), VQ_STATUS_OK);
    double sides[] = {1.0, 1e155, 1e-200};
    for (int i = 0; i < 3; i++) {
        double s = sides[i], q = -1;
        vq_point a = {0, 0}, b = {s, 0}, c = {0.5 * s, sqrt(3.0) / 2 * s};
        CHECK_STATUS(vq_triangle_quality(a, b, c, &q), VQ_STATUS_OK);
        CHECK(fabs(q - 1) < 1e-12);
        double tet[12] = {s, s, s, s, -s, -s, -s, s, -s, -s, -s, s};
        CHECK_STATUS(vq_tetrahedron_quality(tet, &q), VQ_STATUS_OK);
        CHECK(fabs(fabs(q) - 1) < 1e-12);
    }
}

int main(void) {
    crc_init();
    test_limits_api();
    test_bombs();
    test_strict_decoding();
    test_paths();
    test_allocations();
    test_counts();
    test_results();
    if (failures) fprintf(stderr, "test_hostile: %d failures\n", failures);
    else printf("test_hostile: all checks passed\n");
    return failures != 0;
}
