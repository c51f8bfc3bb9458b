/*
 * JPEG decoding through the system's libjpeg (libjpeg-turbo on Debian: the library OpenCV's
 * imgcodecs links), so that a JPEG file gives the pixels `cv::imread` gives: the same inverse
 * DCT (libjpeg's default, JDCT_ISLOW), the same chroma upsampling ("fancy", the default), the
 * same colour conversion tables. Compiled by build.rs with the `cc` crate; called by jpeg.rs.
 *
 * Nothing here aborts or prints: libjpeg's fatal errors come back through setjmp/longjmp as a
 * status and a message, its warnings (corrupt or truncated entropy-coded data) are counted and
 * are fatal in strict mode, and a progressive file with more scans than the caller allows is
 * refused while it is read (the scan bomb of a tiny progressive file).
 */
#include <limits.h>
#include <setjmp.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include <jerror.h>
#include <jpeglib.h>

/* The layout jpeg.rs declares (`ShimInfo`). */
typedef struct vq_jpeg_shim_info {
    unsigned int width;
    unsigned int height;
    int components;       /* components of the frame */
    int color_space;      /* J_COLOR_SPACE of the file */
    int progressive;      /* 1 for a progressive (or multi-scan) file */
    unsigned int warnings; /* libjpeg warnings seen (lenient mode goes on after them) */
    unsigned int scans;    /* scans read */
    int error_code;        /* libjpeg's message code of the failure, or VQ_JPEG_OURS/MEMORY */
    char message[JMSG_LENGTH_MAX + 96];
} vq_jpeg_shim_info;

enum { VQ_JPEG_OK = 0, VQ_JPEG_ERROR = 1 };
/* `error_code` of the failures that are not libjpeg's messages. */
enum { VQ_JPEG_OURS = -1, VQ_JPEG_MEMORY = -2 };
/* Output layouts: gray (1 byte per pixel), RGB (3), CMYK (4, as libjpeg gives it). */
enum { VQ_JPEG_OUT_GRAY = 1, VQ_JPEG_OUT_RGB = 3, VQ_JPEG_OUT_CMYK = 4 };

typedef struct shim_err {
    struct jpeg_error_mgr pub; /* first: libjpeg sees a jpeg_error_mgr */
    jmp_buf jump;
    int strict;
    vq_jpeg_shim_info *info;
} shim_err;

typedef struct shim_progress {
    struct jpeg_progress_mgr pub; /* first: libjpeg sees a jpeg_progress_mgr */
    unsigned long max_scans;
    shim_err *err;
} shim_progress;

static void shim_error_exit(j_common_ptr cinfo) {
    shim_err *e = (shim_err *)cinfo->err;
    int code = cinfo->err->msg_code;
    if (code == JERR_OUT_OF_MEMORY || code == JERR_NO_BACKING_STORE) {
        /* Beyond max_memory_to_use, or malloc failed. */
        e->info->error_code = VQ_JPEG_MEMORY;
        snprintf(e->info->message, sizeof e->info->message,
                 "libjpeg needs more memory than the decoding limit max_alloc allows");
    } else {
        e->info->error_code = code;
        (*cinfo->err->format_message)(cinfo, e->info->message);
    }
    longjmp(e->jump, 1);
}

static void shim_emit_message(j_common_ptr cinfo, int level) {
    shim_err *e = (shim_err *)cinfo->err;
    if (level >= 0) {
        return; /* trace messages */
    }
    e->info->warnings++;
    if (e->info->warnings == 1 || e->strict) {
        char text[JMSG_LENGTH_MAX];
        (*cinfo->err->format_message)(cinfo, text);
        snprintf(e->info->message, sizeof e->info->message, "%s%s",
                 e->strict ? "corrupt data (libjpeg warning, fatal in strict mode): " : "", text);
    }
    if (e->strict) {
        e->info->error_code = cinfo->err->msg_code;
        longjmp(e->jump, 1);
    }
}

static void shim_progress_monitor(j_common_ptr cinfo) {
    shim_progress *p = (shim_progress *)cinfo->progress;
    if (!cinfo->is_decompressor) {
        return;
    }
    j_decompress_ptr d = (j_decompress_ptr)cinfo;
    if (d->input_scan_number > 0 && (unsigned long)d->input_scan_number > p->max_scans) {
        p->err->info->error_code = VQ_JPEG_OURS;
        snprintf(p->err->info->message, sizeof p->err->info->message,
                 "the file has more than %lu scans (the limit max_scans)", p->max_scans);
        longjmp(p->err->jump, 1);
    }
}

