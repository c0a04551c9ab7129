#include "host/calib/export_text.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

#include "host/util/atomic.h"

void ex_put_num(FILE *f, double v)
{
    char buf[64];
    snprintf(buf, sizeof buf, "%.17g", v);
    if (!strpbrk(buf, ".eEni")) strcat(buf, ".0");
    fputs(buf, f);
}

void ex_put_labeled(FILE *f, const char *label, double v)
{
    fputs(label, f);
    ex_put_num(f, v);
}

void ex_put_list(FILE *f, const double *v, int n, const char *open, const char *close)
{
    int i;
    fputs(open, f);
    for (i = 0; i < n; i++) {
        if (i) fputs(", ", f);
        ex_put_num(f, v[i]);
    }
    fputs(close, f);
}

int ex_text(void (*write)(FILE *f, const void *arg), const void *arg, char **text, char *err,
            size_t errlen)
{
    char *buf = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&buf, &len);
    int bad;

    *text = NULL;
    if (!f) {
        eigcal_set_err(err, errlen, "out of memory");
        return -ENOMEM;
    }
    write(f, arg);
    bad = ferror(f);
    if (fclose(f) != 0 || bad) {
        free(buf);
        eigcal_set_err(err, errlen, "out of memory");
        return -ENOMEM;
    }
    *text = buf;
    return 0;
}

int ex_write_text(const char *path, int rc, char *text, char *err, size_t errlen)
{
    if (rc == 0) rc = eigcal_atomic_write_buffer(path, text, strlen(text), err, errlen);
    free(text);
    return rc;
}
