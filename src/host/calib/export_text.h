/*
 * Private to src/host/calib/export*.c: the number and text writing the export formats share.
 *
 *   static void write_it(FILE *f, const void *arg) { ... ex_put_num(f, v); ... }
 *   rc = ex_text(write_it, &args, &text, err, errlen);      (text malloc'ed, or NULL)
 *   rc = ex_write_text(path, rc, text, err, errlen);         (written atomically, freed)
 */
#ifndef EIGCAL_HOST_EXPORT_TEXT_H
#define EIGCAL_HOST_EXPORT_TEXT_H

#include <stddef.h>
#include <stdio.h>

/* A double with 17 significant digits that YAML and JSON readers take as a float (never an
 * int): "1.0", not "1". */
void ex_put_num(FILE *f, double v);

/* label (written as it is), then v as ex_put_num writes it. */
void ex_put_labeled(FILE *f, const char *label, double v);

/* open, the n numbers separated by ", ", close. */
void ex_put_list(FILE *f, const double *v, int n, const char *open, const char *close);

/* The text write(f, arg) writes, malloc'ed into *text. Returns 0, or -ENOMEM with err
 * filled and *text NULL. */
int ex_text(void (*write)(FILE *f, const void *arg), const void *arg, char **text, char *err,
            size_t errlen);

/* When rc is 0, text written atomically to path (eigcal_atomic_write_buffer); text is freed
 * either way. Returns rc when it is not 0, else 0 or the write's negative errno with err
 * filled. */
int ex_write_text(const char *path, int rc, char *text, char *err, size_t errlen);

#endif