/*
 * Reads the header of `data` into `info` and, when `out` is not NULL, decodes the image into
 * `out` (`height` rows of `width * out_components` bytes, `out_len` bytes in all) in the layout
 * `out_components` (VQ_JPEG_OUT_*). `max_memory` bounds libjpeg's own allocations (its
 * coefficient buffers), `max_scans` the scans of a progressive file. Returns VQ_JPEG_OK, or
 * VQ_JPEG_ERROR with `info->message` set.
 */
int vq_jpeg_shim_decode(const unsigned char *data, size_t len, int out_components,
                        unsigned char *out, size_t out_len, int strict, unsigned long max_scans,
                        unsigned long max_memory, vq_jpeg_shim_info *info) {
    struct jpeg_decompress_struct cinfo;
    shim_err err;
    shim_progress progress;

    memset(info, 0, sizeof *info);
    memset(&cinfo, 0, sizeof cinfo);
    cinfo.err = jpeg_std_error(&err.pub);
    err.pub.error_exit = shim_error_exit;
    err.pub.emit_message = shim_emit_message;
    err.strict = strict;
    err.info = info;
    if (setjmp(err.jump)) {
        jpeg_destroy_decompress(&cinfo);
        return VQ_JPEG_ERROR;
    }
    jpeg_create_decompress(&cinfo);
    cinfo.mem->max_memory_to_use = max_memory > (unsigned long)LONG_MAX ? LONG_MAX
                                                                        : (long)max_memory;
    progress.pub.progress_monitor = shim_progress_monitor;
    progress.max_scans = max_scans;
    progress.err = &err;
    cinfo.progress = &progress.pub;
    if (len > (size_t)(unsigned long)-1) {
        info->error_code = VQ_JPEG_OURS;
        snprintf(info->message, sizeof info->message, "the file is too large for libjpeg");
        jpeg_destroy_decompress(&cinfo);
        return VQ_JPEG_ERROR;
    }
    jpeg_mem_src(&cinfo, data, (unsigned long)len);
    jpeg_read_header(&cinfo, TRUE);
    info->width = cinfo.image_width;
    info->height = cinfo.image_height;
    info->components = cinfo.num_components;
    info->color_space = (int)cinfo.jpeg_color_space;
    info->progressive = jpeg_has_multiple_scans(&cinfo) ? 1 : 0;
    if (out == NULL) {
        jpeg_destroy_decompress(&cinfo);
        return VQ_JPEG_OK;
    }
    switch (out_components) {
    case VQ_JPEG_OUT_GRAY:
        cinfo.out_color_space = JCS_GRAYSCALE;
        break;
    case VQ_JPEG_OUT_RGB:
        cinfo.out_color_space = JCS_RGB;
        break;
    case VQ_JPEG_OUT_CMYK:
        cinfo.out_color_space = JCS_CMYK;
        break;
    default:
        info->error_code = VQ_JPEG_OURS;
        snprintf(info->message, sizeof info->message, "bad output layout %d", out_components);
        jpeg_destroy_decompress(&cinfo);
        return VQ_JPEG_ERROR;
    }
    jpeg_start_decompress(&cinfo);
    {
        size_t row = (size_t)cinfo.output_width * (size_t)cinfo.output_components;
        if (cinfo.output_components != out_components || cinfo.output_width != info->width ||
            cinfo.output_height != info->height || row == 0 ||
            (size_t)cinfo.output_height > out_len / row) {
            info->error_code = VQ_JPEG_OURS;
            snprintf(info->message, sizeof info->message,
                     "libjpeg's output (%u x %u x %d) does not fit the buffer",
                     cinfo.output_width, cinfo.output_height, cinfo.output_components);
            jpeg_destroy_decompress(&cinfo);
            return VQ_JPEG_ERROR;
        }
        while (cinfo.output_scanline < cinfo.output_height) {
            JSAMPROW rows[1];
            rows[0] = out + (size_t)cinfo.output_scanline * row;
            if (jpeg_read_scanlines(&cinfo, rows, 1) != 1) {
                info->error_code = VQ_JPEG_OURS;
                snprintf(info->message, sizeof info->message,
                         "libjpeg returned no row at row %u", cinfo.output_scanline);
                jpeg_destroy_decompress(&cinfo);
                return VQ_JPEG_ERROR;
            }
        }
    }
    jpeg_finish_decompress(&cinfo);
    info->scans = cinfo.input_scan_number > 0 ? (unsigned int)cinfo.input_scan_number : 0;
    jpeg_destroy_decompress(&cinfo);
    return VQ_JPEG_OK;
}

/* sizeof(vq_jpeg_shim_info), checked by jpeg.rs against its declaration. */
size_t vq_jpeg_shim_info_size(void) { return sizeof(vq_jpeg_shim_info); }
