/* libFuzzer harness: the PNG reader (host/io/png_io.h), through both entry points. The
 * reader takes a path, so each input is written to a file in TMPDIR first. An accepted
 * image must be within the documented limits and hold samples in 0..1. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "host/io/png_io.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char path[256];

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    struct eigcal_grayf g;
    struct eigcal_img8 im;
    char err[512];
    FILE *f;
    size_t i, n;

    if (path[0] == '\0') {
        const char *t = getenv("TMPDIR");
        int fd;
        snprintf(path, sizeof path, "%s/eigcal-fuzz-png-XXXXXX", t != NULL ? t : "/tmp");
        fd = mkstemp(path);
        if (fd < 0)
            abort();
        close(fd);
    }
    f = fopen(path, "wb");
    if (f == NULL || (size > 0 && fwrite(data, 1, size, f) != size) || fclose(f) != 0)
        abort();
    err[0] = '\0';
    if (eigcal_png_read_gray(path, &g, err, sizeof err) == 0) {
        n = (size_t)g.width * (size_t)g.height;
        if (g.width < 1 || g.height < 1 || g.width > EIGCAL_PNG_MAX_DIM ||
            g.height > EIGCAL_PNG_MAX_DIM || (long)n > EIGCAL_PNG_MAX_PIXELS)
            abort();
        for (i = 0; i < n; i++)
            if (!(g.data[i] >= 0.0f && g.data[i] <= 1.0f))
                abort();
        eigcal_grayf_free(&g);
    } else if (err[0] == '\0' || g.data != NULL) {
        abort();
    }
    err[0] = '\0';
    if (eigcal_png_read8(path, 0, &im, err, sizeof err) == 0) {
        if (im.width < 1 || im.height < 1 || (im.channels != 1 && im.channels != 3) ||
            im.stride < (size_t)im.width * (size_t)im.channels)
            abort();
        eigcal_img8_free(&im);
    } else if (err[0] == '\0' || im.data != NULL) {
        abort();
    }
    return 0;
}
