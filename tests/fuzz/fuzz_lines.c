/* libFuzzer harness: the lines file reader (host/io/lines_io.h). Every accepted input must
 * format and read back to the same set (the writer's promise of exact round trips). */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "host/io/lines_io.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    struct eigcal_lineset a, b;
    char err[512], *text;
    size_t len;

    if (eigcal_lineset_parse((const char *)data, size, "fuzz", &a, err, sizeof err) != 0) {
        if (err[0] == '\0')
            abort(); /* a refusal always says why */
        return 0;
    }
    if (eigcal_lineset_format(&a, &text, &len, err, sizeof err) != 0)
        abort();
    if (eigcal_lineset_parse(text, len, "fuzz-again", &b, err, sizeof err) != 0)
        abort();
    if (a.nlines != b.nlines || a.npoints != b.npoints || a.ngroups != b.ngroups ||
        a.northo != b.northo || a.width != b.width || a.height != b.height ||
        memcmp(a.xy, b.xy, sizeof *a.xy * 2 * (size_t)a.npoints) != 0 ||
        memcmp(a.line_start, b.line_start, sizeof *a.line_start * ((size_t)a.nlines + 1)) != 0)
        abort();
    free(text);
    eigcal_lineset_free(&a);
    eigcal_lineset_free(&b);
    return 0;
}
