/* libFuzzer harness: the calibration JSON reader (host/io/calib_io.h). An accepted file must
 * format and read back to the same model. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "host/io/calib_io.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/* Both large (about 50 kB each): static rather than on the fuzzer's stack. */
static struct eigcal_calib a, b;

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char err[512], *text;
    int k;

    if (eigcal_calib_parse((const char *)data, size, "fuzz", &a, err, sizeof err) != 0) {
        if (err[0] == '\0')
            abort();
        return 0;
    }
    if (eigcal_calib_format(&a, &text, err, sizeof err) != 0)
        return 0; /* e.g. an r_theta value that is not finite: the writer may refuse */
    if (eigcal_calib_parse(text, strlen(text), "fuzz-again", &b, err, sizeof err) != 0)
        abort();
    if (a.width != b.width || a.height != b.height || a.model.projection != b.model.projection ||
        a.model.degree != b.model.degree || a.model.f != b.model.f || a.model.u0 != b.model.u0 ||
        a.model.v0 != b.model.v0 || a.model.f0 != b.model.f0)
        abort();
    for (k = 0; k < a.model.degree; k++)
        if (a.model.a[k] != b.model.a[k])
            abort();
    free(text);
    return 0;
}
